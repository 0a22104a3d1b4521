"""The SITL boat's MAVLink core, sans-IO on simulated time: commands, windows, link plan,
failsafe."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import dialect as mav
from dialect.messages import (
    WINDOW_LAST,
    WINDOW_NEW_PATH,
    Guidance,
    GuidanceMode,
    LinkPlan,
    Origin,
    PathAck,
    PathWindow,
    Result,
    Telemetry,
    UplinkAck,
)
from dialect.stream import Encoder, Frame, FrameParser
from planner import GeoOrigin
from simulator.fleet import SimFleet
from simulator.guidance import GuidanceParams
from simulator.vehicle import RoverMode, VehicleConfig

ORIGIN = GeoOrigin(57.0525, 9.9270)


# Alone on its channel, a boat has nobody to listen for before it streams (listen_s 0).
STANDALONE = {"free_jitter_s": 0.0, "free_batch_len": 5, "std_interval_s": 1.0, "listen_s": 0.0}


class Bench:
    """One simulated boat and a GCS that talks to it in bytes, on a simulated clock."""

    def __init__(
        self, *, config: VehicleConfig | None = None, timeout_s: float = 5.0, seed: int = 1
    ) -> None:
        # One boat alone on its channel: no random access delay, the stand-alone stream rates
        # these tests measure against (a fleet's defaults are sparser; see test_free_access).
        config = config or VehicleConfig(**STANDALONE)
        self.sim = SimFleet(
            1, ORIGIN, config=config, guidance=GuidanceParams(gcs_timeout_s=timeout_s), seed=seed
        )
        self.core = self.sim.cores[0]
        self.gcs = Encoder(255, mav.MAV_COMP_ID_MISSIONPLANNER)
        self.parser = FrameParser(datagram=True)
        self.t = 0.0
        self.log: list[tuple[float, Frame]] = []

    def send(self, msg) -> None:
        self.core.receive(self.gcs.encode(msg), self.t)

    def heartbeat(self) -> None:
        self.send(
            mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
        )

    def command(self, command: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self.send(mav.MAVLink_command_long_message(1, 1, command, 0, *p))

    def run(
        self,
        until_s: float,
        dt_s: float = 0.005,
        beacon_s: float | None = None,
        beacon_until_s: float = math.inf,
    ) -> list[tuple[float, Frame]]:
        """Advance to ``until_s``, polling every ``dt_s``; optional GCS heartbeat every
        ``beacon_s``."""
        out = []
        next_beacon = self.t
        while self.t < until_s - 1e-9:
            if beacon_s is not None and self.t >= next_beacon - 1e-9 and self.t < beacon_until_s:
                self.heartbeat()
                next_beacon += beacon_s
            self.sim.advance_to(self.t)
            for frame in self.core.poll(self.t):
                for ev in self.parser.feed(frame):
                    assert isinstance(ev, Frame)
                    out.append((self.t, ev))
            self.t = round(self.t + dt_s, 9)
        self.log += out
        return out


def _of(frames, name):
    return [(t, f.message) for t, f in frames if f.message.get_type() == name]


def _telemetry(frames):
    """The OCEANO_TELEMETRY frames, decoded (at full resolution: these plans give no steps)."""
    return [Telemetry.from_mavlink(m) for _, m in _of(frames, "OCEANO_TELEMETRY")]


def _acks(frames, command):
    return [m.result for _, m in _of(frames, "COMMAND_ACK") if m.command == command]


def _window(path_id, first, pts, flags=0):
    return PathWindow(1, path_id, first, np.asarray(pts, float), flags)


def _line(n, start=(0.0, 0.0), step=(1.0, 0.0), speed=2.0):
    i = np.arange(n)[:, None]
    xy = np.asarray(start) + i * np.asarray(step)
    return np.hstack([xy, np.full((n, 1), speed)])


def test_heartbeat_is_an_ardupilot_boat_and_reports_arming_and_mode():
    b = Bench()
    frames = b.run(1.5)
    hb = _of(frames, "HEARTBEAT")
    assert len(hb) == 2  # 1 Hz
    m = hb[0][1]
    assert (m.type, m.autopilot, m.custom_mode) == (
        mav.MAV_TYPE_SURFACE_BOAT,
        mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
        RoverMode.HOLD,
    )
    assert m.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    assert m.system_status == mav.MAV_STATE_STANDBY
    b.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    b.command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, RoverMode.GUIDED)
    frames = b.run(3.0)
    assert _acks(frames, mav.MAV_CMD_COMPONENT_ARM_DISARM) == [mav.MAV_RESULT_ACCEPTED]
    assert _acks(frames, mav.MAV_CMD_DO_SET_MODE) == [mav.MAV_RESULT_ACCEPTED]
    m = _of(frames, "HEARTBEAT")[-1][1]
    assert m.custom_mode == RoverMode.GUIDED and m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    assert m.system_status == mav.MAV_STATE_ACTIVE


def test_every_command_is_answered_unknown_ones_unsupported():
    b = Bench()
    b.command(31010)  # MAV_CMD_USER_1: not implemented
    b.send(mav.MAVLink_command_int_message(1, 1, 0, 31011, 0, 0, 0, 0, 0, 0, 0, 0, 0))
    b.command(
        mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 99
    )  # no such Rover mode
    b.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    b.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_HOME_POSITION)
    b.command(mav.MAV_CMD_REQUEST_MESSAGE, 12345)
    b.command(mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1)
    b.command(mav.MAV_CMD_MISSION_START, 0, 0)  # no mission uploaded
    frames = b.run(1.0)
    assert _acks(frames, 31010) == [mav.MAV_RESULT_UNSUPPORTED]
    assert _acks(frames, 31011) == [mav.MAV_RESULT_UNSUPPORTED]
    assert _acks(frames, mav.MAV_CMD_DO_SET_MODE) == [mav.MAV_RESULT_DENIED]
    assert _acks(frames, mav.MAV_CMD_REQUEST_MESSAGE) == [
        mav.MAV_RESULT_ACCEPTED,
        mav.MAV_RESULT_ACCEPTED,
        mav.MAV_RESULT_UNSUPPORTED,
    ]
    assert _acks(frames, mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES) == [mav.MAV_RESULT_ACCEPTED]
    assert _acks(frames, mav.MAV_CMD_MISSION_START) == [mav.MAV_RESULT_FAILED]
    versions = _of(frames, "AUTOPILOT_VERSION")
    assert len(versions) == 2
    assert versions[0][1].capabilities & mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    ((_, home),) = _of(frames, "HOME_POSITION")
    assert home.latitude == pytest.approx(ORIGIN.lat_deg * 1e7, abs=20)
    # Every COMMAND_ACK goes back to the GCS that asked.
    assert all(m.target_system == 255 for _, m in _of(frames, "COMMAND_ACK"))


def test_set_message_interval_applies_to_the_standard_streams():
    b = Bench()
    b.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 200_000)
    b.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE, -1)
    frames = b.run(10.0)
    assert _acks(frames, mav.MAV_CMD_SET_MESSAGE_INTERVAL) == [mav.MAV_RESULT_ACCEPTED] * 2
    n_pos = len(_of(frames, "GLOBAL_POSITION_INT"))
    assert 48 <= n_pos <= 52
    assert len(_of(frames, "ATTITUDE")) <= 1  # at most one sent before the command took effect
    assert 9 <= len(_of(frames, "SYS_STATUS")) <= 11  # the default 1 s


def test_params_list_read_and_set():
    b = Bench()
    b.send(mav.MAVLink_param_request_list_message(1, 1))
    frames = b.run(1.0)
    values = {m.param_id: m.param_value for _, m in _of(frames, "PARAM_VALUE")}
    assert (
        values["SYSID_THISMAV"] == 1
        and values["FRAME_CLASS"] == 2
        and values["FS_GCS_TIMEOUT"] == 5
    )
    assert len(values) == _of(frames, "PARAM_VALUE")[0][1].param_count
    b.send(mav.MAVLink_param_set_message(1, 1, b"FS_GCS_TIMEOUT", 7.5, mav.MAV_PARAM_TYPE_REAL32))
    frames = b.run(2.0)
    assert [m.param_value for _, m in _of(frames, "PARAM_VALUE")] == [7.5]
    assert b.core.follower.params.gcs_timeout_s == 7.5


def test_window_accept_gap_unknown_path_and_overlap():
    b = Bench()
    b.send(_window(7, 0, _line(20), WINDOW_NEW_PATH).to_mavlink())
    b.send(_window(8, 20, _line(5, (20.0, 0.0))).to_mavlink())  # not NEW_PATH, other id
    b.send(_window(7, 25, _line(5, (25.0, 0.0))).to_mavlink())  # leaves 20..24 out
    b.send(_window(7, 20, _line(20, (20.0, 0.0)), WINDOW_LAST).to_mavlink())
    b.send(_window(7, 30, _line(6, (30.0, 0.0))).to_mavlink())  # overlap: replaces from 30 on
    b.send(_window(9, 0, _line(3, (0.0, 5.0)), WINDOW_NEW_PATH | WINDOW_LAST).to_mavlink())
    frames = b.run(0.5)
    acks = [PathAck.from_mavlink(m) for _, m in _of(frames, "OCEANO_PATH_ACK")][:6]
    got = [(a.path_id, a.held_first, a.held_end, a.result, a.flags) for a in acks]
    assert got == [
        (7, 0, 20, Result.ACCEPTED, 0),
        (7, 0, 20, Result.UNKNOWN_PATH, 0),
        (7, 0, 20, Result.GAP, 0),
        (7, 0, 40, Result.ACCEPTED, WINDOW_LAST),
        (7, 0, 36, Result.ACCEPTED, 0),
        (9, 0, 3, Result.ACCEPTED, WINDOW_LAST),
    ]
    assert all(a.target_system == 255 for a in acks)
    b2 = Bench()
    b2.send(_window(3, 0, _line(5)).to_mavlink())  # nothing held and no NEW_PATH
    a = PathAck.from_mavlink(_of(b2.run(0.2), "OCEANO_PATH_ACK")[0][1])
    assert (a.path_id, a.held_end, a.result) == (0, 0, Result.UNKNOWN_PATH)


def test_follows_windows_in_auto_reports_progress_and_holds_at_the_end():
    b = Bench()
    b.heartbeat()
    b.send(_window(1, 0, _line(40, (0.0, 0.0), (1.0, 0.5)), WINDOW_NEW_PATH).to_mavlink())
    frames = b.run(10.0, beacon_s=1.0)
    log = b.sim.truth(0)
    assert np.max(np.hypot(log.x_m, log.y_m + 0.0)) < 1.0  # disarmed in HOLD: it stays
    b.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    b.command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, RoverMode.AUTO)
    b.send(_window(1, 40, _line(20, (40.0, 20.0), (1.0, 0.5)), WINDOW_LAST).to_mavlink())
    frames = b.run(60.0, beacon_s=1.0)
    acks = [PathAck.from_mavlink(m) for _, m in _of(frames, "OCEANO_PATH_ACK")]
    currents = [a.current_index for a in acks]
    assert currents == sorted(currents) and currents[-1] == 59
    assert acks[-1].held_end == 60 and acks[-1].flags == WINDOW_LAST
    # Progress reports come about once a second without a link plan.
    times = [t for t, _ in _of(frames, "OCEANO_PATH_ACK")]
    assert 40 <= len(times) <= 55
    log = b.sim.truth(0)
    end = np.array([59.0, 29.5])
    tail = log.t_s > log.t_s[-1] - 15.0
    assert np.all(np.hypot(log.x_m[tail] - end[0], log.y_m[tail] - end[1]) < 4.0)
    assert _of(frames, "HEARTBEAT")[-1][1].custom_mode == RoverMode.AUTO  # holds in AUTO


def _air(frame: Frame) -> float:
    return len(frame.raw) * 10 / 9600.0


def test_link_plan_frames_only_inside_the_slot_with_airtime():
    b = Bench()
    b.heartbeat()
    b.run(0.3)
    plan = LinkPlan(
        1,
        42,
        sample_rate_hz=5.0,
        batch_len=5,
        cycle_s=1.0,
        slot_start_s=0.40,
        slot_len_s=0.15,
        std_interval_s=0.0,
    )
    b.send(plan.to_mavlink())
    b.send(_window(5, 0, _line(10), WINDOW_NEW_PATH).to_mavlink())
    b.command(31010)
    # Beacons every second from t = 1.0 to 6.0, then none: the phase must carry on.
    b.t = 1.0
    frames = b.run(12.0, dt_s=0.001, beacon_s=1.0, beacon_until_s=6.5)
    assert frames
    per_cycle: dict[int, float] = {}
    for t, f in frames:
        k = math.floor(t - 1.0 + 1e-9)
        phase = t - 1.0 - k
        assert phase >= 0.40 - 1e-6 and phase + _air(f) <= 0.55 + 1e-6, (t, f.message.get_type())
        per_cycle[k] = per_cycle.get(k, 0.0) + _air(f)
    assert max(per_cycle.values()) <= 0.15 + 1e-6
    # Consecutive frames never overlap on the air.
    for (t0, f0), (t1, _) in itertools.pairwise(frames):
        assert t1 >= t0 + _air(f0) - 1e-6
    acks = [UplinkAck.from_mavlink(m) for _, m in _of(frames, "OCEANO_ACK")]
    assert (acks[0].msgid, acks[0].ref, acks[0].result) == (54006, 42, Result.ACCEPTED)
    assert _acks(frames, 31010) == [mav.MAV_RESULT_UNSUPPORTED]
    # Under the plan the telemetry frames' status answers the window and reports progress.
    assert not _of(frames, "OCEANO_PATH_ACK") and not _of(frames, "HEARTBEAT")
    # Slots after the last beacon (t = 6.0) are still used.
    assert any(t > 9.0 for t, _ in frames)
    batches = _telemetry(frames)
    # A frame is built for what is left of the slot: after an answer it may carry fewer samples.
    assert len(batches) >= 9 and all(1 <= len(bt.samples) <= 5 for bt in batches)
    assert sum(len(bt.samples) == 5 for bt in batches) >= len(batches) - 2
    assert batches[-1].status.path == (5, 10, batches[-1].status.path[2], False)


def test_link_plan_rate_and_batch_length_and_queue_for_the_next_slot():
    b = Bench()
    b.heartbeat()
    plan = LinkPlan(
        1,
        3,
        sample_rate_hz=2.5,
        batch_len=10,
        cycle_s=2.0,
        slot_start_s=1.0,
        slot_len_s=0.3,
        std_interval_s=0.0,
    )
    b.send(plan.to_mavlink())
    frames = b.run(20.0, dt_s=0.002, beacon_s=2.0)
    batches = _telemetry(frames)
    assert len(batches) >= 3
    for bt in batches:
        assert len(bt.samples) == 10
        dt = np.diff([s.time_boot_ms for s in bt.samples])
        assert np.all(dt == 400)
    assert not _of(frames, "GLOBAL_POSITION_INT")  # std_interval_s = 0 under this plan
    assert not _of(frames, "HEARTBEAT")  # under the plan the telemetry's status stands for it
    assert all(bt.status.mode == int(b.core.helm.mode) for bt in batches)
    for t, f in frames:
        phase = t % 2.0
        assert phase >= 1.0 - 1e-6 and phase + _air(f) <= 1.3 + 1e-6


def test_link_plan_times_are_stretched_by_the_time_scale():
    b = Bench(
        config=VehicleConfig(link_time_scale=10.0, **STANDALONE)
    )  # the GCS plans in wall time at 10x
    b.heartbeat()
    b.send(LinkPlan(1, 8, 5.0, 5, cycle_s=1.0, slot_start_s=0.4, slot_len_s=0.15).to_mavlink())
    frames = b.run(40.0, dt_s=0.01, beacon_s=10.0)
    assert frames
    for t, f in frames:
        phase = t % 10.0
        assert phase >= 4.0 - 1e-6 and phase + _air(f) <= 5.5 + 1e-6
    assert b.core.plan.cycle_s == pytest.approx(10.0)


def test_coarse_polling_with_a_horizon_still_keeps_to_the_slot():
    b = Bench()
    b.heartbeat()
    b.send(LinkPlan(1, 9, 5.0, 5, cycle_s=1.0, slot_start_s=0.5, slot_len_s=0.2).to_mavlink())
    frames, t = [], 0.0
    next_beacon = 0.0
    while t < 10.0:
        if t >= next_beacon - 1e-9:
            b.t = t
            b.heartbeat()
            next_beacon += 1.0
        b.sim.advance_to(t)
        frames += [(t, len(f)) for f in b.core.poll(t, horizon_s=0.1)]
        t = round(t + 0.1, 9)
    assert len(frames) >= 9
    per_cycle: dict[int, float] = {}
    for t, n in frames:
        assert 0.4 - 1e-6 <= t % 1.0 < 0.7  # polled at most one horizon before the slot
        per_cycle[int(t)] = per_cycle.get(int(t), 0.0) + n * 10 / 9600
    assert max(per_cycle.values()) <= 0.2 + 1e-6


def test_free_running_boat_paces_frames_by_airtime():
    b = Bench()
    frames = b.run(5.0, dt_s=0.001)
    for (t0, f0), (t1, _) in itertools.pairwise(frames):
        assert t1 - t0 >= max(_air(f0), 0.002) - 1e-6
    batches = _telemetry(frames)
    assert len(batches) == 5 and all(len(bt.samples) == 5 for bt in batches)


def test_gcs_timeout_failsafe_then_resume():
    b = Bench(timeout_s=3.0)
    b.heartbeat()
    b.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    b.command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, RoverMode.AUTO)
    b.send(_window(2, 0, _line(30), WINDOW_NEW_PATH).to_mavlink())
    b.run(5.0, beacon_s=1.0)
    frames = b.run(35.0)  # no more heartbeats from the GCS
    status = [m.system_status for _, m in _of(frames, "HEARTBEAT")]
    assert status[0] == mav.MAV_STATE_ACTIVE and status[-1] == mav.MAV_STATE_CRITICAL
    assert b.core.follower.failsafe
    log = b.sim.truth(0)
    late = log.t_s > 25.0
    # It finished the 30 points it held and holds station at the last one.
    assert np.all(np.hypot(log.x_m[late] - 29.0, log.y_m[late]) < 4.0)
    b.heartbeat()
    b.send(_window(2, 30, _line(30, (30.0, 0.0)), WINDOW_LAST).to_mavlink())
    frames = b.run(70.0, beacon_s=1.0)
    assert not b.core.follower.failsafe
    assert _of(frames, "HEARTBEAT")[-1][1].system_status == mav.MAV_STATE_ACTIVE
    log = b.sim.truth(0)
    assert log.x_m[-1] > 50.0


def test_guidance_direct_then_resume_and_hold():
    b = Bench()
    b.heartbeat()
    b.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    b.command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, RoverMode.AUTO)
    b.send(_window(4, 0, _line(40, step=(0.0, 1.0)), WINDOW_NEW_PATH).to_mavlink())
    b.send(_window(4, 40, _line(40, (0.0, 40.0), (0.0, 1.0)), WINDOW_LAST).to_mavlink())
    b.run(6.0, beacon_s=1.0)
    b.send(
        Guidance(1, GuidanceMode.DIRECT, speed_mps=1.5, heading_rad=0.0, valid_s=8.0).to_mavlink()
    )
    frames = b.run(14.0, beacon_s=1.0)
    acks = [UplinkAck.from_mavlink(m) for _, m in _of(frames, "OCEANO_ACK") if m.msgid == 54005]
    assert acks and acks[0].result is Result.ACCEPTED
    log = b.sim.truth(0)
    seg = (log.t_s > 10.0) & (log.t_s < 14.0)
    assert np.all(np.abs(np.angle(np.exp(1j * log.heading_rad[seg]))) < 0.3)  # heading east
    assert np.all(np.abs(log.speed_mps[seg] - 1.5) < 0.3)
    b.run(30.0, beacon_s=1.0)
    log = b.sim.truth(0)
    assert abs(log.x_m[-1]) < 3.0 and 20.0 < log.y_m[-1] < 60.0  # back on the northbound path
    b.send(Guidance(1, GuidanceMode.HOLD).to_mavlink())
    b.run(31.0, beacon_s=1.0)
    y_hold = b.sim.truth(0).y_m[-1]
    b.run(50.0, beacon_s=1.0)
    log = b.sim.truth(0)
    assert abs(log.y_m[-1] - y_hold) < 4.0
    # PATH guidance resumes the path with the speed profile scaled to 1 m/s.
    b.send(Guidance(1, GuidanceMode.PATH, speed_mps=1.0, valid_s=60.0).to_mavlink())
    b.run(70.0, beacon_s=1.0)
    log = b.sim.truth(0)
    seg = log.t_s > 60.0
    assert np.all(np.abs(log.speed_mps[seg] - 1.0) < 0.2)
    assert log.y_m[-1] > y_hold + 10.0


def test_origin_report_until_the_gcs_sets_one_and_samples_follow_it():
    b = Bench()
    frames = b.run(11.0)
    reports = [Origin.from_mavlink(m) for _, m in _of(frames, "OCEANO_ORIGIN")]
    assert len(reports) == 2 and reports[0].target_system == 0
    assert reports[0].lat_deg == pytest.approx(ORIGIN.lat_deg, abs=1e-7)
    # The GCS puts its origin 100 m north of the boat's: the boat is then at y = -100 m.
    new = GeoOrigin(ORIGIN.lat_deg + 100.0 / 111_360.0, ORIGIN.lon_deg)
    b.send(Origin(new.lat_deg, new.lon_deg, 0.0, 1, 1).to_mavlink())
    frames = b.run(30.0)
    acks = [UplinkAck.from_mavlink(m) for _, m in _of(frames, "OCEANO_ACK")]
    assert [(a.msgid, a.ref, a.result) for a in acks] == [(54002, 0, Result.ACCEPTED)]
    assert not _of(frames, "OCEANO_ORIGIN")
    batch = _telemetry(frames)[-1]
    ys = [s.y_m for s in batch.samples if not math.isnan(s.y_m)]
    assert np.mean(ys) == pytest.approx(-100.0, abs=2.0)


def test_standard_only_sends_no_oceano_messages():
    b = Bench(config=VehicleConfig(standard_only=True, **STANDALONE))
    b.send(LinkPlan(1, 1, 5.0, 5, 1.0, 0.1, 0.2).to_mavlink())
    frames = b.run(5.0)
    ids = {f.msgid for _, f in frames}
    assert not ids & set(range(54000, 54008))
    assert 18 <= len(_of(frames, "GLOBAL_POSITION_INT")) <= 22  # ArduPilot-like 4 Hz
    assert b.core.plan is None


def test_standard_mission_in_process_reaches_every_item():
    b = Bench()
    b.heartbeat()
    lat0, lon0 = ORIGIN.lat_deg, ORIGIN.lon_deg
    k = 111_320.0
    pts = [(0, 0), (0, 40), (35, 40), (35, 0)]  # home, then three waypoints (north, east m)
    items = [
        mav.MAVLink_mission_item_int_message(
            1,
            1,
            i,
            mav.MAV_FRAME_GLOBAL_INT,
            mav.MAV_CMD_NAV_WAYPOINT,
            0,
            1,
            0,
            0,
            0,
            0,
            int(round((lat0 + n / k) * 1e7)),
            int(round((lon0 + e / (k * math.cos(math.radians(lat0)))) * 1e7)),
            0,
        )
        for i, (n, e) in enumerate(pts)
    ]
    b.send(mav.MAVLink_mission_count_message(1, 1, len(items)))
    for _ in items:
        frames = b.run(b.t + 0.3, beacon_s=1.0)
        ((_, req),) = _of(frames, "MISSION_REQUEST_INT")
        b.send(items[req.seq])
    frames = b.run(b.t + 0.3)
    assert [m.type for _, m in _of(frames, "MISSION_ACK")] == [mav.MAV_MISSION_ACCEPTED]
    b.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    b.command(mav.MAV_CMD_MISSION_START, 0, 0)
    frames = b.run(b.t + 90.0, beacon_s=1.0)
    assert [m.seq for _, m in _of(frames, "MISSION_ITEM_REACHED")] == [1, 2, 3]
    assert _of(frames, "MISSION_CURRENT")[-1][1].mission_state == mav.MISSION_STATE_COMPLETE
    b.send(mav.MAVLink_mission_clear_all_message(1, 1))
    frames = b.run(b.t + 0.5)
    assert [m.type for _, m in _of(frames, "MISSION_ACK")] == [mav.MAV_MISSION_ACCEPTED]
    assert b.core.items == []


def _overlapping_share(config: VehicleConfig) -> float:
    """Share of boat 1's frames that overlap one of boat 2's on the air (3 boats, 30 s)."""
    sim = SimFleet(3, ORIGIN, seed=2, config=config)
    spans: dict[int, list[tuple[float, float]]] = {1: [], 2: [], 3: []}
    t = 0.0
    while t < 30.0:
        t = round(t + 0.005, 9)
        sim.advance_to(t)
        for core in sim.cores:
            start = max(t, spans[core.sysid][-1][1] if spans[core.sysid] else t)
            for frame in core.poll(t):
                end = start + len(frame) * 10 / config.baud
                spans[core.sysid].append((start, end))
                start = end
    hits = sum(any(a0 < b1 and b0 < a1 for b0, b1 in spans[2]) for a0, a1 in spans[1])
    return hits / max(1, len(spans[1]))


def test_free_access_spreads_boats_started_together() -> None:
    """Without a link plan, boats stepped in lockstep must not all transmit at the same instants."""
    lockstep = _overlapping_share(VehicleConfig(**STANDALONE))
    spread = _overlapping_share(VehicleConfig())
    assert lockstep > 0.8  # the failure the random access delay exists for
    assert spread < 0.6 * lockstep  # pure ALOHA at this load still collides; the link plan ends it
