"""The GCS's book of one fleet survey: who sails which line, what the tracks have covered (sans-IO).

:class:`SurveyBook` holds the area, the lines and their owners, and each boat's fused track
(decimated to a point every :data:`TRACK_STEP_M`, at most :data:`MAX_TRACK_POINTS` a boat). From
the tracks it builds the swath footprint (:func:`planner.survey_cover.swath_footprint`, turns
excluded) and from that each line's state:

- ``done``: its cell (the band ``spacing_m`` wide around it) is covered but for holidays smaller
  than :data:`DONE_HOLIDAY_FRACTION` of it;
- ``running``: not done, and its owner is inside its cell now;
- ``partial``: some of it covered, holidays left (they are re-queued as sub-lines);
- ``pending``: nothing of it covered yet.

:meth:`SurveyBook.allocate` (the first plan, and every reallocation: a boat lost, stopped or
joined) gives what is left, whole pending lines and the holidays of partial ones, to the boats
named, by the planner's makespan allocation; nothing done is sailed again. Nothing here does
I/O or reads a clock: the caller feeds positions and says when to update.

**With soundings** (:meth:`SurveyBook.add_soundings`: the boats' cell summaries, into the
survey's :class:`~gcs.survey.grid.LiveGrid`), and an S-44 order that asks for full coverage
(Exclusive, Special, 1a), the data decide instead of the track (:attr:`SurveyBook.by_data`):

- **Surveyable cells.** The area's cells whose centre a sounder can reach: within half a swath of
  the sailable water (the water shrunk by the run-out and half the clearance, where lines and
  infill may run). Cells beyond (a shore the area reaches, an exclusion zone's margin) are counted
  (the report's ``unreachable_cells``, :mod:`gcs.survey.report`), never sailed for, and left out of
  the lines' states and of completion; :meth:`coverage` stays the compliant share of *all* the
  area's cells (the issue's figure), :meth:`surveyable_coverage` is that of the surveyable ones.
- **Line states** come from the surveyable grid cells whose centres lie in a line's cell:
  ``covered`` their compliant share, ``done`` when no more than :data:`DONE_HOLIDAY_FRACTION` of
  them lack compliant data, its holidays the stretches along it of cells without.
- **Infill** is planned over the holidays themselves (:meth:`plan_infill`): the surveyable cells
  without compliant data, less those *held* (the cells of a line, or of an infill line, whose owner
  is still sailing its route: its cells are still on their way over the radio, and its owner may
  yet pass them), grouped 8-connected; each group gets lines along the survey's heading with nadir
  over it (:func:`planner.survey_area.holiday_lines`), clipped to the sailable water. A group of
  fewer than :data:`MIN_INFILL_CELLS` cells is *too small* (a lone cell a flag or a thin swath edge
  left: sailing for it costs two turns and rarely mends it); one that yields no sailable line is
  *unreachable*; a cell infilled in :data:`MAX_INFILL_TRIES` rounds and still not compliant (the
  radio lost its summaries each time, or its data stay inconsistent) is *abandoned*. All three are
  counted in :attr:`infill_stats` (as of the last plan) and stay holidays in the report; none is
  sailed for (the first two are judged again at each plan: a holiday grows, or merges).
- :meth:`allocate_infill` gives the infill, at most :data:`MAX_INFILL_LINES_PER_BOAT` lines a
  boat (largest holidays first), to the *idle* boats named only, by the planner's makespan
  allocation, and never touches a busy boat's route. :meth:`allocate` (the first plan, a boat
  lost or back) gives everyone the untouched lines whole and infill over every other holiday.
- **Complete** (:attr:`SurveyBook.complete`) only when every line is done, or the holidays are
  below the stated bound: at most ``1 - target_coverage`` of the surveyable cells (of the area,
  judged by the tracks) without coverage. A survey where nothing a boat can reach is left to sail
  (every holiday left is too small, unreachable or abandoned) but the holidays are above the bound
  is *settled* (:attr:`SurveyBook.settled`: nothing more is allocated), not complete;
  :meth:`SurveyBook.completion` says which, in those words.
- **Progress** of a boat (:meth:`SurveyBook.progress`) is measured over work, not over its route:
  the metres of line it holds or has done that are covered, over the metres of those lines. A new
  route (lines reallocated) does not reset it; only more lines given lower it.

A survey without a sounding (stock boats without a sonar) keeps the track-based coverage above.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import shapely
import shapely.ops
from shapely.geometry import Polygon

from planner.limits import VehicleLimits
from planner.survey_alloc import Boat, SurveyPlan, allocate
from planner.survey_area import MIN_LINE_M, Region, SurveyLines, holiday_lines, run_out_m
from planner.survey_cover import cross_track_stats, line_cells, line_coverage, swath_footprint

from ..errors import GridError, SurveyError
from .grid import LiveGrid
from .s44 import s44_order

LINE_STATES = ("pending", "running", "partial", "done")
#: Sub-lines re-queued keep this clearance from the shore and exclusion zones (half the planner's
#: default: what the first plan's lines may reach), m.
SAILABLE_CLEARANCE_M = 2.0
#: Track decimation: a point is kept once the boat is this far from the last kept one, m.
TRACK_STEP_M = 1.0
#: Bound on each boat's stored track (a 400 km survey line budget at 1 m steps).
MAX_TRACK_POINTS = 400_000
#: A line is done when its holidays add up to less than this fraction of its cell.
DONE_HOLIDAY_FRACTION = 0.005
#: A holiday shorter than this along its line is not worth a line of its own, m: the coverage of a
#: track is judged straight over 15 m chords, so a shorter re-run between two turns would map
#: nothing and be re-queued for ever. It stays a holiday in the report.
MIN_REQUEUE_M = 15.0
#: A re-queued stretch is sailed this much longer at each end (within its line), m, so that its
#: straight run is long enough to be seen straight and its swath overlaps what is mapped.
REQUEUE_EXTEND_M = 10.0
#: A fused track maps while it turns less than this, 1/m (a 100 m radius): looser than the plan's
#: threshold, since 0.3 m of position noise over the 10 m chords reads as ~0.004 1/m of curvature.
TRACK_MAX_CURVATURE_1PM = 0.01
#: Track points kept before the new ones when the footprint is extended (the curvature estimate
#: looks 10 m back), so a straight run crossing two updates maps without a seam.
CONTEXT_POINTS = 16
#: The clearance from the shore the planner's transits keep (planner.survey_alloc.allocate), m.
TRANSIT_CLEARANCE_M = 2.0
#: A holiday of fewer cells than this is too small to sail for (counted, reported).
MIN_INFILL_CELLS = 2
#: A cell infilled this many times and still without compliant data is abandoned (counted).
MAX_INFILL_TRIES = 3
#: One round of infill gives a boat at most this many lines (largest holidays first): the rest
#: waits for the next round, when the grid has what these lines mapped.
MAX_INFILL_LINES_PER_BOAT = 4


@dataclass
class Line:
    """One survey line: id, ends (local ENU, m), owner and place in its order, state, figures."""

    line_id: str
    xy_m: np.ndarray  # (2, 2)
    vessel: int | None = None
    order: int = -1
    state: str = "pending"
    covered: float = 0.0
    holidays_m: tuple[tuple[float, float], ...] = ()
    cross_track: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Assignment:
    """A boat's new route: its waypoints (local ENU, m) and the line ids in the order sailed."""

    vessel: int
    waypoints_xy_m: np.ndarray
    line_ids: tuple[str, ...]
    duration_s: float


class SurveyBook:
    """One survey (see the module docstring).

    Parameters
    ----------
    survey_id : str
    area, water : shapely Polygon or MultiPolygon, local ENU (m)
    lines : SurveyLines
    limits : VehicleLimits
        Of the boats that sail it.
    """

    def __init__(
        self,
        survey_id: str,
        area: Region,
        water: Region,
        lines: SurveyLines,
        limits: VehicleLimits = VehicleLimits(),
        order: str = "1a",
        target_coverage: float = 0.99,
    ) -> None:
        if not survey_id or len(survey_id) > 64 or any(c in survey_id for c in "/*$?#"):
            raise SurveyError(f"survey id {survey_id!r}: 1..64 characters, none of '/*$?#'")
        self.survey_id = survey_id
        self.area = area
        self.water = water
        self.lines = lines
        self.limits = limits
        self.book = {lid: Line(lid, lines.xy_m[i].copy()) for i, lid in enumerate(lines.ids)}
        self._cells = line_cells(lines, area)
        self._sailable = water.buffer(-(run_out_m(limits) + SAILABLE_CLEARANCE_M * 0.5))
        self._index = lines.index()
        self.tracks: dict[int, list[tuple[float, float]]] = {}
        self._fresh: dict[
            int, int
        ] = {}  # vessel -> index of its first point not yet in the footprint
        self.footprint: Region | Polygon = Polygon()
        self.position: dict[int, tuple[float, float]] = {}
        self.boats: set[int] = set()  # the boats that have lines now
        self.reallocations = 0
        self.stats = {"positions": 0, "refused_positions": 0, "updates": 0, "refused_cells": 0}
        self.order = s44_order(order).name
        if not (isinstance(target_coverage, (int, float)) and 0.0 < float(target_coverage) <= 1.0):
            raise SurveyError(f"survey target_coverage = {target_coverage!r}: expected (0, 1]")
        self.target_coverage = float(target_coverage)
        #: The live bathymetry grid, made on the first soundings (their lattice's cell size).
        self.grid: LiveGrid | None = None
        self._grid_cells: list[tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None
        #: Where a sounder on the sailable water reaches: half a swath beyond it.
        #: Where infill lines may run: their run-outs stay inside the water the planner transits
        #: in (its clearance and 0.5 m more), so a route over them can always be planned.
        self._infill_water = water.buffer(-(run_out_m(limits) + TRANSIT_CLEARANCE_M + 0.5))
        self._reach = self._infill_water.buffer(0.5 * lines.swath_m).intersection(area)
        self._surveyable: np.ndarray | None = None  # over the grid's layers
        #: Where the planner's transits may start: the water less its clearance (2 m) and 1 m.
        self._transit_water = water.buffer(-(TRANSIT_CLEARANCE_M + 1.0))
        #: Infill lines given (ids ``i001``...): owner, order, state ``running`` or ``done``.
        self.infill: dict[str, Line] = {}
        self.infill_stats: dict[str, float] = {
            "rounds": 0,
            "lines": 0,
            "length_m": 0.0,
            "too_small": 0,
            "too_small_cells": 0,
            "unreachable": 0,
            "unreachable_cells": 0,
            "abandoned_cells": 0,
        }
        #: Cell ``(i, j)`` → the rounds of infill given over it.
        self.infill_tries: dict[tuple[int, int], int] = {}
        self._planned: dict[str, tuple[np.ndarray, np.ndarray]] = {}  # plan id -> its cells

    # ------------------------------------------------------------- allocation
    def remaining(self) -> SurveyLines | None:
        """What is left to sail: pending lines whole, the holidays of partial ones as sub-lines
        (ids ``<line>/<k>``); with the grid deciding, infill over the holidays instead
        (:meth:`plan_infill`, ids ``h<k>``); None when nothing is left."""
        if self.by_data:
            return self._remaining_by_data()
        ids, xy, rows = [], [], []
        for i, lid in enumerate(self.lines.ids):
            ln = self.book[lid]
            if ln.state == "done":
                continue
            length = float(np.hypot(*(ln.xy_m[1] - ln.xy_m[0])))
            whole = (
                len(ln.holidays_m) == 1
                and ln.holidays_m[0][1] - ln.holidays_m[0][0] >= length - MIN_REQUEUE_M
            )
            if (
                ln.covered <= 0.01 or not ln.holidays_m or whole
            ):  # a neighbour's overlap is no start
                ids.append(lid)
                xy.append(ln.xy_m)
                rows.append(self.lines.row[i])
                continue
            a, b = ln.xy_m
            u = (b - a) / max(float(np.hypot(*(b - a))), 1e-12)
            n = 0
            for s0, s1 in ln.holidays_m:
                if s1 - s0 < MIN_REQUEUE_M:
                    continue
                s0, s1 = max(0.0, s0 - REQUEUE_EXTEND_M), min(length, s1 + REQUEUE_EXTEND_M)
                # only what a boat can reach: the part of the holiday in the sailable water (a
                # holiday by an exclusion zone, inside the run-out it needs, stays a holiday)
                for p0, p1 in self._sailable_spans(a + s0 * u, a + s1 * u):
                    if float(np.hypot(*(p1 - p0))) < max(MIN_REQUEUE_M, MIN_LINE_M):
                        continue
                    n += 1
                    ids.append(f"{lid}/{n}")
                    xy.append(np.stack([p0, p1]))
                    rows.append(self.lines.row[i])
        if not ids:
            return None
        return SurveyLines(
            tuple(ids),
            np.asarray(xy),
            np.asarray(rows, float),
            self.lines.swath_m,
            self.lines.spacing_m,
            self.lines.heading_rad,
        )

    def _remaining_by_data(self) -> SurveyLines | None:
        """Untouched lines whole (the plan's rows), infill over every other holiday."""
        whole = [
            i
            for i, lid in enumerate(self.lines.ids)
            if self.book[lid].state != "done" and self.book[lid].covered <= 0.01
        ]
        infill = self.plan_infill(set(), skip=[self.lines.ids[i] for i in whole], cap=None)
        if not whole and infill is None:
            return None
        part = self.lines.subset(whole)
        if infill is None:
            return part
        return SurveyLines(
            part.ids + infill.ids,
            np.concatenate([part.xy_m.reshape(-1, 2, 2), infill.xy_m]),
            np.concatenate([part.row, infill.row]),
            self.lines.swath_m,
            self.lines.spacing_m,
            self.lines.heading_rad,
        )

    # ------------------------------------------------------------- infill
    def surveyable(self, lay) -> np.ndarray:
        """The surveyable cells (module docstring) over the grid's ``lay`` (GridLayers)."""
        if self._surveyable is None or self._surveyable.shape != lay.in_area.shape:
            x, y = np.meshgrid(lay.x_m(), lay.y_m())
            self._surveyable = lay.in_area & shapely.contains_xy(self._reach, x, y)
        return self._surveyable

    def surveyable_coverage(self) -> float:
        """Compliant share of the surveyable cells (0..1; the footprint's share without data)."""
        if not self.by_data:
            return self.coverage()
        assert self.grid is not None
        lay = self.grid.layers()
        surv = self.surveyable(lay)
        n = int(surv.sum())
        return float((lay.ok & surv).sum() / n) if n else 1.0

    def _held(self, busy: set[int], skip: Collection[str] = ()) -> Region | Polygon:
        """Where cells are held (module docstring): the cells of the lines (not done) and infill
        lines (running) of the ``busy`` boats, and of the lines ``skip``."""
        parts = [
            self._cells[self._index[lid]]
            for lid, ln in self.book.items()
            if lid in skip or (ln.state != "done" and ln.vessel in busy)
        ]
        for ln in self.infill.values():
            if ln.state == "running" and ln.vessel in busy:
                parts.append(
                    shapely.LineString(ln.xy_m).buffer(0.5 * self.lines.spacing_m, cap_style="flat")
                )
        return shapely.union_all(parts) if parts else Polygon()

    def plan_infill(
        self, busy: set[int], skip: Collection[str] = (), cap: int | None = None
    ) -> SurveyLines | None:
        """Infill lines over the holidays nobody holds (module docstring), ids ``h<k>``, the
        largest holidays first and at most ``cap`` lines; None when there is none. Updates the
        counts of too small, unreachable and abandoned holidays in :attr:`infill_stats`."""
        if not self.by_data:
            return None
        from scipy import ndimage

        assert self.grid is not None
        lay = self.grid.layers()
        c = lay.cell_m
        bad = self.surveyable(lay) & ~lay.ok
        rows, cols = np.nonzero(bad)
        gi, gj = lay.i0 + cols, lay.j0 + rows
        x, y = (gi + 0.5) * c, (gj + 0.5) * c
        held = self._held(busy, skip)
        drop = shapely.contains_xy(held, x, y) if not held.is_empty else np.zeros(len(x), bool)
        abandoned = 0
        for k in np.flatnonzero(~drop).tolist():
            cell = (int(gi[k]), int(gj[k]))
            if self.infill_tries.get(cell, 0) >= MAX_INFILL_TRIES:  # tried enough: not again
                drop[k] = True
                abandoned += 1
        bad[rows[drop], cols[drop]] = False
        labels, count = ndimage.label(bad, structure=np.ones((3, 3), bool))
        small = small_cells = unreachable = unreachable_cells = 0
        rows_of: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        ids: list[str] = []
        xy: list[np.ndarray] = []
        planned: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        if count:
            r_all, q_all = np.nonzero(labels)
            lab_all = labels[r_all, q_all]
            by = np.argsort(lab_all, kind="stable")
            groups = np.split(by, np.flatnonzero(np.diff(lab_all[by])) + 1)
            for g in sorted(groups, key=len, reverse=True):
                r, q = r_all[g], q_all[g]
                ci, cj = lay.i0 + q, lay.j0 + r
                if len(r) < MIN_INFILL_CELLS:
                    small, small_cells = small + 1, small_cells + len(r)
                    continue
                ends = holiday_lines(
                    np.column_stack([(ci + 0.5) * c, (cj + 0.5) * c]),
                    c,
                    self.lines.heading_rad,
                    self.lines.spacing_m,
                    REQUEUE_EXTEND_M,
                    MIN_REQUEUE_M,
                )
                got = [
                    (p0, p1)
                    for a, b in ends
                    for p0, p1 in self._sailable_spans(a, b, self._infill_water)
                    if float(np.hypot(*(p1 - p0))) >= MIN_REQUEUE_M
                ]
                if not got:  # no line a boat can sail maps it: reported, not sailed for
                    unreachable, unreachable_cells = unreachable + 1, unreachable_cells + len(r)
                    continue
                rows_of += [(p0, p1, ci, cj) for p0, p1 in got]
        for p0, p1, ci, cj in self._merge_close(rows_of):
            lid = f"h{len(ids) + 1}"
            ids.append(lid)
            xy.append(np.stack([p0, p1]))
            planned[lid] = (ci, cj)
        self.infill_stats.update(
            too_small=small,
            too_small_cells=small_cells,
            unreachable=unreachable,
            unreachable_cells=unreachable_cells,
            abandoned_cells=abandoned,
        )
        if cap is not None:
            ids, xy = ids[:cap], xy[:cap]
        self._planned = {lid: planned[lid] for lid in ids}
        if not ids:
            return None
        a = np.asarray(xy)
        u = np.array([math.cos(self.lines.heading_rad), math.sin(self.lines.heading_rad)])
        # rows by the band they lie in (whole spacings across): lines of one band are one row of
        # the planner's boustrophedon, sailed along it, never a U-turn between two 2 m apart
        across = np.round((a.mean(axis=1) @ np.array([-u[1], u[0]])) / self.lines.spacing_m)
        return SurveyLines(
            tuple(ids),
            a,
            across,
            self.lines.swath_m,
            self.lines.spacing_m,
            self.lines.heading_rad,
        )

    def _merge_close(
        self, rows: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]
    ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
        """Infill lines less than half a spacing apart across whose stretches overlap or nearly
        touch (less than two run-outs between them) become one, at their length-weighted mean
        offset, over both stretches: two neighbouring holidays make one line, not two a boat
        cannot turn between (the planner refuses a join shorter than its turns). Order kept (the
        first of each merged set's place); the merged lines are clipped to the water again."""
        h = self.lines.heading_rad
        u, v = np.array([math.cos(h), math.sin(h)]), np.array([-math.sin(h), math.cos(h)])
        gap = 2.0 * run_out_m(self.limits)
        items: list[list[Any]] = []  # [offset across m, along from m, along to m, [ci], [cj]]
        for p0, p1, ci, cj in rows:
            a0, a1 = sorted((float(p0 @ u), float(p1 @ u)))
            items.append([0.5 * float((p0 + p1) @ v), a0, a1, [ci], [cj]])
        merged = True
        while merged:
            merged = False
            for i in range(len(items)):
                for j in range(i + 1, len(items)):
                    n_i, a0i, a1i, _, _ = items[i]
                    n_j, a0j, a1j, _, _ = items[j]
                    if abs(n_i - n_j) < 0.5 * self.lines.spacing_m and (
                        max(a0i, a0j) - min(a1i, a1j) < gap
                    ):
                        wi, wj = a1i - a0i, a1j - a0j
                        items[i] = [
                            (wi * n_i + wj * n_j) / (wi + wj),
                            min(a0i, a0j),
                            max(a1i, a1j),
                            items[i][3] + items[j][3],
                            items[i][4] + items[j][4],
                        ]
                        del items[j]
                        merged = True
                        break
                if merged:
                    break
        out = []
        for n, a0, a1, cis, cjs in items:
            ci, cj = np.concatenate(cis), np.concatenate(cjs)
            for p0, p1 in self._sailable_spans(a0 * u + n * v, a1 * u + n * v, self._infill_water):
                if float(np.hypot(*(p1 - p0))) >= MIN_REQUEUE_M:
                    out.append((p0, p1, ci, cj))
        return out

    def allocate_infill(
        self, boats: Mapping[int, tuple[float, ...]], busy: set[int]
    ) -> list[Assignment]:
        """Give infill over the holidays nobody holds to the idle ``boats`` (vessel id →
        position, as :meth:`allocate`), by makespan among them only: the ``busy`` boats' routes
        and the cells they hold are left alone. The boats given nothing are not in the result.

        Raises
        ------
        SurveyError
            The planner cannot plan the routes (its message).
        """
        if not boats:
            return []
        for ln in self.infill.values():  # what the idle boats sailed is behind them
            if ln.vessel in boats:
                ln.state = "done"
        left = self.plan_infill(set(busy) - set(boats), cap=MAX_INFILL_LINES_PER_BOAT * len(boats))
        if left is None:
            return []
        out = self._book_plan(left, self._route(left, boats))
        self.infill_stats["rounds"] += 1
        self.boats |= {a.vessel for a in out}
        return out

    def _route(self, left: SurveyLines, boats: Mapping[int, tuple[float, ...]]) -> SurveyPlan:
        """``left`` allocated to ``boats`` by the planner, nothing of the book changed. A boat
        outside the water the planner transits in (at the end of a line by the shore, in its
        run-out) starts from the nearest point inside it: it goes there first."""
        from planner.errors import PlannerError

        fleet = []
        for v, p in sorted(boats.items()):
            x, y = float(p[0]), float(p[1])
            if not shapely.contains_xy(self._transit_water, x, y):
                _, q = shapely.ops.nearest_points(shapely.Point(x, y), self._transit_water)
                x, y = float(q.x), float(q.y)
            fleet.append(Boat(v, (x, y), self.limits, float(p[2]) if len(p) > 2 else None))
        try:
            return allocate(left, fleet, self.water)
        except PlannerError as exc:
            first = exc
        # a boat's heading can leave no room to turn onto what is near it (a short first leg):
        # planned from its position alone, the route leaves on the bearing to its first waypoint
        try:
            return allocate(left, [replace(b, heading_rad=None) for b in fleet], self.water)
        except PlannerError:
            raise SurveyError(
                f"survey {self.survey_id}: cannot plan what is left: {first}"
            ) from first

    def _book_plan(self, left: SurveyLines, plan: SurveyPlan) -> list[Assignment]:
        """The planner's ``plan`` of ``left`` into the book: owners, and infill ids (``h<k>``)
        as infill lines of the book (``i<n>``), each of their cells counted once more tried."""
        out = []
        tried: set[tuple[int, int]] = set()  # a cell counts one try a round, however many rows
        for b in plan.boats:
            ids = []
            for k, v in enumerate(b.visits):
                lid = left.ids[v.line]
                if lid in self._planned:
                    ids.append(self._give_infill(lid, left.xy_m[v.line], b.vessel, k))
                    ci, cj = self._planned[lid]
                    tried.update(zip(ci.tolist(), cj.tolist()))
                    continue
                ids.append(lid)
                ln = self.book[lid.split("/")[0]]
                if ln.vessel is None:
                    ln.vessel, ln.order = b.vessel, k
            if b.path is not None:
                out.append(
                    Assignment(
                        b.vessel, np.asarray(b.path.waypoints_xy_m), tuple(ids), b.duration_s
                    )
                )
        for cell in tried:
            self.infill_tries[cell] = self.infill_tries.get(cell, 0) + 1
        return out

    def _give_infill(self, plan_id: str, xy_m: np.ndarray, vessel: int, order: int) -> str:
        lid = f"i{len(self.infill) + 1:03d}"
        self.infill[lid] = Line(lid, np.asarray(xy_m, float).copy(), vessel, order, "running")
        self.infill_stats["lines"] += 1
        self.infill_stats["length_m"] = round(
            self.infill_stats["length_m"] + float(np.hypot(*(xy_m[1] - xy_m[0]))), 1
        )
        return lid

    def _sailable_spans(
        self, p0: np.ndarray, p1: np.ndarray, water: Region | None = None
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        sea = self._sailable if water is None else water
        cut = sea.intersection(shapely.LineString([p0, p1]))
        out = []
        for g in getattr(cut, "geoms", [cut]):
            if isinstance(g, shapely.LineString) and g.length > 0:
                c = np.asarray(g.coords)
                out.append((c[0], c[-1]) if np.dot(c[-1] - c[0], p1 - p0) >= 0 else (c[-1], c[0]))
        return out

    def allocate(self, boats: Mapping[int, tuple[float, ...]]) -> list[Assignment]:
        """Give what is left to ``boats`` (vessel id → ``(x_m, y_m)`` or
        ``(x_m, y_m, heading_rad)``, local ENU), balancing makespan; a boat already on a line, its
        way, carries on along it.

        Raises
        ------
        SurveyError
            No boat, or the planner cannot plan the routes (its message).
        """
        if not boats:
            raise SurveyError(f"survey {self.survey_id}: no boat to sail what is left")
        left = self.remaining()
        plan = None if left is None else self._route(left, boats)  # raises before any change
        for ln in self.book.values():
            if ln.state != "done":
                ln.vessel, ln.order = None, -1
        for ln in self.infill.values():  # replanned: what was given is behind, or in `left`
            ln.state = "done"
        self.boats = set(boats)
        if left is None or plan is None:
            return []
        out = self._book_plan(left, plan)
        # with the grid deciding, a boat given nothing now stays: it is asked for infill when
        # the busy boats free the cells they hold
        self.boats = set(boats) if self.by_data else {a.vessel for a in out}
        return out

    def lines_of(self, vid: int) -> list[str]:
        """Line ids (not done) that boat ``vid`` holds, in its order."""
        mine = [ln for ln in self.book.values() if ln.vessel == vid and ln.state != "done"]
        ids = [ln.line_id for ln in sorted(mine, key=lambda ln: ln.order)]
        fill = [ln for ln in self.infill.values() if ln.vessel == vid and ln.state == "running"]
        return ids + [ln.line_id for ln in sorted(fill, key=lambda ln: ln.order)]

    # ------------------------------------------------------------- tracking
    def observe(self, vid: int, x_m: float, y_m: float) -> None:
        """A fused position of boat ``vid`` (local ENU, m); kept when it moved by
        ``TRACK_STEP_M``."""
        if not (
            isinstance(x_m, (int, float))
            and isinstance(y_m, (int, float))
            and math.isfinite(x_m)
            and math.isfinite(y_m)
            and abs(x_m) < 1e6
            and abs(y_m) < 1e6
        ):
            self.stats["refused_positions"] += 1
            return
        self.stats["positions"] += 1
        self.position[vid] = (float(x_m), float(y_m))
        track = self.tracks.setdefault(vid, [])
        if track and math.hypot(x_m - track[-1][0], y_m - track[-1][1]) < TRACK_STEP_M:
            return
        if len(track) >= MAX_TRACK_POINTS:
            self.stats["refused_positions"] += 1
            return
        track.append((float(x_m), float(y_m)))

    def add_soundings(self, report, horizontal_sigma_m: float) -> int:
        """A vessel's :class:`~dialect.soundings.DepthReport` for the grid, sent when its fused
        horizontal 1σ was ``horizontal_sigma_m`` (m); how many cells were queued (the others are
        counted: another lattice than the grid's, out of the area, not valid)."""
        if self.grid is None:
            try:
                self.grid = LiveGrid(report.cell_m, self.order, self.area)
            except GridError:
                self.stats["refused_cells"] += len(report.cells)
                return 0
        n = self.grid.add(report.cells, horizontal_sigma_m, report.cell_m)
        self.stats["refused_cells"] += len(report.cells) - n
        return n

    @property
    def by_data(self) -> bool:
        """Whether the grid decides coverage: it has data and the order asks for full coverage."""
        return self.grid is not None and self.grid.order.full_coverage and self.grid.with_data > 0

    def _line_cells_of_grid(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Each line's grid cells (centre inside its cell): ``i``, ``j`` and the distance of the
        centre along the line from its start, m."""
        if self._grid_cells is None:
            assert self.grid is not None
            c = self.grid.cell_m
            out = []
            for (a, b), cell in zip(self.lines.xy_m, self._cells):
                if cell.is_empty:
                    out.append((np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0)))
                    continue
                x0, y0, x1, y1 = cell.bounds
                ii = np.arange(math.floor(x0 / c), math.floor(x1 / c) + 1)
                jj = np.arange(math.floor(y0 / c), math.floor(y1 / c) + 1)
                gi, gj = (g.ravel() for g in np.meshgrid(ii, jj))
                x, y = (gi + 0.5) * c, (gj + 0.5) * c
                # the surveyable cells only: a cell no sounder reaches never holds a line back
                inside = shapely.contains_xy(cell, x, y) & shapely.contains_xy(self._reach, x, y)
                u = (b - a) / max(float(np.hypot(*(b - a))), 1e-12)
                s = (x[inside] - a[0]) * u[0] + (y[inside] - a[1]) * u[1]
                out.append((gi[inside].astype(np.int64), gj[inside].astype(np.int64), s))
            self._grid_cells = out
        return self._grid_cells

    def _states_from_grid(self) -> list[str]:
        """Every line's state from the grid's compliant cells; the ids of those that changed."""
        assert self.grid is not None
        cells = self._line_cells_of_grid()
        n = [len(ci) for ci, _, _ in cells]
        ok_all = self.grid.ok_at(
            np.concatenate([ci for ci, _, _ in cells]), np.concatenate([cj for _, cj, _ in cells])
        )
        c = self.grid.cell_m
        changed = []
        for i, (lid, (_, _, s), ok) in enumerate(
            zip(self.lines.ids, cells, np.split(ok_all, np.cumsum(n)[:-1]))
        ):
            ln = self.book[lid]
            before = (ln.state, round(ln.covered, 4), ln.holidays_m)
            bad = ~ok
            length = float(np.hypot(*(ln.xy_m[1] - ln.xy_m[0])))
            if not len(ok) or bad.sum() <= DONE_HOLIDAY_FRACTION * len(ok):
                ln.state, ln.covered, ln.holidays_m = (
                    "done",
                    1.0 if not len(ok) else float(ok.mean()),
                    (),
                )
            else:
                ln.covered = float(ok.mean())
                sb = np.sort(s[bad])
                cut = np.flatnonzero(np.diff(sb) > 2.0 * c)
                starts, ends = sb[np.r_[0, cut + 1]], sb[np.r_[cut, len(sb) - 1]]
                ln.holidays_m = tuple(
                    (max(0.0, float(a) - 0.5 * c), min(length, float(b) + 0.5 * c))
                    for a, b in zip(starts, ends)
                )
                here = self.position.get(ln.vessel) if ln.vessel is not None else None
                cell = self._cells[i]
                if here is not None and cell.buffer(1.0).contains(shapely.Point(here)):
                    ln.state = "running"
                else:
                    ln.state = "partial" if ln.covered > 0.01 else "pending"
            if ln.vessel is not None and ln.vessel in self.tracks:
                tr = np.asarray(self.tracks[ln.vessel], float)
                ln.cross_track = cross_track_stats(ln.xy_m, tr, 0.5 * self.lines.spacing_m)
            if (ln.state, round(ln.covered, 4), ln.holidays_m) != before:
                changed.append(lid)
        return changed

    def update(self) -> list[str]:
        """Extend the footprint with the new track, update the lines it touches (every line from
        the grid, when the grid decides); their ids."""
        self.stats["updates"] += 1
        pieces = []
        for vid, track in self.tracks.items():
            first = self._fresh.get(vid, 0)
            if len(track) - first < 2 and first:
                continue
            lo = max(0, first - CONTEXT_POINTS)
            xy = np.asarray(track[lo:], float)
            if len(xy) >= 2:
                pieces.append(
                    swath_footprint(
                        xy, self.lines.swath_m, max_curvature_1pm=TRACK_MAX_CURVATURE_1PM
                    )
                )
            self._fresh[vid] = max(len(track) - 1, 0)
        if self.grid is not None:
            self.grid.flush()
        by_data = self.by_data
        touched: set[int] = set()
        if pieces:
            new = shapely.union_all(pieces)
            if not new.is_empty:
                self.footprint = self.footprint.union(new)
                hits = shapely.intersects(np.array(self._cells, dtype=object), new)
                touched = set(np.flatnonzero(hits).tolist())
        if by_data:
            return self._states_from_grid()
        for lid, ln in self.book.items():  # running follows the boats even without new coverage
            if ln.state != "done" and ln.vessel is not None and ln.vessel in self.position:
                touched.add(self._index[lid])
        changed = []
        if touched:
            idx = sorted(touched)
            for i, cov in zip(
                idx, line_coverage(self.lines, self._cells, self.footprint, indices=idx)
            ):
                lid = self.lines.ids[i]
                ln = self.book[lid]
                before = (ln.state, round(ln.covered, 4))
                self._set_state(i, ln, cov)
                if (ln.state, round(ln.covered, 4)) != before:
                    changed.append(lid)
        return changed

    def _set_state(self, i: int, ln: Line, cov) -> None:
        cell = self._cells[i]
        ln.covered, ln.holidays_m = cov.covered, cov.holidays_m
        if cell.is_empty or cov.holiday_m2 <= DONE_HOLIDAY_FRACTION * cell.area:
            ln.state, ln.holidays_m = "done", ()
        else:
            here = self.position.get(ln.vessel) if ln.vessel is not None else None
            if here is not None and cell.buffer(1.0).contains(shapely.Point(here)):
                ln.state = "running"
            else:
                ln.state = "partial" if cov.covered > 0.01 else "pending"
        if ln.vessel is not None and ln.vessel in self.tracks:
            tr = np.asarray(self.tracks[ln.vessel], float)
            ln.cross_track = cross_track_stats(ln.xy_m, tr, 0.5 * self.lines.spacing_m)

    # ------------------------------------------------------------- figures
    def coverage(self) -> float:
        """Fraction of the area inside the footprint (0..1); with the grid deciding, its
        compliant share of the area's cells."""
        if self.by_data:
            assert self.grid is not None
            return self.grid.compliant_share()
        return float(self.area.intersection(self.footprint).area / self.area.area)

    def counts(self) -> dict[str, int]:
        out = dict.fromkeys(LINE_STATES, 0)
        for ln in self.book.values():
            out[ln.state] += 1
        return out

    @property
    def holiday_share(self) -> float:
        """Share (0..1) of the survey without coverage: of the surveyable cells without
        compliant data with the grid deciding, else of the area outside the swath footprint."""
        return max(0.0, 1.0 - self.surveyable_coverage())

    @property
    def holiday_bound(self) -> float:
        """The stated bound on :attr:`holiday_share` (0..1): ``1 - target_coverage``."""
        return 1.0 - self.target_coverage

    @property
    def complete(self) -> bool:
        """Every line done, or the holidays below the stated bound (:attr:`holiday_share` at
        most :attr:`holiday_bound`); nothing else is complete (:attr:`settled`). Judged by the
        tracks, a line its owner is still on holds it back: its unsailed end is no holiday yet."""
        if all(ln.state == "done" for ln in self.book.values()):
            return True
        if not self.by_data and any(ln.state == "running" for ln in self.book.values()):
            return False
        return self.holiday_share <= self.holiday_bound + 1e-12

    @property
    def settled(self) -> bool:
        """Complete, or no line being sailed and nothing a boat can reach left to sail
        (holidays inside the margin kept from the shore and exclusion zones stay holidays, in the
        report; the unsailed end of a line its owner is still on is no holiday yet): nothing more
        is allocated."""
        if self.complete:
            return True
        sailing = any(ln.state == "running" for ln in self.book.values()) or (
            self.by_data and any(ln.state == "running" for ln in self.infill.values())
        )
        return not sailing and self.remaining() is None

    def completion(self) -> str:
        """Whether the survey is complete, and why, in words: ``complete: every line done``,
        ``complete: 13 of 15 lines done, holidays 0.42 % of the surveyable cells, below the
        1 % bound``, or ``not complete: ...`` with ``above the 1 % bound`` and whether
        anything a boat can reach is left to sail."""
        c, n = self.counts(), len(self.book)
        if c["done"] == n:
            return "complete: every line done"
        share, bound = self.holiday_share, self.holiday_bound
        of = "of the surveyable cells" if self.by_data else "of the area"
        words = f"{c['done']} of {n} lines done, holidays {100 * share:.2f} % {of}"
        if self.complete:
            return f"complete: {words}, below the {100 * bound:g} % bound"
        left = "nothing a boat can reach is left to sail" if self.settled else "work left to sail"
        return f"not complete: {words}, above the {100 * bound:g} % bound; {left}"

    def progress(self, vid: int) -> float | None:
        """Boat ``vid``'s share of its work done (0..1): the covered metres of the lines it
        holds or has done (a done line counts whole, an infill line when done) over their metres;
        None when it has none. Measured over the work, so a new route over the same lines leaves
        it where it was; a boat whose lines went to others holds only what it did (1.0): the demo
        keeps a dropped boat's progress as it was at its drop."""
        done = total = 0.0
        for ln in (*self.book.values(), *self.infill.values()):
            if ln.vessel != vid:
                continue
            length = float(np.hypot(*(ln.xy_m[1] - ln.xy_m[0])))
            total += length
            if ln.state == "done":
                done += length
            elif ln.line_id in self.book:
                done += min(max(ln.covered, 0.0), 1.0) * length
        return done / total if total > 0 else None

    def holidays(self, min_m2: float = 25.0) -> list[Polygon]:
        """Uncovered parts of the area larger than ``min_m2`` (with the grid deciding: its
        holidays, groups of area cells without compliant data)."""
        if self.by_data:
            assert self.grid is not None
            # a 4-connected group of cells is one polygon
            return [
                h.polygon
                for h in self.grid.holidays()
                if h.area_m2 > min_m2 and isinstance(h.polygon, Polygon)
            ]
        gap = self.area.difference(self.footprint)
        return [
            g for g in getattr(gap, "geoms", [gap]) if isinstance(g, Polygon) and g.area > min_m2
        ]


__all__ = [
    "DONE_HOLIDAY_FRACTION",
    "LINE_STATES",
    "MAX_TRACK_POINTS",
    "TRACK_STEP_M",
    "Assignment",
    "Line",
    "SurveyBook",
]
