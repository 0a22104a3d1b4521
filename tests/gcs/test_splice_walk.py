"""The splice's pieces, pure: a held path walked ahead by a time, the first window's latency,
and which new paths the core takes as a splice of the held one."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from gcs.core.paths import SPLICE_TOLERANCE_M, ahead_on_path, splice_heading
from gcs.uplink import PathUplink, first_window_latency_s


def _line(n=50, step_m=5.0, speed_mps=2.0):
    """Sub-waypoints east along y = 0 (x = 0, 5, ... m), then north from the last one."""
    east = np.column_stack([np.arange(n) * step_m, np.zeros(n), np.full(n, speed_mps)])
    north = np.column_stack(
        [np.full(n, east[-1, 0]), np.arange(1, n + 1) * step_m, np.full(n, speed_mps)]
    )
    return np.vstack([east, north])


def test_a_boat_on_a_straight_is_walked_its_speed_times_the_time_ahead():
    pts = _line()
    a = ahead_on_path(pts, 4, (21.0, 0.4), 3.65, end=len(pts))  # 1 m past point 4, 0.4 m off
    assert a.ahead_m == pytest.approx(7.3) and not a.bounded
    assert (a.x_m, a.y_m) == pytest.approx((28.3, 0.0))
    assert a.heading_rad == pytest.approx(0.0)


def test_the_walk_follows_the_path_round_a_corner_and_slows_where_it_is_told_to():
    pts = _line()
    pts[49:52, 2] = 1.0  # slower over the corner's legs
    a = ahead_on_path(pts, 47, (240.0, 0.0), 10.0, end=len(pts))  # 5 m before the corner
    # 5 m at 2 m/s (2.5 s) to the corner, 5 m north at 1 m/s (5 s), 2.5 m more in the 2.5 s left
    assert a.ahead_m == pytest.approx(12.5)
    assert (a.x_m, a.y_m) == pytest.approx((245.0, 7.5))
    assert a.heading_rad == pytest.approx(math.pi / 2)


def test_the_walk_stops_at_the_last_sub_waypoint_the_boat_holds():
    pts = _line()
    a = ahead_on_path(pts, 4, (20.0, 0.0), math.inf, end=10)  # holds points 0..9
    assert a.bounded and (a.x_m, a.y_m) == pytest.approx((45.0, 0.0)) and a.ahead_m == 25.0


def test_the_first_window_waits_half_a_cycle_then_the_slots_its_bytes_take():
    # 1 s cycle, 122 B a slot, 0.15 s slot; 210 B (a 20-point window and two commands) each
    assert first_window_latency_s(1.0, 122, 0.15, 210, 1.0) == pytest.approx(0.5 + 1 + 0.15)
    assert first_window_latency_s(1.0, 122, 0.15, 210, 2.0) == pytest.approx(0.5 + 3 + 0.15)
    # a smaller slot (a 10x demo's 79 B): more slots for the same bytes
    assert first_window_latency_s(1.0, 79, 0.15, 79 + 88, 2.0) == pytest.approx(0.5 + 4 + 0.15)


def _vessel(pts, current_index, held_end):
    up = PathUplink(1, 7, pts)
    up.current_index, up.held_end = current_index, held_end
    return SimpleNamespace(path=up, fused=SimpleNamespace(x_m=0.0, y_m=0.0))


def test_a_new_path_that_starts_on_the_held_path_ahead_is_a_splice_and_others_are_not():
    pts = _line()
    v = _vessel(pts, 4, 30)
    assert splice_heading(v, np.array([[28.3, 0.1], [200.0, 0.0]])) == pytest.approx(0.0)
    off = SPLICE_TOLERANCE_M + 0.1
    assert splice_heading(v, np.array([[28.3, off], [200.0, 0.0]])) is None  # beside it
    assert splice_heading(v, np.array([[160.0, 0.0], [200.0, 0.0]])) is None  # past what it holds
    assert splice_heading(v, np.array([[5.0, 0.0], [200.0, 0.0]])) is None  # behind it
    assert splice_heading(_vessel(pts, 99, 100), np.array([[245.0, 9.0], [0.0, 0.0]])) is None


def test_a_window_in_flight_counts_as_held_for_the_splice():
    # the boat may have it (sent, its acknowledgement not in yet) and sail on along it: a route
    # replanned then is spliced onto it, not onto the end of what was acknowledged
    pts = _line()
    v = _vessel(pts, 4, 10)
    v.path.lookahead_points = 30
    window, _ = v.path.next_frame(0.0, 1.0, 0.1, max_points=7)
    assert window is not None and (window.first_index, window.end_index) == (10, 17)
    assert v.path.may_hold_end == 17 and v.path.held_end == 10
    assert splice_heading(v, np.array([[75.0, 0.0], [200.0, 0.0]])) == pytest.approx(0.0)
    a = ahead_on_path(pts, 4, (20.0, 0.0), math.inf, end=v.path.may_hold_end)
    assert a.bounded and a.x_m == pytest.approx(80.0)
