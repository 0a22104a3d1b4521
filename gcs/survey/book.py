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
  is still sailing its route: its cells are still on their way over the radio, and its owner may yet
  pass them), grouped 8-connected; each group gets lines along the survey's heading with nadir over
  it (:func:`planner.survey_area.holiday_lines`), clipped to the sailable water. A group of fewer
  than :data:`~gcs.survey.infill.MIN_INFILL_CELLS` cells is *too small* (a lone cell a flag or a
  thin swath edge left: sailing for it costs two turns and rarely mends it); one that yields no
  sailable line is *unreachable*; a cell infilled in :data:`MAX_INFILL_TRIES` rounds and still not
  compliant (the radio lost its summaries each time, or its data stay inconsistent) is *abandoned*.
  All three are counted in :attr:`infill_stats` (as of the last plan) and stay holidays in the
  report; none is sailed for (the first two are judged again at each plan: a holiday grows, or
  merges).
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

**Shoals** (:mod:`gcs.survey.shoals`, with :attr:`SurveyBook.min_depth_m` set): the grid's cells
too shallow for the boats, grown by a clearance, are land to every plan. What is left is cut at
them (each piece a line ``<id>/<k>``, pieces too short or out of every boat's reach dropped and
noticed, ``book.guard``), and transits keep to the water less that land. :meth:`replan` plans
one boat's own work again round them (the keel watch held it ahead of one): the lines it holds
that are not done (untouched ones whole, else their holidays) and its running infill lines
(given again as new ones), the other boats' routes and lines untouched.

**Where it lives.** This module is the book's decisions: allocation and reallocation, which
holidays are infilled, progress and the completion rule. What was sailed (tracks, footprint,
grid, the lines' states and the coverage figures) is kept by its collaborator
:class:`~gcs.survey.coverage.SurveyCoverage` (``SurveyBook.cover``), which the book feeds and
reads through :meth:`~SurveyBook.observe`, :meth:`~SurveyBook.update` and the like; the infill's
geometry (holiday cells to sailable lines) is the pure functions of :mod:`gcs.survey.infill`.
``Line``, ``LINE_STATES`` and the track constants are re-exported here.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping

import numpy as np
import shapely
import shapely.ops
from shapely.geometry import Polygon

from planner.limits import VehicleLimits
from planner.survey_alloc import SurveyPlan
from planner.survey_area import MIN_LINE_M, Region, SurveyLines, run_out_m

from ..errors import SurveyError
from .coverage import (
    DONE_HOLIDAY_FRACTION,
    LINE_STATES,
    MAX_TRACK_POINTS,
    TRACK_STEP_M,
    Line,
    SurveyCoverage,
)
from .grid import GridLayers, LiveGrid
from .infill import (
    MIN_REQUEUE_M,
    REQUEUE_EXTEND_M,
    holiday_rows,
    merge_close,
    sailable_spans,
)
from .plan_job import Assignment, PlanJob, start_fleet
from .s44 import s44_order
from .shoals import ShoalGuard, Shoals

#: Sub-lines re-queued keep this clearance from the shore and exclusion zones (half the planner's
#: default: what the first plan's lines may reach), m.
SAILABLE_CLEARANCE_M = 2.0
#: The clearance from the shore the planner's transits keep (planner.survey_alloc.allocate), m.
TRANSIT_CLEARANCE_M = 2.0
#: A cell infilled this many times and still without compliant data is abandoned (counted).
MAX_INFILL_TRIES = 3
#: One round of infill gives a boat at most this many lines (largest holidays first): the rest
#: waits for the next round, when the grid has what these lines mapped.
MAX_INFILL_LINES_PER_BOAT = 4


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
        min_depth_m: float | None = None,
    ) -> None:
        if not survey_id or len(survey_id) > 64 or any(c in survey_id for c in "/*$?#"):
            raise SurveyError(f"survey id {survey_id!r}: 1..64 characters, none of '/*$?#'")
        self.survey_id = survey_id
        self.area = area
        self.water = water
        self.lines = lines
        self.limits = limits
        self.book = {lid: Line(lid, lines.xy_m[i].copy()) for i, lid in enumerate(lines.ids)}
        self._sailable = water.buffer(-(run_out_m(limits) + SAILABLE_CLEARANCE_M * 0.5))
        self.boats: set[int] = set()  # the boats that have lines now
        self.reallocations = 0
        self.order = s44_order(order).name
        if not (isinstance(target_coverage, (int, float)) and 0.0 < float(target_coverage) <= 1.0):
            raise SurveyError(f"survey target_coverage = {target_coverage!r}: expected (0, 1]")
        self.target_coverage = float(target_coverage)
        #: Where infill lines may run: their run-outs stay inside the water the planner transits
        #: in (its clearance and 0.5 m more), so a route over them can always be planned.
        self._infill_water = water.buffer(-(run_out_m(limits) + TRANSIT_CLEARANCE_M + 0.5))
        #: What was sailed: tracks, footprint, grid and the lines' states (where a sounder on the
        #: sailable water reaches: half a swath beyond where infill may run).
        self.cover = SurveyCoverage(
            area,
            self._infill_water.buffer(0.5 * lines.swath_m).intersection(area),
            lines,
            self.book,
            self.order,
        )
        #: Where the planner's transits may start: the water less its clearance (2 m) and 1 m.
        self._transit_water = water.buffer(-(TRANSIT_CLEARANCE_M + 1.0))
        #: Infill lines given (ids ``i001``...): owner, order, state ``running`` or ``done``.
        self.infill: dict[str, Line] = {}
        self.infill_stats: dict[str, float] = dict.fromkeys(
            ("rounds", "lines", "too_small", "too_small_cells", "unreachable"), 0
        )
        self.infill_stats.update(length_m=0.0, unreachable_cells=0, abandoned_cells=0)
        #: Cell ``(i, j)`` → the rounds of infill given over it.
        self.infill_tries: dict[tuple[int, int], int] = {}
        self._planned: dict[str, tuple[np.ndarray, np.ndarray]] = {}  # plan id -> its cells
        #: The boats' under-keel limit (m; None: no shoal kept clear): the grid's cells shallower
        #: (and a margin) are land to every plan (:mod:`gcs.survey.shoals`).
        self.min_depth_m = min_depth_m
        self.guard = ShoalGuard(survey_id)  # what it knows of them, what they cut off
        #: Counts the changes a plan depends on (lines done, owners booked, boats given): a plan
        #: asked at one generation is booked only at the same (:mod:`gcs.survey.plan_job`).
        self.generation = 0

    # ------------------------------------------------------------- what was sailed
    # SurveyCoverage keeps it (gcs.survey.coverage); the book reads and feeds it through these.
    @property
    def tracks(self) -> dict[int, list[tuple[float, float]]]:
        """Each boat's decimated fused track (local ENU, m)."""
        return self.cover.tracks

    @property
    def position(self) -> dict[int, tuple[float, float]]:
        """Each boat's last fused position (local ENU, m)."""
        return self.cover.position

    @property
    def footprint(self) -> Region | Polygon:
        """The tracks' swath footprint (local ENU, m), turns excluded."""
        return self.cover.footprint

    @property
    def stats(self) -> dict[str, int]:
        """Positions and cells taken and refused, updates."""
        return self.cover.stats

    @property
    def grid(self) -> LiveGrid | None:
        """The live bathymetry grid, made on the first soundings (their lattice's cell size)."""
        return self.cover.grid

    @grid.setter
    def grid(self, grid: LiveGrid | None) -> None:
        self.cover.grid = grid

    @property
    def by_data(self) -> bool:
        """Whether the grid decides coverage: it has data and the order asks for full coverage."""
        return self.cover.by_data

    def observe(self, vid: int, x_m: float, y_m: float) -> None:
        """A fused position of boat ``vid`` (local ENU, m): :meth:`SurveyCoverage.observe`."""
        self.cover.observe(vid, x_m, y_m)

    def add_soundings(self, report, horizontal_sigma_m: float) -> int:
        """A vessel's cell summaries for the grid: :meth:`SurveyCoverage.add_soundings`."""
        return self.cover.add_soundings(report, horizontal_sigma_m)

    def update(self) -> list[str]:
        """The footprint and the lines' states from what is new (:meth:`SurveyCoverage.update`);
        the ids of the lines that changed (a change is a new :attr:`generation`)."""
        changed = self.cover.update()
        if changed:
            self.generation += 1
        return changed

    def coverage(self) -> float:
        """Covered share of the area (0..1): :meth:`SurveyCoverage.coverage`."""
        return self.cover.coverage()

    def surveyable(self, lay: GridLayers) -> np.ndarray:
        """The surveyable cells over the grid's ``lay``: :meth:`SurveyCoverage.surveyable`."""
        return self.cover.surveyable(lay)

    def surveyable_coverage(self) -> float:
        """Compliant share of the surveyable cells: :meth:`SurveyCoverage.surveyable_coverage`."""
        return self.cover.surveyable_coverage()

    def holidays(self, min_m2: float = 25.0) -> list[Polygon]:
        """Uncovered parts of the area larger than ``min_m2``: :meth:`SurveyCoverage.holidays`."""
        return self.cover.holidays(min_m2)

    # ------------------------------------------------------------- shoals
    def shoals(self) -> Shoals:
        """The grid's cells too shallow for :attr:`min_depth_m` (:class:`ShoalGuard`)."""
        return self.guard.shoals(self.grid, self.min_depth_m)

    def safe_water(self) -> Region | Polygon:
        """The water less the shoals' land: where every plan's transits keep to."""
        return self.guard.safe_water(self.water, self.grid, self.min_depth_m)

    def _cut(self, left: SurveyLines | None, starts=None) -> SurveyLines | None:
        """``left`` cut at the shoals (:meth:`ShoalGuard.cut`) for boats at ``starts`` (m)."""
        if starts is None:
            starts = [self.position[v] for v in sorted(self.boats) if v in self.position]
        return self.guard.cut(
            left, self.grid, self.min_depth_m, self.water, run_out_m(self.limits), starts
        )

    # ------------------------------------------------------------- allocation
    def remaining(self) -> SurveyLines | None:
        """What is left to sail: pending lines whole, the holidays of partial ones as sub-lines
        (ids ``<line>/<k>``); with the grid deciding, infill over the holidays instead
        (:meth:`plan_infill`, ids ``h<k>``); None when nothing is left. Cut at the shoals
        (:meth:`_cut`)."""
        if self.by_data:
            return self._remaining_by_data()
        return self._cut(self._remaining_by_track())

    def _remaining_by_track(self, vessel: int | None = None) -> SurveyLines | None:
        ids, xy, rows = [], [], []
        for i, lid in enumerate(self.lines.ids):
            ln = self.book[lid]
            if ln.state == "done" or (vessel is not None and ln.vessel != vessel):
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
                for p0, p1 in sailable_spans(a + s0 * u, a + s1 * u, self._sailable):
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
        part = self._cut(self.lines.subset(whole)) if whole else None
        if part is None or infill is None:
            return part or infill
        return SurveyLines(
            part.ids + infill.ids,
            np.concatenate([part.xy_m.reshape(-1, 2, 2), infill.xy_m]),
            np.concatenate([part.row, infill.row]),
            self.lines.swath_m,
            self.lines.spacing_m,
            self.lines.heading_rad,
        )

    # ------------------------------------------------------------- infill
    def _held(self, busy: set[int], skip: Collection[str] = ()) -> Region | Polygon:
        """Where cells are held (module docstring): the cells of the lines (not done) and infill
        lines (running) of the ``busy`` boats, and of the lines ``skip``."""
        parts = [
            self.cover.cells[self.cover.index[lid]]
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
        rows_of, counts = holiday_rows(bad, lay, self.lines, self._infill_water)
        gap = 2.0 * run_out_m(self.limits)
        ids: list[str] = []
        xy: list[np.ndarray] = []
        planned: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for p0, p1, ci, cj in merge_close(rows_of, self.lines, gap, self._infill_water):
            lid = f"h{len(ids) + 1}"
            ids.append(lid)
            xy.append(np.stack([p0, p1]))
            planned[lid] = (ci, cj)
        self.infill_stats.update(counts, abandoned_cells=abandoned)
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
        sl = self._cut(
            SurveyLines(
                tuple(ids),
                a,
                across,
                self.lines.swath_m,
                self.lines.spacing_m,
                self.lines.heading_rad,
            )
        )
        if sl is not None:  # a cut infill line's pieces infill its cells
            self._planned = {lid: planned[lid.split("/")[0]] for lid in sl.ids}
        return sl

    def allocate_infill(
        self, boats: Mapping[int, tuple[float, ...]], busy: set[int]
    ) -> list[Assignment]:
        """Give infill over the holidays nobody holds to the idle ``boats`` (vessel id →
        position, as :meth:`allocate`), by makespan among them only: the ``busy`` boats' routes
        and the cells they hold are left alone; the boats given nothing are not in the result
        (:meth:`infill_job`, run, :meth:`apply_infill`).

        Raises
        ------
        SurveyError
            The planner cannot plan the routes (its message).
        """
        job = self.infill_job(boats, busy)
        return self.apply_infill(job, job.run())

    def infill_job(self, boats: Mapping[int, tuple[float, ...]], busy: set[int]) -> PlanJob:
        """The plan :meth:`allocate_infill` asks for (:mod:`gcs.survey.plan_job`); the idle
        boats' infill lines are behind them from now on."""
        if not boats:
            return self._nothing("infill", boats)
        for ln in self.infill.values():  # what the idle boats sailed is behind them
            if ln.vessel in boats:
                ln.state = "done"
        left = self.plan_infill(set(busy) - set(boats), cap=MAX_INFILL_LINES_PER_BOAT * len(boats))
        if left is None:
            return self._nothing("infill", boats)
        return self._route_job(left, boats, "infill", busy)

    def apply_infill(self, job: PlanJob, plan: SurveyPlan | None) -> list[Assignment]:
        """Book the infill ``plan`` made of ``job`` (None: nothing); its assignments."""
        if plan is None:
            return []
        self._planned = dict(job.planned)
        out = self._book_plan(plan)
        self.infill_stats["rounds"] += 1
        self.boats |= {a.vessel for a in out}
        return out

    def _route_job(
        self,
        left: SurveyLines,
        boats: Mapping[int, tuple[float, ...]],
        kind: str = "allocate",
        busy: Collection[int] = (),
    ) -> PlanJob:
        """The job that allocates ``left`` to ``boats``, nothing of the book changed (its lines
        None: nothing of it these boats can reach round the shoals). A boat outside the water the
        planner transits in (at the end of a line by the shore, in its run-out, by a shoal)
        starts from the nearest point inside it: it goes there first. Transits keep to the
        water less the shoals' land (:meth:`safe_water`)."""
        sea = self.safe_water()
        # (as _transit_water: the planner's clearance and 1 m, here from the shoals too)
        start_water = self._transit_water if sea is self.water else sea.buffer(-3.0)
        fleet = start_fleet(boats, start_water, self.limits)
        if sea is not self.water:
            left = self._cut(left, [b.xy_m for b in fleet])  # None: nothing reachable
        head = (self.survey_id, kind, self.generation, left, fleet, sea)
        return PlanJob(*head, dict(boats), frozenset(busy), dict(self._planned))

    def _nothing(self, kind: str, boats: Mapping[int, tuple[float, ...]]) -> PlanJob:  # -> None
        return PlanJob(self.survey_id, kind, self.generation, None, boats=dict(boats))

    def _book_plan(self, plan: SurveyPlan) -> list[Assignment]:
        """The planner's ``plan`` of ``left`` into the book: owners, and infill ids (``h<k>``)
        as infill lines of the book (``i<n>``), each of their cells counted once more tried."""
        left = plan.lines  # what was planned: less what the shoals cut off
        self.generation += 1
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

    def allocate(self, boats: Mapping[int, tuple[float, ...]]) -> list[Assignment]:
        """Give what is left to ``boats`` (vessel id → ``(x_m, y_m)`` or
        ``(x_m, y_m, heading_rad)``, local ENU), balancing makespan; a boat already on a line, its
        way, carries on along it. :meth:`allocate_job`, run, then :meth:`apply_allocate`.

        Raises
        ------
        SurveyError
            No boat, or the planner cannot plan the routes (its message).
        """
        job = self.allocate_job(boats)
        return self.apply_allocate(job, job.run())  # raises before any change

    def allocate_job(self, boats: Mapping[int, tuple[float, ...]]) -> PlanJob:
        """The plan :meth:`allocate` asks for (:mod:`gcs.survey.plan_job`); nothing changed.

        Raises
        ------
        SurveyError
            No boat.
        """
        if not boats:
            raise SurveyError(f"survey {self.survey_id}: no boat to sail what is left")
        left = self.remaining()
        if left is None:
            return self._nothing("allocate", boats)
        return self._route_job(left, boats)

    def apply_allocate(self, job: PlanJob, plan: SurveyPlan | None) -> list[Assignment]:
        """Book the ``plan`` made of ``job`` (None: nothing left to sail); its assignments."""
        boats = job.boats
        for ln in self.book.values():
            if ln.state != "done":
                ln.vessel, ln.order = None, -1
        for ln in self.infill.values():  # replanned: what was given is behind, or in `left`
            ln.state = "done"
        self.boats = set(boats)
        self.generation += 1
        if plan is None:
            return []
        out = self._book_plan(plan)
        # with the grid deciding, a boat given nothing now stays: it is asked for infill when
        # the busy boats free the cells they hold
        self.boats = set(boats) if self.by_data else {a.vessel for a in out}
        return out

    def replan(self, vid: int, position: tuple[float, ...]) -> list[Assignment]:
        """Boat ``vid``'s own work left, planned again from ``position`` (as :meth:`allocate`'s)
        round the shoals known now (module docstring); [] when nothing it can reach is left.

        Raises
        ------
        SurveyError
            The planner cannot plan the route (its message); nothing of the book changed.
        """
        own = self._remaining_by_track(vessel=vid) or self.lines.subset([])
        fill = sorted(
            (ln for ln in self.infill.values() if ln.vessel == vid and ln.state == "running"),
            key=lambda ln: ln.order,
        )
        h, sp = self.lines.heading_rad, self.lines.spacing_m
        a = np.asarray([ln.xy_m for ln in fill], float).reshape(-1, 2, 2)
        across = np.round((a.mean(axis=1) @ np.array([-math.sin(h), math.cos(h)])) / sp)
        ids = own.ids + tuple(f"f{k + 1}" for k in range(len(fill)))
        xy, rows = np.concatenate([own.xy_m, a]), np.concatenate([own.row, across])
        both = SurveyLines(ids, xy, rows, self.lines.swath_m, sp, h) if ids else None
        left = self._cut(both, [tuple(position[:2])])
        plan = None if left is None else self._route_job(left, {vid: position}).run()
        if plan is None:
            return []
        for ln in fill:  # given again below as what is left of them
            ln.state = "done"
        no_cells = (np.empty(0, np.int64), np.empty(0, np.int64))  # no new try of their cells
        self._planned = {lid: no_cells for lid in plan.lines.ids if lid.startswith("f")}
        return self._book_plan(plan)

    def lines_of(self, vid: int) -> list[str]:
        """Line ids (not done) that boat ``vid`` holds, in its order."""
        mine = [ln for ln in self.book.values() if ln.vessel == vid and ln.state != "done"]
        ids = [ln.line_id for ln in sorted(mine, key=lambda ln: ln.order)]
        fill = [ln for ln in self.infill.values() if ln.vessel == vid and ln.state == "running"]
        return ids + [ln.line_id for ln in sorted(fill, key=lambda ln: ln.order)]

    # ------------------------------------------------------------- figures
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


__all__ = [
    "DONE_HOLIDAY_FRACTION",
    "LINE_STATES",
    "MAX_TRACK_POINTS",
    "TRACK_STEP_M",
    "Assignment",
    "Line",
    "SurveyBook",
    "SurveyCoverage",
]
