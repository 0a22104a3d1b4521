"""The MAVLink vehicle of the SITL boat: a sans-IO protocol core on top of the physics.

:class:`VehicleCore` is one boat's autopilot as the outside world sees it. It takes bytes
(``receive(data, now_s)``) and gives bytes (``poll(now_s)``), never touches a socket or a
clock, and is handed the boat's sensor readings and navigation estimate by its owner
(``observe``), which steps the physics separately (:class:`simulator.boat.Fleet`). It speaks
enough of ArduPilot Rover (FRAME_CLASS boat) for stock ground stations and the oceano dialect
besides, by composing one part per role, each given its collaborators explicitly: the
:class:`~simulator.vehicle.transmitter.Transmitter` (queues, slots, airtime), the
:class:`~simulator.vehicle.telemetry.TelemetryStreams` (what is sent and when), the
:class:`~simulator.vehicle.helm.Helm` (mode, arming, what the follower follows), the
:class:`~simulator.vehicle.commands.Commands` (commands and parameters), the
:class:`~simulator.vehicle.missions.MissionServer` (the mission protocol, sans-IO) and the
:class:`~simulator.vehicle.uplink.OceanoUplink` (windows, guidance, origin, link plan). The
core parses and authenticates what comes in, routes each message to its part and keeps the
boat's clock.

Signing, the boat's trust boundary: with keys, only signed uplink with a fresh timestamp
takes effect (:class:`dialect.signing.SignatureVerifier`), judged against the boat's UTC
(``signing_clock``, or ``utc_at_boot_s`` plus simulated time). A signed timestamp more than
``VehicleConfig.signing_max_lead_s`` (10 s) ahead of that clock is refused and counted
(``rejected_future``), so one frame from a key holder dated a year ahead cannot lock the
genuine GCS's stream for a year. Should a stream still lead the boat's clock (the clock stepped
back), the way back in: when the GCS-loss failsafe (``FS_GCS_TIMEOUT``) fires, the boat forgets
every stream whose last timestamp leads its clock (``signing_unlocks``), and the GCS's next
frame starts a new stream.
A new stream, after that or after a reboot, must start within
``VehicleConfig.signing_window_s`` (10 s) of the clock, so frames recorded earlier (a
previous boot's among them) are refused from the first frame on. Without a clock the verifier
behaves as pymavlink's: no lead bound, 60 s from the newest timestamp, nothing forgotten.
With a clock, one frame moves a stream's timestamp at most to the clock's now (see
:mod:`dialect.signing`), so a key holder's frames dated ahead (inside the lead bound) lock
nobody out in the first place.

Keys that isolate: a boat with a key of its own takes the fleet key (``broadcast_keys``) only
for what the GCS broadcasts to every boat (:data:`BROADCAST_MSGIDS`: the beacon and the join
window), so a boat that holds the fleet key cannot command, re-plan or re-route another boat.
:meth:`VehicleCore.rekey` swaps the keys while running (a rotation: the new key and the previous
one verify; telemetry is signed with the new one at once, the GCS having reloaded first).

Conventions (ArduPilot's where the issue is silent): mission item 0 is the home position
and is not navigated; items from seq 1 are, and MISSION_ITEM_REACHED is sent for each of
them. At the end of an oceano path (LAST window) or of a mission the mode stays AUTO and
the guidance holds station at the last point.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping
from dataclasses import replace

import numpy as np

import dialect as mav
from dialect.modes import RoverMode
from dialect.params import Param
from dialect.signing import SignatureVerifier, unix_to_ticks
from dialect.soundings import DEFAULT_CELL_M, DepthReport
from dialect.stream import REJECTED_KINDS, Frame, FrameParser
from dialect.units import e7_to_deg
from planner import GeoOrigin
from simulator.errors import SimulatorParameterError
from simulator.guidance import PathFollower
from simulator.radio.sik import MSG_ID_RADIO_STATUS
from simulator.sensors import SensorReading
from simulator.vehicle.commands import COMMAND_MESSAGES, Commands, Parameters
from simulator.vehicle.config import VehicleConfig
from simulator.vehicle.helm import Helm, VehicleGuidance
from simulator.vehicle.join import Joining
from simulator.vehicle.missions import (
    MISSION_MESSAGES,
    CurrentRequested,
    MissionCleared,
    MissionEvent,
    MissionItem,
    MissionServer,
    MissionStored,
    Reply,
    waypoint_items,
)
from simulator.vehicle.state import BoatState, Following, GnssFix, ReportedFrame, Whereabouts
from simulator.vehicle.telemetry import DepthFrames, TelemetryStreams
from simulator.vehicle.transmitter import LinkSchedule, Transmitter
from simulator.vehicle.uplink import UPLINK_MESSAGES, OceanoUplink

_ITEMS = frozenset({mav.MAVLINK_MSG_ID_MISSION_ITEM, mav.MAVLINK_MSG_ID_MISSION_ITEM_INT})


class VehicleStats(Mapping):
    """The counters of the core and its parts, read live as one mapping (``stats["frames_in"]``)."""

    def __init__(self, *parts: dict[str, int]) -> None:
        self._where = {key: part for part in parts for key in part}

    def __getitem__(self, key: str) -> int:
        return self._where[key][key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._where)

    def __len__(self) -> int:
        return len(self._where)

    def __repr__(self) -> str:
        return repr(dict(self))


#: What the GCS sends every boat alike, signed with the fleet key even to a boat with its own key:
#: the beacon (HEARTBEAT) and the join window.
BROADCAST_MSGIDS = frozenset({mav.MAVLINK_MSG_ID_HEARTBEAT, mav.MAVLINK_MSG_ID_OCEANO_JOIN_WINDOW})


def _broadcast(keys) -> dict[int, tuple[bytes, ...]]:
    """``msgid_keys`` for a verifier: ``keys`` may sign only :data:`BROADCAST_MSGIDS`."""
    keys = tuple(keys or ())
    return dict.fromkeys(BROADCAST_MSGIDS, keys) if keys else {}


class VehicleCore:
    """One boat's MAVLink endpoint, sans-IO.

    Parameters
    ----------
    sysid : int
        MAVLink system id (1..254).
    follower : PathFollower
        The boat's guidance; the core loads windows and missions into it. Put
        :attr:`guidance` where the fleet calls the follower (``fleet.followers[i]``).
    origin : GeoOrigin
        Origin of the physics frame (local ENU); also the reported origin until the GCS
        sends another.
    config : VehicleConfig
    boot_s : float
        Time the boat booted (``time_boot_ms`` counts from it).
    compid : int
    datagram : bool
        Every ``receive`` holds whole frames (UDP); False for a byte stream (serial).
    signing_keys : sequence of bytes, optional
        32-byte MAVLink 2 signing keys (the fleet's and/or this boat's own). When given, every
        frame the boat receives must be signed with one of them and carry a fresh timestamp
        (GCS HEARTBEATs too, since they feed the failsafe); the others are dropped and counted
        in ``stats`` as ``rejected_unsigned``, ``rejected_bad_signature``, ``rejected_replay``
        and ``rejected_future``. Without keys everything is accepted (stock clients).
    broadcast_keys : sequence of bytes, optional
        Keys (the fleet key, beside ``signing_keys`` = the boat's own) that verify only
        :data:`BROADCAST_MSGIDS`.
    sign_telemetry : bool
        Sign what the boat sends with the first of ``signing_keys``.
    signing_clock : callable, optional
        The boat's UTC as a Unix time (s), as its GNSS receiver gives it: the verifier's
        reference for the replay window and the lead bound, and the telemetry timestamps (see
        :class:`dialect.signing.SignatureVerifier`). ``oceano sim`` passes :func:`time.time`.
    utc_at_boot_s : float, optional
        For a simulated-clock run instead of ``signing_clock``: the Unix time (s) at
        ``boot_s``; the boat's UTC is then ``utc_at_boot_s + (now_s − boot_s)`` with ``now_s``
        the latest time its owner handed to :meth:`receive` or :meth:`poll` (not the physics'
        time in :meth:`observe`, which may run up to a control tick ahead), which is what a
        GNSS receiver in the simulation would report. Only sound when the GCS signs on the
        same clock: a GCS that signs with the wall clock beside a simulation that runs faster
        than real time drifts behind it, so there is no default. Neither given: the verifier
        has no clock (no lead bound, no reboot protection, no lock-out recovery).
    """

    def __init__(
        self,
        sysid: int,
        follower: PathFollower,
        origin: GeoOrigin,
        config: VehicleConfig | None = None,
        *,
        boot_s: float = 0.0,
        compid: int = mav.MAV_COMP_ID_AUTOPILOT1,
        datagram: bool = True,
        signing_keys: list[bytes] | tuple[bytes, ...] | None = None,
        sign_telemetry: bool = False,
        signing_clock: Callable[[], float] | None = None,
        utc_at_boot_s: float | None = None,
        broadcast_keys: list[bytes] | tuple[bytes, ...] = (),
    ) -> None:
        if not 1 <= sysid <= 254:
            raise SimulatorParameterError(f"sysid = {sysid!r}: need 1..254")
        keys = tuple(signing_keys or ())
        if sign_telemetry and not keys:
            raise SimulatorParameterError("sign_telemetry = True: needs signing_keys")
        if signing_clock is not None and utc_at_boot_s is not None:
            raise SimulatorParameterError(
                "signing_clock and utc_at_boot_s: give one clock, not both"
            )
        self.sysid = int(sysid)
        self.compid = int(compid)
        self._config = cfg = VehicleConfig() if config is None else config
        self.follower = follower
        self.boot_s = float(boot_s)
        self._now_s = self.boot_s  # latest time the owner handed in (the simulated GNSS clock)
        self._utc_at_boot_s = None if utc_at_boot_s is None else float(utc_at_boot_s)
        if utc_at_boot_s is not None:
            signing_clock = self._simulated_utc
        self._signing_clock = signing_clock
        self.verifier = None
        if keys:
            window_s = cfg.signing_window_s if signing_clock is not None else 60.0
            self.verifier = SignatureVerifier(
                keys,
                clock=signing_clock,
                replay_window_s=window_s,
                max_lead_s=cfg.signing_max_lead_s,
                msgid_keys=_broadcast(broadcast_keys),
            )
        self._failsafe_seen = False  # the follower's failsafe at the last look (lock-out recovery)
        self._parser = FrameParser(datagram=datagram, verifier=self.verifier)
        self.sign_telemetry = bool(sign_telemetry)
        self.on_statustext: Callable[[str], None] | None = None
        # The parts, each with its collaborators.
        self.frame = ReportedFrame(origin)
        self.where = Whereabouts(BoatState(self.boot_s))
        joining = (
            None
            if cfg.standard_only
            else Joining(
                self.sysid, [sysid, int(boot_s * 1000) & 0xFFFFFFFF], self.boot_s, cfg.listen_s
            )
        )
        self.schedule = LinkSchedule(joining, cfg.link_time_scale, cfg.plan_timeout_s)
        self.missions = MissionServer(cfg.mission_item_timeout_s, cfg.mission_retries)
        self.tx = Transmitter(
            self.sysid,
            self.compid,
            cfg,
            self.schedule,
            seed=[sysid, int(boot_s * 1000) & 0xFFFFFFFF],
            signing_key=keys[0] if self.sign_telemetry else None,
            signing_clock=signing_clock,
        )
        self.helm = Helm(
            follower, self.missions, self.tx, self.where, self.frame, cfg, self.statustext
        )
        self.telemetry = TelemetryStreams(
            self.sysid, self.boot_s, cfg, self.frame, self.where, self.schedule, self.tx, self.helm
        )
        self.parameters = Parameters(self.sysid, follower, self.helm)
        self.commands = Commands(
            self.helm, self.parameters, self.telemetry, self.where, self.frame, self.tx
        )
        self.uplink = OceanoUplink(
            cfg, self.helm, self.frame, self.schedule, self.telemetry, self.tx
        )
        #: The survey's depth summaries: see :meth:`queue_depth`.
        self.depth = DepthFrames(cfg, self.telemetry.scratch)
        if not cfg.standard_only:
            self.tx.filler = self.depth
        self._counts = {"frames_in": 0, "bad_in": 0}
        self._signing_counts = {
            "rejected_unsigned": 0,
            "rejected_bad_signature": 0,
            "rejected_replay": 0,
            "rejected_future": 0,
            "signing_unlocks": 0,
        }
        #: Counters: frames and bytes out, telemetry dropped, frames in, bad and refused frames in,
        #: unsupported commands, signing unlocks.
        self.stats = VehicleStats(
            self.tx.stats,
            self._counts,
            self.commands.stats,
            self._signing_counts,
            self.depth.stats,
        )

    def rekey(
        self,
        signing_keys: list[bytes] | tuple[bytes, ...],
        broadcast_keys: list[bytes] | tuple[bytes, ...] = (),
    ) -> None:
        """New keys while running (``oceano sim`` on SIGHUP): the first of ``signing_keys`` signs
        the telemetry from now on; all of them (a rotation's new and previous key) verify.

        Raises
        ------
        SimulatorParameterError
            When the boat was made without keys (signing cannot be turned on while running).
        dialect.signing.SigningKeyError
            A key that is not 32 bytes, or none; the keys stay as they were.
        """
        if self.verifier is None:
            raise SimulatorParameterError(
                f"sysid {self.sysid}: rekey: this boat was started without keys"
            )
        self.verifier.rekey(tuple(signing_keys), _broadcast(broadcast_keys))
        if self.sign_telemetry:
            self.tx.set_signing_key(signing_keys[0])

    # -- the parts' state, as the owner and the tests see it -------------------------------
    @property
    def config(self) -> VehicleConfig:
        """The configuration, with the planning limits as the parameters have set them."""
        if self.helm.limits is self._config.limits:
            return self._config
        return replace(self._config, limits=self.helm.limits)

    @property
    def guidance(self) -> VehicleGuidance:
        """Put this where the fleet calls the follower (``fleet.followers[i]``)."""
        return self.helm.guidance

    @property
    def state(self) -> BoatState:
        return self.where.state

    @state.setter
    def state(self, state: BoatState) -> None:
        self.where.state = state

    @property
    def home(self) -> tuple[float, float] | None:
        """Home (lat, lon in degrees); None until the first observation."""
        return self.where.home

    @home.setter
    def home(self, home: tuple[float, float] | None) -> None:
        self.where.home = home

    @property
    def world_origin(self) -> GeoOrigin:
        return self.frame.world_origin

    @property
    def origin(self) -> GeoOrigin:
        """The origin of reported and received local coordinates."""
        return self.frame.origin

    @property
    def plan(self):
        """The link plan in force (simulated time), or None."""
        return self.schedule.plan

    @property
    def cell_m(self) -> float:
        """The survey lattice's cell size (m) the link plan in force gives (``cell_dm``), or the
        default 5 m without one: what an on-board gridder grids the soundings in."""
        plan = self.schedule.plan
        return plan.cell_m if plan is not None else DEFAULT_CELL_M

    @property
    def beacon_s(self) -> float | None:
        return self.schedule.beacon_s

    @property
    def beacons(self) -> int:
        return self.schedule.beacons

    @property
    def active(self) -> Following | None:
        """What the follower holds: an oceano path, the mission, or None."""
        return self.helm.following

    @property
    def reference_xy(self) -> np.ndarray:
        """Sub-waypoints of the path being followed (physics frame), shape (M, 2), for plots."""
        return self.helm.reference_xy

    @property
    def items(self) -> list[MissionItem]:
        return self.missions.items

    @property
    def mission_current(self) -> int:
        return self.helm.mission_current

    @property
    def mission_complete(self) -> bool:
        return self.helm.mission_complete

    @property
    def params(self) -> dict[str, Param]:
        return self.parameters.params

    @property
    def queued(self) -> tuple[int, int]:
        """(acknowledgements, telemetry frames) waiting."""
        return self.tx.queued

    def airtime_s(self, nbytes: int) -> float:
        return self.tx.airtime_s(nbytes)

    def slot_window(self, now_s: float) -> tuple[float, float] | None:
        return self.schedule.slot_window(now_s)

    def next_slot_start(self, now_s: float) -> float | None:
        return self.schedule.next_slot_start(now_s)

    def stream_interval_s(self, msgid: int) -> float:
        return self.telemetry.stream_interval_s(msgid)

    def time_boot_ms(self, t_s: float) -> int:
        return self.telemetry.time_boot_ms(t_s)

    def set_origin(self, origin: GeoOrigin) -> None:
        """Make ``origin`` the frame of reported and received local coordinates."""
        self.frame.set_origin(origin)

    # -- what the owner may ask of the autopilot directly -------------------------------------
    def set_armed(self, armed: bool) -> None:
        self.helm.set_armed(armed)

    def set_mode(self, mode: RoverMode) -> None:
        self.helm.set_mode(mode)

    def start_mission(self, first_seq: int | None) -> bool:
        return self.helm.start_mission(first_seq)

    def follow_planned(self, path, seqs: list[int], waypoints_xy_m: np.ndarray) -> None:
        """See :meth:`Helm.follow_planned`."""
        self.helm.follow_planned(path, seqs, waypoints_xy_m)

    def load_mission_waypoints(self, lat_deg: np.ndarray, lon_deg: np.ndarray) -> None:
        """Store waypoints as a mission (item 0 home, then NAV_WAYPOINT items)."""
        home = self.home if self.home is not None else (self.origin.lat_deg, self.origin.lon_deg)
        self._apply([self.missions.store(waypoint_items(home, lat_deg, lon_deg))])

    def statustext(self, text: str, severity: int = mav.MAV_SEVERITY_INFO) -> None:
        """Queue a STATUSTEXT (as an acknowledgement: it explains a refusal)."""
        self.tx.queue(
            mav.MAVLink_statustext_message(severity, text.encode("ascii", "replace")[:50]), ack=True
        )
        if self.on_statustext is not None:
            self.on_statustext(text)

    # -- time ------------------------------------------------------------------------------
    def _simulated_utc(self) -> float:
        return self._utc_at_boot_s + (self._now_s - self.boot_s)

    def _tick(self, now_s: float | None) -> None:
        """Advance the core's notion of now (unless None); on the failsafe's rising edge, unlock
        signing and take the GCS failsafe's action (FS_GCS_ENABLE, FS_ACTION)."""
        if now_s is not None:
            self._now_s = max(self._now_s, float(now_s))
        failsafe = self.follower.failsafe
        if failsafe and not self._failsafe_seen:
            self._unlock_signing()
            params = self.commands.params.params
            mode = self.helm.gcs_failsafe(
                int(params["FS_GCS_ENABLE"].value), int(params["FS_ACTION"].value)
            )
            if mode is not None:
                self.statustext(f"Failsafe: GCS lost, {mode.name}", mav.MAV_SEVERITY_WARNING)
        self._failsafe_seen = failsafe

    def _unlock_signing(self) -> None:
        """The way back in after a lock-out: forget the senders whose stream leads the clock.

        A stream whose last timestamp is ahead of the boat's clock refuses its genuine sender
        until the clock catches up (by at most ``signing_max_lead_s``). When the GCS-loss
        failsafe fires, the boat forgets the streams of every system with such a stream, so
        the GCS's next frame starts a new stream, which must still be within
        ``signing_window_s`` of the clock. Streams behind the clock lock nobody out and are
        kept, so frames already accepted from them cannot be replayed. Without a clock a
        lock-out cannot be told from a sender that is merely quiet: nothing is forgotten.
        """
        if self.verifier is None or self._signing_clock is None:
            return
        now = unix_to_ticks(self._signing_clock())
        ahead = sorted({sysid for (_, sysid, _), ts in self.verifier.streams.items() if ts > now})
        for sysid in ahead:
            self.verifier.forget(sysid)
        if ahead:
            self._signing_counts["signing_unlocks"] += 1
            self.statustext(
                "signing: unlocked sysid " + ",".join(map(str, ahead)), mav.MAV_SEVERITY_WARNING
            )

    # -- inputs ----------------------------------------------------------------------------
    def observe(self, reading: SensorReading, state: BoatState) -> None:
        """The sensors' reading of one control tick and the navigation estimate after it."""
        self._tick(None)  # the follower may have just entered its failsafe
        where = self.where
        where.state = state
        if math.isfinite(reading.x_m) and math.isfinite(reading.y_m):
            where.gnss = GnssFix(reading.x_m, reading.y_m, reading.t_s)
        if where.home is None:
            where.home = self.frame.latlon(state.x_m, state.y_m)
        self.helm.check_progress()
        if not self._config.standard_only:
            self.telemetry.sample(reading)

    def queue_depth(self, report: DepthReport, now_s: float) -> None:
        """The on-board gridder's closed cells and nadir depth (``report``, on the telemetry's
        clock: :meth:`time_boot_ms`), for OCEANO_DEPTH_CELLS frames: in the channel's depth slot
        in the cycles whose beacon gives this boat its turn, or, under a plan without a depth
        slot, in its own slot after its telemetry
        (:class:`~simulator.vehicle.telemetry.DepthFrames`,
        :class:`~simulator.vehicle.transmitter.Transmitter`)."""
        self.depth.queue(report, now_s)

    def receive(self, data: bytes, now_s: float) -> None:
        """Bytes from the link (a datagram or a piece of a serial stream)."""
        self._tick(now_s)
        for ev in self._parser.feed(data):
            if not isinstance(ev, Frame):
                if ev.kind in REJECTED_KINDS:
                    if ev.sysid != self.sysid:  # not our own frames echoed by a shared medium
                        self._signing_counts[f"rejected_{ev.kind.value}"] += 1
                else:
                    self._counts["bad_in"] += 1
                continue
            if ev.sysid == self.sysid:
                continue  # our own frames echoed by a shared medium
            self._counts["frames_in"] += 1
            self._handle(ev, now_s)

    # -- output ----------------------------------------------------------------------------
    def poll(self, now_s: float, horizon_s: float = 0.0) -> list[bytes]:
        """Frames to send now.

        Periodic telemetry is generated, then the queues drain (acknowledgements first) as
        far as the transmitter and, under a link plan, the slot allow: frame ``k`` starts
        when frame ``k − 1`` has left (its airtime, at least ``min_gap_s``), and only if it
        ends inside the slot it starts in.

        Parameters
        ----------
        now_s : float
        horizon_s : float
            Also return the frames that would start before ``now_s + horizon_s``: a caller
            that polls only every ``horizon_s`` still fills the channel (they leave early
            by at most that much).
        """
        self._tick(now_s)
        self.schedule.expire(now_s)
        self._apply(self.missions.tick(now_s))
        self.telemetry.periodic(now_s)
        return self.tx.drain(now_s, horizon_s)

    def next_wakeup_s(self, now_s: float) -> float:
        """Earliest time after which :meth:`poll` may return something new (a hint)."""
        return self.tx.next_wakeup_s(now_s)

    # -- dispatch ----------------------------------------------------------------------------
    def _handle(self, ev: Frame, now_s: float) -> None:
        m = ev.message
        # Only messages with a target field can be addressed to another system.
        if "target_system" in m.fieldnames and m.target_system not in (0, self.sysid):
            return
        msgid = ev.msgid
        if msgid == mav.MAVLINK_MSG_ID_HEARTBEAT:
            if m.type == mav.MAV_TYPE_GCS or ev.sysid == self._config.gcs_sysid:
                self.follower.gcs_heartbeat(now_s)
            if ev.sysid == self._config.gcs_sysid:
                self.schedule.beacon(now_s, m.custom_mode if m.type == mav.MAV_TYPE_GCS else 0)
        elif msgid == MSG_ID_RADIO_STATUS:  # its radio's buffer: the streams slow or speed up
            self.telemetry.radio_status(m.txbuf, now_s)
        elif msgid in COMMAND_MESSAGES:
            self.commands.handle(ev, now_s)
        elif (
            msgid in _ITEMS and m.current == 2
        ):  # a guided goto (MAVProxy's and MAVSDK's older way)
            item = MissionItem.from_mavlink(m)
            ok = item.refusal() is None and self.helm.goto(e7_to_deg(item.x), e7_to_deg(item.y))
            result = mav.MAV_MISSION_ACCEPTED if ok else mav.MAV_MISSION_ERROR
            self.tx.queue(
                mav.MAVLink_mission_ack_message(ev.sysid, ev.compid, result, m.mission_type),
                ack=True,
            )
        elif msgid in MISSION_MESSAGES:
            self._apply(self.missions.receive(m, ev.sysid, ev.compid, now_s))
        elif self._config.standard_only:
            return
        elif msgid in UPLINK_MESSAGES:
            self.uplink.handle(ev, now_s)

    def _apply(self, events: list[MissionEvent]) -> None:
        """Carry out what the mission server asks for, in its order."""
        for ev in events:
            if isinstance(ev, Reply):
                self.tx.queue(ev.message, ack=True)
            elif isinstance(ev, MissionStored):
                self.helm.mission_stored()
            elif isinstance(ev, MissionCleared):
                self.helm.mission_cleared()
            elif isinstance(ev, CurrentRequested):
                if self.helm.set_current(ev.seq):
                    self.tx.queue(self.helm.mission_current_message(), ack=True)
                else:
                    self.statustext(
                        f"mission seq {ev.seq} outside 1..{len(self.items) - 1}",
                        mav.MAV_SEVERITY_WARNING,
                    )


__all__ = ["VehicleCore", "VehicleStats"]
