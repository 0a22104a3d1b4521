"""What the boat says about itself: the messages it builds and when it queues them.

Builders of the HEARTBEAT (an ArduPilot Rover boat: ``MAV_TYPE_SURFACE_BOAT`` with Rover mode
numbers), the standard streams and the messages clients request (GLOBAL_POSITION_INT, ATTITUDE,
SYS_STATUS, MISSION_CURRENT, GPS_RAW_INT, VFR_HUD, AUTOPILOT_VERSION, HOME_POSITION,
GPS_GLOBAL_ORIGIN), the oceano PATH_ACK progress report and the oceano telemetry frames
(``OCEANO_TELEMETRY``: samples at the link plan's steps with the status folded in, or the
older OCEANO_SAMPLE_BATCH with ``downlink="batch"``). :class:`TelemetryStreams` decides when each
periodic message is due (heartbeat at 1 Hz, streams at their interval or the link plan's, the
origin report until the GCS sets one, progress once per cycle under a link plan) and hands it
to the :class:`~simulator.vehicle.transmitter.Transmitter`, keyed so that a newer value
replaces a queued older one. With telemetry frames the status they carry replaces the
HEARTBEAT, the PATH_ACK progress report and the answer to an accepted window under a link plan.

A radio that reports its buffer (a SiK radio's RADIO_STATUS after the boat's HEARTBEATs) slows
the streams as ArduPilot's ``GCS_MAVLINK::handle_radio_status`` does and thins the telemetry
frames, and under a plan the boat beats every few seconds so that its radio reports at all
(:mod:`simulator.vehicle.radioflow`); the HEARTBEAT keeps its 1 Hz without a plan. A frame built
for its slot never exceeds ``VehicleConfig.max_frame_bytes`` (the radio's packet).
"""

from __future__ import annotations

import math
from collections import deque
from typing import TYPE_CHECKING

import dialect as mav
from dialect import depth_codec as dc
from dialect import telemetry_codec as tc
from dialect.messages import (
    WINDOW_LAST,
    DepthCells,
    Origin,
    PathAck,
    Result,
    VesselSample,
    split_batches,
)
from dialect.messages import Telemetry as TelemetryFrame
from dialect.modes import RoverMode
from dialect.soundings import DepthReport
from dialect.stream import Frame
from dialect.units import compass_cdeg, deg_to_e7, enu_from_compass
from dialect.wrap import UINT32_RANGE, serial_delta
from simulator.sensors import SensorReading
from simulator.vehicle.config import VehicleConfig
from simulator.vehicle.missions import mission_current_message
from simulator.vehicle.radioflow import RadioFlow
from simulator.vehicle.soundings import combine_summaries
from simulator.vehicle.state import (
    MANUAL_MODES,
    MISSION_PATH_ID,
    RETURN_MODES,
    Following,
    ReportedFrame,
    Whereabouts,
)
from simulator.vehicle.transmitter import LinkSchedule, Transmitter

if TYPE_CHECKING:
    from simulator.vehicle.helm import Helm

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
REQUESTABLE = frozenset(STANDARD_STREAMS) | {
    mav.MAVLINK_MSG_ID_HEARTBEAT,
    mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
    mav.MAVLINK_MSG_ID_HOME_POSITION,
    mav.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN,
}

#: Longest a reported position is carried on from the navigation estimate's time (s).
MAX_LEAD_S = 1.0

#: SYS_STATUS sensors, present, enabled and healthy. The geofence and AHRS bits are there as on
#: ArduPilot: a ground station reads a fence present and enabled but not healthy as a breach.
_SENSORS = (
    mav.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mav.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mav.MAV_SYS_STATUS_SENSOR_GPS
    | mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mav.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | mav.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mav.MAV_SYS_STATUS_GEOFENCE
    | mav.MAV_SYS_STATUS_AHRS
)


def heartbeat_message(
    mode: RoverMode, armed: bool, failsafe: bool
) -> mav.MAVLink_heartbeat_message:
    """HEARTBEAT of an ArduPilot Rover boat in ``mode``."""
    base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if mode in MANUAL_MODES:
        base |= mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    elif mode in (RoverMode.AUTO, RoverMode.GUIDED) + RETURN_MODES:
        base |= mav.MAV_MODE_FLAG_GUIDED_ENABLED | mav.MAV_MODE_FLAG_AUTO_ENABLED
    else:
        base |= mav.MAV_MODE_FLAG_STABILIZE_ENABLED
    if armed:
        base |= mav.MAV_MODE_FLAG_SAFETY_ARMED
    if failsafe:
        status = mav.MAV_STATE_CRITICAL
    else:
        status = mav.MAV_STATE_ACTIVE if armed else mav.MAV_STATE_STANDBY
    return mav.MAVLink_heartbeat_message(
        mav.MAV_TYPE_SURFACE_BOAT, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, base, int(mode), status, 3
    )


class TelemetryStreams:
    """Builds the boat's messages and queues the periodic ones when due.

    Parameters
    ----------
    sysid : int
    boot_s : float
        Time the boat booted (``time_boot_ms`` counts from it).
    config : VehicleConfig
    frame : ReportedFrame
    where : Whereabouts
    schedule : LinkSchedule
        Rates, batch length and progress cycle come from its plan when there is one.
    tx : Transmitter
    helm : Helm
        Mode, arming, failsafe, the mission's state and what the follower holds.
    """

    def __init__(
        self,
        sysid: int,
        boot_s: float,
        config: VehicleConfig,
        frame: ReportedFrame,
        where: Whereabouts,
        schedule: LinkSchedule,
        tx: Transmitter,
        helm: Helm,
    ) -> None:
        self.sysid = sysid
        self.boot_s = boot_s
        self.config = config
        self.frame = frame
        self.where = where
        self.schedule = schedule
        self.tx = tx
        self.helm = helm
        self._samples: list[VesselSample] = []
        self._live: _LiveFrame | None = None  # the telemetry frame queued, until it is sent
        self.scratch = mav.MAVLink(None, sysid, mav.MAV_COMP_ID_AUTOPILOT1)  # packs to measure
        self.samples_dropped = 0
        self._last_sample_s = -math.inf
        self._queued_s = -math.inf  # when the last telemetry frame was queued
        self._intervals: dict[int, float] = {}  # SET_MESSAGE_INTERVAL overrides (s; 0 = off)
        self._next_due: dict[object, float] = {}
        self._last_progress_cycle: float | None = None
        #: The radio's reports, the slowdown and the radio HEARTBEAT (:mod:`.radioflow`).
        self.flow = RadioFlow(config.radio_heartbeat_s)
        #: ``time_boot_ms`` at ``boot_s`` (ms): an autopilot that had run this long before the
        #: simulation began (2**32 - 10_000: 10 s before its clock wraps, 49.7 days after it
        #: booted).
        self.clock_at_boot_ms = 0

    def time_boot_ms(self, t_s: float) -> int:
        """``time_boot_ms`` at ``t_s`` as the wire carries it: uint32 ms, wrapping after 49.7
        days."""
        ms = self.clock_at_boot_ms + max(0, int(round((t_s - self.boot_s) * 1000.0)))
        return ms % UINT32_RANGE

    # -- the oceano downlink -----------------------------------------------------------------
    def sample(self, reading: SensorReading) -> None:
        """Take one sensor reading into the next sample batch (at the plan's or the free rate)."""
        plan = self.schedule.plan
        if self.schedule.quiet(reading.t_s):
            return  # asking for a slot: nothing but the request goes on the air
        rate = plan.sample_rate_hz if plan is not None else self.config.free_rate_hz
        if reading.t_s - self._last_sample_s < 1.0 / rate - 1e-6:
            return
        self._last_sample_s = reading.t_s
        vals = reading.as_array()
        vals[0], vals[1] = self.frame.to_reported(vals[0], vals[1])
        self._samples.append(
            VesselSample.from_readings(self.time_boot_ms(reading.t_s), vals, reading.valid)
        )
        batch_len = plan.batch_len if plan is not None else self.config.free_batch_len
        if self.config.downlink == "batch":
            if len(self._samples) >= batch_len:
                for batch in split_batches(self._samples, batch_len):
                    self.tx.queue(batch.to_mavlink())
                self._samples = []
            return
        if len(self._samples) > batch_len:
            # The frame waiting for the slot takes the newest batch: under a plan one frame a
            # cycle goes, so a slot taken by an answer costs samples, never a growing backlog.
            self.samples_dropped += len(self._samples) - batch_len
            del self._samples[:-batch_len]
        # A slow radio's frames go every other cycle (.radioflow), whose samples are the newest.
        spaced = plan is None or self.flow.frame_due(reading.t_s - self._queued_s, plan.cycle_s)
        if (
            spaced
            and len(self._samples) >= batch_len
            and (self._live is None or self._live.taken or not self.tx.holds(self._live))
        ):
            self._queued_s = reading.t_s
            steps = plan.step_mult if plan is not None else tc.FULL_STEPS
            self._live = _LiveFrame(self, steps)
            self.tx.queue(self._live)

    @property
    def waiting(self) -> list[VesselSample]:
        """The samples waiting for the next telemetry frame, oldest first."""
        return self._samples

    def took(self, n: int) -> None:
        """The frame going on the air carries the newest ``n`` waiting samples: the older are
        dropped."""
        self.samples_dropped += len(self._samples) - n
        self._samples = []

    def status(self) -> tc.Status:
        """What the telemetry frame says of the boat: its HEARTBEAT's facts and its path
        progress."""
        helm = self.helm
        ack = self.path_ack(Result.ACCEPTED)
        path = (
            (ack.path_id, ack.held_end, ack.current_index, bool(ack.flags & WINDOW_LAST))
            if ack.path_id
            else None
        )
        return tc.Status(int(helm.mode), bool(helm.armed), bool(helm.follower.failsafe), path)

    @property
    def folds_status(self) -> bool:
        """Whether the telemetry frames' status stands for the HEARTBEAT, the progress PATH_ACK and
        the answer to an accepted window: under a link plan, whose slots hold one frame a batch."""
        return (
            self.config.downlink == "telemetry"
            and not self.config.standard_only
            and self.schedule.plan is not None
        )

    def path_ack(self, result: Result, ev: Frame | None = None) -> PathAck:
        """PATH_ACK for the oceano path held (all zero when none): to ``ev``'s sender, or the
        GCS."""
        prog = self.helm.follower.progress
        held = (
            self.helm.following is Following.PATH
            and prog.path_id is not None
            and prog.path_id != MISSION_PATH_ID
        )
        if held and prog.first_index >= 0:
            first, end, cur = prog.first_index, prog.last_index + 1, max(prog.current_index, 0)
        else:
            first = end = cur = 0
        flags = WINDOW_LAST if held and self.helm.path_last else 0
        ts, tc = (
            (ev.sysid, ev.compid)
            if ev is not None
            else (self.config.gcs_sysid, mav.MAV_COMP_ID_MISSIONPLANNER)
        )
        return PathAck(prog.path_id if held else 0, first, end, cur, result, flags, ts, tc)

    # -- stream rates --------------------------------------------------------------------------
    def stream_interval_s(self, msgid: int) -> float:
        """Interval of a standard stream (s; 0 = off)."""
        if msgid in self._intervals:
            return self._intervals[msgid]
        if self.config.standard_only:
            return ARDUPILOT_INTERVALS_S.get(msgid, 0.0)
        if self.schedule.plan is not None:
            return self.schedule.plan.std_interval_s
        if msgid == mav.MAVLINK_MSG_ID_VFR_HUD:
            return 0.0
        return self.config.std_interval_s

    def radio_status(self, txbuf_pct: int, now_s: float | None = None) -> None:
        """A RADIO_STATUS from the boat's radio at ``now_s``: its buffer ``txbuf_pct`` % free."""
        self.flow.report(txbuf_pct, now_s)

    @property
    def slowdown_ms(self) -> int:
        """ArduPilot's ``stream_slowdown_ms`` (simulated ms)."""
        return self.flow.slowdown_ms

    @property
    def radio_reports(self) -> int:
        return self.flow.reports

    def set_interval(self, msgid: int, interval_us: float) -> int:
        """MAV_CMD_SET_MESSAGE_INTERVAL: < 0 off, 0 back to the default; returns the MAV_RESULT."""
        if msgid == mav.MAVLINK_MSG_ID_HEARTBEAT:
            return mav.MAV_RESULT_DENIED  # the heartbeat keeps its 1 Hz
        if msgid not in STANDARD_STREAMS:
            return mav.MAV_RESULT_UNSUPPORTED
        if interval_us < 0:
            self._intervals[msgid] = 0.0
        elif interval_us == 0:
            self._intervals.pop(msgid, None)
        else:
            self._intervals[msgid] = interval_us * 1e-6
            self._next_due.pop(msgid, None)
        return mav.MAV_RESULT_ACCEPTED

    def restart_streams(self) -> None:
        """A new link plan: the streams and the progress report start over on its clock. A
        HEARTBEAT still queued from before goes no more: under the plan the telemetry frames
        stand for it, and to the GCS a HEARTBEAT from a vessel in its slot asks for a slot again."""
        self._last_progress_cycle = None
        if self.folds_status:
            self.tx.discard("heartbeat")
            self._next_due.pop("radio-heartbeat", None)
        for msgid in STANDARD_STREAMS:
            self._next_due.pop(msgid, None)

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

    def periodic(self, now_s: float) -> None:
        """Queue what is due at ``now_s``."""
        cfg = self.config
        tx = self.tx
        # Without a slot the request in its minislot is all that goes; just switched on, the
        # HEARTBEAT alone (it tells a GCS the boat is there).
        quiet = self.schedule.quiet(now_s)
        beat = not quiet or self.schedule.listening(now_s)
        if not self.folds_status:
            if beat and self._due("heartbeat", now_s, cfg.heartbeat_interval_s):
                tx.queue(self.heartbeat(), key="heartbeat")
        elif (every := self.flow.heartbeat_interval_s) > 0:
            # For the radio's report (.radioflow); the first a period into the plan, when the
            # GCS hears the boat's telemetry (a HEARTBEAT without it asks for a new slot).
            self._next_due.setdefault("radio-heartbeat", now_s + every)
            if self._due("radio-heartbeat", now_s, every):
                tx.queue(self.heartbeat(), key="heartbeat")
        if quiet:
            return
        slowdown_s = self.slowdown_ms / 1000.0
        for msgid in STANDARD_STREAMS:
            interval = self.stream_interval_s(msgid)
            if self._due(msgid, now_s, interval + slowdown_s if interval > 0 else 0.0):
                tx.queue(self.message(msgid, now_s), key=msgid)
        if cfg.standard_only:
            return
        origin = self.frame.origin
        if not self.frame.from_gcs and self._due("origin", now_s, cfg.origin_interval_s):
            tx.queue(
                Origin(origin.lat_deg, origin.lon_deg, origin.alt_m).to_mavlink(), key="origin"
            )
        if self.helm.following is Following.PATH and not self.folds_status:
            cycle_start = self.schedule.cycle_start(now_s)
            if cycle_start is not None:
                # Cycles are told apart by their start time: a beacon restarts the count.
                cycle = round(cycle_start, 3)
                if self._last_progress_cycle is None or cycle > self._last_progress_cycle + 1e-3:
                    self._last_progress_cycle = cycle
                    tx.queue(self.path_ack(Result.ACCEPTED).to_mavlink(), key="progress")
            elif self._due("progress", now_s, cfg.progress_interval_s):
                tx.queue(self.path_ack(Result.ACCEPTED).to_mavlink(), key="progress")

    def join_request(self):
        """What the boat sends in a join window's minislot: its origin report, else its
        HEARTBEAT."""
        origin = self.frame.origin
        if not self.frame.from_gcs and not self.config.standard_only:
            return Origin(origin.lat_deg, origin.lon_deg, origin.alt_m).to_mavlink()
        return self.heartbeat()

    # -- standard messages -------------------------------------------------------------------
    def heartbeat(self) -> mav.MAVLink_heartbeat_message:
        helm = self.helm
        return heartbeat_message(helm.mode, helm.armed, helm.follower.failsafe)

    def message(self, msgid: int, now_s: float):
        """The standard message ``msgid`` as of ``now_s`` (KeyError for one not built here)."""
        s = self.where.state
        frame = self.frame
        alt_mm = int(round(frame.world_origin.alt_m * 1000))
        if msgid == mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            # An autopilot reports its estimate at the time it stamps (ArduPilot's EKF output
            # predictor): the last tick's estimate is carried on to now at its velocity.
            lead_s = min(max(now_s - s.t_s, 0.0), MAX_LEAD_S)
            lat, lon = frame.latlon(s.x_m + s.vx_mps * lead_s, s.y_m + s.vy_mps * lead_s)
            return mav.MAVLink_global_position_int_message(
                self.time_boot_ms(now_s),
                deg_to_e7(lat),
                deg_to_e7(lon),
                alt_mm,
                0,
                int(round(s.vy_mps * 100)),
                int(round(s.vx_mps * 100)),
                0,
                compass_cdeg(s.heading_rad),
            )
        if msgid == mav.MAVLINK_MSG_ID_ATTITUDE:
            return mav.MAVLink_attitude_message(
                self.time_boot_ms(now_s),
                0.0,
                0.0,
                enu_from_compass(s.heading_rad),
                0.0,
                0.0,
                -s.yaw_rate_radps,
            )
        if msgid == mav.MAVLINK_MSG_ID_SYS_STATUS:
            return mav.MAVLink_sys_status_message(
                _SENSORS, _SENSORS, _SENSORS, 100, 12600, 150, 95, 0, 0, 0, 0, 0, 0
            )
        if msgid == mav.MAVLINK_MSG_ID_MISSION_CURRENT:
            return self.helm.mission_current_message()
        if msgid == mav.MAVLINK_MSG_ID_GPS_RAW_INT:
            # The receiver's own fix (world frame), as on a real autopilot; GLOBAL_POSITION_INT
            # carries the navigation filter's estimate. Before the first fix: the estimate.
            fix = self.where.gnss
            lat, lon = (
                frame.latlon(fix.x_m, fix.y_m) if fix is not None else frame.latlon(s.x_m, s.y_m)
            )
            cog = (
                compass_cdeg(math.atan2(s.vy_mps, s.vx_mps)) if s.ground_speed_mps > 0.1 else 65535
            )
            t_fix = fix.t_s if fix is not None else now_s
            return mav.MAVLink_gps_raw_int_message(
                int(round((t_fix - self.boot_s) * 1e6)),
                mav.GPS_FIX_TYPE_3D_FIX,
                deg_to_e7(lat),
                deg_to_e7(lon),
                alt_mm,
                80,
                120,
                int(round(s.ground_speed_mps * 100)),
                cog,
                12,
            )
        if msgid == mav.MAVLINK_MSG_ID_VFR_HUD:
            thr = int(min(100, max(0, round(50 * s.ground_speed_mps))))
            return mav.MAVLink_vfr_hud_message(
                s.ground_speed_mps,
                s.ground_speed_mps,
                compass_cdeg(s.heading_rad) // 100,
                thr,
                0.0,
                0.0,
            )
        if msgid == mav.MAVLINK_MSG_ID_HEARTBEAT:
            return self.heartbeat()
        if msgid == mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            caps = (
                mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                | mav.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
                | mav.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
            )
            # 4.5.0 official, as ArduPilot packs it: major, minor, patch, type (255 = official).
            version = (4 << 24) | (5 << 16) | (0 << 8) | 255
            return mav.MAVLink_autopilot_version_message(
                caps, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0x0CEA0000 + self.sysid
            )
        if msgid == mav.MAVLINK_MSG_ID_HOME_POSITION:
            home = self.where.home
            lat, lon = home if home is not None else (frame.origin.lat_deg, frame.origin.lon_deg)
            hx, hy = frame.local([lat], [lon])
            rx, ry = frame.to_reported(float(hx[0]), float(hy[0]))
            return mav.MAVLink_home_position_message(
                deg_to_e7(lat),
                deg_to_e7(lon),
                alt_mm,
                ry,
                rx,
                0.0,
                [1.0, 0.0, 0.0, 0.0],
                0.0,
                0.0,
                0.0,
                int(round((now_s - self.boot_s) * 1e6)),
            )
        if msgid == mav.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN:
            origin = frame.origin
            return mav.MAVLink_gps_global_origin_message(
                deg_to_e7(origin.lat_deg),
                deg_to_e7(origin.lon_deg),
                int(round(origin.alt_m * 1000)),
                int(round((now_s - self.boot_s) * 1e6)),
            )
        raise KeyError(msgid)


class _LiveFrame:
    """A telemetry frame built when it goes on the air, not when it was queued: it takes the
    newest samples then, and its status answers a window received while it waited for the slot.

    Sized for what is left of the slot (:meth:`fit`): late in it, or longer than planned, it
    leaves out its oldest samples, down to half of them; with less room than that it waits for
    the next slot whole. Nothing is taken before it is packed for the air.
    """

    __slots__ = ("_keep", "_steps", "_telemetry", "sent")

    def __init__(self, telemetry: TelemetryStreams, steps: tuple[int, ...]) -> None:
        self._telemetry, self._steps = telemetry, steps
        self._keep: int | None = None  # newest samples to carry (None: all waiting)
        self.sent = False

    @property
    def taken(self) -> bool:
        """Whether it went on the air (a new frame may then be queued)."""
        return self.sent

    def _frame(self, samples) -> TelemetryFrame:
        return TelemetryFrame(
            tuple(samples), self._telemetry.status(), self._steps, self._steps != tc.FULL_STEPS
        )

    def _pool(self) -> list[VesselSample]:
        """The waiting samples this frame may carry: thinned while the radio fills."""
        t = self._telemetry
        plan = t.schedule.plan
        return t.flow.thin(t.waiting, plan.cycle_s if plan is not None else 1.0)

    def _samples(self):
        waiting = self._pool()
        return waiting[-self._keep :] if self._keep else waiting

    def fit(self, max_bytes: int) -> None:
        waiting = self._pool()
        n = len(waiting)
        self._keep = None
        cap = self._telemetry.config.max_frame_bytes
        # Late in a slot it sheds down to half its samples (else it waits for the next slot
        # whole); held under the radio's packet it sheds as many as it must.
        least = 1 if cap is not None and max_bytes >= cap - 13 else (n + 1) // 2
        for k in range(n, least - 1, -1):
            if (
                k
                and len(self._frame(waiting[-k:]).to_mavlink().pack(self._telemetry.scratch))
                <= max_bytes
            ):
                self._keep = k
                return

    def measure(self) -> int:
        """Bytes on the air of the frame as it would go now."""
        return len(self._frame(self._samples()).to_mavlink().pack(self._telemetry.scratch))

    def pack(self, mav_obj) -> bytes:
        samples = self._samples()
        self._telemetry.took(len(samples))
        self.sent = True
        return self._frame(samples).to_mavlink().pack(mav_obj)


class DepthFrames:
    """The boat's closed survey cells waiting for OCEANO_DEPTH_CELLS, and the frame that takes them.

    :meth:`queue` takes the gridder's :class:`~dialect.soundings.DepthReport` s (their cells, each
    with its report's time, and the nadir depths); the queue is bounded
    (``VehicleConfig.depth_queue_cells``), the oldest cell dropped first and counted; a cell
    closed again while it waits (the boat came back) is combined into its queued entry
    (:func:`~simulator.vehicle.soundings.combine_summaries`), so it costs the link once. As the
    transmitter's filler (:class:`~simulator.vehicle.transmitter.Filler`) it is :meth:`ready`
    when ``depth_min_cells`` wait or the oldest is ``depth_max_age_s`` old, and packs as many of
    the oldest cells as the room left in the slot holds (:func:`dialect.depth_codec.pack`); the
    frame's time is its last cell's report's, its nadir the newest measured by then. Cells go in
    the order the gridder closed them; what did not fit waits for the next slot.
    """

    def __init__(self, config: VehicleConfig, scratch) -> None:
        self.config = config
        self._scratch = scratch
        self._cells: deque[list] = deque()  # [time ms, queued s, cell]
        self._queued: dict[tuple[int, int], list] = {}  # a cell's entry in _cells
        self._nadirs: deque[tuple[int, float]] = deque(maxlen=16)  # (measured ms, depth m)
        self._cell_m = dc.DEFAULT_CELL_M
        self._fit: tuple[DepthCells, int] | None = None
        self.stats = {
            "depth_frames_out": 0,
            "depth_cells_out": 0,
            "depth_cells_dropped": 0,
            "depth_cells_combined": 0,
        }

    def queue(self, report: DepthReport, now_s: float) -> None:
        self._cell_m = report.cell_m
        if not math.isnan(report.nadir_m):
            measured = (report.time_boot_ms - report.nadir_age_ms) % UINT32_RANGE
            self._nadirs.append((measured, report.nadir_m))
        for cell in report.cells:
            try:  # one cell the frame cannot carry must never block the queue behind it
                dc.pack(
                    DepthReport(report.time_boot_ms, report.cell_m, math.nan, 0, (cell,)),
                    self.config.depth_step_m,
                )
            except ValueError:
                self.stats["depth_cells_refused"] = self.stats.get("depth_cells_refused", 0) + 1
                continue
            entry = self._queued.get((cell.i, cell.j))
            if entry is not None:
                entry[2] = combine_summaries(entry[2], cell)
                self.stats["depth_cells_combined"] += 1
                continue
            if len(self._cells) >= self.config.depth_queue_cells:
                self._forget(self._cells.popleft())
                self.stats["depth_cells_dropped"] += 1
            entry = [report.time_boot_ms, now_s, cell]
            self._cells.append(entry)
            self._queued[(cell.i, cell.j)] = entry

    def _forget(self, entry: list) -> None:
        self._queued.pop((entry[2].i, entry[2].j), None)

    @property
    def waiting(self) -> int:
        return len(self._cells)

    def ready(self, now_s: float) -> bool:
        cfg = self.config
        return bool(self._cells) and (
            len(self._cells) >= cfg.depth_min_cells
            or now_s - self._cells[0][1] >= cfg.depth_max_age_s - 1e-9
        )

    def _report(self, n: int) -> DepthReport:
        t_ms = self._cells[n - 1][0]
        nadir, age = math.nan, 0
        for measured, depth in reversed(self._nadirs):
            back = serial_delta(t_ms, measured, UINT32_RANGE)
            if 0 <= back <= dc.NADIR_AGE_MAX_MS:
                nadir, age = depth, back
                break
        cells = tuple(self._cells[k][2] for k in range(n))
        return DepthReport(t_ms, self._cell_m, nadir, age, cells)

    def fit(self, max_bytes: int) -> None:
        """Take as many of the oldest cells as a frame of ``max_bytes`` (unsigned) holds."""
        self._fit = None
        n = min(len(self._cells), dc.DEPTH_MAX_CELLS)
        room = min(dc.DEPTH_DATA_BYTES, max_bytes - 12 - 4)  # MAVLink 2 framing, time_boot_ms
        if n == 0 or room < 1:
            return
        # The frame's time is its last cell's: pack for the cells that fit, then for that time.
        try:
            _, k = dc.pack(self._report(n), self.config.depth_step_m, max_bytes=room)
        except ValueError:
            return
        if k:
            self._fit = (DepthCells(self._report(k), self.config.depth_step_m), k)

    def measure(self) -> int:
        if self._fit is None:
            return 0
        return len(self._fit[0].to_mavlink().pack(self._scratch))

    def pack(self, mav_obj) -> bytes:
        assert self._fit is not None, "pack() after a fit() that found room"
        frame, k = self._fit
        self._fit = None
        for _ in range(k):
            self._forget(self._cells.popleft())
        self.stats["depth_frames_out"] += 1
        self.stats["depth_cells_out"] += k
        return frame.to_mavlink().pack(mav_obj)


__all__ = [
    "ARDUPILOT_INTERVALS_S",
    "REQUESTABLE",
    "STANDARD_STREAMS",
    "DepthFrames",
    "TelemetryStreams",
    "heartbeat_message",
    "mission_current_message",
]
