"""Standard MAVLink boats: samples from standard telemetry, decimated windowed missions, the core's
entry."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dialect.budget import ARDUPILOT_STREAM_HZ, REDUCED_STREAM_HZ, LinkParams, standard_boat
from dialect.messages import Valid, VesselSample
from gcs.core import CommandError, CoreConfig, Drive, GcsCore, Publish
from gcs.core.linkplan import VesselTraffic, plan_channel
from gcs.standard import SampleBuilder, StandardError, StandardMission, decimate, mission_items
from gcs.standard.mavsdk import link_timeout_s, mavsdk_url
from planner import GeoOrigin, to_geodetic

ORIGIN = GeoOrigin(57.0525, 9.9270, 0.0)


def _gpi(t_ms, x, y, ve, vn, hdg_cdeg=65535):
    lat, lon = to_geodetic(np.array([x]), np.array([y]), ORIGIN)
    return {
        "time_boot_ms": t_ms,
        "lat": int(round(float(lat[0]) * 1e7)),
        "lon": int(round(float(lon[0]) * 1e7)),
        "vx": int(round(vn * 100)),
        "vy": int(round(ve * 100)),
        "hdg": hdg_cdeg,
    }


def test_a_position_report_with_fresh_attitude_gives_position_velocity_heading_and_yaw_rate():
    b = SampleBuilder(ORIGIN, fresh_s=0.5)
    assert b.on_message("ATTITUDE", {"time_boot_ms": 1000, "yaw": 0.0, "yawspeed": 0.1}) is None
    s = b.on_message("GLOBAL_POSITION_INT", _gpi(1100, 30.0, -20.0, 1.5, -0.5))
    assert s.time_boot_ms == 1100
    assert s.x_m == pytest.approx(30.0, abs=0.02) and s.y_m == pytest.approx(-20.0, abs=0.02)
    assert (s.vx_mps, s.vy_mps) == pytest.approx((1.5, -0.5))
    # NED yaw 0 (north) is ENU heading +pi/2; clockwise yawspeed is a negative ENU yaw rate.
    assert s.heading_rad == pytest.approx(math.pi / 2) and s.yaw_rate_radps == pytest.approx(-0.1)
    assert s.valid == Valid.X | Valid.Y | Valid.VX | Valid.VY | Valid.HEADING | Valid.YAW_RATE


def test_stale_attitude_falls_back_to_hdg_and_drops_yaw_rate():
    b = SampleBuilder(ORIGIN, fresh_s=0.5)
    b.on_message("ATTITUDE", {"time_boot_ms": 0, "yaw": 1.0, "yawspeed": 0.2})
    s = b.on_message("GLOBAL_POSITION_INT", _gpi(2000, 0.0, 0.0, 0.0, 0.0, hdg_cdeg=9000))  # east
    assert s.heading_rad == pytest.approx(0.0, abs=1e-9)
    assert not s.valid & Valid.YAW_RATE and not s.valid & Valid.AX
    s2 = b.on_message("GLOBAL_POSITION_INT", _gpi(2200, 0.0, 0.0, 0.0, 0.0))
    assert not s2.valid & Valid.HEADING


def test_fresh_scaled_imu_gives_body_accelerations_forward_and_to_port():
    b = SampleBuilder(ORIGIN)
    b.on_message("SCALED_IMU", {"time_boot_ms": 500, "xacc": 100, "yacc": 50})  # mG, FRD
    s = b.on_message("GLOBAL_POSITION_INT", _gpi(600, 0.0, 0.0, 0.0, 0.0))
    assert s.ax_body_mps2 == pytest.approx(0.980665) and s.ay_body_mps2 == pytest.approx(-0.4903325)
    assert s.valid & Valid.AX and s.valid & Valid.AY


def test_no_fix_clears_the_position_bits():
    s = SampleBuilder(ORIGIN).on_message(
        "GLOBAL_POSITION_INT",
        {"time_boot_ms": 1, "lat": 0, "lon": 0, "vx": 0, "vy": 0, "hdg": 65535},
    )
    assert not s.valid & (Valid.X | Valid.Y) and s.valid & Valid.VX


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 300), st.integers(1, 20), st.floats(0.05, 1.0))
def test_decimation_keeps_ends_in_order_and_bounds_gaps(n, every, turn):
    t = np.linspace(0, 3 * np.pi, n)
    xy = np.column_stack((40 * np.cos(t / 3) * t, 40 * np.sin(t / 3)))
    idx = decimate(xy, every, turn)
    assert idx[0] == 0 and idx[-1] == n - 1
    assert np.all(np.diff(idx) >= 1) and np.all(np.diff(idx) <= every)


def test_decimation_keeps_turns_and_thins_straights():
    straight = np.column_stack((np.arange(0, 100, 2.0), np.zeros(50)))
    arc = np.array(
        [[98 + 20 * math.sin(a), 20 - 20 * math.cos(a)] for a in np.linspace(0.1, math.pi, 30)]
    )
    idx = decimate(np.vstack((straight, arc)), every=10, max_turn_rad=0.35)
    assert sum(i < 50 for i in idx) <= 6  # 50 points on the straight
    assert sum(i >= 50 for i in idx) >= 8  # the half circle keeps its shape (pi / 0.35 ~ 9)
    with pytest.raises(StandardError, match="every"):
        decimate(straight, every=0)


def _mission(m=200, **kw) -> StandardMission:
    pts = np.column_stack((np.arange(m) * 2.0, np.zeros(m), np.full(m, 2.0)))
    return StandardMission(3, 1, pts, ORIGIN, window_items=8, refill_items=2, every=10, **kw)


def test_windows_are_uploaded_as_the_boat_nears_their_end_and_it_finishes():
    m = _mission()
    assert m.waypoints == 21  # 0, 10, ..., 190, 199
    up = m.next_upload(0.0)
    assert up.first_k == 0 and len(up) == 8 and not up.last
    assert m.next_upload(0.0) is None  # one at a time
    m.on_uploaded(True, 2.0)
    assert m.last_ack_delay_s == 2.0 and m.held_end == 71
    items = mission_items(up, (57.0, 9.9))
    assert [it[0] for it in items] == list(range(9)) and items[1][
        3
    ] == 1  # home, then item 1 current
    for seq in range(1, 6):
        m.on_reached(seq)
    assert m.next_upload(3.0) is None  # 3 waypoints still ahead
    m.on_reached(6)
    up2 = m.next_upload(4.0)
    assert up2 is not None and up2.first_k == 6  # from the waypoint the boat heads to
    assert not m.on_current(8)  # mid-upload: a seq of either window is ambiguous
    m.on_uploaded(True, 5.0)
    assert not m.on_current(7)  # a late report of the old window
    assert not m.on_current(1) and m.current_k == 6  # the new window's item 1: the same waypoint
    assert m.on_reached(1) and m.current_k == 7
    k = 0
    while not m.finished and k < 50:
        k += 1
        w = m.window
        for seq in range(1, len(w) + 1):
            m.on_reached(seq)
            up = m.next_upload(10.0 + k)
            if up is not None:
                m.on_uploaded(True, 10.5 + k)
                m.on_current(1)
                break
    assert m.finished and m.current_index == m.total - 1 and m.windows_acked >= 3
    assert m.items_sent < m.total  # decimated: far fewer items than sub-waypoints


def test_a_failed_upload_is_retried_after_a_pause():
    m = _mission(retry_s=5.0)
    m.next_upload(0.0)
    m.on_uploaded(False, 1.0)
    assert m.failures == 1 and m.next_upload(3.0) is None
    assert m.next_upload(6.5) is not None


def _flying_window_two(m: StandardMission):
    """Window 1 acked, the boat past its 6th waypoint, window 2 (from waypoint 6) uploading."""
    m.next_upload(0.0)
    m.on_uploaded(True, 1.0)
    for seq in range(1, 7):
        m.on_reached(seq)
    up = m.next_upload(2.0)
    assert up is not None and up.first_k == 6 and m.current_k == 6
    return up


def test_a_window_whose_ack_was_lost_is_taken_from_the_boats_reports():
    m = _mission(retry_s=5.0)
    up = _flying_window_two(m)
    m.on_uploaded(
        False, 3.0
    )  # MAVSDK gave up waiting for the MISSION_ACK; the boat took the window
    assert m.window.first_k == 0 and m.failures == 1
    assert m.on_current(2)  # item 2 of the new window: the old one could only say 7 or more
    assert m.window is up and m.acks_inferred == 1 and m.current_k == 7
    assert m.on_reached(2) and m.current_k == 8
    assert m.next_upload(3.5) is None  # no retry of a window the boat holds
    for seq in range(3, 7):
        m.on_reached(seq)
    assert m.next_upload(4.0).first_k == 12  # the next one follows on from the real progress


def test_a_window_the_boat_refused_is_not_taken_and_is_retried():
    m = _mission(retry_s=5.0)
    _flying_window_two(m)
    m.on_uploaded(False, 3.0)
    assert m.on_current(7) is False and m.on_reached(6) is False  # still the old window
    assert m.on_current(8) and m.current_k == 7 and m.window.first_k == 0 and m.acks_inferred == 0
    retry = m.next_upload(8.5)
    assert retry is not None and retry.first_k == 7
    m.on_uploaded(False, 9.0)
    assert not m.on_current(0)  # no mission on board is no evidence either
    assert m.window.first_k == 0 and m.acks_inferred == 0


def test_url_and_timeouts():
    assert mavsdk_url("udpin:0.0.0.0:14560") == "udpin://0.0.0.0:14560"
    assert mavsdk_url("serial:/dev/ttyUSB0:57600") == "serial:///dev/ttyUSB0:57600"
    assert link_timeout_s(9, 960) > link_timeout_s(9, 9600) > link_timeout_s(1, 9600) >= 1.5


def test_the_budget_prices_a_stock_boat_and_the_reduced_rates_cost_less():
    full = standard_boat(LinkParams(), ARDUPILOT_STREAM_HZ, "ardupilot_default")
    reduced = standard_boat(LinkParams(), REDUCED_STREAM_HZ)
    assert full.bytes_per_boat_s > 2 * reduced.bytes_per_boat_s
    assert 100 < reduced.bytes_per_boat_s < 400 and full.airtime_share > 0.5
    plan = plan_channel([VesselTraffic(1), VesselTraffic(2, "standard", reduced.bytes_per_boat_s)])
    assert [s.sysid for s in plan.slots] == [1]
    assert plan.contention_s == pytest.approx(reduced.bytes_per_boat_s / 960, rel=1e-6)


def _samples(t0_ms, n, x0=0.0):
    return [
        VesselSample(
            t0_ms + 500 * k,
            x0 + k,
            0.0,
            2.0,
            0.0,
            math.nan,
            math.nan,
            0.0,
            0.0,
            valid=Valid.ALL & ~(Valid.AX | Valid.AY),
        )
        for k in range(n)
    ]


def test_core_ingests_a_standard_vessel_fuses_it_and_sends_it_no_oceano_uplink():
    core = GcsCore(CoreConfig())
    acts = core.ingest_samples(7, _samples(1000, 4), 0.0, heartbeat={"mode": 4, "armed": False})
    assert core.vessels[7].kind == "standard" and core.registry.vessels[7].kind == "standard"
    assert core.plan is not None and core.plan.slots == () and core.plan.contention_s > 0
    states = [a for a in core.flush() if isinstance(a, Publish)]
    assert (
        len(states) == 4
        and states[-1].payload["kind"] == "standard"
        and states[-1].payload["mode"] == "HOLD"
    )
    assert states[-1].payload["x_m"] == pytest.approx(3.0, abs=0.5)
    ticks = [a for t in np.arange(0.0, 3.0, 0.1) for a in core.tick(float(t))]
    assert not any(
        type(a).__name__ == "Send" for a in ticks + acts
    )  # no beacon, origin or plan for it
    _, actions = core.command(
        {"verb": "assign", "sysid": 7, "waypoints": [[0, 0], [200, 0], [200, 60]], "start": True},
        3.0,
    )
    assert [a for a in actions if isinstance(a, Drive)] == [Drive(7, "arm"), Drive(7, "mode", 10)]
    assert isinstance(core.vessels[7].path, StandardMission)
    _, hold = core.command({"verb": "hold", "sysid": 7}, 3.1)
    assert hold == [Drive(7, "mode", 4)]
    status, _ = core.command({"verb": "status"}, 3.2)
    assert status["vessels"][0]["kind"] == "standard" and status["vessels"][0]["path"]["total"] > 50


def test_standard_and_oceano_vessels_share_the_plan_without_replanning_every_tick():
    core = GcsCore(CoreConfig())
    core.ingest_samples(2, _samples(0, 1), 0.0)
    plan_id = core.plan.plan_id
    for t in np.arange(0.1, 2.0, 0.1):
        core.ingest_samples(2, [], float(t), heartbeat={"mode": 10})
        core.tick(float(t))
    assert core.plan.plan_id == plan_id
    with pytest.raises(CommandError, match="system id 255"):
        core.ingest_samples(255, [], 0.0)
