"""One boat's survey route: its lines in order, joined by transits inside the water, planned.

A line is sailed from a run-in point ``run_out`` metres before its start to a run-out point as
far after its end, so the Euler-spiral turns (which cut the corners at the waypoints) end
before the line starts and begin after it ends. Between lines the boat transits from one run-out
point to the next run-in: straight when the segment stays in the water, else along the
shortest path through a visibility graph whose nodes are the vertices of the water shrunk by
the run-out (so the turns at them stay in the water). Two pieces of one row whose run-outs
overlap (a gap shorter than two run-outs) are joined straight through the gap.

Transits are priced: each metre that runs along a survey line (within half a spacing of it,
within 25° of its direction: re-sailing a covered cell, :func:`planner.survey_cover.along_lines_m`)
counts ``1 + REPEAT_PENALTY`` times, and the graph has nodes at the corners of the lines' field
too, so a transit goes round or across the lines where the water allows. Two antiparallel lines
closer than their turns allow (an infill line a few metres off its row) are joined by a bulb
over the field (:func:`_bulb`), never past the shore. A route that cannot be sailed (no transit,
a turn that does not fit its legs, a path that would leave the water) raises
:class:`~planner.errors.SurveyRouteError` naming the place and the reason.

:class:`Transits` answers distances between many points at once (what the allocator needs);
:func:`route_waypoints` and :func:`plan_route` turn an ordered list of lines into waypoints and a
:class:`~planner.path.PlannedPath` with the time at which each line starts and ends.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import overload

import numpy as np
import shapely
import shapely.ops
from scipy.sparse.csgraph import shortest_path
from shapely.geometry import MultiPolygon, Polygon

from planner.errors import PlannerGeometryError, PlannerLegTooShortError, SurveyRouteError
from planner.limits import VehicleLimits
from planner.path import PlannedPath, plan_path
from planner.survey_area import SurveyLines
from planner.survey_cover import along_lines_m
from planner.turns import turn_shape

#: How far a planned route may reach past the water the transits keep to (the shore less the
#: clearance), m: rounding, never a turn past the shore.
FENCE_SLACK_M = 0.05
#: Each metre a transit runs along a line counts this much more than a metre off the lines.
REPEAT_PENALTY = 1.0
#: Metres along lines a straight transit may run before a way round is looked for, m.
MAX_REPEAT_M = 1.0
#: Largest number of visibility-graph nodes (vertices of the simplified water), for bounded time.
MAX_NODES = 400


def _rings(region: Polygon | MultiPolygon) -> list[np.ndarray]:
    out = []
    for poly in getattr(region, "geoms", [region]):
        out.append(np.asarray(poly.exterior.coords)[:-1])
        out += [np.asarray(r.coords)[:-1] for r in poly.interiors]
    return out


class Transits:
    """Shortest transits inside the water (local frame, m).

    Parameters
    ----------
    water : shapely Polygon or MultiPolygon
        Where the boat may be (its path is checked against it).
    margin_m : float
        Nodes of the visibility graph lie on the water shrunk by this much (the turns at them
        cut the corner towards the shore by less than this).
    node_margin_m : float, optional
        Shrink the water by this much instead for the nodes (a retry when a turn at a node of a
        tight corner cut past the shore).
    """

    def __init__(
        self,
        water: Polygon | MultiPolygon,
        margin_m: float,
        node_margin_m: float | None = None,
        lines: SurveyLines | None = None,
        repeat_penalty: float = REPEAT_PENALTY,
    ) -> None:
        self.water = water
        self.lines = lines
        self.repeat_penalty = repeat_penalty
        self._memo: dict[tuple[bytes, bytes], tuple[float, list[int]]] = {}
        shapely.prepare(water)
        inner = water.buffer(-(margin_m if node_margin_m is None else node_margin_m))
        # Coarse: the nodes may move inwards by up to half the margin, and legs between them stay
        # long enough for the turns at both ends.
        tol = max(1.0, 0.5 * margin_m)
        nodes = (
            np.concatenate(_rings(inner.simplify(tol))) if not inner.is_empty else np.empty((0, 2))
        )
        while len(nodes) > MAX_NODES:
            tol *= 2.0
            nodes = np.concatenate(_rings(inner.simplify(tol)))
        if lines is not None and len(lines) and repeat_penalty > 0 and not inner.is_empty:
            # the corners of the lines' field, just outside their cells: a transit that would
            # run along lines can go round the field instead
            hull = shapely.MultiPoint(lines.xy_m.reshape(-1, 2)).convex_hull
            field = hull.buffer(0.5 * lines.spacing_m + 2.0, join_style="mitre")
            if field.geom_type == "Polygon":
                corners = np.asarray(field.exterior.coords)[:-1]
                keep = shapely.covers(inner, shapely.points(corners))
                nodes = np.vstack([nodes, corners[keep]])
        self.nodes = nodes
        n = len(nodes)
        self._dist = np.zeros((0, 0))
        self._pred = np.zeros((0, 0), dtype=int)
        if n:
            i, j = np.triu_indices(n, 1)
            vis = self.visible(nodes[i], nodes[j])
            w = np.full((n, n), np.inf)
            d = self._cost(nodes[i], nodes[j])
            w[i[vis], j[vis]] = d[vis]
            w[j[vis], i[vis]] = d[vis]
            np.fill_diagonal(w, 0.0)
            self._dist, self._pred = shortest_path(
                w, method="D", directed=False, return_predecessors=True
            )

    def inside(self, p: np.ndarray | tuple[float, float]) -> np.ndarray:
        """``p`` if it lies in the transit water, else the nearest point half a metre inside it
        (a boat waiting nearer the shore than the clearance first heads out there), shape (2,)."""
        q = np.asarray(p, float)
        point = shapely.Point(q)
        if shapely.covers(self.water, point):
            return q
        core = self.water.buffer(-0.5)
        near = shapely.ops.nearest_points(core if not core.is_empty else self.water, point)[0]
        return np.array([near.x, near.y])

    def visible(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Whether each straight segment ``a[k] → b[k]`` stays inside the water, shape (K,)."""
        a, b = np.atleast_2d(a), np.atleast_2d(b)
        segs = shapely.linestrings(np.stack([a, b], axis=1))
        same = np.hypot(*(a - b).T) < 1e-9
        inside: np.ndarray = same | shapely.covers(self.water, segs)
        return inside

    def repeat_m(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Metres each segment ``a[k] → b[k]`` runs along the lines (:func:`along_lines_m` over
        half a spacing), shape (K,); zeros without lines."""
        a, b = np.atleast_2d(a), np.atleast_2d(b)
        if self.lines is None or not len(self.lines):
            return np.zeros(len(a))
        out: np.ndarray = along_lines_m(self.lines.xy_m, a, b, 0.5 * self.lines.spacing_m).sum(
            axis=1
        )
        return out

    def _cost(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Length of each segment plus the penalty on the metres it runs along lines, m."""
        cost: np.ndarray = np.hypot(*(np.atleast_2d(a) - np.atleast_2d(b)).T)
        if self.lines is not None and self.repeat_penalty > 0:
            cost = cost + self.repeat_penalty * self.repeat_m(a, b)
        return cost

    def distance_m(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Length of the shortest transit from each ``a[k]`` to ``b[k]``, m (inf: none), shape
        (K,): straight where the water allows (the allocator's estimate; :meth:`polyline` may
        go a little longer round lines)."""
        a, b = np.atleast_2d(np.asarray(a, float)), np.atleast_2d(np.asarray(b, float))
        out = np.hypot(*(a - b).T)
        direct = self.visible(a, b)
        for k in np.flatnonzero(~direct).tolist():
            chain = self.polyline(a[k], b[k], strict=False)
            if chain is None:
                out[k] = math.inf
                continue
            pts = np.vstack([a[k], chain, b[k]])
            out[k] = float(np.hypot(*np.diff(pts, axis=0).T).sum())
        distance: np.ndarray = out
        return distance

    def _via_nodes(self, p: np.ndarray, q: np.ndarray) -> tuple[float, list[int]]:
        key = (p.tobytes(), q.tobytes())
        if key not in self._memo:  # the balanced plan and the equal split ask the same ones
            self._memo[key] = self._via_nodes_uncached(p, q)
        return self._memo[key]

    def _via_nodes_uncached(self, p: np.ndarray, q: np.ndarray) -> tuple[float, list[int]]:
        n = len(self.nodes)
        if n == 0:
            return math.inf, []
        vp = np.flatnonzero(self.visible(np.repeat(p[None], n, 0), self.nodes))
        vq = np.flatnonzero(self.visible(self.nodes, np.repeat(q[None], n, 0)))
        if not len(vp) or not len(vq):
            return math.inf, []
        dp = self._cost(np.repeat(p[None], len(vp), 0), self.nodes[vp])
        dq = self._cost(self.nodes[vq], np.repeat(q[None], len(vq), 0))
        total = dp[:, None] + self._dist[np.ix_(vp, vq)] + dq[None, :]
        k = int(np.argmin(total))
        best = float(total.flat[k])
        if not math.isfinite(best):
            return math.inf, []
        a, b = int(vp[k // len(vq)]), int(vq[k % len(vq)])
        chain = [b]
        while chain[-1] != a:
            chain.append(int(self._pred[a, chain[-1]]))
        return best, chain[::-1]

    @overload
    def polyline(self, p: np.ndarray, q: np.ndarray) -> np.ndarray: ...
    @overload
    def polyline(self, p: np.ndarray, q: np.ndarray, strict: bool) -> np.ndarray | None: ...

    def polyline(self, p: np.ndarray, q: np.ndarray, strict: bool = True) -> np.ndarray | None:
        """Intermediate points of the cheapest transit ``p → q`` (none when direct), shape (J, 2):
        the shortest inside the water, each metre it runs along a line (re-sailing covered
        work) counted ``1 + repeat_penalty`` times, so it goes round or across the lines where
        the water allows.

        Raises
        ------
        SurveyRouteError
            When no transit inside the water joins them (``strict``; else None).
        """
        p, q = np.asarray(p, float), np.asarray(q, float)
        if self.visible(p, q)[0]:
            direct = float(self._cost(p, q)[0])
            if direct - float(np.hypot(*(q - p))) <= self.repeat_penalty * MAX_REPEAT_M:
                return np.empty((0, 2))
            dist, chain = self._via_nodes(p, q)
            return np.empty((0, 2)) if dist >= direct else self.nodes[chain]
        dist, chain = self._via_nodes(p, q)
        if not math.isfinite(dist) and not strict:
            return None
        if not math.isfinite(dist):
            outside = [
                f"({r[0]:.1f}, {r[1]:.1f}) m"
                for r in (p, q)
                if not shapely.covers(self.water, shapely.Point(r))
            ]
            why = (
                f"{' and '.join(outside)} not in the water the transits keep to (the shore less "
                "the clearance)"
                if outside
                else "the water between them is cut in two, or narrower than the turns need"
            )
            raise SurveyRouteError(
                f"no transit inside the water from ({p[0]:.1f}, {p[1]:.1f}) m "
                f"to ({q[0]:.1f}, {q[1]:.1f}) m: {why}",
                float(q[0]),
                float(q[1]),
            )
        return self.nodes[chain]


def line_ends(
    lines: SurveyLines,
    forward: np.ndarray | bool,
    run_out: float,
    index: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Run-in and run-out points of lines ``index`` (default all) sailed forwards (start → end)
    or backwards (``forward`` per line of ``index``), shape (len(index), 2) each."""
    xy = lines.xy_m if index is None else lines.xy_m[np.atleast_1d(index)]
    fwd = np.broadcast_to(np.asarray(forward, bool), (len(xy),))
    a = np.where(fwd[:, None], xy[:, 0], xy[:, 1])
    b = np.where(fwd[:, None], xy[:, 1], xy[:, 0])
    d = b - a
    u = d / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)[:, None]
    return a - run_out * u, b + run_out * u


def merges_straight(lines: SurveyLines, i: int, fi: bool, j: int, fj: bool, run_out: float) -> bool:
    """Whether line ``j`` continues line ``i`` on the same row, same way, closer than two run-outs:
    then the boat sails straight through the gap (no run-out, no turn)."""
    if lines.row[i] != lines.row[j] or fi != fj:
        return False
    _, exit_i = line_ends(lines, fi, run_out, np.array([i]))
    entry_j, _ = line_ends(lines, fj, run_out, np.array([j]))
    end_i = lines.xy_m[i, 1 if fi else 0]
    u = exit_i[0] - end_i
    d = lines.xy_m[j] - end_i
    across = np.abs(d @ np.array([-u[1], u[0]])) / max(float(np.hypot(*u)), 1e-12)
    if float(across.max()) > 1e-6:  # infill lines share a row number but not a line
        return False
    return float(np.dot(entry_j[0] - exit_i[0], u)) <= 0.0


@dataclass(frozen=True)
class Visit:
    """One line in a boat's order: its index in the :class:`SurveyLines` and its direction."""

    line: int
    forward: bool


def _square_ends(
    exit_: np.ndarray, entry: np.ndarray, d_next: np.ndarray, d_prev: np.ndarray, transits: Transits
) -> tuple[np.ndarray, np.ndarray]:
    """Lengthen a run-out or the next run-in so that a join between antiparallel lines is square.

    Neighbouring lines of a slanted shore end at different places along the sweep; a diagonal
    join would turn by more than 90° at one end, and that turn, longer than the run-out, would
    eat into the line. Moving the nearer end out to the farther one's abeam makes both turns
    90°, which the run-out holds (unless the longer run would leave the water: then as it was).
    """
    u = d_prev / max(float(np.hypot(*d_prev)), 1e-12)
    w = d_next / max(float(np.hypot(*d_next)), 1e-12)
    if float(np.dot(u, w)) > -0.98:
        return exit_, entry
    delta = float(np.dot(entry - exit_, u))
    if delta > 0:
        moved = exit_ + delta * u
        return (moved, entry) if transits.visible(exit_, moved)[0] else (exit_, entry)
    moved = entry - delta * u
    return (exit_, moved) if transits.visible(moved, entry)[0] else (exit_, entry)


def _fits(chain: np.ndarray, limits: VehicleLimits) -> bool:
    """Whether each leg of the polyline ``chain`` holds its end turns at the lowest speed."""
    d = np.diff(chain, axis=0)
    ell = np.hypot(d[:, 0], d[:, 1])
    if (ell < 1e-6).any():
        return False
    th = np.arctan2(d[:, 1], d[:, 0])
    eps = np.abs(np.angle(np.exp(1j * np.diff(th))))
    if (eps > math.pi - 1e-6).any():
        return False
    t = turn_shape(
        eps, limits.min_speed_mps, limits.lateral_accel_mps2, limits.yaw_accel_radps2
    ).tangent_m
    need = np.concatenate([[0.0], t]) + np.concatenate([t, [0.0]])
    return bool((need <= ell + 1e-9).all())


def _approach(
    p: np.ndarray,
    entry: np.ndarray,
    d: np.ndarray,
    run_out: float,
    transits: Transits,
    limits: VehicleLimits,
) -> list[np.ndarray] | None:
    """Side points before a run-in the boat cannot turn onto from where it comes (it would head
    back against the line, or is too close): the first of a few candidates off to either side
    whose turns fit their legs and that stay in the water; ``[]`` if the direct way fits, None
    if no candidate does (see :func:`_square_in`)."""
    u = d / max(float(np.hypot(*d)), 1e-12)
    start = entry + run_out * u
    if _fits(np.stack([p, entry, start]), limits):
        return []
    n = np.array([-u[1], u[0]])
    side = 1.0 if float(np.dot(p - entry, n)) >= 0 else -1.0
    for scale in (2.0, 3.0, 1.5, 4.0):
        for sgn in (side, -side):
            q = entry - scale * run_out * u + sgn * scale * run_out * n
            for extra in ([], [entry - scale * run_out * u]):
                chain = np.stack([p, q, *extra, entry, start])
                if _fits(chain, limits) and transits.visible(chain[:-2], chain[1:-1]).all():
                    return [q, *extra]
    return None


def _square_in(
    origin: np.ndarray,
    entry: np.ndarray,
    d: np.ndarray,
    run_out: float,
    transits: Transits,
    limits: VehicleLimits,
) -> list[np.ndarray] | None:
    """A transit from ``origin`` to a point abeam of the run-in ``entry`` (the line runs along
    ``d`` from it), then a 90° turn onto the line: for a run-in with no room before it (an
    island or a shore just behind it, as where a line ends next to an island), where the side
    points of :func:`_approach`, which lie before the run-in, are on land. Returns the transit's
    points and the abeam point, the first candidate (1.5, 2, 3, 1, 4 run-outs off, the side the
    transit comes from first) whose turns all fit their legs and whose last leg stays in the
    water; None if none does."""
    u = d / max(float(np.hypot(*d)), 1e-12)
    n = np.array([-u[1], u[0]])
    start = entry + run_out * u
    near = transits.polyline(origin, entry)
    p = near[-1] if len(near) else origin
    side = 1.0 if float(np.dot(p - entry, n)) >= 0 else -1.0
    for scale in (1.5, 2.0, 3.0, 1.0, 4.0):
        for sgn in (side, -side):
            q = entry + sgn * scale * run_out * n
            if not transits.visible(q, entry)[0]:
                continue
            try:
                way = transits.polyline(origin, q)
            except PlannerGeometryError:
                continue
            if _fits(np.stack([origin, *way, q, entry, start]), limits):
                return [*way, q]
    return None


def _bulb(
    prev: np.ndarray,
    exit_: np.ndarray,
    entry: np.ndarray,
    start: np.ndarray,
    transits: Transits,
    limits: VehicleLimits,
) -> list[np.ndarray] | None:
    """Two corners that turn a boat from one line onto an antiparallel one closer than its turns
    allow (an infill line a few metres off its row): out to the side away from the next line,
    round, and in from beyond it, a bulb of the lines' field rather than past the shore. The
    first of a few sizes (``w`` off to each side, ``t`` along, forward of the run-out point or
    back over the run-out) whose turns fit at the lowest speed and whose legs stay in the water;
    None if none does."""
    d = exit_ - prev
    u = d / max(float(np.hypot(*d)), 1e-12)
    n = np.array([-u[1], u[0]])
    side = 1.0 if float(np.dot(entry - exit_, n)) >= 0 else -1.0
    for w in (3.0, 5.0, 8.0, 12.0):
        for t in (0.0, -2.0, 2.0, -4.0, 4.0, -8.0):
            a = exit_ + t * u - side * w * n
            b = entry + t * u + side * w * n
            chain = np.stack([prev, exit_, a, b, entry, start])
            if _fits(chain, limits) and transits.visible(chain[1:-2], chain[2:-1]).all():
                return [a, b]
    return None


def on_line(
    lines: SurveyLines,
    visit: Visit,
    xy_m: np.ndarray | tuple[float, float],
    heading_rad: float | None,
    run_out: float,
) -> bool:
    """Whether a boat at ``xy_m`` heading ``heading_rad`` (rad CCW from east; None: unknown) is
    already sailing ``visit``'s line its way: within a quarter spacing of it, between its run-in
    and its end, heading along it (within 30°). Such a boat carries on instead of turning back."""
    if heading_rad is None:
        return False
    a, b = lines.xy_m[visit.line] if visit.forward else lines.xy_m[visit.line][::-1]
    d = b - a
    length = float(np.hypot(*d))
    u = d / max(length, 1e-12)
    rel = np.asarray(xy_m, float) - a
    along, across = float(rel @ u), float(rel @ np.array([-u[1], u[0]]))
    h = np.array([math.cos(heading_rad), math.sin(heading_rad)])
    return (
        abs(across) <= 0.25 * lines.spacing_m
        and -run_out <= along < length - 1.0
        and float(h @ u) >= math.cos(math.radians(30.0))
    )


def route_waypoints(
    lines: SurveyLines,
    visits: list[Visit],
    start_xy_m: np.ndarray,
    run_out: float,
    transits: Transits,
    limits: VehicleLimits | None = None,
    heading_rad: float | None = None,
) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Waypoints of a route from ``start_xy_m`` through ``visits``.

    Returns
    -------
    waypoints : ndarray, shape (M, 2)
    spans : list of (int, int)
        For each visit, the indices of the waypoints between which its line is sailed (its
        run-in and run-out points; a straight merge shares them with its neighbour).
    """
    pts: list[np.ndarray] = [np.asarray(start_xy_m, float)]
    out_there = transits.inside(pts[0])
    if np.hypot(*(out_there - pts[0])) > 1e-6:
        pts.append(out_there)  # nearer the shore than the clearance: head out first
    spans: list[tuple[int, int]] = []
    prev: Visit | None = None
    for v in visits:
        entry, exit_ = line_ends(lines, v.forward, run_out, np.array([v.line]))
        entry, exit_ = entry[0], exit_[0]
        if (
            prev is None
            and heading_rad is not None
            and on_line(lines, v, pts[0], heading_rad, run_out)
        ):
            # already on it, its way: carry on to its end (the part behind is not this line's)
            u = (exit_ - entry) / max(float(np.hypot(*(exit_ - entry))), 1e-12)
            end = exit_ - run_out * u
            pts.extend([end, exit_])
            spans.append((0, len(pts) - 2))
            prev = v
            continue
        if prev is not None and merges_straight(
            lines, prev.line, prev.forward, v.line, v.forward, run_out
        ):
            # the previous run-out: sail on straight through the gap (the ends are collinear)
            pts.pop()
            start = entry + run_out * (exit_ - entry) / max(
                float(np.hypot(*(exit_ - entry))), 1e-12
            )
            if np.hypot(*(start - pts[-1])) > 1e-3:
                pts.append(start)
            start_idx = len(pts) - 1
        else:
            if prev is not None:
                pts[-1], entry = _square_ends(
                    pts[-1], entry, exit_ - entry, pts[-1] - pts[-2], transits
                )
            lim = limits or VehicleLimits()
            way = transits.polyline(pts[-1], entry)
            if len(pts) >= 2 and prev is not None:  # leaving a line: the mirror image of arriving
                target = way[0] if len(way) else entry
                dep = _approach(target, pts[-1], pts[-2] - pts[-1], run_out, transits, lim)
                if dep is None:  # no room after the run-out: turn off square
                    square = _square_in(entry, pts[-1], pts[-2] - pts[-1], run_out, transits, lim)
                    dep = square[-1:] if square else []
                if dep:
                    pts.extend(dep[::-1])
                    way = transits.polyline(pts[-1], entry)
            arrive = _approach(
                way[-1] if len(way) else pts[-1], entry, exit_ - entry, run_out, transits, lim
            )
            if arrive is None:  # no room before the run-in: come in square (the transit re-routed)
                square = _square_in(pts[-1], entry, exit_ - entry, run_out, transits, lim)
                way, arrive = (np.asarray(square), []) if square else (way, [])
            start = entry + run_out * (exit_ - entry) / max(
                float(np.hypot(*(exit_ - entry))), 1e-12
            )
            if (
                prev is not None
                and not len(way)
                and not arrive
                and not _fits(np.stack([pts[-2], pts[-1], entry, start]), lim)
            ):
                arrive = _bulb(pts[-2], pts[-1], entry, start, transits, lim) or []
            pts.extend(way)
            pts.extend(arrive)
            if np.hypot(*(pts[-1] - entry)) > 1e-6:
                pts.append(entry)
            start_idx = len(pts)
            # the line's own ends, collinear with the run-in and run-out: no turn there, and the
            # planner fits the turns at the run-in and run-out inside them (slower if need be),
            # so the whole line is sailed straight
            pts.append(
                entry + run_out * (exit_ - entry) / max(float(np.hypot(*(exit_ - entry))), 1e-12)
            )
        line_end = exit_ - run_out * (exit_ - entry) / max(float(np.hypot(*(exit_ - entry))), 1e-12)
        pts.extend([line_end, exit_])
        spans.append((start_idx, len(pts) - 2))
        prev = v
    # A boat that starts right next to its first waypoint cannot turn there: head for the next.
    drop = 0
    lim = limits or VehicleLimits()
    while (
        len(pts) - drop > 3
        and not _fits(np.stack([pts[0], pts[1 + drop], pts[2 + drop]]), lim)
        and transits.visible(pts[0], pts[2 + drop])[0]
        and all(a > 2 + drop for a, _ in spans)
    ):
        drop += 1
    if drop:
        del pts[1 : 1 + drop]
        spans = [(a - drop, b - drop) for a, b in spans]
    return np.asarray(pts), spans


def path_times_s(path: PlannedPath) -> np.ndarray:
    """Time at every sub-waypoint of ``path`` flown at its speed reference, s, shape (M,)."""
    ds = np.diff(path.s_m)
    v = 0.5 * (path.speed_mps[1:] + path.speed_mps[:-1])
    return np.concatenate([[0.0], np.cumsum(ds / v)])


def waypoint_s_m(path: PlannedPath, index: int, tangent: bool, after: bool) -> float:
    """Arc length at waypoint ``index`` of a planned open path: with ``tangent`` the end (``after``)
    or start of its turn, else where the path passes the corner (the middle of the turn)."""
    n = len(path.waypoints_xy_m)
    if index <= 0:
        return 0.0
    if index >= n - 1:
        return path.length_m
    turn = path.turns[index - 1]
    if not tangent:
        return 0.5 * (turn.s_start_m + turn.s_end_m)
    return turn.s_end_m if after else turn.s_start_m


def plan_route(
    lines: SurveyLines,
    visits: list[Visit],
    start_xy_m: np.ndarray,
    limits: VehicleLimits,
    run_out: float,
    transits: Transits,
    spacing_m: float = 2.0,
    heading_rad: float | None = None,
) -> tuple[PlannedPath, np.ndarray, np.ndarray]:
    """Plan a boat's route; returns the path and the time each visit's line starts and ends, s.

    Raises
    ------
    PlannerError
        When the waypoints cannot be joined by feasible turns (the planner's own checks).
    """
    wps, spans = route_waypoints(lines, visits, start_xy_m, run_out, transits, limits, heading_rad)
    try:
        path = plan_path(wps, limits, spacing_m=spacing_m)
    except PlannerLegTooShortError as exc:
        p = wps[min(exc.leg, len(wps) - 1)]
        first = next((k for k, (a, b) in enumerate(spans) if b >= exc.leg), len(spans) - 1)
        lid = lines.ids[visits[first].line] if visits else ""
        raise SurveyRouteError(
            f"the route cannot turn at ({p[0]:.1f}, {p[1]:.1f}) m near line {lid}: {exc}",
            float(p[0]),
            float(p[1]),
            line=lid,
        ) from exc
    fence = transits.water.buffer(FENCE_SLACK_M)
    xy = np.column_stack([path.x_m, path.y_m])
    if not fence.covers(shapely.LineString(xy)):
        out = ~shapely.covers(fence, shapely.points(xy))
        k = int(np.argmax(out)) if out.any() else 0
        raise SurveyRouteError(
            f"the route leaves the water at ({xy[k, 0]:.1f}, {xy[k, 1]:.1f}) m, "
            f"{path.pieces.describe_element(float(path.s_m[k]))} (a turn cuts a corner of "
            "the shore by more than the clearance)",
            float(xy[k, 0]),
            float(xy[k, 1]),
        )
    t = path_times_s(path)
    t_start = np.empty(len(visits))
    t_end = np.empty(len(visits))
    for k, (a, b) in enumerate(spans):
        t_start[k] = np.interp(waypoint_s_m(path, a, True, True), path.s_m, t)
        t_end[k] = np.interp(waypoint_s_m(path, b, True, False), path.s_m, t)
    return path, t_start, t_end


__all__ = [
    "MAX_NODES",
    "Transits",
    "Visit",
    "line_ends",
    "merges_straight",
    "path_times_s",
    "plan_route",
    "route_waypoints",
    "waypoint_s_m",
]
