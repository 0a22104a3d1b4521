"""What a survey's boats have covered: tracks, swath footprint, grid, each line's state.

:class:`~gcs.survey.book.SurveyBook` decides who sails what; this module keeps what has been
sailed, as h11 keeps a connection's state apart from its events. :class:`SurveyCoverage` takes
the fused positions (:meth:`~SurveyCoverage.observe`, decimated to a point every
:data:`TRACK_STEP_M`, at most :data:`MAX_TRACK_POINTS` a boat) and the boats' cell summaries
(:meth:`~SurveyCoverage.add_soundings`, into a :class:`~gcs.survey.grid.LiveGrid`), and on
:meth:`~SurveyCoverage.update` turns them into the swath footprint and every :class:`Line`'s state
(``pending``, ``running``, ``partial``, ``done``: :data:`LINE_STATES`, the rule in the book's
docstring), by the tracks or, when the grid decides (:attr:`~SurveyCoverage.by_data`), by the
grid's compliant cells. It also gives the figures read from those: the area's coverage, the
surveyable cells' share, the holidays.

The seam: this side writes a line's ``state``, ``covered``, ``holidays_m`` and ``cross_track``
from what was sailed; the book's side (allocation, infill, progress and the completion rule)
writes its ``vessel`` and ``order`` and reads the rest. Both hold the same ``Line`` objects (the
book's ``book`` dict). No I/O and no clock: the caller feeds positions and says when to update.
Import these names from :mod:`gcs.survey.book` or the package as before; they are re-exported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry import Polygon

from planner.survey_area import Region, SurveyLines
from planner.survey_cover import cross_track_stats, line_cells, line_coverage, swath_footprint

from ..errors import GridError
from .grid import LiveGrid

LINE_STATES = ("pending", "running", "partial", "done")
#: Track decimation: a point is kept once the boat is this far from the last kept one, m.
TRACK_STEP_M = 1.0
#: Bound on each boat's stored track (a 400 km survey line budget at 1 m steps).
MAX_TRACK_POINTS = 400_000
#: A line is done when its holidays add up to less than this fraction of its cell.
DONE_HOLIDAY_FRACTION = 0.005
#: A fused track maps while it turns less than this, 1/m (a 100 m radius): looser than the plan's
#: threshold, since 0.3 m of position noise over the 10 m chords reads as ~0.004 1/m of curvature.
TRACK_MAX_CURVATURE_1PM = 0.01
#: Track points kept before the new ones when the footprint is extended (the curvature estimate
#: looks 10 m back), so a straight run crossing two updates maps without a seam.
CONTEXT_POINTS = 16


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


class SurveyCoverage:
    """What the tracks and soundings of one survey have covered (see the module docstring).

    Parameters
    ----------
    area : shapely Polygon or MultiPolygon, local ENU (m)
    reach : shapely Polygon or MultiPolygon, local ENU (m)
        Where a sounder on the sailable water reaches (the surveyable cells' centres lie in it).
    lines : SurveyLines
    book : dict of str to Line
        The survey's lines by id, shared with the book: states written here, owners there.
    order : str
        The S-44 order's name, for the grid made on the first soundings.
    """

    def __init__(
        self, area: Region, reach: Region, lines: SurveyLines, book: dict[str, Line], order: str
    ) -> None:
        self.area = area
        self.lines = lines
        self.book = book
        self.order = order
        #: Each line's cell (the band ``spacing_m`` wide around it, in the area), by line index.
        self.cells = line_cells(lines, area)
        #: Line id -> its index in ``lines``.
        self.index = lines.index()
        self.tracks: dict[int, list[tuple[float, float]]] = {}
        self._fresh: dict[
            int, int
        ] = {}  # vessel -> index of its first point not yet in the footprint
        self.footprint: Region | Polygon = Polygon()
        self.position: dict[int, tuple[float, float]] = {}
        self.stats = {"positions": 0, "refused_positions": 0, "updates": 0, "refused_cells": 0}
        #: The live bathymetry grid, made on the first soundings (their lattice's cell size).
        self.grid: LiveGrid | None = None
        self._grid_cells: list[tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None
        self._reach = reach
        self._surveyable: np.ndarray | None = None  # over the grid's layers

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
            for (a, b), cell in zip(self.lines.xy_m, self.cells):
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
                cell = self.cells[i]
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
                hits = shapely.intersects(np.array(self.cells, dtype=object), new)
                touched = set(np.flatnonzero(hits).tolist())
        if by_data:
            return self._states_from_grid()
        for lid, ln in self.book.items():  # running follows the boats even without new coverage
            if ln.state != "done" and ln.vessel is not None and ln.vessel in self.position:
                touched.add(self.index[lid])
        changed = []
        if touched:
            idx = sorted(touched)
            for i, cov in zip(
                idx, line_coverage(self.lines, self.cells, self.footprint, indices=idx)
            ):
                lid = self.lines.ids[i]
                ln = self.book[lid]
                before = (ln.state, round(ln.covered, 4))
                self._set_state(i, ln, cov)
                if (ln.state, round(ln.covered, 4)) != before:
                    changed.append(lid)
        return changed

    def _set_state(self, i: int, ln: Line, cov) -> None:
        cell = self.cells[i]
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

    def surveyable(self, lay) -> np.ndarray:
        """The surveyable cells (:mod:`gcs.survey.book`'s docstring) over the grid's ``lay``
        (GridLayers)."""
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
    "Line",
    "SurveyCoverage",
]
