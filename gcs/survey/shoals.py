"""Known shoals as land for the survey's plans: the grid's too-shallow cells, kept clear (sans-IO).

Under-keel safety (:mod:`gcs.survey.keel`) holds a boat whose water is too shallow; this module
keeps the *plans* out of such water in the first place. From the survey's live grid
(:class:`~gcs.survey.grid.LiveGrid`, read only):

- **Shallow cells.** A cell whose shallowest believable sounding (``LiveGrid.shallowest_at``: its
  ``min_m``, a flier not believed, the keel watch's reading) is shallower than the boats'
  ``min_depth_m`` plus :data:`DEPTH_MARGIN_M` (0.5 m: the order-1a TVU at 10 m is 0.52 m, and the
  shallowest sounding of a cell need not be its least depth). With the margin, a plan never goes
  where the keel watch would hold (it holds below ``min_depth_m`` itself).
- **Land.** Each shallow cell's square grown by half its diagonal (:func:`land_margin_m`: the
  shoal's least depth may lie at the cell's edge, and the shoal goes on past it into cells whose
  mean is deeper), as one region (:attr:`Shoals.land`). The book subtracts it from the water the
  planner transits in, so transits go round (the planner's own 2 m clearance, its turns checked
  inside); every point of a planned route is then at least :func:`clearance_m` (half a diagonal
  and :data:`TRANSIT_CLEARANCE_M`) from every shallow cell's square.
- **Cut lines.** A line (or infill line, or re-queued stretch) is cut where it, or the run-out
  sailed straight on past its end, comes within ``TRANSIT_CLEARANCE_M + 0.5`` m of the land
  (:attr:`Shoals.zone`): :func:`cut_segment` keeps the stretches whose run-outs stay clear,
  each planned as a line of its own (ids ``<line>/<k>``). A piece shorter than ``min_m`` is
  dropped, and so is one in water no boat can reach (a part of the transit water, cut off by
  shoals, with no boat in it): both are reported as a :class:`ShoalNotice` (``short`` or
  ``unreachable``, naming the line, where and how much), never dropped silently.

Functions of arrays and shapely regions in local ENU (m); no state but the frozen
:class:`Shoals`, no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import Polygon

from planner.survey_area import Region, SurveyLines

#: A cell is shallow when its shallowest believable sounding is less than ``min_depth_m`` plus
#: this, m.
DEPTH_MARGIN_M = 0.5
#: The clearance the planner's transits keep from land (``planner.survey_alloc.allocate``), m.
TRANSIT_CLEARANCE_M = 2.0
#: Slack of the planner's fence (``planner.survey_route.FENCE_SLACK_M``), m.
FENCE_SLACK_M = 0.05


def land_margin_m(cell_m: float) -> float:
    """How far beyond a shallow cell's square its land reaches: half the cell's diagonal, m."""
    return 0.5 * math.sqrt(2.0) * cell_m


def clearance_m(cell_m: float) -> float:
    """What a planned route keeps from every shallow cell's square, m: :func:`land_margin_m`
    and the planner's transit clearance, less its fence slack (5.49 m at 5 m cells)."""
    return land_margin_m(cell_m) + TRANSIT_CLEARANCE_M - FENCE_SLACK_M


@dataclass(frozen=True)
class ShoalNotice:
    """Work a shoal cut off: ``what`` is ``short`` (the piece between a shoal and the shore or
    another shoal is shorter than a line can be) or ``unreachable`` (no boat's water reaches
    it); the line (or infill line) id, where (the dropped stretch's middle, local ENU m), its
    length (m), and the least depth (m) of the nearest shallow cell at ``shoal_xy_m``."""

    survey_id: str
    what: str
    line_id: str
    xy_m: tuple[float, float]
    length_m: float
    depth_m: float
    shoal_xy_m: tuple[float, float]

    def text(self) -> str:
        why = (
            "too short to sail between the shoal and what bounds it"
            if self.what == "short"
            else "in water no boat can reach round the shoal"
        )
        return (
            f"survey {self.survey_id}: {self.length_m:.0f} m of line {self.line_id} at "
            f"x {self.xy_m[0]:.0f} m, y {self.xy_m[1]:.0f} m not planned: {why} "
            f"({self.depth_m:.2f} m at x {self.shoal_xy_m[0]:.0f} m, y {self.shoal_xy_m[1]:.0f} m)"
        )


@dataclass(frozen=True)
class Shoals:
    """The survey's known shallow cells (module docstring) for one ``limit_m``: cells ``i``,
    ``j`` (the grid's lattice of ``cell_m``) and their shallowest depths (m); :attr:`land` the
    region plans treat as land, :attr:`zone` where a line or its run-out may not go."""

    cell_m: float
    limit_m: float
    i: np.ndarray
    j: np.ndarray
    depth_m: np.ndarray
    land: Region | Polygon
    zone: Region | Polygon

    @property
    def empty(self) -> bool:
        return len(self.i) == 0

    def squares(self) -> Region | Polygon:
        """The shallow cells' squares (local ENU, m)."""
        c = self.cell_m
        if self.empty:
            return Polygon()
        return shapely.union_all(
            shapely.box(self.i * c, self.j * c, (self.i + 1) * c, (self.j + 1) * c)
        )

    def nearest(self, xy: np.ndarray) -> tuple[float, tuple[float, float]]:
        """The depth (m) and centre (local ENU, m) of the shallow cell nearest ``xy``."""
        c = self.cell_m
        cx, cy = (self.i + 0.5) * c, (self.j + 0.5) * c
        k = int(np.argmin(np.hypot(cx - xy[0], cy - xy[1])))
        return float(self.depth_m[k]), (float(cx[k]), float(cy[k]))


NO_SHOALS_ARRAYS = (np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0))
#: No shoal known (no grid, or no limit).
NO_SHOALS = Shoals(1.0, math.inf, *NO_SHOALS_ARRAYS, Polygon(), Polygon())


def find_shoals(grid, min_depth_m: float, margin_m: float = DEPTH_MARGIN_M) -> Shoals:
    """The cells of ``grid`` (a LiveGrid: every tile with data, the area's margin too) whose
    shallowest believable sounding is under ``min_depth_m + margin_m``, as :class:`Shoals`."""
    limit = float(min_depth_m) + float(margin_m)
    tiles = grid.tiles()
    c = float(grid.cell_m)
    if not tiles:
        return Shoals(c, limit, *NO_SHOALS_ARRAYS, Polygon(), Polygon())
    t = np.asarray(tiles, np.int64)
    k = np.arange(32 * 32)
    i = (t[:, 0:1] * 32 + (k % 32)[None, :]).ravel()
    j = (t[:, 1:2] * 32 + (k // 32)[None, :]).ravel()
    d = np.asarray(grid.shallowest_at(i, j), float)
    sel = np.isfinite(d) & (d < limit)
    i, j, d = i[sel], j[sel], d[sel]
    if not len(i):
        return Shoals(c, limit, *NO_SHOALS_ARRAYS, Polygon(), Polygon())
    squares = shapely.union_all(shapely.box(i * c, j * c, (i + 1) * c, (j + 1) * c))
    # grown a little more than the margin and simplified by less: the land still covers it all
    land = squares.buffer(land_margin_m(c) + 0.3, quad_segs=4).simplify(0.25)
    zone = land.buffer(TRANSIT_CLEARANCE_M + 0.5, quad_segs=4)
    return Shoals(c, limit, i, j, d, land, zone)


def cut_segment(
    p0: np.ndarray, p1: np.ndarray, zone: Region | Polygon, run_out_m: float
) -> list[tuple[np.ndarray, np.ndarray]]:
    """The stretches of the line ``p0``-``p1`` (local ENU, m) that can be sailed clear of
    ``zone``: each stretch, and the ``run_out_m`` sailed straight on past either of its ends,
    outside ``zone``; oriented as the line. The whole line when nothing of it (or of its
    run-outs) touches ``zone``; [] when nothing is left."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    length = float(np.hypot(*(p1 - p0)))
    if length <= 0 or zone.is_empty:
        return [(p0, p1)]
    u = (p1 - p0) / length
    hit = zone.intersection(shapely.LineString([p0 - run_out_m * u, p1 + run_out_m * u]))
    spans = []
    for g in getattr(hit, "geoms", [hit]):
        if g.is_empty:
            continue
        s = (np.asarray(g.coords, float) - p0) @ u
        spans.append((float(s.min()), float(s.max())))
    if not spans:
        return [(p0, p1)]
    spans.sort()
    out = []
    lo = -math.inf
    for f0, f1 in [*spans, (math.inf, math.inf)]:
        s0 = 0.0 if lo == -math.inf else max(0.0, lo + run_out_m + 1e-3)
        # 1 mm short of the zone: a piece cut again is whole (its run-outs do not touch it)
        s1 = length if f0 == math.inf else min(length, f0 - run_out_m - 1e-3)
        if s1 > s0 + 1e-6:
            out.append((p0 + s0 * u, p0 + s1 * u))
        lo = max(lo, f1)
    return out


@dataclass(frozen=True)
class Cut:
    """Lines cut at the shoals: what is left (None: nothing), and the notices of what was not
    planned."""

    lines: SurveyLines | None
    notices: tuple[ShoalNotice, ...]
    cut: int  # lines cut in two or more, or shortened


def cut_lines(
    survey_id: str,
    lines: SurveyLines,
    shoals: Shoals,
    run_out_m: float,
    min_m: float,
    reach: Region | Polygon | None = None,
    starts: Sequence[tuple[float, float]] = (),
) -> Cut:
    """``lines`` cut at ``shoals`` (:func:`cut_segment` against :attr:`Shoals.zone`); a line cut
    or shortened becomes its pieces ``<id>/<k>`` (a line untouched keeps its id). Pieces
    shorter than ``min_m`` are dropped, and with ``reach`` (the water the transits keep to) and
    ``starts`` (where the boats are), so are pieces in a part of ``reach`` with none of the
    ``starts``: both reported."""
    if not len(lines):
        return Cut(None, (), 0)
    if shoals.empty:  # no shoal: the plans as they were
        return Cut(lines, (), 0)
    parts = (
        list(getattr(reach, "geoms", [reach])) if reach is not None and not reach.is_empty else []
    )
    home = None
    if parts and starts:
        pts = shapely.points(np.asarray(starts, float))
        home = [bool(shapely.intersects(p.buffer(1.0), pts).any()) for p in parts]
    ids: list[str] = []
    xy: list[np.ndarray] = []
    rows: list[float] = []
    notices: list[ShoalNotice] = []
    n_cut = 0
    for k, lid in enumerate(lines.ids):
        a, b = lines.xy_m[k]
        pieces = cut_segment(a, b, shoals.zone, run_out_m)
        whole = len(pieces) == 1 and bool(np.allclose(np.stack(pieces[0]), lines.xy_m[k]))
        n_cut += not whole
        kept = 0
        for p0, p1 in pieces:
            what = None
            if not whole and float(np.hypot(*(p1 - p0))) < min_m:
                what = "short"
            elif home is not None:
                mid = shapely.Point(0.5 * (p0 + p1))
                where = [q for q, part in enumerate(parts) if part.distance(mid) < 1.0]
                if where and not any(home[q] for q in where):
                    what = "unreachable"
            if what is not None:
                notices.append(_notice(survey_id, what, lid, p0, p1, shoals))
                continue
            kept += 1
            ids.append(lid if whole else f"{lid}/{kept}")
            xy.append(np.stack([p0, p1]))
            rows.append(float(lines.row[k]))
        # the stretch in the zone itself is no notice: the shoal is there, and its cells, out
        # of every route's reach, stay the book's holidays (counted unreachable by the infill)
    if not ids:
        return Cut(None, tuple(notices), n_cut)
    return Cut(
        SurveyLines(
            tuple(ids),
            np.asarray(xy, float).reshape(-1, 2, 2),
            np.asarray(rows, float),
            lines.swath_m,
            lines.spacing_m,
            lines.heading_rad,
        ),
        tuple(notices),
        n_cut,
    )


class ShoalGuard:
    """A survey's shoals as its plans see them: the :class:`Shoals` of its grid and limit
    (computed again when the grid has merged more or the limit changed), the water less their
    land, and the work they cut off (:meth:`cut`), each line's notice once (:attr:`notices`,
    taken by :meth:`take_notices`) and counted in :attr:`stats`."""

    def __init__(self, survey_id: str) -> None:
        self.survey_id = survey_id
        self._memo: tuple[tuple, Shoals] | None = None
        self._safe: tuple[tuple, Region | Polygon] | None = None
        self.notices: list[ShoalNotice] = []
        self._noticed: set[tuple[str, str]] = set()
        self.stats = {"cells": 0, "lines_cut": 0, "short": 0, "unreachable": 0}

    def shoals(self, grid, min_depth_m: float | None) -> Shoals:
        """The shallow cells of ``grid`` (a LiveGrid or None) for ``min_depth_m`` (None: none)."""
        if grid is None or min_depth_m is None:
            return NO_SHOALS
        key = (grid.stats["merged"], float(min_depth_m))
        if self._memo is None or self._memo[0] != key:
            self._memo = (key, find_shoals(grid, min_depth_m))
            self.stats["cells"] = len(self._memo[1].i)
        return self._memo[1]

    def safe_water(self, water: Region, grid, min_depth_m: float | None) -> Region | Polygon:
        """``water`` less the land of the shoals (``water`` itself when there is none)."""
        sh = self.shoals(grid, min_depth_m)
        if sh.empty:
            return water
        assert self._memo is not None
        key = (self._memo[0], id(water))
        if self._safe is None or self._safe[0] != key:
            self._safe = (key, water.difference(sh.land))
        return self._safe[1]

    def cut(
        self,
        left: SurveyLines | None,
        grid,
        min_depth_m: float | None,
        water: Region,
        run_out_m: float,
        starts: Sequence[tuple[float, float]],
    ) -> SurveyLines | None:
        """``left`` cut at the shoals (:func:`cut_lines`: pieces too short, or in water no boat
        at ``starts`` reaches within the transit clearance, dropped and noticed)."""
        sh = self.shoals(grid, min_depth_m)
        if left is None or sh.empty:
            return left
        sea = self.safe_water(water, grid, min_depth_m)
        from .infill import MIN_REQUEUE_M

        reach = sea.buffer(-TRANSIT_CLEARANCE_M)
        out = cut_lines(self.survey_id, left, sh, run_out_m, MIN_REQUEUE_M, reach, starts)
        self.stats["lines_cut"] = max(self.stats["lines_cut"], out.cut)
        for n in out.notices:
            if (n.what, n.line_id) not in self._noticed:
                self._noticed.add((n.what, n.line_id))
                self.stats[n.what] += 1
                self.notices.append(n)
        return out.lines

    def take_notices(self) -> list[ShoalNotice]:
        out, self.notices = self.notices, []
        return out


def _notice(survey_id: str, what: str, lid: str, p0, p1, shoals: Shoals) -> ShoalNotice:
    mid = 0.5 * (np.asarray(p0) + np.asarray(p1))
    depth, at = shoals.nearest(mid) if not shoals.empty else (math.nan, (math.nan, math.nan))
    return ShoalNotice(
        survey_id,
        what,
        lid,
        (round(float(mid[0]), 1), round(float(mid[1]), 1)),
        round(float(np.hypot(*(np.asarray(p1) - np.asarray(p0)))), 1),
        depth,
        at,
    )


__all__ = [
    "DEPTH_MARGIN_M",
    "NO_SHOALS",
    "Cut",
    "ShoalGuard",
    "ShoalNotice",
    "Shoals",
    "clearance_m",
    "cut_lines",
    "cut_segment",
    "find_shoals",
    "land_margin_m",
]
