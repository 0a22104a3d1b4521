"""The MAVLink vehicle of the SITL boat: a sans-IO protocol core on top of the physics.

:class:`VehicleCore` is one boat's autopilot as the outside world sees it. It takes bytes
(``receive(data, now_s)``) and gives bytes (``poll(now_s)``), never touches a socket or a
clock, and is handed the boat's sensor readings and navigation estimate by its owner
(``observe``), which steps the physics separately (:class:`simulator.boat.Fleet`). It speaks
enough of ArduPilot Rover (FRAME_CLASS boat) for stock ground stations: HEARTBEAT as
``MAV_TYPE_SURFACE_BOAT`` with Rover mode numbers, the standard telemetry streams, the
mission protocol (a mission of ``NAV_WAYPOINT`` items is planned into sub-waypoints on board
with :func:`planner.plan_path`), commands with acknowledgements and a handful of
parameters; and it speaks the oceano dialect: sample batches down, sub-waypoint windows,
guidance, origin and link plan up. Under a link plan every frame it sends goes out inside
its time-division slot only, paced by its airtime at the radio's baud rate.
:class:`VehicleGuidance` stands in for the :class:`simulator.guidance.PathFollower` in the
fleet's control loop and applies the vehicle's mode, arming and guidance overrides to it.

Signing, the boat's trust boundary: with keys, only signed uplink with a fresh timestamp
takes effect (:class:`dialect.signing.SignatureVerifier`), judged against the boat's UTC
(``signing_clock``, or ``utc_at_boot_s`` plus simulated time). A signed timestamp more than
``VehicleConfig.signing_max_lead_s`` (10 s) ahead of that clock is refused and counted
(``rejected_future``), so one frame from a key holder dated a year ahead cannot lock the
genuine GCS's stream for a year: a lock-out lasts at most that lead. The way back in sooner:
when the GCS-loss failsafe (``FS_GCS_TIMEOUT``) fires, the boat forgets every stream whose last
timestamp leads its clock (``signing_unlocks``), and the GCS's next frame starts a new stream.
A new stream, after that or after a reboot, must start within
``VehicleConfig.signing_window_s`` (10 s) of the clock, so frames recorded earlier (a
previous boot's among them) are refused from the first frame on. Without a clock the verifier
behaves as pymavlink's: no lead bound, 60 s from the newest timestamp, nothing forgotten.

Conventions (ArduPilot's where the issue is silent): mission item 0 is the home position
and is not navigated; items from seq 1 are, and MISSION_ITEM_REACHED is sent for each of
them. At the end of an oceano path (LAST window) or of a mission the mode stays AUTO and
the guidance holds station at the last point.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from dialect.modes import RoverMode
from dialect._generated import oceano as mav
from dialect.errors import DialectError
from dialect.messages import (
    GCS_SYSTEM_ID,
    Guidance,
    GuidanceMode,
    LinkPlan,
    Origin,
    PathAck,
    PathWindow,
    Result,
    UplinkAck,
    VesselSample,
    WINDOW_LAST,
    WINDOW_NEW_PATH,
    split_batches,
)
from dialect.signing import SignatureVerifier, unix_to_ticks
from dialect.stream import REJECTED_KINDS, Frame, FrameParser
from planner import GeoOrigin, PlannerError, VehicleLimits, plan_path, to_geodetic, to_local
from dialect.angles import wrap_angle
from simulator.errors import SimulatorParameterError, WindowError
from simulator.guidance import GuidanceOutput, Mode, PathFollower
from simulator.sensors import SensorReading

BURST_GAP_S = 0.02  # a frame queued within this of the last one's end continues its burst

#: Path id the boat uses for a standard mission it planned itself (never sent in PATH_ACK).
MISSION_PATH_ID = 65535
MSG_ORIGIN = mav.MAVLINK_MSG_ID_OCEANO_ORIGIN
MSG_GUIDANCE = mav.MAVLINK_MSG_ID_OCEANO_GUIDANCE
MSG_LINK_PLAN = mav.MAVLINK_MSG_ID_OCEANO_LINK_PLAN

_GLOBAL_FRAMES = frozenset({
    mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_FRAME_GLOBAL_INT,
    mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_FRAME_GLOBAL_TERRAIN_ALT,
    mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT})
_INT_FRAMES = {mav.MAV_FRAME_GLOBAL: mav.MAV_FRAME_GLOBAL_INT,
               mav.MAV_FRAME_GLOBAL_RELATIVE_ALT: mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
               mav.MAV_FRAME_GLOBAL_TERRAIN_ALT: mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT}


_HOLDING_MODES = (RoverMode.HOLD, RoverMode.LOITER, RoverMode.GUIDED)
_RETURN_MODES = (RoverMode.RTL, RoverMode.SMART_RTL)
_MANUAL_MODES = (RoverMode.MANUAL, RoverMode.ACRO, RoverMode.STEERING)

#: Standard streams: message id → default interval (s) when the oceano telemetry runs beside.
STANDARD_STREAMS = (
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    mav.MAVLINK_MSG_ID_ATTITUDE,
    mav.MAVLINK_MSG_ID_SYS_STATUS,
    mav.MAVLINK_MSG_ID_MISSION_CURRENT,
    mav.MAVLINK_MSG_ID_GPS_RAW_INT,
    mav.MAVLINK_MSG_ID_VFR_HUD,
)
#: Typical ArduPilot stream rates (SRx_ defaults as MAVProxy asks for them), for ``standard_only``.
ARDUPILOT_INTERVALS_S = {
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.25,
    mav.MAVLINK_MSG_ID_ATTITUDE: 0.25,
    mav.MAVLINK_MSG_ID_VFR_HUD: 0.25,
    mav.MAVLINK_MSG_ID_GPS_RAW_INT: 0.5,
    mav.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mav.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
}
#: Messages MAV_CMD_REQUEST_MESSAGE can ask for (besides the streams).
_REQUESTABLE = frozenset(STANDARD_STREAMS) | {
    mav.MAVLINK_MSG_ID_HEARTBEAT, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
    mav.MAVLINK_MSG_ID_HOME_POSITION, mav.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN}

_SENSORS = (mav.MAV_SYS_STATUS_SENSOR_3D_GYRO | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | mav.MAV_SYS_STATUS_SENSOR_3D_MAG | mav.MAV_SYS_STATUS_SENSOR_GPS
            | mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | mav.MAV_SYS_STATUS_SENSOR_YAW_POSITION
            | mav.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL)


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
    """

    baud: float = 9600.0
    bits_per_byte: int = 10
    free_rate_hz: float = 5.0
    free_batch_len: int = 10
    free_jitter_s: float = 0.4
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

    def __post_init__(self) -> None:
        for name in ("baud", "free_rate_hz", "link_time_scale", "heartbeat_interval_s", "origin_interval_s",
                     "progress_interval_s", "mission_item_timeout_s", "spacing_m"):
            if not getattr(self, name) > 0:
                raise SimulatorParameterError(f"VehicleConfig.{name} = {getattr(self, name)!r}: must be > 0")
        if not 1 <= self.free_batch_len <= 255:
            raise SimulatorParameterError(
                f"VehicleConfig.free_batch_len = {self.free_batch_len!r}: need 1..255")
        if not self.queue_frames >= 1:
            raise SimulatorParameterError(f"VehicleConfig.queue_frames = {self.queue_frames!r}: must be >= 1")
        if not self.std_interval_s >= 0:
            raise SimulatorParameterError(f"VehicleConfig.std_interval_s = {self.std_interval_s!r}: must be >= 0")
        if self.signing_max_lead_s is not None and not self.signing_max_lead_s >= 0:
            raise SimulatorParameterError(
                f"VehicleConfig.signing_max_lead_s = {self.signing_max_lead_s!r}: must be >= 0 (or None)")
        if not self.signing_window_s >= 0:
            raise SimulatorParameterError(
                f"VehicleConfig.signing_window_s = {self.signing_window_s!r}: must be >= 0")


@dataclass(frozen=True)
class BoatState:
    """What the autopilot believes about its boat (its navigation estimate), local ENU.

    Attributes
    ----------
    t_s : float
    x_m, y_m : float
        Position in the physics frame (m).
    vx_mps, vy_mps : float
        Velocity over ground (m/s).
    heading_rad : float
        ENU yaw (rad).
    yaw_rate_radps : float
        CCW positive (rad/s).
    """

    t_s: float
    x_m: float = 0.0
    y_m: float = 0.0
    vx_mps: float = 0.0
    vy_mps: float = 0.0
    heading_rad: float = 0.0
    yaw_rate_radps: float = 0.0

    @property
    def ground_speed_mps(self) -> float:
        return math.hypot(self.vx_mps, self.vy_mps)


@dataclass(frozen=True)
class MissionItem:
    """A stored MISSION_ITEM_INT (integer lat/lon in 1e-7 degrees for global frames)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float

    def to_mavlink(self, target_system: int, target_component: int) -> mav.MAVLink_mission_item_int_message:
        return mav.MAVLink_mission_item_int_message(
            target_system, target_component, self.seq, self.frame, self.command, self.current,
            self.autocontinue, self.param1, self.param2, self.param3, self.param4, self.x, self.y,
            self.z, mav.MAV_MISSION_TYPE_MISSION)

    @classmethod
    def from_mavlink(cls, m) -> MissionItem:
        if m.get_msgId() == mav.MAVLINK_MSG_ID_MISSION_ITEM:
            frame = _INT_FRAMES.get(m.frame, m.frame)
            glob = m.frame in _GLOBAL_FRAMES
            x = int(round(m.x * 1e7)) if glob else int(round(m.x * 1e4))
            y = int(round(m.y * 1e7)) if glob else int(round(m.y * 1e4))
            return cls(m.seq, frame, m.command, m.current, m.autocontinue, m.param1, m.param2,
                       m.param3, m.param4, x, y, m.z)
        return cls(m.seq, m.frame, m.command, m.current, m.autocontinue, m.param1, m.param2,
                   m.param3, m.param4, m.x, m.y, m.z)


@dataclass
class _Out:
    msg: object
    ack: bool
    key: object = None
    length: int = 0


@dataclass
class _Upload:
    sysid: int
    compid: int
    count: int
    items: list[MissionItem] = field(default_factory=list)
    requested_at: float = 0.0
    retries: int = 0


@dataclass
class _ActiveMission:
    seqs: list[int]
    sub_index: list[int]
    next_k: int = 0


@dataclass(frozen=True)
class Param:
    """An onboard parameter (ArduPilot names; integers use MAVLink's cast encoding)."""

    name: str
    value: float
    type: int = mav.MAV_PARAM_TYPE_REAL32


class VehicleGuidance:
    """What the fleet's control loop calls instead of the boat's :class:`PathFollower`.

    It runs the follower (so its progress and failsafe bookkeeping go on) and then applies
    the vehicle's state: disarmed or a manual mode → thrust off (``Mode.IDLE``); an oceano
    DIRECT guidance → its speed and heading until it expires; a PATH guidance → the path's
    speed profile scaled so that its cruise speed becomes the commanded one.
    """

    def __init__(self, follower: PathFollower) -> None:
        self.follower = follower
        self.armed = False
        self.mode = RoverMode.HOLD
        self.direct: tuple[float, float, float] | None = None  # speed, heading, until_s
        self.speed_override: tuple[float, float] | None = None  # speed, until_s
        self.cruise_mps = 0.0

    @property
    def params(self):
        return self.follower.params

    @property
    def progress(self):
        return self.follower.progress

    def update(self, t_s: float, position_m: np.ndarray, velocity_mps: np.ndarray,
               heading_rad: float) -> GuidanceOutput:
        """Same contract as :meth:`PathFollower.update`."""
        out = self.follower.update(t_s, position_m, velocity_mps, heading_rad)
        if not self.armed or self.mode in _MANUAL_MODES:
            return GuidanceOutput(0.0, float(heading_rad), 0.0, np.nan, Mode.IDLE)
        if self.direct is not None:
            speed, heading, until = self.direct
            if t_s < until:
                return GuidanceOutput(speed, heading, 0.0, np.nan, Mode.FOLLOW)
            self.direct = None
        if self.speed_override is not None:
            speed, until = self.speed_override
            if t_s >= until:
                self.speed_override = None
            elif out.mode is Mode.FOLLOW and self.cruise_mps > 0:
                scale = speed / self.cruise_mps
                return GuidanceOutput(out.speed_mps * scale, out.heading_rad,
                                      out.yaw_rate_radps * scale, out.cross_track_m, out.mode)
        return out


def _heading_cdeg(heading_enu_rad: float) -> int:
    """ENU yaw → compass heading in centidegrees, [0, 36000)."""
    return int(round(math.degrees(math.pi / 2 - heading_enu_rad) * 100.0)) % 36000


def _param_id(name: str) -> bytes:
    return name.encode("ascii")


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

    def __init__(self, sysid: int, follower: PathFollower, origin: GeoOrigin,
                 config: VehicleConfig | None = None, *, boot_s: float = 0.0,
                 compid: int = mav.MAV_COMP_ID_AUTOPILOT1, datagram: bool = True,
                 signing_keys: list[bytes] | tuple[bytes, ...] | None = None, sign_telemetry: bool = False,
                 signing_clock: Callable[[], float] | None = None, utc_at_boot_s: float | None = None) -> None:
        if not 1 <= sysid <= 254:
            raise SimulatorParameterError(f"sysid = {sysid!r}: need 1..254")
        self.sysid = int(sysid)
        self.compid = int(compid)
        self.config = VehicleConfig() if config is None else config
        self.guidance = VehicleGuidance(follower)
        self.follower = follower
        self.world_origin = origin
        self.origin = origin
        self._offset = np.zeros(2)  # reported frame = physics frame − offset
        self.origin_from_gcs = False
        self.boot_s = float(boot_s)
        keys = tuple(signing_keys or ())
        if sign_telemetry and not keys:
            raise SimulatorParameterError("sign_telemetry = True: needs signing_keys")
        if signing_clock is not None and utc_at_boot_s is not None:
            raise SimulatorParameterError("signing_clock and utc_at_boot_s: give one clock, not both")
        self._now_s = self.boot_s  # latest time the owner handed in (the simulated GNSS clock)
        self._utc_at_boot_s = None if utc_at_boot_s is None else float(utc_at_boot_s)
        if utc_at_boot_s is not None:
            signing_clock = self._simulated_utc
        self._signing_clock = signing_clock
        self.verifier = None
        if keys:
            cfg = self.config
            window_s = cfg.signing_window_s if signing_clock is not None else 60.0
            self.verifier = SignatureVerifier(keys, clock=signing_clock, replay_window_s=window_s,
                                              max_lead_s=cfg.signing_max_lead_s)
        self._failsafe_seen = False  # the follower's failsafe at the last look (lock-out recovery)
        self._parser = FrameParser(datagram=datagram, verifier=self.verifier)
        self._mav = mav.MAVLink(None, self.sysid, self.compid)
        self._scratch = mav.MAVLink(None, self.sysid, self.compid)
        self.sign_telemetry = bool(sign_telemetry)
        if self.sign_telemetry:
            for m in (self._mav, self._scratch):  # the scratch packer too: lengths include the signature
                m.signing.secret_key = keys[0]
                m.signing.sign_outgoing = True
        self._acks: deque[_Out] = deque()
        self._telem: deque[_Out] = deque()
        self._busy_until = -math.inf
        # Without a link plan the boats share the channel unscheduled (pure ALOHA): each frame
        # waits a random time first, so boats stepped in lockstep do not collide every time.
        self._aloha = np.random.default_rng([sysid, int(boot_s * 1000) & 0xFFFFFFFF])
        self._free_at: float | None = None
        self.state = BoatState(self.boot_s)
        self.home: tuple[float, float] | None = None  # lat, lon (deg)
        # Link plan (times in simulated seconds) and its beacon.
        self.plan: LinkPlan | None = None
        self.beacon_s: float | None = None
        self.beacons = 0
        # Telemetry.
        self._samples: list[VesselSample] = []
        self._last_sample_s = -math.inf
        self._intervals: dict[int, float] = {}  # SET_MESSAGE_INTERVAL overrides (s; 0 = off)
        self._next_due: dict[object, float] = {}
        self._last_progress_cycle: float | None = None
        # Oceano path.
        self.active: str | None = None  # "path" | "mission" | None
        self._path_last = False
        self._hold_key: object = None
        self._guidance_hold = False
        #: Sub-waypoints of the path being followed (physics frame), shape (M, 2), for plots.
        self.reference_xy = np.zeros((0, 2))
        self._reference_base = 0
        # Mission.
        self.items: list[MissionItem] = []
        self._upload: _Upload | None = None
        self._mission: _ActiveMission | None = None
        self.mission_current = 0
        self.mission_complete = False
        self.params: dict[str, Param] = {}
        self._param_order: list[str] = []
        self._init_params()
        # Statistics.
        self.stats = {"frames_out": 0, "bytes_out": 0, "telemetry_dropped": 0, "frames_in": 0,
                      "bad_in": 0, "unsupported_commands": 0, "rejected_unsigned": 0,
                      "rejected_bad_signature": 0, "rejected_replay": 0, "rejected_future": 0,
                      "signing_unlocks": 0}
        self.on_statustext: Callable[[str], None] | None = None

    # -- parameters ----------------------------------------------------------------------
    def _init_params(self) -> None:
        lim = self.config.limits
        p = self.follower.params
        for prm in (
            Param("SYSID_THISMAV", float(self.sysid), mav.MAV_PARAM_TYPE_INT16),
            Param("FRAME_CLASS", 2.0, mav.MAV_PARAM_TYPE_INT8),  # 2 = boat
            Param("FS_GCS_ENABLE", 1.0, mav.MAV_PARAM_TYPE_INT8),
            Param("FS_GCS_TIMEOUT", float(p.gcs_timeout_s)),
            Param("CRUISE_SPEED", float(lim.speed_mps)),
            Param("WP_SPEED", float(lim.speed_mps)),
            Param("WP_RADIUS", 2.0),
            Param("TURN_MAX_G", float(lim.lateral_accel_mps2 / 9.80665)),
        ):
            self.params[prm.name] = prm
            self._param_order.append(prm.name)

    def _param_value(self, name: str) -> mav.MAVLink_param_value_message:
        prm = self.params[name]
        return mav.MAVLink_param_value_message(_param_id(name), prm.value, prm.type, len(self._param_order),
                                               self._param_order.index(name))

    def _set_param(self, name: str, value: float) -> None:
        prm = self.params[name]
        if prm.type != mav.MAV_PARAM_TYPE_REAL32:
            value = float(round(value))
        if name == "SYSID_THISMAV":
            return  # changing identity on the fly is not simulated
        self.params[name] = replace(prm, value=float(value))
        if name == "FS_GCS_TIMEOUT" and value > 0:
            self.follower.params = replace(self.follower.params, gcs_timeout_s=float(value))
        elif name in ("CRUISE_SPEED", "WP_SPEED") and value > 0:
            lim = self.config.limits
            speed = float(value)
            self.config = replace(self.config, limits=lim.replace(
                speed_mps=speed, min_speed_mps=min(lim.min_speed_mps, speed)))

    # -- frames of the reported local frame -------------------------------------------------
    def _to_reported(self, x: float, y: float) -> tuple[float, float]:
        return x - self._offset[0], y - self._offset[1]

    def _latlon(self, x: float, y: float) -> tuple[float, float]:
        lat, lon = to_geodetic(np.array([x]), np.array([y]), self.world_origin)
        return float(lat[0]), float(lon[0])

    def _local(self, lat_deg: np.ndarray, lon_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return to_local(np.asarray(lat_deg, float), np.asarray(lon_deg, float), self.world_origin)

    def set_origin(self, origin: GeoOrigin) -> None:
        """Make ``origin`` the frame of reported and received local coordinates.

        Nearby ENU frames differ by a translation to within a rotation of Δλ·sin φ (1e-4 rad
        for a kilometre), so the frame change is applied as the translation of its origin.
        """
        ox, oy = self._local([origin.lat_deg], [origin.lon_deg])
        self._offset = np.array([float(ox[0]), float(oy[0])])
        self.origin = origin

    # -- time ------------------------------------------------------------------------------
    def time_boot_ms(self, t_s: float) -> int:
        return max(0, int(round((t_s - self.boot_s) * 1000.0)))

    def _simulated_utc(self) -> float:
        return self._utc_at_boot_s + (self._now_s - self.boot_s)

    def _tick(self, now_s: float | None) -> None:
        """Advance the core's notion of now (unless None); on the failsafe's rising edge, unlock signing."""
        if now_s is not None:
            self._now_s = max(self._now_s, float(now_s))
        failsafe = self.follower.failsafe
        if failsafe and not self._failsafe_seen:
            self._unlock_signing()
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
            self.stats["signing_unlocks"] += 1
            self.statustext("signing: unlocked sysid " + ",".join(map(str, ahead)), mav.MAV_SEVERITY_WARNING)

    # -- inputs ----------------------------------------------------------------------------
    def observe(self, reading: SensorReading, state: BoatState) -> None:
        """The sensors' reading of one control tick and the navigation estimate after it."""
        self._tick(None)  # the follower may have just entered its failsafe
        self.state = state
        if math.isfinite(reading.x_m) and math.isfinite(reading.y_m):
            # GPS_RAW_INT carries the receiver's own fix (world frame), as on a real autopilot;
            # GLOBAL_POSITION_INT carries the navigation filter's estimate.
            self._gnss_fix = (reading.x_m, reading.y_m, reading.t_s)
        if self.home is None:
            self.home = self._latlon(state.x_m, state.y_m)
        self._check_mission_progress()
        if self.config.standard_only:
            return
        rate = self.plan.sample_rate_hz if self.plan is not None else self.config.free_rate_hz
        if reading.t_s - self._last_sample_s < 1.0 / rate - 1e-6:
            return
        self._last_sample_s = reading.t_s
        vals = reading.as_array()
        vals[0], vals[1] = self._to_reported(vals[0], vals[1])
        self._samples.append(VesselSample.from_readings(self.time_boot_ms(reading.t_s), vals, reading.valid))
        batch_len = self.plan.batch_len if self.plan is not None else self.config.free_batch_len
        if len(self._samples) >= batch_len:
            for batch in split_batches(self._samples, batch_len):
                self._queue(batch.to_mavlink())
            self._samples = []

    def receive(self, data: bytes, now_s: float) -> None:
        """Bytes from the link (a datagram or a piece of a serial stream)."""
        self._tick(now_s)
        for ev in self._parser.feed(data):
            if not isinstance(ev, Frame):
                if ev.kind in REJECTED_KINDS:
                    if ev.sysid != self.sysid:  # not our own frames echoed by a shared medium
                        self.stats[f"rejected_{ev.kind.value}"] += 1
                else:
                    self.stats["bad_in"] += 1
                continue
            if ev.sysid == self.sysid:
                continue  # our own frames echoed by a shared medium
            self.stats["frames_in"] += 1
            self._handle(ev, now_s)

    # -- output ----------------------------------------------------------------------------
    def _queue(self, msg, *, ack: bool = False, key: object = None) -> None:
        out = _Out(msg, ack, key)
        if ack:
            self._acks.append(out)
            return
        if key is not None:
            for old in self._telem:
                if old.key == key:
                    # A newer value of a periodic message takes the older one's place in the
                    # queue, so that under load it is not pushed back behind every batch.
                    old.msg, old.length = msg, 0
                    return
        if len(self._telem) >= self.config.queue_frames:
            self._telem.popleft()
            self.stats["telemetry_dropped"] += 1
        self._telem.append(out)

    def airtime_s(self, nbytes: int) -> float:
        """Seconds the transmitter needs for ``nbytes``."""
        return nbytes * self.config.bits_per_byte / self.config.baud

    def slot_window(self, now_s: float) -> tuple[float, float] | None:
        """The transmit slot ``[start, end)`` that contains ``now_s``, or None.

        None also without a link plan (the boat then sends freely) or before the first
        beacon (it then holds everything back); check :attr:`plan` to tell them apart.
        Without new beacons the last cycle's phase and period carry on.
        """
        plan = self.plan
        if plan is None or self.beacon_s is None:
            return None
        k = math.floor((now_s - self.beacon_s) / plan.cycle_s + 1e-12)
        start = self.beacon_s + k * plan.cycle_s + plan.slot_start_s
        end = start + plan.slot_len_s
        if start - 1e-9 <= now_s < end:
            return start, end
        return None

    def next_slot_start(self, now_s: float) -> float | None:
        """When the next slot opens (None without a plan or a beacon)."""
        plan = self.plan
        if plan is None or self.beacon_s is None:
            return None
        k = math.floor((now_s - self.beacon_s) / plan.cycle_s)
        start = self.beacon_s + k * plan.cycle_s + plan.slot_start_s
        return start if start > now_s else start + plan.cycle_s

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
        self._periodic(now_s)
        frames: list[bytes] = []
        while self._acks or self._telem:
            start = max(now_s, self._busy_until)
            if start > now_s + horizon_s + 1e-9:
                break  # the transmitter is still busy with the previous frame
            if self.plan is not None:
                window = self.slot_window(start)
                if window is None:
                    nxt = self.next_slot_start(start)
                    if nxt is None or nxt > now_s + horizon_s + 1e-9:
                        break
                    start = nxt
                    window = (nxt, nxt + self.plan.slot_len_s)
                slot_end = window[1]
            else:
                slot_end = math.inf
                if self._free_at is None and start > self._busy_until + BURST_GAP_S:
                    # The transmitter was idle: a new burst starts after a random wait; frames
                    # already queued behind it follow back to back, as a radio sends its buffer.
                    self._free_at = start + float(self._aloha.uniform(0.0, self.config.free_jitter_s))
                elif self._free_at is None:
                    self._free_at = start
                if self._free_at > now_s + horizon_s + 1e-9:
                    break
                start = max(start, self._free_at)
            q = self._acks if self._acks else self._telem
            out = q[0]
            if not out.length:
                out.length = len(out.msg.pack(self._scratch))
            air = self.airtime_s(out.length)
            oversize = self.plan is not None and air > self.plan.slot_len_s + 1e-9
            if oversize and not out.ack:
                q.popleft()  # could never fit a slot: drop it rather than block the queue
                self.stats["telemetry_dropped"] += 1
                continue
            if start + air > slot_end + 1e-9 and not (oversize and start <= window[0] + 1e-9):
                # Not enough of this slot left: the frame waits for the next one. (An
                # acknowledgement longer than a whole slot goes at a slot's start anyway.)
                self._busy_until = slot_end
                continue
            q.popleft()
            if self.sign_telemetry and self._signing_clock is not None:
                sig = self._mav.signing
                sig.timestamp = max(sig.timestamp, unix_to_ticks(self._signing_clock()))
            frame = bytes(out.msg.pack(self._mav))
            self._mav.seq = (self._mav.seq + 1) % 256
            frames.append(frame)
            self.stats["frames_out"] += 1
            self.stats["bytes_out"] += len(frame)
            self._busy_until = start + max(self.airtime_s(len(frame)), self.config.min_gap_s)
            self._free_at = None
        return frames

    def next_wakeup_s(self, now_s: float) -> float:
        """Earliest time after which :meth:`poll` may return something new (a hint)."""
        t = now_s + 0.05
        if self._acks or self._telem:
            t = min(t, max(self._busy_until, now_s))
            if self.plan is None and self._free_at is not None:
                t = max(t, self._free_at)
            if self.plan is not None and self.slot_window(now_s) is None:
                nxt = self.next_slot_start(now_s)
                if nxt is not None:
                    t = max(t, nxt)
        return t

    @property
    def queued(self) -> tuple[int, int]:
        """(acknowledgements, telemetry frames) waiting."""
        return len(self._acks), len(self._telem)

    # -- periodic telemetry ------------------------------------------------------------------
    def _due(self, key: object, now_s: float, interval_s: float) -> bool:
        if interval_s <= 0:
            return False
        due = self._next_due.get(key)
        if due is None or now_s >= due - 1e-9:
            # Keep the phase but never fall behind by more than one period.
            nxt = (due if due is not None else now_s) + interval_s
            self._next_due[key] = nxt if nxt > now_s else now_s + interval_s
            return True
        return False

    def stream_interval_s(self, msgid: int) -> float:
        """Interval of a standard stream (s; 0 = off)."""
        if msgid in self._intervals:
            return self._intervals[msgid]
        if self.config.standard_only:
            return ARDUPILOT_INTERVALS_S.get(msgid, 0.0)
        if self.plan is not None:
            return self.plan.std_interval_s
        if msgid == mav.MAVLINK_MSG_ID_VFR_HUD:
            return 0.0
        return self.config.std_interval_s

    def _periodic(self, now_s: float) -> None:
        cfg = self.config
        if self._upload is not None and now_s - self._upload.requested_at > cfg.mission_item_timeout_s:
            up = self._upload
            if up.retries >= cfg.mission_retries:
                self._queue(mav.MAVLink_mission_ack_message(up.sysid, up.compid,
                                                            mav.MAV_MISSION_OPERATION_CANCELLED), ack=True)
                self._upload = None
            else:
                up.retries += 1
                self._request_item(now_s)
        if self._due("heartbeat", now_s, cfg.heartbeat_interval_s):
            self._queue(self._heartbeat(), key="heartbeat")
        for msgid in STANDARD_STREAMS:
            if self._due(msgid, now_s, self.stream_interval_s(msgid)):
                self._queue(self._standard(msgid, now_s), key=msgid)
        if cfg.standard_only:
            return
        if not self.origin_from_gcs and self._due("origin", now_s, cfg.origin_interval_s):
            self._queue(Origin(self.origin.lat_deg, self.origin.lon_deg, self.origin.alt_m).to_mavlink(),
                        key="origin")
        if self.active == "path":
            if self.plan is not None and self.beacon_s is not None:
                k = math.floor((now_s - self.beacon_s) / self.plan.cycle_s + 1e-12)
                # Cycles are told apart by their start time: a beacon restarts the count.
                cycle = round(self.beacon_s + k * self.plan.cycle_s, 3)
                if self._last_progress_cycle is None or cycle > self._last_progress_cycle + 1e-3:
                    self._last_progress_cycle = cycle
                    self._queue(self._path_ack(Result.ACCEPTED).to_mavlink(), key="progress")
            elif self._due("progress", now_s, cfg.progress_interval_s):
                self._queue(self._path_ack(Result.ACCEPTED).to_mavlink(), key="progress")

    # -- standard messages -------------------------------------------------------------------
    def _heartbeat(self) -> mav.MAVLink_heartbeat_message:
        g = self.guidance
        base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if g.mode in _MANUAL_MODES:
            base |= mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        elif g.mode in (RoverMode.AUTO, RoverMode.GUIDED) + _RETURN_MODES:
            base |= mav.MAV_MODE_FLAG_GUIDED_ENABLED | mav.MAV_MODE_FLAG_AUTO_ENABLED
        else:
            base |= mav.MAV_MODE_FLAG_STABILIZE_ENABLED
        if g.armed:
            base |= mav.MAV_MODE_FLAG_SAFETY_ARMED
        if self.follower.failsafe:
            status = mav.MAV_STATE_CRITICAL
        else:
            status = mav.MAV_STATE_ACTIVE if g.armed else mav.MAV_STATE_STANDBY
        return mav.MAVLink_heartbeat_message(mav.MAV_TYPE_SURFACE_BOAT, mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                             base, int(g.mode), status, 3)

    def _standard(self, msgid: int, now_s: float):
        s = self.state
        tb = self.time_boot_ms(now_s)
        if msgid == mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            lat, lon = self._latlon(s.x_m, s.y_m)
            alt_mm = int(round(self.world_origin.alt_m * 1000))
            return mav.MAVLink_global_position_int_message(
                tb, int(round(lat * 1e7)), int(round(lon * 1e7)), alt_mm, 0,
                int(round(s.vy_mps * 100)), int(round(s.vx_mps * 100)), 0, _heading_cdeg(s.heading_rad))
        if msgid == mav.MAVLINK_MSG_ID_ATTITUDE:
            return mav.MAVLink_attitude_message(tb, 0.0, 0.0, float(wrap_angle(math.pi / 2 - s.heading_rad)),
                                                0.0, 0.0, -s.yaw_rate_radps)
        if msgid == mav.MAVLINK_MSG_ID_SYS_STATUS:
            return mav.MAVLink_sys_status_message(_SENSORS, _SENSORS, _SENSORS, 100, 12600, 150, 95,
                                                  0, 0, 0, 0, 0, 0)
        if msgid == mav.MAVLINK_MSG_ID_MISSION_CURRENT:
            return self._mission_current_msg()
        if msgid == mav.MAVLINK_MSG_ID_GPS_RAW_INT:
            fix = getattr(self, "_gnss_fix", None)
            lat, lon = self._latlon(*(fix[:2] if fix is not None else (s.x_m, s.y_m)))
            cog = _heading_cdeg(math.atan2(s.vy_mps, s.vx_mps)) if s.ground_speed_mps > 0.1 else 65535
            t_fix = fix[2] if fix is not None else now_s
            return mav.MAVLink_gps_raw_int_message(
                int(round((t_fix - self.boot_s) * 1e6)), mav.GPS_FIX_TYPE_3D_FIX, int(round(lat * 1e7)),
                int(round(lon * 1e7)), int(round(self.world_origin.alt_m * 1000)), 80, 120,
                int(round(s.ground_speed_mps * 100)), cog, 12)
        if msgid == mav.MAVLINK_MSG_ID_VFR_HUD:
            thr = int(min(100, max(0, round(50 * s.ground_speed_mps))))
            return mav.MAVLink_vfr_hud_message(s.ground_speed_mps, s.ground_speed_mps,
                                               _heading_cdeg(s.heading_rad) // 100, thr, 0.0, 0.0)
        if msgid == mav.MAVLINK_MSG_ID_HEARTBEAT:
            return self._heartbeat()
        if msgid == mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            caps = (mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                    | mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                    | mav.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE | mav.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)
            # 4.5.0 official, as ArduPilot packs it: major, minor, patch, type (255 = official).
            version = (4 << 24) | (5 << 16) | (0 << 8) | 255
            return mav.MAVLink_autopilot_version_message(caps, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
                                                         0, 0, 0x0CEA0000 + self.sysid)
        if msgid == mav.MAVLINK_MSG_ID_HOME_POSITION:
            lat, lon = self.home if self.home is not None else (self.origin.lat_deg, self.origin.lon_deg)
            hx, hy = self._local([lat], [lon])
            rx, ry = self._to_reported(float(hx[0]), float(hy[0]))
            return mav.MAVLink_home_position_message(
                int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(self.world_origin.alt_m * 1000)),
                ry, rx, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int(round((now_s - self.boot_s) * 1e6)))
        if msgid == mav.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN:
            return mav.MAVLink_gps_global_origin_message(
                int(round(self.origin.lat_deg * 1e7)), int(round(self.origin.lon_deg * 1e7)),
                int(round(self.origin.alt_m * 1000)), int(round((now_s - self.boot_s) * 1e6)))
        raise KeyError(msgid)

    def _mission_current_msg(self) -> mav.MAVLink_mission_current_message:
        n = len(self.items)
        if n <= 1:
            return mav.MAVLink_mission_current_message(0, 65535 if n == 0 else 0, mav.MISSION_STATE_NO_MISSION, 0)
        if self.mission_complete:
            state = mav.MISSION_STATE_COMPLETE
        elif self._mission is not None:
            state = mav.MISSION_STATE_ACTIVE if self.guidance.mode == RoverMode.AUTO else mav.MISSION_STATE_PAUSED
        else:
            state = mav.MISSION_STATE_NOT_STARTED
        in_auto = 1 if self.guidance.mode == RoverMode.AUTO else 2
        return mav.MAVLink_mission_current_message(self.mission_current, n - 1, state, in_auto)

    def statustext(self, text: str, severity: int = mav.MAV_SEVERITY_INFO) -> None:
        """Queue a STATUSTEXT (as an acknowledgement: it explains a refusal)."""
        self._queue(mav.MAVLink_statustext_message(severity, text.encode("ascii", "replace")[:50]), ack=True)
        if self.on_statustext is not None:
            self.on_statustext(text)

    # -- dispatch ----------------------------------------------------------------------------
    def _handle(self, ev: Frame, now_s: float) -> None:
        m = ev.message
        target = getattr(m, "target_system", None)
        if target is not None and target not in (0, self.sysid):
            return
        msgid = ev.msgid
        if msgid == mav.MAVLINK_MSG_ID_HEARTBEAT:
            self._on_heartbeat(ev, now_s)
        elif msgid == mav.MAVLINK_MSG_ID_COMMAND_LONG:
            self._on_command(ev, m.command, (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6,
                                             m.param7), False, now_s)
        elif msgid == mav.MAVLINK_MSG_ID_COMMAND_INT:
            self._on_command(ev, m.command, (m.param1, m.param2, m.param3, m.param4, m.x, m.y, m.z), True,
                             now_s)
        elif msgid == mav.MAVLINK_MSG_ID_SET_MODE:
            ok = self._set_mode(m.custom_mode, now_s) if m.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED else False
            self._ack_command(ev, mav.MAVLINK_MSG_ID_SET_MODE,
                              mav.MAV_RESULT_ACCEPTED if ok else mav.MAV_RESULT_DENIED)
        elif msgid in (mav.MAVLINK_MSG_ID_MISSION_COUNT, mav.MAVLINK_MSG_ID_MISSION_ITEM_INT,
                       mav.MAVLINK_MSG_ID_MISSION_ITEM, mav.MAVLINK_MSG_ID_MISSION_REQUEST_LIST,
                       mav.MAVLINK_MSG_ID_MISSION_REQUEST_INT, mav.MAVLINK_MSG_ID_MISSION_REQUEST,
                       mav.MAVLINK_MSG_ID_MISSION_CLEAR_ALL, mav.MAVLINK_MSG_ID_MISSION_SET_CURRENT,
                       mav.MAVLINK_MSG_ID_MISSION_ACK):
            self._on_mission(ev, now_s)
        elif msgid == mav.MAVLINK_MSG_ID_PARAM_REQUEST_LIST:
            for name in self._param_order:
                self._queue(self._param_value(name), ack=True)
        elif msgid == mav.MAVLINK_MSG_ID_PARAM_REQUEST_READ:
            name = m.param_id if isinstance(m.param_id, str) else m.param_id.decode("ascii", "replace")
            name = name.rstrip("\0")
            if m.param_index >= 0 and m.param_index < len(self._param_order):
                name = self._param_order[m.param_index]
            if name in self.params:
                self._queue(self._param_value(name), ack=True)
        elif msgid == mav.MAVLINK_MSG_ID_PARAM_SET:
            name = m.param_id if isinstance(m.param_id, str) else m.param_id.decode("ascii", "replace")
            name = name.rstrip("\0")
            if name in self.params:
                self._set_param(name, float(m.param_value))
                self._queue(self._param_value(name), ack=True)
        elif msgid == mav.MAVLINK_MSG_ID_SET_GPS_GLOBAL_ORIGIN:
            self._set_origin_from_gcs(GeoOrigin(m.latitude * 1e-7, m.longitude * 1e-7, m.altitude * 1e-3))
            self._queue(self._standard(mav.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, now_s), ack=True)
        elif self.config.standard_only:
            return
        elif msgid == mav.MAVLINK_MSG_ID_OCEANO_ORIGIN:
            self._on_origin(ev)
        elif msgid == mav.MAVLINK_MSG_ID_OCEANO_PATH_WINDOW:
            self._on_window(ev)
        elif msgid == mav.MAVLINK_MSG_ID_OCEANO_GUIDANCE:
            self._on_guidance(ev, now_s)
        elif msgid == mav.MAVLINK_MSG_ID_OCEANO_LINK_PLAN:
            self._on_link_plan(ev, now_s)

    def _on_heartbeat(self, ev: Frame, now_s: float) -> None:
        m = ev.message
        if m.type == mav.MAV_TYPE_GCS or ev.sysid == self.config.gcs_sysid:
            self.follower.gcs_heartbeat(now_s)
        if ev.sysid == self.config.gcs_sysid:
            self.beacon_s = now_s
            self.beacons += 1

    # -- commands ------------------------------------------------------------------------------
    def _ack_command(self, ev: Frame, command: int, result: int) -> None:
        self._queue(mav.MAVLink_command_ack_message(command, result, 0, 0, ev.sysid, ev.compid), ack=True)

    def _on_command(self, ev: Frame, command: int, p: tuple, is_int: bool, now_s: float) -> None:
        R = mav
        result = R.MAV_RESULT_ACCEPTED
        follow_up = None
        if command == R.MAV_CMD_COMPONENT_ARM_DISARM:
            self.set_armed(p[0] > 0.5)
        elif command == R.MAV_CMD_DO_SET_MODE:
            if int(p[0]) & R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                result = R.MAV_RESULT_ACCEPTED if self._set_mode(int(p[1]), now_s) else R.MAV_RESULT_DENIED
            else:
                result = R.MAV_RESULT_UNSUPPORTED
        elif command == R.MAV_CMD_MISSION_START:
            first = int(p[0])
            result = R.MAV_RESULT_ACCEPTED if self.start_mission(first if first >= 1 else None) else R.MAV_RESULT_FAILED
        elif command == R.MAV_CMD_DO_SET_MISSION_CURRENT:
            result = R.MAV_RESULT_ACCEPTED if self._set_current(int(p[0])) else R.MAV_RESULT_DENIED
        elif command == R.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self._set_mode(RoverMode.RTL, now_s)
        elif command == R.MAV_CMD_DO_SET_HOME:
            if p[0] > 0.5:
                self.home = self._latlon(self.state.x_m, self.state.y_m)
            else:
                lat, lon = (p[4] * 1e-7, p[5] * 1e-7) if is_int else (p[4], p[5])
                if not (-90 <= lat <= 90 and -180 <= lon <= 180) or (lat == 0 and lon == 0):
                    result = R.MAV_RESULT_DENIED
                else:
                    self.home = (float(lat), float(lon))
            follow_up = R.MAVLINK_MSG_ID_HOME_POSITION if result == R.MAV_RESULT_ACCEPTED else None
        elif command == R.MAV_CMD_REQUEST_MESSAGE:
            msgid = int(p[0])
            if msgid in _REQUESTABLE:
                follow_up = msgid
            else:
                result = R.MAV_RESULT_UNSUPPORTED
        elif command == R.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            follow_up = R.MAVLINK_MSG_ID_AUTOPILOT_VERSION
        elif command == R.MAV_CMD_SET_MESSAGE_INTERVAL:
            msgid, interval_us = int(p[0]), p[1]
            if msgid in STANDARD_STREAMS or msgid == R.MAVLINK_MSG_ID_HEARTBEAT:
                if msgid == R.MAVLINK_MSG_ID_HEARTBEAT:
                    result = R.MAV_RESULT_DENIED  # the heartbeat keeps its 1 Hz
                elif interval_us < 0:
                    self._intervals[msgid] = 0.0
                elif interval_us == 0:
                    self._intervals.pop(msgid, None)
                else:
                    self._intervals[msgid] = interval_us * 1e-6
                    self._next_due.pop(msgid, None)
            else:
                result = R.MAV_RESULT_UNSUPPORTED
        else:
            result = R.MAV_RESULT_UNSUPPORTED
            self.stats["unsupported_commands"] += 1
        self._ack_command(ev, command, result)
        if follow_up is not None:
            self._queue(self._standard(follow_up, now_s), ack=True)

    def set_armed(self, armed: bool) -> None:
        """Arm or disarm (no pre-arm checks are simulated)."""
        self.guidance.armed = bool(armed)
        self._sync_follower()

    def _set_mode(self, custom_mode: int, now_s: float) -> bool:
        try:
            mode = RoverMode(custom_mode)
        except ValueError:
            return False
        self.set_mode(mode)
        return True

    def set_mode(self, mode: RoverMode) -> None:
        """Switch the Rover mode; entering AUTO with a mission and no oceano path starts it."""
        old = self.guidance.mode
        self.guidance.mode = RoverMode(mode)
        if mode == RoverMode.AUTO and old != RoverMode.AUTO:
            self._guidance_hold = False
            if self.active is None and len(self.items) > 1 and not self.mission_complete:
                self.start_mission(None)
                return
        self._sync_follower()

    def _sync_follower(self) -> None:
        """Put the follower in the state the mode, arming and guidance ask for."""
        g = self.guidance
        s = self.state
        if g.mode == RoverMode.AUTO and not self._guidance_hold and self.active is not None:
            key = None
        elif g.mode in _RETURN_MODES:
            key = ("rtl", self.home)
        else:
            key = ("hold", g.mode, self._guidance_hold, self.active)
        if key == self._hold_key:
            return
        self._hold_key = key
        if key is None:
            self.follower.resume()
        elif key[0] == "rtl" and self.home is not None:
            hx, hy = self._local([self.home[0]], [self.home[1]])
            self.follower.hold(float(hx[0]), float(hy[0]), s.heading_rad)
        else:
            self.follower.hold(s.x_m, s.y_m, s.heading_rad)

    # -- the mission protocol --------------------------------------------------------------------
    def _on_mission(self, ev: Frame, now_s: float) -> None:
        m = ev.message
        msgid = ev.msgid
        mtype = getattr(m, "mission_type", mav.MAV_MISSION_TYPE_MISSION)
        if msgid == mav.MAVLINK_MSG_ID_MISSION_COUNT:
            if mtype != mav.MAV_MISSION_TYPE_MISSION:
                res = mav.MAV_MISSION_ACCEPTED if m.count == 0 else mav.MAV_MISSION_UNSUPPORTED
                self._queue(mav.MAVLink_mission_ack_message(ev.sysid, ev.compid, res, mtype), ack=True)
                return
            if m.count == 0:
                self.clear_mission()
                self._queue(mav.MAVLink_mission_ack_message(ev.sysid, ev.compid, mav.MAV_MISSION_ACCEPTED),
                            ack=True)
                return
            self._upload = _Upload(ev.sysid, ev.compid, m.count)
            self._request_item(now_s)
        elif msgid in (mav.MAVLINK_MSG_ID_MISSION_ITEM_INT, mav.MAVLINK_MSG_ID_MISSION_ITEM):
            up = self._upload
            if up is None or mtype != mav.MAV_MISSION_TYPE_MISSION:
                return
            expected = len(up.items)
            if m.seq != expected:
                if m.seq < expected:
                    self._request_item(now_s)  # a duplicate: ask again for the one we need
                return
            item = MissionItem.from_mavlink(m)
            error = self._check_item(item)
            if error is not None:
                self._queue(mav.MAVLink_mission_ack_message(up.sysid, up.compid, error), ack=True)
                self._upload = None
                return
            up.items.append(item)
            up.retries = 0
            if len(up.items) < up.count:
                self._request_item(now_s)
                return
            self._upload = None
            self._mission_uploaded(up.items)
            self._queue(mav.MAVLink_mission_ack_message(up.sysid, up.compid, mav.MAV_MISSION_ACCEPTED), ack=True)
        elif msgid == mav.MAVLINK_MSG_ID_MISSION_REQUEST_LIST:
            n = len(self.items) if mtype == mav.MAV_MISSION_TYPE_MISSION else 0
            self._queue(mav.MAVLink_mission_count_message(ev.sysid, ev.compid, n, mtype), ack=True)
        elif msgid in (mav.MAVLINK_MSG_ID_MISSION_REQUEST_INT, mav.MAVLINK_MSG_ID_MISSION_REQUEST):
            if mtype != mav.MAV_MISSION_TYPE_MISSION or not 0 <= m.seq < len(self.items):
                self._queue(mav.MAVLink_mission_ack_message(ev.sysid, ev.compid, mav.MAV_MISSION_INVALID_SEQUENCE,
                                                            mtype), ack=True)
                return
            item = self.items[m.seq]
            if msgid == mav.MAVLINK_MSG_ID_MISSION_REQUEST_INT:
                self._queue(item.to_mavlink(ev.sysid, ev.compid), ack=True)
            else:
                glob = item.frame in _GLOBAL_FRAMES
                inv = {v: k for k, v in _INT_FRAMES.items()}
                scale = 1e-7 if glob else 1e-4
                self._queue(mav.MAVLink_mission_item_message(
                    ev.sysid, ev.compid, item.seq, inv.get(item.frame, item.frame), item.command,
                    item.current, item.autocontinue, item.param1, item.param2, item.param3, item.param4,
                    item.x * scale, item.y * scale, item.z), ack=True)
        elif msgid == mav.MAVLINK_MSG_ID_MISSION_CLEAR_ALL:
            if mtype == mav.MAV_MISSION_TYPE_MISSION or mtype == mav.MAV_MISSION_TYPE_ALL:
                self.clear_mission()
            self._queue(mav.MAVLink_mission_ack_message(ev.sysid, ev.compid, mav.MAV_MISSION_ACCEPTED, mtype),
                        ack=True)
        elif msgid == mav.MAVLINK_MSG_ID_MISSION_SET_CURRENT:
            if self._set_current(m.seq):
                self._queue(self._mission_current_msg(), ack=True)
            else:
                self.statustext(f"mission seq {m.seq} outside 1..{len(self.items) - 1}", mav.MAV_SEVERITY_WARNING)
        # MISSION_ACK from a client ends a download: nothing to do.

    def _request_item(self, now_s: float) -> None:
        up = self._upload
        if up is None:
            return
        up.requested_at = now_s
        self._queue(mav.MAVLink_mission_request_int_message(up.sysid, up.compid, len(up.items)), ack=True)

    @staticmethod
    def _check_item(item: MissionItem) -> int | None:
        if item.command == mav.MAV_CMD_NAV_WAYPOINT:
            if item.frame not in _GLOBAL_FRAMES:
                return mav.MAV_MISSION_UNSUPPORTED_FRAME
            if not (-900_000_000 <= item.x <= 900_000_000 and -1_800_000_000 <= item.y <= 1_800_000_000):
                return mav.MAV_MISSION_INVALID_PARAM5_X
        return None

    def _mission_uploaded(self, items: list[MissionItem]) -> None:
        running = self.active == "mission"
        self.items = list(items)
        self._mission = None
        self.mission_complete = False
        self.mission_current = 1 if len(items) > 1 else 0
        if running:
            self.active = None
            if self.guidance.mode == RoverMode.AUTO:
                self.start_mission(1)
            else:
                self._sync_follower()

    def clear_mission(self) -> None:
        """Forget the mission; a running one stops (the boat holds station)."""
        self.items = []
        self._mission = None
        self.mission_current = 0
        self.mission_complete = False
        if self.active == "mission":
            self.active = None
            self.follower.path_id = None
            self._hold_key = "cleared"
            self._sync_follower()

    def _set_current(self, seq: int) -> bool:
        if not 1 <= seq < len(self.items):
            return False
        self.mission_current = seq
        self.mission_complete = False
        if self.active == "mission":
            return self.start_mission(seq)
        return True

    def load_mission_waypoints(self, lat_deg: np.ndarray, lon_deg: np.ndarray) -> None:
        """Store waypoints as a mission (item 0 home, then NAV_WAYPOINT items)."""
        home = self.home if self.home is not None else (self.origin.lat_deg, self.origin.lon_deg)
        items = [MissionItem(0, mav.MAV_FRAME_GLOBAL_INT, mav.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0,
                             int(round(home[0] * 1e7)), int(round(home[1] * 1e7)), 0.0)]
        for k, (la, lo) in enumerate(zip(np.atleast_1d(lat_deg), np.atleast_1d(lon_deg)), start=1):
            items.append(MissionItem(k, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_CMD_NAV_WAYPOINT, 0, 1,
                                     0, 0, 0, 0, int(round(la * 1e7)), int(round(lo * 1e7)), 0.0))
        self._mission_uploaded(items)

    def start_mission(self, first_seq: int | None) -> bool:
        """Plan the mission from ``first_seq`` (default: the current item) and follow it in AUTO.

        The path starts at the boat when it is farther than ``join_distance_m`` from the
        first waypoint. Returns False (and says why in a STATUSTEXT) when it cannot be planned.
        """
        if len(self.items) <= 1:
            self.statustext("no mission", mav.MAV_SEVERITY_WARNING)
            return False
        seq0 = first_seq if first_seq is not None else max(self.mission_current, 1)
        if self.mission_complete and first_seq is None:
            seq0 = 1
        wps = [it for it in self.items[seq0:] if it.command == mav.MAV_CMD_NAV_WAYPOINT]
        self.guidance.mode = RoverMode.AUTO
        self._guidance_hold = False
        self.mission_complete = False
        self.mission_current = seq0
        if not wps:
            self.mission_complete = True
            self._sync_follower()
            return True
        lat = np.array([it.x * 1e-7 for it in wps])
        lon = np.array([it.y * 1e-7 for it in wps])
        x, y = self._local(lat, lon)
        seqs = [it.seq for it in wps]
        xy = np.stack([x, y], axis=1)
        here = np.array([self.state.x_m, self.state.y_m])
        # Drop waypoints that coincide with the one before (the planner refuses them).
        keep = [0] + [i for i in range(1, len(xy)) if np.hypot(*(xy[i] - xy[i - 1])) > 0.5]
        xy_k = xy[keep]
        candidates = []
        if np.hypot(*(xy_k[0] - here)) > self.config.join_distance_m:
            candidates.append(np.vstack([here, xy_k]))
        if len(xy_k) >= 2:
            candidates.append(xy_k)
        path = None
        error = "a single waypoint at the boat"
        for pts in candidates:
            try:
                path = plan_path(pts, limits=self.config.limits, spacing_m=self.config.spacing_m)
                break
            except PlannerError as exc:
                error = str(exc)
        if path is None:
            self.statustext(f"mission not planned: {error}"[:50], mav.MAV_SEVERITY_ERROR)
            if len(xy_k) == 1:
                self.mission_complete = True
                self._sync_follower()
                return True
            return False
        self.follow_planned(path, seqs, xy)
        return True

    def follow_planned(self, path, seqs: list[int], waypoints_xy_m: np.ndarray) -> None:
        """Follow a planned path (physics frame) as the mission items ``seqs`` in AUTO.

        Parameters
        ----------
        path : planner.PlannedPath
        seqs : list of int
            Mission sequence numbers of the waypoints, shape (K,).
        waypoints_xy_m : ndarray, shape (K, 2)
            Where those items are; each is reached at the sub-waypoint nearest to it.
        """
        px, py = np.asarray(path.x_m, float), np.asarray(path.y_m, float)
        xy = np.asarray(waypoints_xy_m, float)
        sub = []
        lo = 0
        for i in range(len(xy)):
            d = np.hypot(px[lo:] - xy[i, 0], py[lo:] - xy[i, 1])
            j = lo + int(np.argmin(d))
            sub.append(j)
            lo = j
        sub[-1] = len(px) - 1
        self.follower.path_id = None  # a new path whatever was held before
        self.follower.load_window(MISSION_PATH_ID, 0, px, py, np.asarray(path.speed_mps, float),
                                  np.asarray(path.heading_rad, float), np.asarray(path.curvature_1pm, float))
        self.reference_xy = np.stack([px, py], axis=1)
        self._reference_base = 0
        self.guidance.cruise_mps = float(np.max(path.speed_mps))
        self.guidance.mode = RoverMode.AUTO
        self._guidance_hold = False
        self.mission_complete = False
        self.mission_current = seqs[0]
        self._mission = _ActiveMission(list(seqs), sub)
        self.active = "mission"
        self._path_last = True
        self._hold_key = "replanned"
        self._sync_follower()
        self._queue(self._mission_current_msg(), key=mav.MAVLINK_MSG_ID_MISSION_CURRENT)

    def _check_mission_progress(self) -> None:
        ms = self._mission
        if ms is None or self.active != "mission":
            return
        prog = self.follower.progress
        if prog.path_id != MISSION_PATH_ID:
            return
        changed = False
        while ms.next_k < len(ms.seqs) and (prog.finished or prog.current_index > ms.sub_index[ms.next_k]):
            self._queue(mav.MAVLink_mission_item_reached_message(ms.seqs[ms.next_k]), ack=True)
            ms.next_k += 1
            changed = True
            if ms.next_k < len(ms.seqs):
                self.mission_current = ms.seqs[ms.next_k]
            else:
                self.mission_complete = True
        if changed:
            self._queue(self._mission_current_msg(), key=mav.MAVLINK_MSG_ID_MISSION_CURRENT)

    # -- the oceano uplink ---------------------------------------------------------------------
    def _uplink_ack(self, ev: Frame, msgid: int, ref: int, result: Result) -> None:
        self._queue(UplinkAck(msgid, ref, result, ev.sysid, ev.compid).to_mavlink(), ack=True)

    def _set_origin_from_gcs(self, origin: GeoOrigin) -> None:
        self.set_origin(origin)
        self.origin_from_gcs = True

    def _on_origin(self, ev: Frame) -> None:
        m = ev.message
        if m.target_system == 0 and ev.sysid != self.config.gcs_sysid:
            return  # another boat's report
        try:
            o = Origin.from_mavlink(m)
            self._set_origin_from_gcs(GeoOrigin(o.lat_deg, o.lon_deg, o.alt_m))
        except (DialectError, PlannerError, ValueError):
            self._uplink_ack(ev, MSG_ORIGIN, 0, Result.INVALID)
            return
        self._uplink_ack(ev, MSG_ORIGIN, 0, Result.ACCEPTED)

    def _path_ack(self, result: Result, ev: Frame | None = None) -> PathAck:
        prog = self.follower.progress
        held = self.active == "path" and prog.path_id is not None and prog.path_id != MISSION_PATH_ID
        if held and prog.first_index >= 0:
            first, end, cur = prog.first_index, prog.last_index + 1, max(prog.current_index, 0)
        else:
            first = end = cur = 0
        flags = WINDOW_LAST if held and self._path_last else 0
        ts, tc = (ev.sysid, ev.compid) if ev is not None else (self.config.gcs_sysid, mav.MAV_COMP_ID_MISSIONPLANNER)
        return PathAck(prog.path_id if held else 0, first, end, cur, result, flags, ts, tc)

    def _on_window(self, ev: Frame) -> None:
        try:
            w = PathWindow.from_mavlink(ev.message)
        except DialectError:
            self._queue(self._path_ack(Result.INVALID, ev).to_mavlink(), ack=True)
            return
        prog = self.follower.progress
        held = self.active == "path" and prog.path_id == w.path_id and prog.first_index >= 0
        new = bool(w.flags & WINDOW_NEW_PATH)
        if not new:
            if not held:
                self._queue(self._path_ack(Result.UNKNOWN_PATH, ev).to_mavlink(), ack=True)
                return
            if w.first_index > prog.last_index + 1:
                self._queue(self._path_ack(Result.GAP, ev).to_mavlink(), ack=True)
                return
        pts = np.asarray(w.points, float)
        x = pts[:, 0] + self._offset[0]
        y = pts[:, 1] + self._offset[1]
        if new:
            self.follower.path_id = None  # drop whatever is held, even under the same id
        try:
            self.follower.load_window(w.path_id, w.first_index, x, y, pts[:, 2])
        except WindowError:
            if new:
                self.active = None
            self._queue(self._path_ack(Result.INVALID, ev).to_mavlink(), ack=True)
            return
        self._path_last = w.last
        xy = np.stack([x, y], axis=1)
        if new or self.active != "path" or self.reference_xy.size == 0:
            self.reference_xy, self._reference_base = xy, w.first_index
        else:
            keep = max(w.first_index - self._reference_base, 0)
            self.reference_xy = np.vstack([self.reference_xy[:keep], xy])
        if new or self.active != "path":
            self.guidance.cruise_mps = float(np.max(pts[:, 2]))
            self._mission = None
        else:
            self.guidance.cruise_mps = max(self.guidance.cruise_mps, float(np.max(pts[:, 2])))
        self.active = "path"
        self._sync_follower()
        self._queue(self._path_ack(Result.ACCEPTED, ev).to_mavlink(), ack=True)

    def _on_guidance(self, ev: Frame, now_s: float) -> None:
        try:
            gd = Guidance.from_mavlink(ev.message)
        except DialectError:
            self._uplink_ack(ev, MSG_GUIDANCE, 0, Result.INVALID)
            return
        g = self.guidance
        if gd.mode is GuidanceMode.HOLD:
            g.direct = None
            self._guidance_hold = True
        elif gd.mode is GuidanceMode.DIRECT:
            if gd.speed_mps < 0:
                self._uplink_ack(ev, MSG_GUIDANCE, 0, Result.INVALID)
                return
            self._guidance_hold = False
            g.direct = (gd.speed_mps, gd.heading_rad, now_s + gd.valid_s)
        else:
            self._guidance_hold = False
            g.direct = None
            g.speed_override = (max(gd.speed_mps, 0.0), now_s + gd.valid_s) if gd.valid_s > 0 else None
        self._sync_follower()
        self._uplink_ack(ev, MSG_GUIDANCE, 0, Result.ACCEPTED)

    def _on_link_plan(self, ev: Frame, now_s: float) -> None:
        try:
            plan = LinkPlan.from_mavlink(ev.message)
        except DialectError:
            self._uplink_ack(ev, MSG_LINK_PLAN, ev.message.plan_id, Result.INVALID)
            return
        ok = (plan.cycle_s > 0 and plan.slot_len_s > 0 and plan.sample_rate_hz > 0 and plan.batch_len >= 1
              and plan.slot_start_s + plan.slot_len_s <= plan.cycle_s + 1e-9)
        if not ok:
            self._uplink_ack(ev, MSG_LINK_PLAN, plan.plan_id, Result.INVALID)
            return
        k = self.config.link_time_scale
        self.plan = replace(plan, cycle_s=plan.cycle_s * k, slot_start_s=plan.slot_start_s * k,
                            slot_len_s=plan.slot_len_s * k, std_interval_s=plan.std_interval_s * k)
        self._last_progress_cycle = None
        for msgid in STANDARD_STREAMS:
            self._next_due.pop(msgid, None)
        self._uplink_ack(ev, MSG_LINK_PLAN, plan.plan_id, Result.ACCEPTED)


__all__ = ["ARDUPILOT_INTERVALS_S", "BoatState", "MISSION_PATH_ID", "MissionItem", "Param", "RoverMode",
           "STANDARD_STREAMS", "VehicleConfig", "VehicleCore", "VehicleGuidance"]
