"""Start a path from the boat's pose: leave its position on its heading, then turn onto the path.

A path planned from the boat's position alone begins on the bearing to the next waypoint, so a
boat pointing elsewhere is asked to change its heading at once by whatever the two differ
(130° for the demo's boats, which lie heading east with their first waypoint to the
south-west). It cannot: it sails off while turning at its limits, metres off the path, and
the guidance then converges back. :func:`start_from_pose` inserts virtual corners after the
first waypoint (the boat's position) so that the first leg runs along the boat's heading and
:func:`planner.plan_path` turns it, with the same Euler-spiral turns and limits as every other
corner, onto the bearing of the leg to the next waypoint. The manoeuvre is then part of the
planned path, flown and measured like any other turn.

A deflection larger than :data:`MAX_CORNER_RAD` is split into equal corners (a single corner
of 170° would need a tangent of ~90 m at 2 m/s; two of 85° need ~10 m each). Where the corners
go depends on the final bearing, and the final bearing on where the corners go: a fixed-point
iteration settles it (a few steps while the next waypoint is farther than the manoeuvre).
"""

from __future__ import annotations

import math

import numpy as np

from dialect.angles import wrap_angle
from planner.errors import PlannerInputError
from planner.limits import VehicleLimits
from planner.turns import tangent_length_m

#: Below this difference between heading and first leg (rad) the path is left as it is: the
#: turn would be a metre or two long and the guidance's line of sight takes it within cm.
MIN_DEFLECTION_RAD = math.radians(3.0)
#: Largest deflection of one virtual corner (rad); larger ones are split in equal corners.
MAX_CORNER_RAD = math.radians(90.0)
#: Straight (m) added to each virtual leg beyond its turns' tangents, so that no leg is used up
#: exactly (rounding) and the boat has a moment on its heading to gather way.
MARGIN_M = 0.5
_ITERATIONS = 50
_TOLERANCE_RAD = 1e-9


def start_corners(
    x_m: float,
    y_m: float,
    heading_rad: float,
    next_xy_m: np.ndarray,
    limits: VehicleLimits | None = None,
) -> np.ndarray:
    """The virtual corners (shape (K, 2), local ENU m) that take a boat at ``(x_m, y_m)``
    heading ``heading_rad`` (ENU, CCW from east) onto a straight leg to ``next_xy_m``.

    Empty (shape (0, 2)) when the heading is within :data:`MIN_DEFLECTION_RAD` of the
    bearing, or when no placement settles (the next waypoint is too close for the turn; the
    caller keeps the path as it was).
    """
    lim = VehicleLimits() if limits is None else limits
    here = np.array([x_m, y_m], float)
    target = np.asarray(next_xy_m, float).reshape(2)
    if not (
        np.all(np.isfinite(here)) and np.all(np.isfinite(target)) and math.isfinite(heading_rad)
    ):
        raise PlannerInputError(
            f"start pose ({x_m!r}, {y_m!r}, {heading_rad!r}) and next waypoint "
            f"{next_xy_m!r}: all must be finite"
        )
    none = np.zeros((0, 2))

    def bearing(frm: np.ndarray) -> float:
        d = target - frm
        return math.atan2(d[1], d[0])

    eps = float(wrap_angle(bearing(here) - heading_rad))
    if abs(eps) < MIN_DEFLECTION_RAD:
        return none
    side = math.copysign(1.0, eps)  # the side turned to is kept while the corners settle
    for _ in range(_ITERATIONS):
        k = max(1, math.ceil(abs(eps) / MAX_CORNER_RAD - 1e-9))
        step = eps / k
        t = float(
            tangent_length_m(
                np.array([abs(step)]), lim.speed_mps, lim.lateral_accel_mps2, lim.yaw_accel_radps2
            )[0]
        )
        corners = np.empty((k, 2))
        p, h = here, heading_rad
        for i in range(k):
            p = p + (t + MARGIN_M if i == 0 else 2 * t + MARGIN_M) * np.array(
                [math.cos(h), math.sin(h)]
            )
            corners[i] = p
            h += step
        new = float(wrap_angle(bearing(corners[-1]) - heading_rad))
        if math.copysign(1.0, new) != side:
            new += side * 2 * math.pi
        if abs(new - eps) < _TOLERANCE_RAD:
            # The last leg must hold the last corner's tangent (the turn at the next waypoint
            # is the planner's to fit or to slow).
            if np.hypot(*(target - corners[-1])) < t + MARGIN_M:
                return none
            return corners
        eps = new
        if not abs(eps) < 2 * math.pi - MIN_DEFLECTION_RAD:
            return none
    return none


def start_from_pose(
    waypoints_xy_m: np.ndarray, heading_rad: float, limits: VehicleLimits | None = None
) -> np.ndarray:
    """``waypoints_xy_m`` (shape (N, 2), N >= 2; the first is the boat's position) with the
    :func:`start_corners` for a boat there heading ``heading_rad`` inserted after the first."""
    wps = np.asarray(waypoints_xy_m, float)
    if wps.ndim != 2 or wps.shape[1] != 2 or len(wps) < 2:
        raise PlannerInputError(f"waypoints_xy_m of shape {wps.shape}: expected (N, 2) with N >= 2")
    corners = start_corners(float(wps[0, 0]), float(wps[0, 1]), float(heading_rad), wps[1], limits)
    return np.vstack((wps[:1], corners, wps[1:])) if len(corners) else wps


__all__ = ["MAX_CORNER_RAD", "MIN_DEFLECTION_RAD", "start_corners", "start_from_pose"]
