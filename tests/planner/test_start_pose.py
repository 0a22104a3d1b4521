"""A path planned from the boat's pose leaves along its heading and turns onto the path within the
limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner import VehicleLimits, plan_path
from planner.errors import PlannerInputError
from planner.start import MAX_CORNER_RAD, start_corners, start_from_pose

WPS = np.array(
    [[0.0, 0.0], [-91.0, -111.0], [0.0, -200.0]]
)  # the demo's first leg: 129° right of east


@pytest.mark.parametrize("heading_rad", [0.0, 1.0, 3.0, -2.5, math.pi - 0.01, -math.pi / 2, 0.2])
def test_the_path_leaves_on_the_heading_and_reaches_every_waypoint_within_the_limits(
    heading_rad: float,
) -> None:
    lim = VehicleLimits()
    posed = start_from_pose(WPS, heading_rad, lim)
    path = plan_path(posed, lim)
    assert abs(math.remainder(path.heading_rad[0] - heading_rad, 2 * math.pi)) < 1e-6
    assert np.allclose(posed[0], WPS[0]) and np.allclose(posed[-2:], WPS[1:])
    # Every virtual corner turns at most 90°, with the planner's own turns (curvature <= a / v²).
    turns = [t for t in path.turns if t.kind != "none"][: len(posed) - len(WPS)]
    assert all(abs(t.deflection_rad) <= MAX_CORNER_RAD + 1e-9 for t in turns)
    assert np.abs(path.curvature_1pm).max() <= lim.kappa_max_1pm() + 1e-9
    # It ends on the last waypoint, and the manoeuvre costs no more than ~60 m of path.
    assert np.hypot(path.x_m[-1] - WPS[-1, 0], path.y_m[-1] - WPS[-1, 1]) < 1e-9
    assert path.length_m < plan_path(WPS, lim).length_m + 60.0


def test_a_heading_on_the_bearing_or_a_waypoint_too_close_adds_nothing() -> None:
    bearing = math.atan2(-111.0, -91.0)
    assert start_corners(0.0, 0.0, bearing + 0.01, WPS[1]).shape == (0, 2)
    assert start_corners(0.0, 0.0, 0.0, np.array([-3.0, -3.0])).shape == (0, 2)  # no room to turn
    assert len(start_corners(0.0, 0.0, 0.0, WPS[1])) == 2  # 129°: two corners of 64.6°


def test_bad_inputs_are_refused_by_name() -> None:
    with pytest.raises(PlannerInputError, match="finite"):
        start_corners(0.0, math.nan, 0.0, WPS[1])
    with pytest.raises(PlannerInputError, match="N >= 2"):
        start_from_pose(WPS[:1], 0.0)
