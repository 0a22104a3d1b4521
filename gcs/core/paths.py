"""Checks and shaping of an operator's path before the core takes it (pure functions).

Waypoints are refused before planning when the wire cannot code them or the path would be
longer than the configured limits (the planner's work grows with the path's length over its
spacing); the planned path is refused outside the dialect's range, over the point limit or
outside a geofence. :func:`join` starts a plan from where the vessel is, :func:`plan_from_pose`
plans it leaving the way the vessel points, and :func:`wire_points` turns a planned path into
the sub-waypoints the uplinks carry. Every refusal is a :class:`~gcs.core.commands.CommandError`
naming the vessel and the field.

**Splices.** A path replanned for a boat under way (a survey's lines moved) reaches it only when
its first window comes up the link, seconds later, while the boat sails on along the path it
holds. :func:`ahead_on_path` walks that path ahead of the boat by a time (the first window's
expected latency, :func:`gcs.uplink.first_window_latency_s`) and gives the point and heading
there; a new path whose first waypoint lies on the held path ahead of the boat
(:func:`splice_heading`) is planned from that point on the held path's heading, not joined to
the boat's position: the new path continues the old one, with no transit back to where the boat
was when it was planned.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from planner import GeoOrigin, Mission, PlannedPath, VehicleLimits, plan_path
from planner.errors import PlannerError
from planner.start import start_from_pose

from ..uplink import PathUplink
from .commands import MAX_OFFSET_M, CommandError
from .model import CoreConfig, Vessel

if TYPE_CHECKING:
    from shapely.geometry import MultiPolygon, Polygon

#: The dialect codes positions within ±20 971.51 m of the origin: a planned point outside is
#: refused.
MAX_POSITION_M = 20_971.0
#: A fused heading less certain than this (1 sigma, rad) is not planned from (no compass yet).
START_HEADING_SIGMA_RAD = 0.2
#: A new path's first waypoint this close (m) to the path a boat holds, ahead of its progress, is
#: a splice (:func:`splice_heading`): the desk puts it on the held path to the centimetre.
SPLICE_TOLERANCE_M = 0.25
#: :func:`ahead_on_path` looks for the boat this many sub-waypoints around its reported progress
#: (the progress comes in the boat's slot, a cycle or so behind its fused position).
SPLICE_SEARCH_POINTS = 40
#: Below this speed reference (m/s) a sub-waypoint is walked at it (a path's last point is 0).
SPLICE_MIN_SPEED_MPS = 0.3


@dataclass(frozen=True)
class Ahead:
    """Where a boat will be on the path it holds (:func:`ahead_on_path`): local ENU (m), the
    path's heading there (rad, ENU), the metres walked from the boat's projection onto the path,
    and whether the walk stopped at the last sub-waypoint the boat holds (``bounded``)."""

    x_m: float
    y_m: float
    heading_rad: float
    ahead_m: float
    bounded: bool


def check_extent(vid: int, wps: np.ndarray, spacing_m: float, closed: bool, c: CoreConfig) -> None:
    """Refuse, before planning, waypoints the wire cannot code and paths over the limits.

    The planner's work grows with the path's length over its spacing: a 2 000 km leg asked
    for a million sub-waypoints. The straight legs' length bounds the path's (a turn is
    never longer than the corner it cuts by more than a few metres).
    """
    if wps.ndim != 2 or wps.shape[1] != 2 or not np.all(np.isfinite(wps)):
        raise CommandError(
            f"vessel {vid}: waypoints: expected finite [[x_m, y_m], ...]", "assign", "waypoints"
        )
    far = np.abs(wps).max(initial=0.0)
    if far > MAX_OFFSET_M:
        i = int(np.argmax(np.abs(wps).max(axis=1)))
        raise CommandError(
            f"vessel {vid}: waypoint {i} at ({wps[i, 0]:.0f}, {wps[i, 1]:.0f}) m: "
            f"the dialect codes positions within {MAX_OFFSET_M:g} m of the origin",
            "assign",
            "waypoints",
        )
    legs = np.vstack((wps, wps[:1])) if closed else wps
    length = float(np.hypot(*np.diff(legs, axis=0).T).sum()) if len(legs) > 1 else 0.0
    if length > c.max_path_m:
        raise CommandError(
            f"vessel {vid}: path of {length / 1000:.1f} km: at most {c.max_path_m / 1000:g} km "
            "(limits.max_path_m)",
            "assign",
            "waypoints",
        )
    if length / spacing_m > c.max_points:
        raise CommandError(
            f"vessel {vid}: {length:.0f} m at {spacing_m:g} m spacing is {length / spacing_m:.0f} "
            f"sub-waypoints: at most {c.max_points} (limits.max_points)",
            "assign",
            "waypoints",
        )


def check_path(
    vid: int, path: PlannedPath, c: CoreConfig, geofence: Polygon | MultiPolygon | None = None
) -> None:
    """The planned path: inside the dialect's range, under the point limit, inside the fences."""
    if len(path.x_m) > c.max_points:
        raise CommandError(
            f"vessel {vid}: {len(path.x_m)} sub-waypoints: at most {c.max_points} "
            "(limits.max_points)",
            "assign",
            "waypoints",
        )
    far = float(max(np.abs(path.x_m).max(initial=0.0), np.abs(path.y_m).max(initial=0.0)))
    if far > MAX_POSITION_M:
        raise CommandError(
            f"vessel {vid}: the planned path reaches {far:.0f} m from the origin: "
            f"the dialect codes at most {MAX_POSITION_M:g} m",
            "assign",
            "waypoints",
        )
    from planner import check_geofence

    for fence in (geofence, c.geofence):
        if fence is None:
            continue
        try:
            check_geofence(path, fence)
        except PlannerError as exc:
            raise CommandError(f"vessel {vid}: {exc}", "assign", "waypoints") from exc


def same_frame(origin: GeoOrigin, ref: GeoOrigin) -> bool:
    return abs(origin.lat_deg - ref.lat_deg) < 1e-9 and abs(origin.lon_deg - ref.lon_deg) < 1e-9


def join(v: Vessel, waypoints: np.ndarray, join_distance_m: float) -> np.ndarray:
    """Start the plan from where the vessel is, when it is away from the first waypoint.

    A path that began elsewhere would make the boat cut in part-way along it; a transit leg
    from its fused position keeps the whole mission flown as planned.
    """
    if v.fused is None or waypoints.ndim != 2 or len(waypoints) < 1:
        return waypoints
    here = np.array([float(v.fused.x_m), float(v.fused.y_m)])
    if np.hypot(*(waypoints[0] - here)) <= join_distance_m:
        return waypoints
    return np.vstack((here, waypoints))


def ahead_on_path(
    points: np.ndarray, from_index: int, xy_m: tuple[float, float], seconds: float, end: int
) -> Ahead:
    """Where a boat at ``xy_m`` (local ENU, m) sailing the sub-waypoints ``points`` ((M, 3): x m,
    y m, speed m/s) will be ``seconds`` (s) from now.

    The boat is put on the path at its projection onto the legs within
    :data:`SPLICE_SEARCH_POINTS` of ``from_index`` (its reported progress), and walked along the
    legs at each leg's speed reference (the speed the boat is told to sail there: slower in the
    turns), at least :data:`SPLICE_MIN_SPEED_MPS`; never past index ``end - 1``, the last
    sub-waypoint it holds, where it stops (``bounded``).
    """
    pts = np.asarray(points, float)
    last = min(int(end), len(pts)) - 1
    lo = max(min(int(from_index), last) - 1, 0)
    if last < 1 or lo >= last:
        k = max(last, 0)
        h = _leg_heading(pts, max(k - 1, 0))
        return Ahead(float(pts[k, 0]), float(pts[k, 1]), h, 0.0, True)
    hi = min(lo + SPLICE_SEARCH_POINTS, last)
    a, d = pts[lo:hi, :2], np.diff(pts[lo : hi + 1, :2], axis=0)
    l2 = np.maximum(np.einsum("ij,ij->i", d, d), 1e-12)
    q = np.asarray(xy_m, float) - a
    t = np.clip(np.einsum("ij,ij->i", q, d) / l2, 0.0, 1.0)
    j = int(np.argmin(np.hypot(*(q - t[:, None] * d).T)))
    k, frac = lo + j, float(t[j])  # on leg k (points k -> k + 1), frac of the way along it
    left, walked = max(float(seconds), 0.0), 0.0
    while True:
        leg = float(np.hypot(*(pts[k + 1, :2] - pts[k, :2])))
        rest = (1.0 - frac) * leg
        v = max(float(pts[k, 2]), SPLICE_MIN_SPEED_MPS)
        if rest >= v * left:  # it gets there on this leg
            frac += v * left / max(leg, 1e-12)
            walked += v * left
            p = pts[k, :2] + frac * (pts[k + 1, :2] - pts[k, :2])
            return Ahead(float(p[0]), float(p[1]), _leg_heading(pts, k), walked, False)
        left -= rest / v
        walked += rest
        k, frac = k + 1, 0.0
        if k >= last:
            h = _leg_heading(pts, last - 1)
            return Ahead(float(pts[last, 0]), float(pts[last, 1]), h, walked, True)


def _leg_heading(pts: np.ndarray, k: int) -> float:
    """The heading (rad, ENU) of leg ``k`` (points k -> k + 1) of ``pts``; 0 for a lone point."""
    if len(pts) < 2:
        return 0.0
    k = min(max(k, 0), len(pts) - 2)
    dx, dy = pts[k + 1, :2] - pts[k, :2]
    return math.atan2(float(dy), float(dx))


def splice_heading(v: Vessel, waypoints: np.ndarray) -> float | None:
    """The held path's heading (rad, ENU) where ``waypoints[0]`` lies on the path vessel ``v``
    holds, ahead of its progress (within :data:`SPLICE_TOLERANCE_M`), or None: a splice.

    Only for an oceano boat sailing its path (not finished); the legs searched run from the one
    before its reported progress to the last sub-waypoint it may hold (it stops there; a window
    in flight counts, :attr:`gcs.uplink.PathUplink.may_hold_end`).
    """
    path = v.path
    if (
        not isinstance(path, PathUplink)
        or v.fused is None
        or path.finished
        or waypoints.ndim != 2
        or len(waypoints) < 2
    ):
        return None
    last = min(path.may_hold_end, path.total) - 1
    lo = max(path.current_index - 1, 0)
    if last - lo < 1:
        return None
    pts = path.points[lo : last + 1, :2]
    a, d = pts[:-1], np.diff(pts, axis=0)
    l2 = np.maximum(np.einsum("ij,ij->i", d, d), 1e-12)
    q = np.asarray(waypoints[0], float) - a
    t = np.clip(np.einsum("ij,ij->i", q, d) / l2, 0.0, 1.0)
    off = np.hypot(*(q - t[:, None] * d).T)
    j = int(np.argmin(off))
    if off[j] > SPLICE_TOLERANCE_M:
        return None
    return _leg_heading(pts, j)


def plan_from_pose(
    v: Vessel,
    waypoints: np.ndarray,
    limits: VehicleLimits,
    spacing_m: float,
    closed: bool = False,
    check: Callable[[PlannedPath], None] | None = None,
    heading_rad: float | None = None,
) -> tuple[PlannedPath, str | None]:
    """Plan ``waypoints`` (the first where the vessel is: :func:`join`) leaving the way it points.

    A path that began on another heading than the boat's asks it to turn on the spot; it
    cannot, and sails metres off the path while it turns (issue 15: 4.6-5.2 m in the demo's
    first 15 s, the boats lying east with their path leaving south-west). So the first leg
    leaves along the fused heading and a planned turn within ``limits``
    (:func:`planner.start.start_from_pose`) brings it onto the path. ``check`` (raising
    :class:`CommandError`, e.g. :func:`check_path`) is run on the path returned.

    ``heading_rad`` (rad, ENU): leave on this heading instead of the fused one (a splice:
    :func:`splice_heading`, the held path's heading where the new path begins).

    Planned as given instead: a closed loop (the turn would become part of every lap), a
    vessel whose heading is not known to :data:`START_HEADING_SIGMA_RAD`, and a start turn
    that does not fit (the next waypoint too close for it, or the turn refused by ``check``:
    outside a geofence, say); the second item then says why, for the operator.

    Raises
    ------
    PlannerError
        The waypoints as given cannot be planned.
    CommandError
        From ``check``, on the path as given.
    """
    f, note = v.fused, None
    if heading_rad is None and (
        f is not None
        and np.isfinite(f.heading_rad)
        and f.sigma_heading_rad <= START_HEADING_SIGMA_RAD
    ):
        heading_rad = float(f.heading_rad)
    if heading_rad is not None and not closed and waypoints.ndim == 2 and len(waypoints) >= 2:
        posed = start_from_pose(waypoints, heading_rad, limits)
        if len(posed) > len(waypoints):
            try:
                path = plan_path(posed, limits, spacing_m=spacing_m, closed=closed)
                if check is not None:
                    check(path)
                return path, None
            except (PlannerError, CommandError) as exc:
                note = (
                    "the path leaves on the bearing to its first waypoint, "
                    f"not the vessel's heading ({exc})"
                )
    path = plan_path(waypoints, limits, spacing_m=spacing_m, closed=closed)
    if check is not None:
        check(path)
    return path, note


def plan_waypoints(
    v: Vessel,
    waypoints_xy_m: np.ndarray,
    c: CoreConfig,
    *,
    closed: bool = False,
    limits: VehicleLimits | None = None,
    spacing_m: float | None = None,
    geofence: Polygon | MultiPolygon | None = None,
    what: str = "mission",
    field: str = "waypoints",
) -> tuple[PlannedPath, str | None]:
    """Plan ``waypoints_xy_m`` (local ENU, m) for ``v`` from its pose, every check applied:
    the path and its notice, or a CommandError naming ``what`` and the verb's ``field``. A path
    that begins on the path ``v`` holds, ahead of it, is a splice: planned from there on that
    path's heading (:func:`splice_heading`), not joined to where the vessel is."""
    spacing = spacing_m or c.spacing_m
    wps = np.asarray(waypoints_xy_m, float)
    spliced = None if closed else splice_heading(v, wps)
    if spliced is None:
        wps = join(v, wps, c.join_distance_m)
    check_extent(v.vid, wps, spacing, closed, c)
    try:
        return plan_from_pose(
            v,
            wps,
            limits or c.limits,
            spacing,
            closed,
            lambda p: check_path(v.vid, p, c, geofence),
            heading_rad=spliced,
        )
    except PlannerError as exc:
        raise CommandError(
            f"vessel {v.vid}: {what} cannot be flown: {exc}", "assign", field
        ) from exc


def plan_mission(
    v: Vessel,
    mission: Mission,
    name: str,
    c: CoreConfig,
    offset_m: tuple[float, float] = (0.0, 0.0),
) -> tuple[PlannedPath, str | None]:
    """Plan a loaded :class:`planner.Mission` for ``v`` in the fleet's local frame (moved by
    ``offset_m``, m); the mission's own water bounds it when it is drawn in the fleet's frame."""
    from planner import to_geodetic, to_local

    lat, lon = to_geodetic(
        mission.waypoints_xy_m[:, 0], mission.waypoints_xy_m[:, 1], mission.origin
    )
    x, y = to_local(lat, lon, c.origin)
    fence = None
    if (
        mission.geofence is not None
        and offset_m == (0.0, 0.0)
        and same_frame(mission.origin, c.origin)
    ):
        fence = mission.geofence  # the mission's own water, when it is in the fleet's frame
    return plan_waypoints(
        v,
        np.column_stack((x, y)) + np.asarray(offset_m, float),
        c,
        closed=mission.closed,
        limits=mission.limits,
        spacing_m=c.spacing_m,
        geofence=fence,
        what=f"mission {name}",
        field="mission",
    )


def wire_points(path: PlannedPath) -> np.ndarray:
    """The (M, 3) sub-waypoints (x m, y m, speed m/s) an uplink carries of a planned path."""
    points = np.column_stack((path.x_m, path.y_m, np.clip(path.speed_mps, 0, 12.75)))
    # The planner's last step is whatever is left of the path (possibly millimetres); on the
    # wire's 1 cm grid two such points coincide and a boat refuses the window. Merge it.
    if len(points) >= 3 and np.hypot(*(points[-1, :2] - points[-2, :2])) < 0.5 * path.spacing_m:
        points = np.delete(points, -2, axis=0)
    return points


__all__ = [
    "MAX_POSITION_M",
    "SPLICE_TOLERANCE_M",
    "START_HEADING_SIGMA_RAD",
    "Ahead",
    "ahead_on_path",
    "check_extent",
    "check_path",
    "join",
    "plan_from_pose",
    "same_frame",
    "splice_heading",
    "wire_points",
]
