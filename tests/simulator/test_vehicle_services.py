"""The SITL boat answers what stock ground stations ask beyond the basics (issue 16), on simulated
time: GET_HOME_POSITION, DO_CHANGE_SPEED, REQUEST_DATA_STREAM, TIMESYNC, PING, MAVFTP, the
SYS_STATUS health bits, and the guided goto by DO_REPOSITION, MISSION_ITEM current=2 and
SET_POSITION_TARGET_GLOBAL_INT."""

from __future__ import annotations

import numpy as np
import pytest

import dialect as mav
from planner import PlannerError, plan_path, to_geodetic
from simulator.vehicle import RoverMode
from tests.simulator.test_vehicle_core import ORIGIN, Bench, _acks, _of


def _latlon(x_m: float, y_m: float) -> tuple[float, float]:
    lat, lon = to_geodetic(np.array([x_m]), np.array([y_m]), ORIGIN)
    return float(lat[0]), float(lon[0])


def test_home_speed_timesync_ping_ftp_and_health_are_answered() -> None:
    b = Bench()
    b.command(mav.MAV_CMD_GET_HOME_POSITION)
    b.command(mav.MAV_CMD_DO_CHANGE_SPEED, 1, 1.2, -1)
    b.send(mav.MAVLink_timesync_message(0, 777))
    b.send(mav.MAVLink_ping_message(5, 9, 0, 0))
    req = [0] * 251
    req[0], req[3] = 3, 14  # seq 3, OpenFileRO
    b.send(mav.MAVLink_file_transfer_protocol_message(0, 1, 1, req))
    b.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_SYS_STATUS)
    frames = b.run(1.0)
    assert _acks(frames, mav.MAV_CMD_GET_HOME_POSITION) == [mav.MAV_RESULT_ACCEPTED]
    assert len(_of(frames, "HOME_POSITION")) == 1
    assert _acks(frames, mav.MAV_CMD_DO_CHANGE_SPEED) == [mav.MAV_RESULT_ACCEPTED]
    assert b.core.params["WP_SPEED"].value == pytest.approx(
        1.2
    ) and b.core.helm.limits.speed_mps == pytest.approx(1.2)
    ((_, ts),) = _of(frames, "TIMESYNC")
    assert ts.ts1 == 777 and ts.tc1 > 0
    ((_, ping),) = _of(frames, "PING")
    assert (ping.seq, ping.target_system) == (9, 255)
    ((_, nak),) = _of(frames, "FILE_TRANSFER_PROTOCOL")
    assert (nak.payload[0], nak.payload[3], nak.payload[5]) == (4, 129, 14)
    sys_status = _of(frames, "SYS_STATUS")[-1][1]
    fence = mav.MAV_SYS_STATUS_GEOFENCE
    assert (
        sys_status.onboard_control_sensors_enabled & fence
        and sys_status.onboard_control_sensors_health & fence
    )


def test_request_data_stream_sets_the_group_rate() -> None:
    b = Bench()
    b.send(mav.MAVLink_request_data_stream_message(1, 1, mav.MAV_DATA_STREAM_POSITION, 4, 1))
    b.send(mav.MAVLink_request_data_stream_message(1, 1, mav.MAV_DATA_STREAM_EXTRA1, 0, 0))
    b.run(0.1)
    assert b.core.stream_interval_s(mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT) == 0.25
    assert b.core.stream_interval_s(mav.MAVLINK_MSG_ID_ATTITUDE) == 0.0


def _sail(b: Bench, until_s: float) -> None:
    b.run(until_s, dt_s=0.02, beacon_s=1.0)


def test_guided_gotos_take_the_boat_there() -> None:
    b = Bench()
    b.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    lat, lon = _latlon(30.0, 10.0)
    b.send(
        mav.MAVLink_command_int_message(
            1,
            1,
            mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            mav.MAV_CMD_DO_REPOSITION,
            0,
            0,
            -1,
            1,
            0,
            0,
            round(lat * 1e7),
            round(lon * 1e7),
            0,
        )
    )
    _sail(b, 40.0)
    assert _acks(b.log, mav.MAV_CMD_DO_REPOSITION) == [mav.MAV_RESULT_ACCEPTED]
    s = b.core.state
    assert b.core.helm.mode == RoverMode.GUIDED and np.hypot(s.x_m - 30.0, s.y_m - 10.0) < 1.5
    # MAVProxy's and MAVSDK's guided item: a MISSION_ITEM_INT with current = 2.
    lat, lon = _latlon(0.0, 30.0)
    b.send(
        mav.MAVLink_mission_item_int_message(
            1,
            1,
            0,
            mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            16,
            2,
            0,
            0,
            0,
            0,
            0,
            round(lat * 1e7),
            round(lon * 1e7),
            0,
            0,
        )
    )
    _sail(b, 80.0)
    assert [m.type for _, m in _of(b.log, "MISSION_ACK")] == [mav.MAV_MISSION_ACCEPTED]
    s = b.core.state
    assert np.hypot(s.x_m - 0.0, s.y_m - 30.0) < 1.5
    # SET_POSITION_TARGET_GLOBAL_INT, taken in GUIDED.
    lat, lon = _latlon(-20.0, 20.0)
    b.send(
        mav.MAVLink_set_position_target_global_int_message(
            0,
            1,
            1,
            mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            0b110111111000,
            round(lat * 1e7),
            round(lon * 1e7),
            0,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
        )
    )
    _sail(b, 120.0)
    s = b.core.state
    assert np.hypot(s.x_m + 20.0, s.y_m - 20.0) < 1.5
    # Out of GUIDED the target is not taken: in HOLD the boat stays where it is.
    b.command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, int(RoverMode.HOLD))
    b.send(
        mav.MAVLink_set_position_target_global_int_message(
            0,
            1,
            1,
            mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            0b110111111000,
            round(lat * 1e7) + 3000,
            round(lon * 1e7),
            0,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
        )
    )
    _sail(b, 140.0)
    assert np.hypot(b.core.state.x_m + 20.0, b.core.state.y_m - 20.0) < 2.0


def _plain_mission(b: Bench) -> None:
    """Upload a three-waypoint mission (item 0 home) and start it armed in AUTO."""
    pts = [(0.0, 0.0), (60.0, 0.0), (60.0, 40.0), (0.0, 40.0)]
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
            *(round(c * 1e7) for c in _latlon(x, y)),
            0,
        )
        for i, (x, y) in enumerate(pts)
    ]
    b.send(mav.MAVLink_mission_count_message(1, 1, len(items)))
    for _ in items:
        ((_, req),) = _of(b.run(b.t + 0.3, beacon_s=1.0), "MISSION_REQUEST_INT")
        b.send(items[req.seq])
    b.run(b.t + 0.3, beacon_s=1.0)
    b.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    b.command(mav.MAV_CMD_MISSION_START, 0, 0)
    b.run(b.t + 5.0, beacon_s=1.0)


def _after_gcs_loss(enable: int, action: int = 2) -> Bench:
    b = Bench(timeout_s=3.0)
    b.heartbeat()
    b.send(
        mav.MAVLink_param_set_message(
            1, 1, b"FS_GCS_ENABLE", float(enable), mav.MAV_PARAM_TYPE_INT8
        )
    )
    b.send(
        mav.MAVLink_param_set_message(1, 1, b"FS_ACTION", float(action), mav.MAV_PARAM_TYPE_INT8)
    )
    _plain_mission(b)
    b.run(b.t + 10.0)  # no more heartbeats from the GCS
    return b


def test_gcs_failsafe_follows_fs_gcs_enable_in_a_plain_mission() -> None:
    off, hold, go_on = _after_gcs_loss(0), _after_gcs_loss(1), _after_gcs_loss(2)
    assert all(b.core.follower.failsafe for b in (off, hold, go_on))
    assert off.core.helm.mode == RoverMode.AUTO and go_on.core.helm.mode == RoverMode.AUTO
    assert hold.core.helm.mode == RoverMode.HOLD
    assert any(
        m.text.startswith("Failsafe: GCS lost, HOLD") for _, m in _of(hold.log, "STATUSTEXT")
    )
    assert _after_gcs_loss(1, action=1).core.helm.mode == RoverMode.RTL
    # HOLD stops the boat; AUTO goes on along the mission.
    assert hold.core.state.ground_speed_mps < 0.5 < go_on.core.state.ground_speed_mps


def test_a_mission_with_waypoints_closer_than_the_turns_need_is_flown_not_refused() -> None:
    # A stock autopilot flies any list of waypoints; this boat plans its turns between them, and
    # a leg of 1.8 m between two turns is shorter than they need (the planner refuses it), as a
    # GCS's decimated window can hold: the nearer waypoint counts as reached and the rest is flown.
    b = Bench()
    b.heartbeat()
    pts = [(0.0, 0.0), (60.0, 0.0), (61.5, 1.0), (61.5, 40.0), (0.0, 40.0)]
    with pytest.raises(PlannerError):
        plan_path(np.array(pts), limits=b.core.helm.limits, spacing_m=2.0)
    items = [
        mav.MAVLink_mission_item_int_message(
            1, 1, i, mav.MAV_FRAME_GLOBAL_INT, mav.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0,
            *(round(c * 1e7) for c in _latlon(x, y)), 0,
        )
        for i, (x, y) in enumerate(pts)
    ]  # fmt: skip
    b.send(mav.MAVLink_mission_count_message(1, 1, len(items)))
    for _ in items:
        ((_, req),) = _of(b.run(b.t + 0.3, beacon_s=1.0), "MISSION_REQUEST_INT")
        b.send(items[req.seq])
    b.run(b.t + 0.3, beacon_s=1.0)
    b.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    b.command(mav.MAV_CMD_MISSION_START, 0, 0)
    texts = [m.text for _, m in _of(b.run(b.t + 5.0, beacon_s=1.0), "STATUSTEXT")]
    assert not [t for t in texts if "not planned" in t], texts
    _sail(b, b.t + 250.0)  # 161 m of legs, and the way from where the bench's boat starts
    assert np.hypot(b.core.state.x_m - 0.0, b.core.state.y_m - 40.0) < 3.0
