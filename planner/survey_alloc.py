"""Allocate survey lines to N boats, balancing the time to finish (makespan), and plan them.

The lines are put in one boustrophedon order (rows across the sweep, every other row
reversed, the pieces of a row along its direction). Each boat takes a contiguous block of that
order, entered at whichever end its transit from where it is reaches sooner, and sails it with
a turn between neighbouring lines. A block's time is estimated as the length of its waypoint
polyline (transit from the boat, every line with its two run-outs, the joins) over the boat's
cruise speed, from prefix sums, so every block costs O(1). An exact dynamic programme over
(boat, end of its block) then minimises the largest estimated time, for the boats in the
order of their positions across the sweep (and the reverse order; the better is kept), so
boats never cross each other's blocks.

The equal split of JaiaBot (``numLanes / numBots`` consecutive lanes each, for the boats in
the same order) is planned alongside as the reference; both are planned for real
(:func:`planner.plan_path`: Euler-spiral turns, lowered speeds where a join is tight) and the
one with the smaller planned makespan is returned, so the result is never worse than the
equal split. :func:`lower_bound_s` is ``max(total work / N, the longest single line's share)``.

Boats with no known position wait where :func:`water_starts` puts them (around the area on the
water, or on the first line of their share when the area is the water itself); a boat placed
off the water is refused with a :class:`~planner.errors.SurveyRouteError` naming ``--start``.
When a route cannot be sailed with the first transit graph, the graphs of
:data:`TRANSIT_TRIES` are tried in turn. Each :class:`BoatPlan` carries its lines' length, its
transits' and the metres its transits run along lines (what the route builder promises:
:attr:`BoatPlan.sailed_bound_m`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
import shapely.ops

from planner.errors import PlannerError, PlannerGeometryError, PlannerInputError, SurveyRouteError
from planner.limits import VehicleLimits
from planner.path import PlannedPath
from planner.survey_area import Region, SurveyLines, run_out_m
from planner.survey_cover import along_lines_m
from planner.survey_route import (
    REPEAT_PENALTY,
    Transits,
    Visit,
    line_ends,
    merges_straight,
    on_line,
    plan_route,
)

#: A boat sails its lines at most this much longer than they are (BoatPlan.sailed_bound_m).
LINE_FACTOR = 1.05
#: Stand-in length of a transit that does not exist, m (so sums stay finite).
UNREACHABLE_M = 1e9


@dataclass(frozen=True)
class Boat:
    """A boat that can take lines: its vessel id, where it is (local ENU, m), its limits, and
    its heading (rad CCW from east) if known: a boat already sailing along a line carries on."""

    vessel: int
    xy_m: tuple[float, float]
    limits: VehicleLimits = VehicleLimits()
    heading_rad: float | None = None
    #: Time before the boat is free to start its block, s (a line it finishes first).
    busy_s: float = 0.0


@dataclass(frozen=True)
class BoatPlan:
    """One boat's share: its lines in order, its planned path, when each line starts and ends.

    ``t_start_s``/``t_end_s`` are seconds from the boat's start, shape (len(visits),);
    ``path`` is None for a boat with no line.
    """

    vessel: int
    visits: tuple[Visit, ...]
    path: PlannedPath | None
    t_start_s: np.ndarray
    t_end_s: np.ndarray
    #: Length of the boat's lines, m.
    lines_m: float = 0.0
    #: Length of everything else on its waypoint polyline (transits, joins, run-ins, run-outs),
    #: m: the turns cut its corners, so the planned path is no longer than lines + transits.
    transit_m: float = 0.0
    #: Metres its transits run along survey lines (any boat's; :func:`along_lines_m`): what it
    #: re-sails of covered work. The transits go round or across lines where the water allows.
    repeat_m: float = 0.0

    @property
    def sailed_bound_m(self) -> float:
        """What the route builder promises the boat sails, m: ``LINE_FACTOR`` times its lines
        plus its transits' own length (:attr:`transit_m`)."""
        return LINE_FACTOR * self.lines_m + self.transit_m

    @property
    def duration_s(self) -> float:
        """Time to sail the whole route, s (0 without lines)."""
        return float(self.t_end_s[-1]) if len(self.visits) else 0.0

    @property
    def length_m(self) -> float:
        return 0.0 if self.path is None else self.path.length_m


@dataclass(frozen=True)
class SurveyPlan:
    """Lines, their allocation, each boat's route; figures to compare against."""

    lines: SurveyLines
    boats: tuple[BoatPlan, ...]
    run_out_m: float
    lower_bound_s: float
    equal_split_s: float
    method: str  # "balanced" or "equal split" (whichever planned faster)

    @property
    def makespan_s(self) -> float:
        return max((b.duration_s for b in self.boats), default=0.0)

    def owners(self) -> dict[str, tuple[int, int]]:
        """Line id → (vessel, position in that boat's order)."""
        return {
            self.lines.ids[v.line]: (b.vessel, k)
            for b in self.boats
            for k, v in enumerate(b.visits)
        }


def boat_plan(
    lines: SurveyLines,
    vessel: int,
    visits: list[Visit],
    path: PlannedPath,
    t_start_s: np.ndarray,
    t_end_s: np.ndarray,
) -> BoatPlan:
    """A :class:`BoatPlan` with its figures: the lines' length, the transits' length and the
    metres of transit along lines, from the path's waypoint polyline."""
    wp = path.waypoints_xy_m
    a, b = wp[:-1], wp[1:]
    own = lines.xy_m[[v.line for v in visits]]  # (V, 2, 2)
    ab = np.stack([a, b], axis=1)[:, None]  # (E, 1, 2, 2)
    same = np.abs(ab - own[None]).max(axis=(2, 3)) < 1e-3
    flipped = np.abs(ab - own[None, :, ::-1]).max(axis=(2, 3)) < 1e-3
    on_line = (same | flipped).any(axis=1)
    leg = np.hypot(*(b - a).T)
    lines_m = float(lines.length_m[[v.line for v in visits]].sum())
    repeat = along_lines_m(lines.xy_m, a[~on_line], b[~on_line], 0.5 * lines.spacing_m)
    return BoatPlan(
        vessel,
        tuple(visits),
        path,
        t_start_s,
        t_end_s,
        lines_m,
        float(leg[~on_line].sum()),
        float(repeat.sum()),
    )


def snake(lines: SurveyLines) -> list[Visit]:
    """The lines in boustrophedon order: rows ascending, every other row reversed."""
    rows = np.unique(lines.row)
    rank = {float(r): k for k, r in enumerate(rows.tolist())}
    mid = lines.xy_m.mean(axis=1)
    out: list[Visit] = []
    for r in rows.tolist():
        members = np.flatnonzero(lines.row == r)
        forward = rank[float(r)] % 2 == 0
        d = lines.xy_m[members, 1] - lines.xy_m[members, 0]
        u = d.mean(axis=0)
        along = mid[members] @ u
        order = members[np.argsort(along if forward else -along, kind="stable")]
        out += [Visit(int(i), forward) for i in order.tolist()]
    return out


@dataclass(frozen=True)
class _Costs:
    seq: list[Visit]
    entry: np.ndarray  # (K, 2) run-in of each visit as in seq
    exit: np.ndarray  # (K, 2) its run-out
    line_m: np.ndarray  # (K,) line + run-outs (0 run-out where merged straight)
    join_m: np.ndarray  # (K-1,) transit seq[t] -> seq[t+1]


def _costs(lines: SurveyLines, seq: list[Visit], run_out: float, transits: Transits) -> _Costs:
    idx = np.array([v.line for v in seq])
    entry, exit_ = line_ends(lines, np.array([v.forward for v in seq]), run_out, idx)
    line_m = lines.length_m[idx] + 2.0 * run_out
    # a join with no transit (water cut in two) costs as if very long, never inf - inf in the sums
    join = (
        np.minimum(transits.distance_m(exit_[:-1], entry[1:]), UNREACHABLE_M)
        if len(seq) > 1
        else np.empty(0)
    )
    for t in range(len(seq) - 1):
        a, b = seq[t], seq[t + 1]
        if merges_straight(lines, a.line, a.forward, b.line, b.forward, run_out):
            join[t] = -2.0 * run_out  # the two run-outs are not sailed: straight through the gap
    return _Costs(seq, entry, exit_, line_m, join)


@dataclass(frozen=True)
class _Setup:
    run_out: float
    transits: Transits
    costs: _Costs
    d_entry: np.ndarray  # (N, K): transit from each boat to each visit's run-in, m
    d_exit: np.ndarray  # (N, K): ... to its run-out (the block entered from its far end)


#: Transit graphs tried in turn while a route cannot be sailed: (node margin in run-outs, penalty
#: on metres along lines). Nodes farther from the shore keep the turns at them off it; a graph
#: that may run along lines keeps transits through a tight field short enough for their turns.
TRANSIT_TRIES = ((1.0, 1.0), (1.6, 1.0), (1.0, 0.0), (2.5, 0.0))


def _setup(
    lines: SurveyLines,
    boats: list[Boat],
    water: Region,
    clearance_m: float,
    node_scale: float = 1.0,
    penalty: float = REPEAT_PENALTY,
) -> _Setup:
    if not boats:
        raise PlannerInputError("allocate: needs at least one boat")
    if len({b.vessel for b in boats}) != len(boats):
        raise PlannerInputError(
            f"allocate: vessel ids must be distinct, got {[b.vessel for b in boats]}"
        )
    if not len(lines):
        raise PlannerInputError("allocate: no lines to allocate")
    for b in boats:
        if not water.covers(shapely.Point(b.xy_m)):
            raise SurveyRouteError(
                f"boat {b.vessel} starts at ({b.xy_m[0]:.1f}, {b.xy_m[1]:.1f}) m, outside the "
                "water: give its position on the water (oceano survey --start LAT,LON)",
                float(b.xy_m[0]),
                float(b.xy_m[1]),
                vessel=b.vessel,
            )
    run_out = max(run_out_m(b.limits) for b in boats)
    transits = Transits(
        water.buffer(-clearance_m) if clearance_m > 0 else water,
        run_out,
        node_scale * run_out,
        lines=lines,
        repeat_penalty=penalty,
    )
    c = _costs(lines, snake(lines), run_out, transits)
    k, n = len(c.seq), len(boats)
    starts = np.repeat(np.array([transits.inside(b.xy_m) for b in boats], dtype=float), k, 0)
    d_entry = np.minimum(
        transits.distance_m(starts, np.tile(c.entry, (n, 1))), UNREACHABLE_M
    ).reshape(n, k)
    d_exit = np.minimum(
        transits.distance_m(starts, np.tile(c.exit, (n, 1))), UNREACHABLE_M
    ).reshape(n, k)
    return _Setup(run_out, transits, c, d_entry, d_exit)


def _block_cost(c: _Costs, d_entry: np.ndarray, d_exit: np.ndarray, speed: float) -> np.ndarray:
    """Estimated time of every block ``[i, j)`` for one boat, s, shape (K+1, K+1), inf for i > j."""
    k = len(c.seq)
    p = np.concatenate([[0.0], np.cumsum(c.line_m)])
    jn = np.concatenate([[0.0], np.cumsum(c.join_m)])
    i = np.arange(k + 1)[:, None]
    j = np.arange(k + 1)[None, :]
    ii = np.minimum(i, k - 1)
    jj = np.clip(j - 1, 0, k - 1)
    inner = p[j] - p[i] + jn[np.maximum(j - 1, 0)] - jn[np.minimum(i, np.maximum(j - 1, 0))]
    reach = np.minimum(d_entry[ii], d_exit[jj])
    cost = (reach + inner) / speed
    cost = np.where(j == i, 0.0, cost)
    return np.where(j < i, np.inf, cost)


def _dp(costs: list[np.ndarray]) -> tuple[float, list[int]]:
    """Min-max partition of ``[0, K)`` into consecutive blocks, block b for boat b; returns the
    objective and the block ends."""
    k1 = costs[0].shape[0]
    best = costs[0][0].copy()  # best[j]: first boat takes [0, j)
    choice = []
    for c in costs[1:]:
        m = np.maximum(best[:, None], c)  # (i, j)
        arg = np.argmin(m, axis=0)
        choice.append(arg)
        best = m[arg, np.arange(k1)]
    ends = [k1 - 1]
    for arg in reversed(choice):
        ends.append(int(arg[ends[-1]]))
    ends.reverse()
    return float(best[-1]), ends  # ends[b] is where block b ends (block b is [ends[b-1], ends[b]))


def _across(boats: list[Boat], heading_rad: float) -> list[int]:
    n = np.array([-math.sin(heading_rad), math.cos(heading_rad)])
    return sorted(range(len(boats)), key=lambda b: float(np.dot(boats[b].xy_m, n)))


def _blocks_to_visits(c: _Costs, lo: int, hi: int, d_entry: float, d_exit: float) -> list[Visit]:
    block = c.seq[lo:hi]
    if d_exit < d_entry:  # enter at the far end: the block reversed, every line the other way
        return [Visit(v.line, not v.forward) for v in reversed(block)]
    return list(block)


def lower_bound_s(lines: SurveyLines, boats: list[Boat], setup: _Setup) -> float:
    """``max(total work / N, the longest single line's share)``, s, at cruise speed.

    Total work: the length of every line, plus ``K - N`` times the shortest straight gap from a
    line's end to the next line's start in the boustrophedon order (a boat with ``k`` lines
    sails at least ``k - 1`` gaps), over the fleet's summed cruise speed. The unsplittable
    share: a line is sailed whole by one boat, so some boat reaches its far end no sooner than
    its transit to the nearer end plus the line; the longest such, at the best boat for it.
    Run-outs and turns are not counted (turns cut corners), so this is a true lower bound.
    """
    c = setup.costs
    idx = np.array([v.line for v in c.seq])
    fwd = np.array([v.forward for v in c.seq])
    a_end = np.where(fwd[:, None], lines.xy_m[idx, 0], lines.xy_m[idx, 1])
    b_end = np.where(fwd[:, None], lines.xy_m[idx, 1], lines.xy_m[idx, 0])
    length = lines.length_m[idx]
    k, n = len(idx), len(boats)
    gap = float(np.min(np.hypot(*(a_end[1:] - b_end[:-1]).T))) if k > 1 else 0.0
    total = (float(length.sum()) + max(k - n, 0) * gap) / sum(b.limits.speed_mps for b in boats)
    speed = np.array([b.limits.speed_mps for b in boats])[:, None]
    starts = np.repeat(np.array([b.xy_m for b in boats], dtype=float), k, 0)
    reach = np.minimum(
        setup.transits.distance_m(starts, np.tile(a_end, (n, 1))),
        setup.transits.distance_m(starts, np.tile(b_end, (n, 1))),
    ).reshape(n, k)
    single = (reach + length[None, :]) / speed
    return max(total, float(single.min(axis=0).max()))


def _plan_blocks(
    lines: SurveyLines, boats: list[Boat], order: list[int], ends: list[int], st: _Setup
) -> list[BoatPlan]:
    c, d_entry, d_exit = st.costs, st.d_entry, st.d_exit
    out = []
    lo = 0
    for pos, b in enumerate(order):
        hi = ends[pos]
        boat = boats[b]
        if hi <= lo:
            out.append(BoatPlan(boat.vessel, (), None, np.empty(0), np.empty(0)))
            continue
        visits = _blocks_to_visits(c, lo, hi, d_entry[b, lo], d_exit[b, hi - 1])
        here = (boat.xy_m, boat.heading_rad, st.run_out)
        if on_line(lines, visits[-1], *here) and not on_line(lines, visits[0], *here):
            visits = [
                Visit(v.line, not v.forward) for v in reversed(visits)
            ]  # it is on the far end's line
        boat_args = (np.asarray(boat.xy_m, float), boat.limits, st.run_out, st.transits)
        try:
            path, ts, te = plan_route(lines, visits, *boat_args, heading_rad=boat.heading_rad)
        except PlannerError:
            # the approach to this end does not fit the boat's turns from where it is: the other end
            visits = [Visit(v.line, not v.forward) for v in reversed(visits)]
            path, ts, te = plan_route(lines, visits, *boat_args, heading_rad=boat.heading_rad)
        out.append(boat_plan(lines, boat.vessel, visits, path, ts, te))
        lo = hi
    return sorted(out, key=lambda p: p.vessel)


def _equal_ends(k: int, n: int) -> list[int]:
    return [round(k * (p + 1) / n) for p in range(n)]


def run_out_m_of(boats: list[Boat]) -> float:
    """The run-out every boat of the fleet can turn in, m (the largest of theirs)."""
    return max(run_out_m(b.limits) for b in boats)


def _pins(lines: SurveyLines, boats: list[Boat], run_out: float) -> dict[int, Visit]:
    """Boats (by index) already sailing a line their way: that line stays theirs, first."""
    out: dict[int, Visit] = {}
    taken: set[int] = set()
    for b, boat in enumerate(boats):
        if boat.heading_rad is None:
            continue
        for i in range(len(lines)):
            hit = next(
                (
                    Visit(i, f)
                    for f in (True, False)
                    if i not in taken
                    and on_line(lines, Visit(i, f), boat.xy_m, boat.heading_rad, run_out)
                ),
                None,
            )
            if hit is not None:
                out[b] = hit
                taken.add(i)
                break
    return out


def _allocate_pinned(
    lines: SurveyLines,
    boats: list[Boat],
    water: Region,
    clearance_m: float,
    compare_equal_split: bool,
    pins: dict[int, Visit],
) -> SurveyPlan:
    """Each pinned boat finishes its line first (it is on it): the rest is allocated to every boat
    from where it will be free (a pinned boat: its line's run-out, ``busy_s`` later)."""
    run_out = run_out_m_of(boats)
    rest = [i for i in range(len(lines)) if i not in {v.line for v in pins.values()}]
    shifted = []
    for b, boat in enumerate(boats):
        if b not in pins:
            shifted.append(boat)
            continue
        _, exit_ = line_ends(lines, pins[b].forward, run_out, np.array([pins[b].line]))
        left_m = float(np.hypot(*(exit_[0] - np.asarray(boat.xy_m, float))))
        shifted.append(
            Boat(
                boat.vessel,
                (float(exit_[0, 0]), float(exit_[0, 1])),
                boat.limits,
                None,
                boat.busy_s + left_m / boat.limits.speed_mps,
            )
        )
    sub = (
        allocate(lines.subset(rest), shifted, water, clearance_m, compare_equal_split)
        if rest
        else None
    )
    st = _setup(lines, boats, water, clearance_m)
    out = []
    for b, boat in enumerate(boats):
        tail = (
            []
            if sub is None
            else [
                Visit(rest[v.line], v.forward)
                for v in next(p for p in sub.boats if p.vessel == boat.vessel).visits
            ]
        )
        visits = ([pins[b]] if b in pins else []) + tail
        if not visits:
            out.append(BoatPlan(boat.vessel, (), None, np.empty(0), np.empty(0)))
            continue
        path, ts, te = plan_route(
            lines,
            visits,
            np.asarray(boat.xy_m, float),
            boat.limits,
            st.run_out,
            st.transits,
            heading_rad=boat.heading_rad,
        )
        out.append(boat_plan(lines, boat.vessel, visits, path, ts, te))
    bound = lower_bound_s(lines, boats, st)
    span = max(p.duration_s for p in out)
    return SurveyPlan(
        lines, tuple(out), run_out, bound, sub.equal_split_s if sub else span, "balanced, pinned"
    )


def allocate(
    lines: SurveyLines,
    boats: list[Boat],
    water: Region,
    clearance_m: float = 2.0,
    compare_equal_split: bool = True,
) -> SurveyPlan:
    """Allocate ``lines`` to ``boats`` by makespan and plan each boat's route (module docstring).

    Parameters
    ----------
    lines : SurveyLines
    boats : list of Boat
        At least one; vessel ids distinct.
    water : shapely Polygon or MultiPolygon
        Where the boats may sail; paths keep ``clearance_m`` from its edge.
    compare_equal_split : bool
        Also plan the equal split and return it if it planned faster.
    """
    last: SurveyRouteError | None = None
    for scale, penalty in TRANSIT_TRIES:
        try:
            return _allocate(lines, boats, water, clearance_m, compare_equal_split, scale, penalty)
        except SurveyRouteError as exc:
            if exc.vessel is not None:  # a boat on land: no other graph helps
                raise
            last = exc
    assert last is not None
    raise last


def _allocate(
    lines: SurveyLines,
    boats: list[Boat],
    water: Region,
    clearance_m: float,
    compare_equal_split: bool,
    node_scale: float,
    penalty: float,
) -> SurveyPlan:
    st = _setup(lines, boats, water, clearance_m, node_scale, penalty)
    pins = _pins(lines, boats, run_out_m_of(boats))
    if pins:
        return _allocate_pinned(lines, boats, water, clearance_m, compare_equal_split, pins)
    block = [
        _block_cost(st.costs, st.d_entry[b], st.d_exit[b], boats[b].limits.speed_mps)
        + boats[b].busy_s
        for b in range(len(boats))
    ]
    first = _across(boats, lines.heading_rad)
    best = None
    for order in (first, first[::-1]):
        value, ends = _dp([block[b] for b in order])
        if best is None or value < best[0]:
            best = (value, order, ends)
    assert best is not None
    balanced = _plan_blocks(lines, boats, best[1], best[2], st)
    span = max(b.duration_s for b in balanced)
    bound = lower_bound_s(lines, boats, st)
    if not compare_equal_split:
        return SurveyPlan(lines, tuple(balanced), st.run_out, bound, math.nan, "balanced")
    equal = _plan_blocks(lines, boats, first, _equal_ends(len(st.costs.seq), len(boats)), st)
    equal_span = max(b.duration_s for b in equal)
    if equal_span < span:
        return SurveyPlan(lines, tuple(equal), st.run_out, bound, equal_span, "equal split")
    return SurveyPlan(lines, tuple(balanced), st.run_out, bound, equal_span, "balanced")


def equal_split(
    lines: SurveyLines, boats: list[Boat], water: Region, clearance_m: float = 2.0
) -> SurveyPlan:
    """JaiaBot's split: ``numLanes / numBots`` consecutive lines a boat, boats in order across."""
    st = _setup(lines, boats, water, clearance_m)
    plans = _plan_blocks(
        lines,
        boats,
        _across(boats, lines.heading_rad),
        _equal_ends(len(st.costs.seq), len(boats)),
        st,
    )
    span = max(b.duration_s for b in plans)
    return SurveyPlan(
        lines, tuple(plans), st.run_out, lower_bound_s(lines, boats, st), span, "equal split"
    )


def start_positions(
    area: Region, water: Region, n: int, offset_m: float
) -> list[tuple[float, float]]:
    """``n`` start points spread along a ring ``offset_m`` outside the area, in the water (local,
    m): where boats wait for a survey when nothing says where they are."""
    ring = area.buffer(offset_m).exterior.intersection(water.buffer(-0.25 * offset_m))
    parts = [g for g in getattr(ring, "geoms", [ring]) if g.length > 0]
    if not parts:
        c = area.representative_point()
        return [(c.x, c.y)] * n
    ring = max(parts, key=lambda g: g.length)
    return [
        tuple(ring.interpolate(0.05 + 0.9 * k / max(n - 1, 1), normalized=True).coords[0])
        for k in range(n)
    ]


def water_starts(
    area: Region,
    water: Region,
    lines: SurveyLines,
    n: int,
    offset_m: float = 30.0,
    limits: VehicleLimits | None = None,
    clearance_m: float = 2.0,
) -> list[tuple[float, float]]:
    """``n`` start points on the water for boats whose positions are not known (local ENU, m).

    The documented choice, in order:

    1. spread along the ring ``offset_m`` outside the area, where that ring lies in the water
       the transits use (the water shrunk by the clearance and the run-out): boats waiting
       around the area, as :func:`start_positions`;
    2. else (the area is the water itself, or fills it): boat ``k`` waits on the line of the
       first visit of the ``k``-th equal share of the boustrophedon order, ``2 · run-out``
       before its run-in (heading straight onto it), or where that is land, at the nearest
       point of the transit water to its run-in.

    Raises
    ------
    PlannerGeometryError
        When the transit water is empty (the water is narrower than twice the run-out plus the
        clearance): no boat can wait anywhere; give the boats' positions (``--start``).
    """
    if n < 1:
        raise PlannerInputError(f"water_starts: n = {n} must be >= 1")
    lim = limits or VehicleLimits()
    run_out = run_out_m(lim)
    inner = water.buffer(-(clearance_m + run_out))
    if inner.is_empty:
        raise PlannerGeometryError(
            f"no start point on the water: it is nowhere {2 * (clearance_m + run_out):.1f} m "
            "wide (twice the run-out and the clearance); give the boats' positions (--start)"
        )
    ring = area.buffer(offset_m).exterior.intersection(inner)
    parts = [g for g in getattr(ring, "geoms", [ring]) if g.length > 0]
    if parts and max(g.length for g in parts) >= min(n, 4) * offset_m:
        best = max(parts, key=lambda g: g.length)
        return [
            tuple(best.interpolate(0.05 + 0.9 * k / max(n - 1, 1), normalized=True).coords[0])
            for k in range(n)
        ]
    seq = snake(lines)
    shapely.prepare(inner)
    out = []
    for k in range(n):
        v = seq[min(len(seq) - 1, (k * len(seq)) // n)]
        entry, _ = line_ends(lines, v.forward, run_out, np.array([v.line]))
        a, b = lines.xy_m[v.line] if v.forward else lines.xy_m[v.line][::-1]
        u = (b - a) / max(float(np.hypot(*(b - a))), 1e-12)
        back = entry[0] - 2.0 * run_out * u
        if inner.covers(shapely.LineString([back, entry[0]])):
            p = back
        else:
            near = shapely.ops.nearest_points(inner, shapely.Point(entry[0]))[0]
            p = np.array([near.x, near.y])
        out.append((float(p[0]), float(p[1])))
    return out


__all__ = [
    "LINE_FACTOR",
    "Boat",
    "BoatPlan",
    "SurveyPlan",
    "allocate",
    "boat_plan",
    "equal_split",
    "lower_bound_s",
    "snake",
    "start_positions",
    "water_starts",
]
