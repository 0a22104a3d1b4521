"""ArduPilot Rover's habits kept by the proxy core (:mod:`gcs.proxy.habits`), with the fake fleet.

Parameter refusals as the parameter protocol says (PARAM_ERROR before the unchanged value), the HOLD
at a mission's end, DO_CHANGE_SPEED within the vessel's limit (and the verb it runs),
PROTOCOL_VERSION on request and the geofence reported disabled. The real processes are in
tests/e2e/test_proxy_habits.py.
"""

from __future__ import annotations

import struct

import numpy as np
import pytest
from pymavlink.generator.mavcrc import x25crc

import dialect as mav
from gcs.errors import CommandError
from gcs.proxy.habits import PROTOCOL_VERSION_ID, ends_in_hold
from tests.gcs.test_commands import _core
from tests.gcs.test_proxy_core import CLIENT, _msgs, _setup, _types_of, _upload


def _cmd(enc, command: int, *p: float) -> bytes:
    p = tuple(p) + (0.0,) * (7 - len(p))
    return enc.encode(mav.MAVLink_command_long_message(2, 1, command, 0, *p))


def test_a_read_only_set_is_a_param_error_then_the_unchanged_value() -> None:
    fleet, core, enc = _setup()
    core.tick(0.0)
    out = _msgs(
        core.receive(
            CLIENT,
            enc.encode(
                mav.MAVLink_param_set_message(2, 1, b"CRUISE_SPEED", 3.0, mav.MAV_PARAM_TYPE_REAL32)
            ),
            1.0,
        )
    )
    assert _types_of(out) == ["PARAM_ERROR", "STATUSTEXT", "PARAM_VALUE"]
    err = out[0]
    assert err.error == mav.MAV_PARAM_ERROR_READ_ONLY and err.param_id == "CRUISE_SPEED"
    assert (err.target_system, err.target_component) == (255, 190)  # to the client that asked
    assert out[2].param_value == 2.0 and fleet.requests == [] and core.stats.params_refused == 1


def test_a_value_the_verb_refuses_is_out_of_range_and_an_unknown_name_does_not_exist() -> None:
    fleet, core, enc = _setup()
    core.tick(0.0)
    fleet.refuse = "set_rates: rate_hz=500: expected 0.1..20"
    out = _msgs(
        core.receive(
            CLIENT,
            enc.encode(
                mav.MAVLink_param_set_message(
                    2, 1, b"OCN_RATE_HZ", 500.0, mav.MAV_PARAM_TYPE_REAL32
                )
            ),
            1.0,
        )
    )
    assert (
        out[0].get_type() == "PARAM_ERROR"
        and out[0].error == mav.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
    )
    assert out[2].param_value == 5.0
    out = _msgs(
        core.receive(
            CLIENT,
            enc.encode(
                mav.MAVLink_param_set_message(
                    2, 1, b"NO_SUCH_PARAM", 1.0, mav.MAV_PARAM_TYPE_REAL32
                )
            ),
            1.0,
        )
    )
    out += _msgs(
        core.receive(
            CLIENT, enc.encode(mav.MAVLink_param_request_read_message(2, 1, b"RTL_SPEED", -1)), 1.0
        )
    )
    assert [(m.get_type(), m.error) for m in out] == [
        ("PARAM_ERROR", mav.MAV_PARAM_ERROR_DOES_NOT_EXIST)
    ] * 2
    assert core.stats.params_unknown == 2 and core.stats.params_refused == 1


def test_the_parameters_stock_stations_read_at_connect_have_the_vessels_values() -> None:
    _, core, enc = _setup()
    core.tick(0.0)
    out = _msgs(core.receive(CLIENT, enc.encode(mav.MAVLink_param_request_list_message(2, 1)), 1.0))
    got = {m.param_id: (m.param_value, m.param_type) for m in out}
    assert got["FRAME_CLASS"] == (2.0, mav.MAV_PARAM_TYPE_INT8) and got["SYSID_MYGCS"][0] == 255.0
    assert (
        got["MIS_DONE_BEHAVE"][0] == 0.0 and got["BATT_MONITOR"][0] == 0.0
    )  # HOLD; no battery known
    assert (
        got["FENCE_ENABLE"][0] == 0.0
        and got["FENCE_TOTAL"][0] == 0.0
        and got["CRUISE_SPEED"][0] == 2.0
    )


def test_the_mission_end_holds_the_boat_once() -> None:
    fleet, core, enc = _setup()
    core.tick(0.0)
    _upload(core, enc, [(570_000_000, 99_000_000), (570_001_000, 99_001_000)], 1.0)
    fleet.mode = 10  # AUTO
    fleet.path_state = (7, 50, 100, False)
    core.tick(2.0)
    assert [r["verb"] for r in fleet.requests] == ["assign"]  # under way: nothing
    fleet.path_state = (7, 99, 100, True)
    core.tick(3.0)
    core.tick(3.5)  # the boat has not yet shown HOLD: not asked again
    assert fleet.requests[1:] == [{"verb": "hold", "vessel": 2}] and core.stats.missions_held == 1
    fleet.mode = 10  # the operator puts it back in AUTO at the end: obeyed
    core.tick(4.0)
    assert len(fleet.requests) == 2


def test_ends_in_hold_needs_the_missions_own_path_finished_in_auto() -> None:
    assert ends_in_hold((7, 99, 100, True), 7, 10, None)
    assert not ends_in_hold((8, 99, 100, True), 7, 10, None)  # a goto's path, not the mission's
    assert not ends_in_hold((7, 99, 100, True), 7, 4, None)  # already in HOLD
    assert not ends_in_hold((7, 98, 100, False), 7, 10, None)
    assert not ends_in_hold(None, None, 10, None)


def _speed(core, enc, speed_mps: float, t_s: float) -> tuple[int, list[str]]:
    out = _msgs(core.receive(CLIENT, _cmd(enc, mav.MAV_CMD_DO_CHANGE_SPEED, 1, speed_mps, -1), t_s))
    assert out[0].command == mav.MAV_CMD_DO_CHANGE_SPEED
    return out[0].result, _types_of(out[1:])


def test_change_speed_replans_the_waypoints_ahead_within_the_limit() -> None:
    fleet, core, enc = _setup()
    core.tick(0.0)
    assert (
        _speed(core, enc, -1.0, 0.5) == (mav.MAV_RESULT_ACCEPTED, []) and fleet.requests == []
    )  # no change
    items = [(570_000_000, 99_000_000), (570_001_000, 99_001_000), (570_002_000, 99_001_000)]
    _upload(core, enc, items, 1.0)
    fleet.mode, fleet.path_state = 10, (7, 35, 100, False)  # AUTO, past item 1's mark (30)
    core.tick(2.0)
    assert _speed(core, enc, 1.5, 2.5) == (mav.MAV_RESULT_ACCEPTED, [])
    req = fleet.requests[-1]  # from the boat over item 2 only, at 1.5 m/s
    assert (
        req["verb"] == "assign"
        and req["speed_mps"] == 1.5
        and np.allclose(req["waypoints"], [[6.0, 22.2]], atol=0.01)
    )
    assert _speed(core, enc, 3.0, 3.0) == (
        mav.MAV_RESULT_DENIED,
        ["STATUSTEXT"],
    )  # over the 2 m/s limit
    assert _speed(core, enc, float("nan"), 3.0) == (mav.MAV_RESULT_DENIED, ["STATUSTEXT"])
    fleet.refuse = "assign: speed_mps=0.1: expected 0.5..2 (the vessel's limits)"
    assert _speed(core, enc, 0.1, 3.0) == (mav.MAV_RESULT_DENIED, ["STATUSTEXT"])
    assert (
        core.sessions[2].speed_mps == 1.5 and core.stats.speeds_refused == 3
    )  # the refused one changed nothing


def test_the_assign_verb_plans_at_a_speed_within_the_vessels_limits() -> None:
    core = _core()
    x0, y0 = float(core.vessels[1].fused.x_m), float(core.vessels[1].fused.y_m)
    waypoints = [[x0 + 20, y0], [x0 + 200, y0]]
    core.command({"verb": "assign", "vessel": 1, "waypoints": waypoints, "speed_mps": 1.2}, 1.0)
    assert np.max(np.asarray(core.vessels[1].path.points)[:, 2]) == pytest.approx(1.2, abs=0.01)
    for speed_mps in (
        2.5,
        0.2,
    ):  # over the cruise limit (2 m/s), under the planner's least (0.5 m/s)
        with pytest.raises(CommandError) as info:
            core.command(
                {"verb": "assign", "vessel": 1, "waypoints": waypoints, "speed_mps": speed_mps}, 2.0
            )
        assert info.value.field == "speed_mps"


def _protocol_versions(out) -> list[tuple[int, int, int]]:
    """PROTOCOL_VERSION frames among ``out``, decoded by hand (no pymavlink dialect has id 300)."""
    got = []
    for d in out:
        b = d.data
        if b[0] != 0xFD or int.from_bytes(b[7:10], "little") != PROTOCOL_VERSION_ID:
            continue
        n = b[1]
        crc = x25crc(b[1 : 10 + n])
        crc.accumulate([217])
        assert (
            int.from_bytes(b[10 + n : 12 + n], "little") == crc.crc
        )  # MAVLink's CRC with its CRC extra
        got.append(struct.unpack("<HHH", (b[10 : 10 + n] + bytes(22))[:6]))
    return got


def test_protocol_version_is_sent_on_either_request() -> None:
    _, core, enc = _setup()
    core.tick(0.0)
    out = core.receive(CLIENT, _cmd(enc, mav.MAV_CMD_REQUEST_PROTOCOL_VERSION, 1), 1.0)
    assert [(m.command, m.result) for m in _msgs(out)] == [
        (mav.MAV_CMD_REQUEST_PROTOCOL_VERSION, mav.MAV_RESULT_ACCEPTED)
    ]
    assert _protocol_versions(out) == [(200, 200, 200)]
    out = core.receive(CLIENT, _cmd(enc, mav.MAV_CMD_REQUEST_MESSAGE, PROTOCOL_VERSION_ID), 1.0)
    assert [m.result for m in _msgs(out)] == [mav.MAV_RESULT_ACCEPTED] and _protocol_versions(
        out
    ) == [(200, 200, 200)]
    for msgid in (mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION, mav.MAVLINK_MSG_ID_HOME_POSITION):
        out = _msgs(core.receive(CLIENT, _cmd(enc, mav.MAV_CMD_REQUEST_MESSAGE, msgid), 1.0))
        assert out[0].get_type() == "COMMAND_ACK" and out[1].get_msgId() == msgid


def test_the_geofence_is_reported_present_healthy_and_disabled() -> None:
    _, core, _ = _setup()
    status = next(m for m in _msgs(core.tick(0.0)) if m.get_type() == "SYS_STATUS")
    fence = mav.MAV_SYS_STATUS_GEOFENCE
    assert (
        status.onboard_control_sensors_present & fence
        and status.onboard_control_sensors_health & fence
    )
    assert not status.onboard_control_sensors_enabled & fence
    assert status.onboard_control_sensors_enabled & mav.MAV_SYS_STATUS_SENSOR_GPS
