"""How a simulated vehicle behaves on its link: the typed, immutable settings of
:class:`VehicleCore`.

One frozen dataclass, validated on construction (a bad value raises
:class:`~simulator.errors.SimulatorParameterError` naming the field), handed to every part of the
vehicle that needs a setting: radio airtime and queueing (transmitter), stream rates
(telemetry), mission-protocol timing (missions), planning limits (helm) and the signing
bounds (core).
"""

from __future__ import annotations

from dataclasses import dataclass

from dialect.messages import GCS_SYSTEM_ID
from dialect.units import BAUD, BITS_PER_BYTE_8N1
from planner.limits import VehicleLimits
from simulator.errors import SimulatorParameterError


@dataclass(frozen=True)
class VehicleConfig:
    """Protocol settings of a simulated vehicle.

    Attributes
    ----------
    baud : float
        Radio baud rate (bit/s) for airtime accounting; a frame of ``n`` bytes occupies the
        transmitter for ``n · bits_per_byte / baud`` s.
    bits_per_byte : int
        10 for 8N1.
    free_jitter_s : float
        Without a link plan, each frame waits a random time up to this (s) before it goes
        (unscheduled ALOHA access), so that boats started together do not always collide.
    listen_s : float
        After switch-on, until it hears a GCS beacon, the boat sends only its HEARTBEAT this long
        (s; times ``link_time_scale``), then streams freely: boats switched on with their fleet
        do not bury the GCS's first beacons and join windows under their free streams. 0: stream
        at once (a boat alone with a standard GCS).
    plan_timeout_s : float
        Without a beacon for this long (s; times ``link_time_scale``) the boat gives its slot up,
        as the GCS releases the slot of a vessel it does not hear (its ``release_slot_after_s``).
    free_rate_hz, free_batch_len : float, int
        Sample rate and batch length before any link plan (a stand-alone boat).
    std_interval_s : float
        Interval of the standard streams without a link plan (s; 0 = off).
    heartbeat_interval_s : float
    origin_interval_s : float
        Origin report period until the GCS has sent an origin (s).
    progress_interval_s : float
        PATH_ACK progress period without a link plan (s; with one: once per cycle).
    min_gap_s : float
        Smallest spacing between two frames (s), whatever the airtime.
    queue_frames : int
        Telemetry frames queued at most; the oldest is dropped beyond (acks never are).
    mission_item_timeout_s : float
        Re-request a mission item after this long without it (s of the core's clock).
    mission_retries : int
    standard_only : bool
        Behave as a stock ArduPilot boat: no oceano messages in or out, standard streams at
        typical ArduPilot rates.
    gcs_sysid : int
        System id whose HEARTBEAT is the link plan's beacon.
    limits : VehicleLimits
        For planning standard missions on board.
    spacing_m : float
        Sub-waypoint spacing of missions planned on board (m).
    join_distance_m : float
        A mission starts with a leg from the boat's position when it is farther than this
        from the first waypoint (m).
    link_time_scale : float
        Simulated seconds per second of the GCS's clock. A link plan's cycle, slot and
        standard-stream interval are multiplied by it, so that a sped-up simulation keeps
        to the slots of a GCS that plans in wall-clock time. 1 (``oceano sim``) for a GCS
        on the simulation's scaled clock. Airtime is always simulated time.
    signing_max_lead_s : float or None
        With signing keys and a clock (UTC, see :class:`VehicleCore`): how far a signed uplink
        timestamp may lead the boat's clock (s) before the frame is refused as ``FUTURE``
        (``rejected_future``). 10 s, the GCS's bound on telemetry (``admission.max_lead_s``):
        GNSS and NTP clocks agree to well under a second, and a frame a key holder dates
        further ahead could lock the genuine GCS's stream for as long. None: no bound.
    signing_window_s : float
        With signing keys and a clock: how far behind the boat's clock (or the newest timestamp
        it accepted) a new signed stream may start (s). 10 s: a fresh verifier (a rebooted
        boat, or one that forgot a locked stream) takes no frame recorded longer ago, yet a
        GCS frame that waited a few radio cycles in a queue still starts its stream. Keep it
        at least ``signing_max_lead_s``: then a timestamp that led by up to that much cannot
        keep a newly started stream of the genuine GCS out. Without a clock pymavlink's 60 s
        apply (the newest accepted timestamp is then the only reference).
    depth_queue_cells : int
        Closed survey cells (:meth:`VehicleCore.queue_depth`) waiting for OCEANO_DEPTH_CELLS at
        most; beyond, the oldest is dropped and counted (``depth_cells_dropped``). Room for a
        survey's backlog (a cell ~0.3 kB: 10 MB), which drains in the slots after the lines.
    depth_min_cells : int
        A depth frame waits until this many cells are queued (to amortise its ~30 B of header and
        framing) or its oldest cell is ``depth_max_age_s`` old (s).
    depth_step_m : float
        The depth frames' depth step (m, a whole mm; :func:`dialect.depth_codec.depth_step_for`).
    downlink : str
        ``"telemetry"``: OCEANO_TELEMETRY frames that carry the status (mode, arming, path
        progress); under a link plan they stand for the HEARTBEAT, the progress PATH_ACK and
        the answer to an accepted window, which then stay off the radio. ``"batch"``:
        OCEANO_SAMPLE_BATCH with HEARTBEAT and PATH_ACK (the encoding before it, kept to
        compare).
    radio_heartbeat_s : float or None
        Under a link plan, a HEARTBEAT every this many seconds (simulated) so that a radio which
        reports after HEARTBEATs (SiK) reports to the boat (:mod:`simulator.vehicle.radioflow`):
        None (default) every 5 s once the radio has reported, 0 never.
    max_frame_bytes : int or None
        The radio's packet (B): no frame the boat builds for a slot (telemetry, depth cells) is
        longer, signature included; None: no limit beyond the slot's. 250 for a SiK radio (118
        with ECC), 256 for an XBee (:data:`simulator.radio.profiles.MAX_FRAME_BYTES`).
    """

    baud: float = float(BAUD)
    bits_per_byte: int = BITS_PER_BYTE_8N1
    free_rate_hz: float = 5.0
    free_batch_len: int = 10
    free_jitter_s: float = 0.4
    listen_s: float = 5.0
    plan_timeout_s: float = 30.0
    std_interval_s: float = 5.0
    heartbeat_interval_s: float = 1.0
    origin_interval_s: float = 10.0
    progress_interval_s: float = 1.0
    min_gap_s: float = 0.002
    queue_frames: int = 64
    mission_item_timeout_s: float = 1.5
    mission_retries: int = 5
    standard_only: bool = False
    gcs_sysid: int = GCS_SYSTEM_ID
    limits: VehicleLimits = VehicleLimits()
    spacing_m: float = 1.0
    join_distance_m: float = 3.0
    link_time_scale: float = 1.0
    signing_max_lead_s: float | None = 10.0
    signing_window_s: float = 10.0
    downlink: str = "telemetry"
    depth_queue_cells: int = 32_768
    depth_min_cells: int = 32
    depth_max_age_s: float = 12.0
    depth_step_m: float = 0.01
    radio_heartbeat_s: float | None = None
    max_frame_bytes: int | None = None

    def __post_init__(self) -> None:
        if self.downlink not in ("telemetry", "batch"):
            raise SimulatorParameterError(
                f"VehicleConfig.downlink = {self.downlink!r}: need 'telemetry' or 'batch'"
            )
        for name in (
            "baud",
            "free_rate_hz",
            "link_time_scale",
            "heartbeat_interval_s",
            "origin_interval_s",
            "plan_timeout_s",
            "progress_interval_s",
            "mission_item_timeout_s",
            "spacing_m",
        ):
            if not getattr(self, name) > 0:
                raise SimulatorParameterError(
                    f"VehicleConfig.{name} = {getattr(self, name)!r}: must be > 0"
                )
        if not 1 <= self.free_batch_len <= 255:
            raise SimulatorParameterError(
                f"VehicleConfig.free_batch_len = {self.free_batch_len!r}: need 1..255"
            )
        if not self.listen_s >= 0:
            raise SimulatorParameterError(
                f"VehicleConfig.listen_s = {self.listen_s!r}: must be >= 0"
            )
        if not self.queue_frames >= 1:
            raise SimulatorParameterError(
                f"VehicleConfig.queue_frames = {self.queue_frames!r}: must be >= 1"
            )
        if not (self.depth_queue_cells >= 1 and self.depth_min_cells >= 1):
            raise SimulatorParameterError(
                f"VehicleConfig.depth_queue_cells = {self.depth_queue_cells!r}, depth_min_cells = "
                f"{self.depth_min_cells!r}: must be >= 1"
            )
        if not (self.depth_max_age_s > 0 and self.depth_step_m > 0):
            raise SimulatorParameterError(
                f"VehicleConfig.depth_max_age_s = {self.depth_max_age_s!r}, depth_step_m = "
                f"{self.depth_step_m!r}: must be > 0"
            )
        if self.radio_heartbeat_s is not None and not (
            self.radio_heartbeat_s >= 0 and self.radio_heartbeat_s < float("inf")
        ):
            raise SimulatorParameterError(
                f"VehicleConfig.radio_heartbeat_s = {self.radio_heartbeat_s!r}: must be >= 0"
            )
        if self.max_frame_bytes is not None and not 64 <= self.max_frame_bytes <= 280:
            raise SimulatorParameterError(
                f"VehicleConfig.max_frame_bytes = {self.max_frame_bytes!r}: need 64..280 (or None)"
            )
        if not self.std_interval_s >= 0:
            raise SimulatorParameterError(
                f"VehicleConfig.std_interval_s = {self.std_interval_s!r}: must be >= 0"
            )
        if self.signing_max_lead_s is not None and not self.signing_max_lead_s >= 0:
            raise SimulatorParameterError(
                f"VehicleConfig.signing_max_lead_s = {self.signing_max_lead_s!r}: "
                "must be >= 0 (or None)"
            )
        if not self.signing_window_s >= 0:
            raise SimulatorParameterError(
                f"VehicleConfig.signing_window_s = {self.signing_window_s!r}: must be >= 0"
            )


__all__ = ["VehicleConfig"]
