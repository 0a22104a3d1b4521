"""The MAVLink vehicle proxy's sans-IO core with a fake fleet: what a client asks, what it is
answered.

The fake stands for the GCS core (its views, its verbs, the boats' radio answers); the real
thing is exercised end to end by tests/e2e/test_mavproxy_proxy.py and test_mavsdk_proxy.py.
"""

from __future__ import annotations

import numpy as np

import dialect as mav
from dialect.stream import Encoder, Frame, FrameParser
from gcs.errors import CommandError
from gcs.proxy import ProxyCore, VesselView
from gcs.proxy.params import vessel_params
from gcs.proxy.streams import ClientStreams


class FakeFleet:
    def __init__(self) -> None:
        self.requests: list[dict] = []
        self.results: list[
            tuple[int, int]
        ] = []  # the boat's (command, MAV_RESULT) as the radio brings them
        self.refuse: str | None = None
        self.mode = 4
        self.lost = False
        self.armed = False
        self.path_state: tuple[int, int, int, bool] | None = None

    def views(self, now_s):
        return [
            VesselView(
                2,
                2,
                "oceano",
                self.mode,
                self.armed,
                self.lost,
                57.0,
                9.9,
                0.0,
                lat_deg=57.0001,
                lon_deg=9.9001,
                vx_mps=1.0,
                sigma_pos_m=0.2,
                link_loss=0.0512,
                frames_missing=12,
            )
        ]

    def command(self, request, now_s):
        if self.refuse:
            raise CommandError(self.refuse, request["verb"], None)
        self.requests.append(request)
        if request["verb"] == "assign":
            self.path_state = (7, 0, 100, False)
        return {}

    def radio_mark(self, vid):
        return len(self.results)

    def radio_result(self, vid, mark, command):
        return next((r for c, r in self.results[mark:] if c == command), None)

    def path(self, vid):
        return self.path_state

    def marks(self, vid, waypoints_xy_m):
        return [30 * (k + 1) for k in range(len(waypoints_xy_m))]

    def to_local(self, lat_deg, lon_deg):
        return (lon_deg - 9.9) * 60_000.0, (lat_deg - 57.0) * 111_000.0

    def params(self, vid):
        return vessel_params(2, 2.0, 0.5, 5.0, 1.0)


CLIENT = ("127.0.0.1", 14550)


def _setup():
    fleet = FakeFleet()
    core = ProxyCore(fleet, ack_timeout_s=10.0)
    core.add_client(CLIENT, 0.0)
    return fleet, core, Encoder(255, 190)


def _msgs(out) -> list:
    parser = FrameParser(datagram=True)
    return [e.message for d in out for e in parser.feed(d.data) if isinstance(e, Frame)]


def _types(out) -> list[str]:
    return [m.get_type() for m in _msgs(out)]


def test_a_sender_that_was_not_admitted_gets_nothing() -> None:
    _, core, enc = _setup()
    assert (
        core.receive(
            ("10.0.0.9", 1), enc.encode(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)), 0.0
        )
        == []
    )
    assert core.stats.not_a_client == 1


def test_default_telemetry_and_rates_set_per_client() -> None:
    _, core, enc = _setup()
    first = _types(core.tick(0.0))
    for t in (
        "HEARTBEAT",
        "SYS_STATUS",
        "GLOBAL_POSITION_INT",
        "ATTITUDE",
        "VFR_HUD",
        "GPS_RAW_INT",
        "MISSION_CURRENT",
        "HOME_POSITION",
        "EXTENDED_SYS_STATE",
    ):
        assert t in first, t
    sys_status = next(m for m in _msgs(core.tick(1.0)) if m.get_type() == "SYS_STATUS")
    fence = mav.MAV_SYS_STATUS_GEOFENCE
    assert (
        sys_status.onboard_control_sensors_present & fence
        and sys_status.onboard_control_sensors_health & fence
    )
    # POSITION stream at 10 Hz (REQUEST_DATA_STREAM), ATTITUDE off (SET_MESSAGE_INTERVAL -1).
    core.receive(
        CLIENT,
        enc.encode(
            mav.MAVLink_request_data_stream_message(2, 1, mav.MAV_DATA_STREAM_POSITION, 10, 1)
        ),
        1.0,
    )
    out = core.receive(
        CLIENT,
        enc.encode(
            mav.MAVLink_command_long_message(
                2,
                1,
                mav.MAV_CMD_SET_MESSAGE_INTERVAL,
                0,
                mav.MAVLINK_MSG_ID_ATTITUDE,
                -1,
                0,
                0,
                0,
                0,
                0,
            )
        ),
        1.0,
    )
    assert [m.result for m in _msgs(out)] == [mav.MAV_RESULT_ACCEPTED]
    seen = [t for k in range(10) for t in _types(core.tick(1.01 + k * 0.1))]
    assert seen.count("GLOBAL_POSITION_INT") == 10 and seen.count("ATTITUDE") == 0


def test_rates_are_bounded() -> None:
    s = ClientStreams()
    assert s.set_interval(mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 1.0) == mav.MAV_RESULT_ACCEPTED
    assert s.interval_s(mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT) == 0.1  # 1 µs asked, 10 Hz given
    assert s.set_interval(999_999, 1e6) == mav.MAV_RESULT_UNSUPPORTED


def test_timesync_ping_ftp_and_the_home_position_are_answered_at_once() -> None:
    _, core, enc = _setup()
    core.tick(0.0)
    out = _msgs(core.receive(CLIENT, enc.encode(mav.MAVLink_timesync_message(0, 12345)), 1.0))
    assert [(m.get_type(), m.ts1) for m in out] == [("TIMESYNC", 12345)] and out[0].tc1 > 0
    out = _msgs(core.receive(CLIENT, enc.encode(mav.MAVLink_ping_message(99, 4, 0, 0)), 1.0))
    assert [(m.seq, m.target_system, m.target_component) for m in out] == [(4, 255, 190)]
    req = [0] * 251
    req[0:2], req[3] = [5, 0], 14  # seq 5, OpenFileRO
    out = _msgs(
        core.receive(
            CLIENT, enc.encode(mav.MAVLink_file_transfer_protocol_message(0, 2, 1, req)), 1.0
        )
    )
    assert (
        out[0].payload[3] == 129 and out[0].payload[5] == 14 and out[0].payload[0] == 6
    )  # NAK of seq 5
    out = _msgs(
        core.receive(
            CLIENT,
            enc.encode(
                mav.MAVLink_command_long_message(
                    2, 1, mav.MAV_CMD_GET_HOME_POSITION, 0, 0, 0, 0, 0, 0, 0, 0
                )
            ),
            1.0,
        )
    )
    assert _types_of(out) == ["COMMAND_ACK", "HOME_POSITION"] and out[1].latitude == 570_000_000


def _types_of(msgs) -> list[str]:
    return [m.get_type() for m in msgs]


def _acks(msgs) -> list[tuple[int, int]]:
    return [(m.command, m.result) for m in msgs if m.get_type() == "COMMAND_ACK"]


def _texts(msgs) -> list[tuple[int, str]]:
    return [(m.severity, m.text) for m in msgs if m.get_type() == "STATUSTEXT"]


def test_a_mode_change_is_accepted_at_once_and_every_retry_again() -> None:
    fleet, core, enc = _setup()
    core.tick(0.0)
    set_mode = mav.MAV_CMD_DO_SET_MODE
    hold = enc.encode(mav.MAVLink_command_long_message(2, 1, set_mode, 0, 1, 4, 0, 0, 0, 0, 0))
    # In HOLD already: ACCEPTED, and nothing goes up the radio (as ArduPilot answers its own mode).
    assert _acks(_msgs(core.receive(CLIENT, hold, 0.5))) == [(set_mode, mav.MAV_RESULT_ACCEPTED)]
    assert fleet.requests == [] and core.stats.commands_satisfied == 1 and core.pending == []
    fleet.mode = 10  # AUTO
    core.tick(0.6)
    out = _msgs(core.receive(CLIENT, hold, 1.0))
    # ACCEPTED at once, never IN_PROGRESS (MAVSDK's mission plugins end a mode change at one, as
    # BUSY).
    assert _acks(out) == [(set_mode, mav.MAV_RESULT_ACCEPTED)]
    assert _texts(out) == [(mav.MAV_SEVERITY_INFO, "mode HOLD: sent, the boat's answer follows")]
    assert fleet.requests == [{"verb": "mode", "vessel": 2, "mode": "HOLD"}]
    assert _acks(_msgs(core.tick(1.5, 1.5))) == []  # nothing more while the boat is reached
    # The client's retry (its ack lost): answered the same, the verb not run again.
    assert _acks(_msgs(core.receive(CLIENT, hold, 1.6))) == [(set_mode, mav.MAV_RESULT_ACCEPTED)]
    assert (
        len(fleet.requests) == 1
        and core.stats.commands_retried == 1
        and core.stats.progress_sent == 0
    )
    # The boat refuses: a STATUSTEXT says so, no late COMMAND_ACK (MAVSDK would end a later mode
    # change with it).
    fleet.results.append((set_mode, mav.MAV_RESULT_FAILED))
    out = _msgs(core.tick(2.0, 2.0))
    assert _acks(out) == [] and _texts(out) == [
        (mav.MAV_SEVERITY_ERROR, "mode HOLD not done: boat answered 4")
    ]
    assert core.stats.commands_unconfirmed == 1 and core.pending == []
    # HOLD, then AUTO before HOLD is confirmed: AUTO is run, not taken for a retry of HOLD.
    core.receive(CLIENT, hold, 3.0)
    auto = enc.encode(mav.MAVLink_command_long_message(2, 1, set_mode, 0, 1, 10, 0, 0, 0, 0, 0))
    assert _acks(_msgs(core.receive(CLIENT, auto, 3.2))) == [(set_mode, mav.MAV_RESULT_ACCEPTED)]
    assert [r.get("mode") for r in fleet.requests] == ["HOLD", "HOLD", "AUTO"] and len(
        core.pending
    ) == 1
    # MISSION_START of an armed vessel with AUTO in flight: the same verb, not sent up the radio
    # again.
    fleet.armed = True
    core.tick(3.3)
    start = enc.encode(
        mav.MAVLink_command_long_message(2, 1, mav.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0)
    )
    assert _acks(_msgs(core.receive(CLIENT, start, 3.4))) == [
        (mav.MAV_CMD_MISSION_START, mav.MAV_RESULT_ACCEPTED)
    ]
    assert len(fleet.requests) == 3 and len(core.pending) == 2
    fleet.results.append((set_mode, mav.MAV_RESULT_ACCEPTED))  # the boat's one answer ends both
    assert _texts(_msgs(core.tick(4.0))) == [] and core.pending == []


def test_arming_is_in_progress_until_the_boat_answers_and_a_retried_goto_too() -> None:
    fleet, core, enc = _setup()
    core.tick(0.0, 100.0)
    arm_cmd = mav.MAV_CMD_COMPONENT_ARM_DISARM
    arm = enc.encode(mav.MAVLink_command_long_message(2, 1, arm_cmd, 0, 1, 0, 0, 0, 0, 0, 0))
    assert _acks(_msgs(core.receive(CLIENT, arm, 1.0))) == [(arm_cmd, mav.MAV_RESULT_IN_PROGRESS)]
    # Repeated every PROGRESS_EVERY_S of wall time (the GCS clock here runs 2x), under QGC's 1.2 s.
    walls = [100.0 + 0.05 * k for k in range(1, 61)]
    repeats = [w for w in walls if _acks(_msgs(core.tick(1.0 + 2 * (w - 100.0), w)))]
    gaps = np.diff([100.0] + repeats)
    assert len(repeats) == 5 and gaps.max() < 0.6 and core.stats.progress_sent == 6, repeats
    assert _acks(_msgs(core.receive(CLIENT, arm, 7.5))) == [
        (arm_cmd, mav.MAV_RESULT_IN_PROGRESS)
    ]  # a retry
    assert len(fleet.requests) == 1
    fleet.results.append((arm_cmd, mav.MAV_RESULT_ACCEPTED))
    assert _acks(_msgs(core.tick(8.0, 103.1))) == [(arm_cmd, mav.MAV_RESULT_ACCEPTED)]
    assert _acks(_msgs(core.tick(8.5, 104.0))) == [] and core.pending == []
    goto = enc.encode(
        mav.MAVLink_command_int_message(
            2, 1, 0, mav.MAV_CMD_DO_REPOSITION, 0, 0, -1, 0, 0, 0, 570_001_000, 100_000_000, 0
        )
    )
    assert _acks(_msgs(core.receive(CLIENT, goto, 19.0))) == [
        (mav.MAV_CMD_DO_REPOSITION, mav.MAV_RESULT_IN_PROGRESS)
    ]
    assert _acks(_msgs(core.receive(CLIENT, goto, 19.6))) == [
        (mav.MAV_CMD_DO_REPOSITION, mav.MAV_RESULT_IN_PROGRESS)
    ]
    assert [r["verb"] for r in fleet.requests] == [
        "arm",
        "goto",
    ] and core.stats.commands_retried == 2


def test_unanswered_commands_fail_with_the_reason_and_refused_verbs_are_denied() -> None:
    fleet, core, enc = _setup()
    core.tick(0.0)
    arm = enc.encode(
        mav.MAVLink_command_long_message(
            2, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
        )
    )
    core.receive(CLIENT, arm, 1.0)
    fleet.results.append((mav.MAV_CMD_COMPONENT_ARM_DISARM, -1))  # the uplink's retries spent
    out = _msgs(core.tick(2.0))
    assert [r for _, r in _acks(out)] == [mav.MAV_RESULT_FAILED] and core.stats.commands_failed == 1
    assert _texts(out) == [(mav.MAV_SEVERITY_WARNING, "arm failed: uplink retries spent")]
    rtl = enc.encode(
        mav.MAVLink_command_long_message(
            2, 1, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0, 0, 0, 0, 0, 0
        )
    )
    rtl_cmd = mav.MAV_CMD_NAV_RETURN_TO_LAUNCH
    assert _acks(_msgs(core.receive(CLIENT, rtl, 2.0))) == [(rtl_cmd, mav.MAV_RESULT_IN_PROGRESS)]
    out = _msgs(core.tick(12.0))  # ack_timeout_s (10 s) without the boat's answer
    assert _acks(out) == [(rtl_cmd, mav.MAV_RESULT_FAILED)]
    assert _texts(out) == [(mav.MAV_SEVERITY_WARNING, "mode RTL failed: no answer in 10 s")]
    # MISSION_START is answered as a mode change is (MAVSDK's start_mission reads IN_PROGRESS as
    # BUSY); the boat never confirms it: a STATUSTEXT says so.
    start = enc.encode(
        mav.MAVLink_command_long_message(2, 1, mav.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0)
    )
    assert _acks(_msgs(core.receive(CLIENT, start, 12.0))) == [
        (mav.MAV_CMD_MISSION_START, mav.MAV_RESULT_ACCEPTED)
    ]
    out = _msgs(core.tick(23.0))
    assert _acks(out) == [] and _texts(out) == [
        (mav.MAV_SEVERITY_ERROR, "start not done: no answer in 10 s")
    ]
    fleet.refuse = "vessel 2 is not known"
    out = _msgs(core.receive(CLIENT, arm, 23.0))
    assert (
        _types_of(out) == ["COMMAND_ACK", "STATUSTEXT"] and out[0].result == mav.MAV_RESULT_DENIED
    )
    out = _msgs(
        core.receive(
            CLIENT,
            enc.encode(
                mav.MAVLink_command_long_message(
                    2, 1, mav.MAV_CMD_DO_TRIGGER_CONTROL, 0, 1, 0, 0, 0, 0, 0, 0
                )
            ),
            23.0,
        )
    )
    assert out[0].result == mav.MAV_RESULT_UNSUPPORTED
    out = _msgs(
        core.receive(
            CLIENT,
            enc.encode(
                mav.MAVLink_command_long_message(
                    2, 1, mav.MAV_CMD_DO_SET_MODE, 0, 1, 0, 0, 0, 0, 0, 0
                )
            ),
            23.0,
        )
    )  # MANUAL: not a mode the GCS flies
    assert out[0].result == mav.MAV_RESULT_DENIED


def test_a_lost_vessel_sends_nothing_until_it_is_found_and_drop_rates_are_the_radio_link_s() -> (
    None
):
    fleet, core, _enc = _setup()
    first = _msgs(core.tick(0.0))
    assert "HEARTBEAT" in _types_of(first)
    sys_status = next(m for m in first if m.get_type() == "SYS_STATUS")
    assert (sys_status.drop_rate_comm, sys_status.errors_comm) == (
        512,
        12,
    )  # c%: 5.12 % of the boat's frames
    fleet.lost = True
    silent = [t for k in range(1, 31) for t in _types(core.tick(0.1 * k))]
    assert silent == []  # no HEARTBEAT (ground stations judge the link by them), no frozen position
    fleet.lost = False
    back = [t for k in range(31, 42) for t in _types(core.tick(0.1 * k))]  # a second of ticks
    assert "HEARTBEAT" in back and "GLOBAL_POSITION_INT" in back


def test_a_reposition_is_a_goto_verb_in_the_local_frame() -> None:
    fleet, core, enc = _setup()
    core.tick(0.0)
    core.receive(
        CLIENT,
        enc.encode(
            mav.MAVLink_command_int_message(
                2,
                1,
                mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                mav.MAV_CMD_DO_REPOSITION,
                0,
                0,
                -1,
                1,
                0,
                0,
                570_001_000,
                99_001_000,
                0,
            )
        ),
        1.0,
    )
    (req,) = fleet.requests
    assert req["verb"] == "goto" and np.allclose(req["point"], [6.0, 11.1], atol=0.01)


def test_parameters_complete_at_once_and_a_read_only_set_is_refused() -> None:
    fleet, core, enc = _setup()
    core.tick(0.0)
    out = _msgs(core.receive(CLIENT, enc.encode(mav.MAVLink_param_request_list_message(2, 1)), 1.0))
    assert [m.param_index for m in out] == list(range(15)) and {m.param_count for m in out} == {15}
    out = _msgs(
        core.receive(
            CLIENT,
            enc.encode(
                mav.MAVLink_param_set_message(2, 1, b"WP_SPEED", 9.0, mav.MAV_PARAM_TYPE_REAL32)
            ),
            1.0,
        )
    )
    assert (
        _types_of(out) == ["PARAM_ERROR", "STATUSTEXT", "PARAM_VALUE"] and out[2].param_value == 2.0
    )
    out = _msgs(
        core.receive(
            CLIENT,
            enc.encode(
                mav.MAVLink_param_set_message(2, 1, b"OCN_RATE_HZ", 2.0, mav.MAV_PARAM_TYPE_REAL32)
            ),
            1.0,
        )
    )
    assert (
        fleet.requests == [{"verb": "set_rates", "rate_hz": 2.0}] and core.stats.params_refused == 1
    )


def _upload(core, enc, items, t0: float) -> list:
    out = _msgs(
        core.receive(CLIENT, enc.encode(mav.MAVLink_mission_count_message(2, 1, len(items), 0)), t0)
    )
    for k, (lat, lon) in enumerate(items):
        out += _msgs(
            core.receive(
                CLIENT,
                enc.encode(
                    mav.MAVLink_mission_item_int_message(
                        2,
                        1,
                        k,
                        mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                        16,
                        0,
                        1,
                        0,
                        0,
                        0,
                        0,
                        lat,
                        lon,
                        0,
                        0,
                    )
                ),
                t0 + 0.1 * k,
            )
        )
    return out


def test_an_uploaded_mission_is_planned_listed_and_followed() -> None:
    fleet, core, enc = _setup()
    core.tick(0.0)
    items = [(570_000_000, 99_000_000), (570_001_000, 99_001_000), (570_002_000, 99_001_000)]
    out = _upload(core, enc, items, 1.0)
    assert out[-1].get_type() == "MISSION_ACK" and out[-1].type == mav.MAV_MISSION_ACCEPTED
    (req,) = fleet.requests  # item 0 is home: the planner gets items 1 and 2
    assert req["verb"] == "assign" and np.allclose(
        req["waypoints"], [[6.0, 11.1], [6.0, 22.2]], atol=0.01
    )
    out = _msgs(
        core.receive(CLIENT, enc.encode(mav.MAVLink_mission_request_list_message(2, 1, 0)), 2.0)
    )
    assert out[0].count == 3
    got = [
        _msgs(
            core.receive(
                CLIENT, enc.encode(mav.MAVLink_mission_request_int_message(2, 1, k, 0)), 2.0
            )
        )[0]
        for k in range(3)
    ]
    assert [(m.x, m.y) for m in got] == items
    fleet.path_state = (7, 35, 100, False)  # past the first waypoint's mark (30)
    msgs = _msgs(core.tick(3.0))
    assert [m.seq for m in msgs if m.get_type() == "MISSION_ITEM_REACHED"] == [1]
    assert [m.seq for m in msgs if m.get_type() == "MISSION_CURRENT"] == [2]


def test_a_mission_the_planner_refuses_is_an_error_and_the_old_one_stays() -> None:
    fleet, core, enc = _setup()
    core.tick(0.0)
    fleet.refuse = "vessel 2: mission cannot be flown"
    out = _upload(core, enc, [(570_000_000, 99_000_000), (570_001_000, 99_001_000)], 1.0)
    assert out[-1].type == mav.MAV_MISSION_ERROR and core.stats.missions_refused == 1
    out = _msgs(
        core.receive(CLIENT, enc.encode(mav.MAVLink_mission_request_list_message(2, 1, 0)), 2.0)
    )
    assert out[0].count == 0


def test_with_a_key_only_signed_frames_change_anything_and_unsigned_clients_may_only_read() -> None:
    from gcs.proxy.core import ProxySigning

    key = bytes(range(32))
    wall = [1_800_000_000.0]
    fleet = FakeFleet()
    fleet.mode = 10  # AUTO: a HOLD is a change to send
    core = ProxyCore(
        fleet, signing=ProxySigning(key, read_only_unsigned=True, clock=lambda: wall[0])
    )
    signed_client, reader = ("10.0.0.1", 1), ("10.0.0.2", 2)
    core.add_client(signed_client, 0.0)
    core.add_client(reader, 0.0)
    signer = Encoder(255, 190, signing_key=key, clock=lambda: wall[0])
    plain = Encoder(254, 190)
    hold = mav.MAVLink_command_long_message(2, 1, mav.MAV_CMD_DO_SET_MODE, 0, 1, 4, 0, 0, 0, 0, 0)
    assert core.receive(reader, plain.encode(hold), 1.0) == [] and fleet.requests == []
    assert core.stats.unsigned_refused == 1
    out = _msgs(
        core.receive(reader, plain.encode(mav.MAVLink_param_request_list_message(2, 1)), 1.0)
    )
    assert len(out) == 15  # reading is allowed
    core.receive(signed_client, signer.encode(hold), 1.0)
    assert fleet.requests == [{"verb": "mode", "vessel": 2, "mode": "HOLD"}]
    # A frame signed with another key is refused and counted.
    other = Encoder(253, 190, signing_key=bytes(32), clock=lambda: wall[0])
    core.receive(signed_client, other.encode(hold), 1.0)
    assert core.stats.bad_signatures == 1 and len(fleet.requests) == 1
    # Everything the proxy sends is signed.
    parser = FrameParser(datagram=True)
    assert all(
        e.signed for d in core.tick(2.0) for e in parser.feed(d.data) if isinstance(e, Frame)
    )


def test_with_a_key_and_no_read_only_clients_an_unsigned_client_gets_nothing() -> None:
    from gcs.proxy.core import ProxySigning

    core = ProxyCore(FakeFleet(), signing=ProxySigning(bytes(range(32))))
    core.add_client(CLIENT, 0.0)
    plain = Encoder(254, 190)
    assert (
        core.receive(CLIENT, plain.encode(mav.MAVLink_param_request_list_message(2, 1)), 1.0) == []
    )
    assert core.tick(2.0) == [] and core.stats.unsigned_refused == 1


def test_a_position_target_is_a_goto_in_guided_only() -> None:
    fleet, core, enc = _setup()
    core.tick(0.0)
    target = enc.encode(
        mav.MAVLink_set_position_target_global_int_message(
            0,
            2,
            1,
            mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            0b110111111000,
            570_001_000,
            99_001_000,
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
    core.receive(CLIENT, target, 1.0)
    assert fleet.requests == []  # HOLD: not taken
    fleet.mode = 15
    core.receive(CLIENT, target, 2.0)
    assert [r["verb"] for r in fleet.requests] == ["goto"]
