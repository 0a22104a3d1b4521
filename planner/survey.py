"""Survey patterns: parallel lines covering a polygon, flown back and forth.

Sea-floor mapping sweeps an area with parallel lines ``spacing_m`` apart (the swath width
minus overlap). :func:`survey_lines` clips such lines to the polygon; :func:`survey_waypoints`
orders them boustrophedon (alternate directions) as waypoints, so :func:`planner.plan_path`
joins each line to the next with two feasible turns through the short connecting leg.
Lines are centred on the polygon's extent across the sweep direction, so the strips of
width ``spacing_m`` around them cover it. A non-convex polygon may cut a line into several
pieces; they are kept in order along the line and the boat crosses the gap between them,
so split such an area into convex parts (or let the geofence catch a crossing over land).
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from shapely import affinity
from shapely.geometry import LineString, Polygon

from planner.errors import PlannerInputError


def _as_polygon(polygon: Polygon | np.ndarray) -> Polygon:
    if isinstance(polygon, Polygon):
        poly = polygon
    else:
        arr = np.asarray(polygon, dtype=float)
        if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < 3:
            raise PlannerInputError(
                f"survey polygon must be (V >= 3, 2) vertices, got shape {arr.shape}"
            )
        poly = Polygon(arr)
    if poly.is_empty or not poly.is_valid or poly.area <= 0:
        raise PlannerInputError(
            "survey polygon must be a valid polygon with positive area"
            + ("" if poly.is_empty else f" ({shapely.is_valid_reason(poly)})")
        )
    return poly


def survey_lines(
    polygon: Polygon | np.ndarray, spacing_m: float, angle_rad: float = 0.0
) -> np.ndarray:
    """Parallel survey lines clipped to a polygon.

    Parameters
    ----------
    polygon : shapely Polygon or array_like, shape (V, 2)
        Area to cover, local frame, m.
    spacing_m : float
        Distance between neighbouring lines, m (> 0).
    angle_rad : float
        Direction of the lines, rad CCW from east.

    Returns
    -------
    ndarray, shape (K, 2, 2)
        ``lines[k] = [[x_start, y_start], [x_end, y_end]]``, ordered across the sweep
        (left of the line direction last), each pointing along ``angle_rad``.
    """
    if not math.isfinite(spacing_m) or spacing_m <= 0:
        raise PlannerInputError(f"spacing_m = {spacing_m!r} must be finite and > 0")
    if not math.isfinite(angle_rad):
        raise PlannerInputError(f"angle_rad = {angle_rad!r} must be finite")
    poly = _as_polygon(polygon)
    # Work in a frame where the lines run along +x.
    centre = poly.centroid
    rot = affinity.rotate(poly, -angle_rad, origin=centre, use_radians=True)
    xmin, ymin, xmax, ymax = rot.bounds
    width = ymax - ymin
    count = max(1, math.ceil(width / spacing_m - 1e-9))
    mid = 0.5 * (ymin + ymax)
    offsets = mid + (np.arange(count) - 0.5 * (count - 1)) * spacing_m
    pad = 1.0 + (xmax - xmin)
    out: list[np.ndarray] = []
    for y in offsets:
        cut = rot.intersection(LineString([(xmin - pad, y), (xmax + pad, y)]))
        pieces = [
            g for g in getattr(cut, "geoms", [cut]) if isinstance(g, LineString) and g.length > 0
        ]
        for g in sorted(pieces, key=lambda g: min(c[0] for c in g.coords)):
            xs = [c[0] for c in g.coords]
            seg = LineString([(min(xs), y), (max(xs), y)])
            back = affinity.rotate(seg, angle_rad, origin=centre, use_radians=True)
            out.append(np.asarray(back.coords, dtype=float))
    if not out:
        raise PlannerInputError("survey polygon yields no lines at this spacing")
    return np.stack(out)


def survey_waypoints(lines: np.ndarray, run_out_m: float = 0.0) -> np.ndarray:
    """Boustrophedon waypoints through survey lines.

    Parameters
    ----------
    lines : ndarray, shape (K, 2, 2)
        From :func:`survey_lines`.
    run_out_m : float
        Extend every line by this much at both ends (>= 0), m, so that the turns, which
        cut the corners, start and end outside the surveyed area.

    Returns
    -------
    ndarray, shape (2K, 2)
        Waypoints: line 0 forwards, line 1 backwards, and so on.
    """
    arr = np.asarray(lines, dtype=float)
    if arr.ndim != 3 or arr.shape[1:] != (2, 2):
        raise PlannerInputError(f"lines must have shape (K, 2, 2), got {arr.shape}")
    if not math.isfinite(run_out_m) or run_out_m < 0:
        raise PlannerInputError(f"run_out_m = {run_out_m!r} must be finite and >= 0")
    d = arr[:, 1] - arr[:, 0]
    u = d / np.hypot(d[:, 0], d[:, 1])[:, None]
    start = arr[:, 0] - run_out_m * u
    end = arr[:, 1] + run_out_m * u
    flip = (np.arange(arr.shape[0]) % 2) == 1
    first = np.where(flip[:, None], end, start)
    second = np.where(flip[:, None], start, end)
    return np.stack([first, second], axis=1).reshape(-1, 2)
