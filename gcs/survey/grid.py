"""The survey's live bathymetry grid: the boats' cell summaries merged, judged to S-44 (sans-IO).

:class:`LiveGrid` holds one survey's cells on the lattice of :mod:`dialect.soundings` (local ENU,
cell ``(i, j)`` the square east ``[i·c, (i+1)·c)``, north ``[j·c, (j+1)·c)``). Its state is sums,
so that merging a summary, two boats or two GCS processes is addition (in any order, the same
grid). For each summary ``k`` of a cell, with weight ``w_k = 1/σ_k²`` (inverse variance):

    W = Σ w_k     S1 = Σ w_k d_k     S2 = Σ w_k d_k²     WW = Σ w_k²     SH = Σ w_k σh_k²
    n = number of summaries     hits = Σ hits_k     min = min min_k     max = max max_k

What they say is :mod:`gcs.survey.judge`'s: depth ``S1/W``, its σ with a random-effects
(DerSimonian–Laird) between-summary variance pooled over each tile's consistent cells, the
inconsistent and flier flags, S-44 compliance; ``u95 = 1.96 σ``. THU (95 %) ``= 2.45 · √(SH/W)``:
the 2-D 95 % factor (√χ²₂(0.95) = 2.448) times the weight-averaged fused horizontal σ of the
vessels when they sent the cell (the ``horizontal_sigma_m`` of each
:class:`gcs.core.model.Soundings`). The cell's half size is not added: the cell is the grid's
resolution, which S-44 judges by coverage and feature detection, not its position uncertainty
(added, no cell over 4 m could ever meet Special's 2 m).

Storage is sparse: tiles of :data:`TILE_CELLS` × :data:`TILE_CELLS` cells (``ti = floor(i/32)``),
each a row of 1024 in preallocated numpy arrays (a slot), made on a tile's first data. Cells
outside the area's bounding box grown by ``margin_m`` are refused and counted, so memory is
bounded by the area. :meth:`LiveGrid.add` only queues a report's cells (O(1) a report);
:meth:`LiveGrid.flush` merges every queued summary at once, vectorised (``np.add.at`` on the flat
slot arrays), recomputes the layers of the tiles it touched and their neighbours, and returns the
tiles whose published values changed. Every reader flushes first.

Coverage and holidays come from the compliant cells, not the tracks: the area's cells are those
whose centre lies inside the area (its holes, islands and exclusion zones, excluded); the
compliant share is compliant cells over area cells; a holiday is a 4-connected group of area
cells that are empty or not compliant, as a polygon in local ENU (m).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from operator import attrgetter

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import MultiPolygon, Polygon

from dialect.soundings import CELL_INDEX_MAX, CellSummary
from planner.survey_area import Region

from ..errors import GridError, GridRecordError
from . import grid_record
from .grid_record import RECORD_SCHEMA
from .judge import (
    FLAG_FLIER,
    FLAG_INCONSISTENT,
    FLAG_NONE,
    FLIER_MIN_NEIGHBOURS,
    INCONSISTENT_K,
    MAX_HOLIDAY_POLYGONS,
    MIN_HITS,
    Z95_1D,
    Z95_2D,
    Holiday,
    depth_sigma,
    holidays_of,
    judge,
)
from .s44 import S44Order, s44_order

#: Cells a tile side (a tile is 32 × 32 cells; ``ti = floor(i / 32)``).
TILE_CELLS = 32
_SHIFT = 5  # log2(TILE_CELLS)
_TILE_N = TILE_CELLS * TILE_CELLS
#: Cells are taken this far outside the area's bounding box, m (a boat's swath beyond its edge).
AREA_MARGIN_M = 50.0
#: Largest area the grid holds, in cells of its lattice (100 km² at 5 m cells).
MAX_AREA_CELLS = 4_000_000
#: Summaries queued before :meth:`LiveGrid.add` flushes by itself (bounds the queue).
MAX_QUEUED = 1_000_000
#: A summary's accepted ranges: depth m (positive down), σ m, horizontal σ m.
DEPTH_RANGE_M = (-20.0, 12_000.0)
MAX_SIGMA_M = 100.0
MAX_HSIGMA_M = 1_000.0
_FIELDS = attrgetter("i", "j", "depth_m", "sigma_m", "hits", "min_m", "max_m")


@dataclass(frozen=True)
class GridLayers:
    """The grid as dense arrays over cells ``i0 .. i0+nx-1``, ``j0 .. j0+ny-1``: row ``r`` is
    ``j = j0 + r`` (north up the rows), column ``c`` is ``i = i0 + c``. NaN (floats) or 0 (hits)
    where a cell has no data."""

    i0: int
    j0: int
    cell_m: float
    depth_m: NDArray[np.float64]
    u95_m: NDArray[np.float64]
    thu95_m: NDArray[np.float64]
    hits: NDArray[np.int64]
    min_m: NDArray[np.float64]
    max_m: NDArray[np.float64]
    ok: NDArray[np.bool_]
    flag: NDArray[np.int8]
    in_area: NDArray[np.bool_]

    def x_m(self) -> NDArray[np.float64]:
        """East of each column's cell centre, m."""
        return (self.i0 + np.arange(self.depth_m.shape[1]) + 0.5) * self.cell_m

    def y_m(self) -> NDArray[np.float64]:
        """North of each row's cell centre, m."""
        return (self.j0 + np.arange(self.depth_m.shape[0]) + 0.5) * self.cell_m


@dataclass
class _Slots:
    """Per-tile arrays, one row of 1024 cells a tile (flat index ``k = j_local·32 + i_local``)."""

    cap: int
    w: NDArray[np.float64] = field(init=False)
    s1: NDArray[np.float64] = field(init=False)
    s2: NDArray[np.float64] = field(init=False)
    sh: NDArray[np.float64] = field(init=False)
    ww: NDArray[np.float64] = field(init=False)
    n: NDArray[np.int32] = field(init=False)
    hits: NDArray[np.int64] = field(init=False)
    mn: NDArray[np.float64] = field(init=False)
    mx: NDArray[np.float64] = field(init=False)
    depth: NDArray[np.float64] = field(init=False)
    u95: NDArray[np.float64] = field(init=False)
    thu: NDArray[np.float64] = field(init=False)
    ok: NDArray[np.bool_] = field(init=False)
    flag: NDArray[np.int8] = field(init=False)
    area: NDArray[np.bool_] = field(init=False)
    unsent: NDArray[np.bool_] = field(init=False)

    _SPEC = (
        ("w", np.float64, 0.0),
        ("s1", np.float64, 0.0),
        ("s2", np.float64, 0.0),
        ("sh", np.float64, 0.0),
        ("ww", np.float64, 0.0),
        ("n", np.int32, 0),
        ("hits", np.int64, 0),
        ("mn", np.float64, np.inf),
        ("mx", np.float64, -np.inf),
        ("depth", np.float64, np.nan),
        ("u95", np.float64, np.nan),
        ("thu", np.float64, np.nan),
        ("ok", np.bool_, False),
        ("flag", np.int8, 0),
        ("area", np.bool_, False),
        ("unsent", np.bool_, False),
    )

    def __post_init__(self) -> None:
        for name, dtype, fill in self._SPEC:
            setattr(self, name, np.full((self.cap, _TILE_N), fill, dtype))

    def grow(self, cap: int) -> None:
        for name, dtype, fill in self._SPEC:
            old = getattr(self, name)
            new = np.full((cap, _TILE_N), fill, dtype)
            new[: self.cap] = old
            setattr(self, name, new)
        self.cap = cap


class LiveGrid:
    """One survey's live grid (see the module docstring).

    Parameters
    ----------
    cell_m : float
        The lattice's cell size, m (the boats' :attr:`DepthReport.cell_m`).
    order : str
        The S-44 order cells are judged against (``exclusive``, ``special``, ``1a``, ``1b``, ``2``).
    area : shapely Polygon or MultiPolygon
        The survey area, local ENU (m); holes (islands, exclusion zones) are not area.
    margin_m : float
        Cells are taken this far outside the area's bounding box, m.
    """

    def __init__(
        self, cell_m: float, order: str | S44Order, area: Region, margin_m: float = AREA_MARGIN_M
    ) -> None:
        if not (
            isinstance(cell_m, (int, float)) and math.isfinite(cell_m) and 0.1 <= cell_m <= 1e3
        ):
            raise GridError(f"grid cell_m = {cell_m!r}: expected 0.1..1000 m")
        if not (isinstance(area, (Polygon, MultiPolygon)) and area.is_valid and area.area > 0):
            raise GridError("grid area: expected a valid Polygon or MultiPolygon of positive area")
        if not (math.isfinite(margin_m) and 0 <= margin_m <= 10_000):
            raise GridError(f"grid margin_m = {margin_m!r}: expected 0..10000 m")
        self.cell_m = float(cell_m)
        self.order = s44_order(order)
        self.area = area
        c = self.cell_m
        x0, y0, x1, y1 = area.bounds
        # the area's own cells (centre inside), and the accepted box (area bounds + margin)
        self._ai0, self._aj0 = math.floor(x0 / c), math.floor(y0 / c)
        nx = max(1, math.ceil(x1 / c) - self._ai0)  # a cell starting at the edge is outside
        ny = max(1, math.ceil(y1 / c) - self._aj0)
        if nx * ny > MAX_AREA_CELLS:
            raise GridError(
                f"grid area: {nx} x {ny} cells of {c:g} m = {nx * ny}: at most {MAX_AREA_CELLS}"
            )
        xs = (self._ai0 + np.arange(nx) + 0.5) * c
        ys = (self._aj0 + np.arange(ny) + 0.5) * c
        gx, gy = np.meshgrid(xs, ys)
        self._area_mask: NDArray[np.bool_] = shapely.contains_xy(area, gx, gy)
        self.area_cells = int(self._area_mask.sum())
        m = math.ceil(margin_m / c)
        lo_i, lo_j = self._ai0 - m, self._aj0 - m
        hi_i, hi_j = self._ai0 + nx - 1 + m, self._aj0 + ny - 1 + m
        self._box = (
            max(lo_i, -CELL_INDEX_MAX - 1),
            max(lo_j, -CELL_INDEX_MAX - 1),
            min(hi_i, CELL_INDEX_MAX),
            min(hi_j, CELL_INDEX_MAX),
        )
        self._ti0, self._tj0 = self._box[0] >> _SHIFT, self._box[1] >> _SHIFT
        self._nti = (self._box[2] >> _SHIFT) - self._ti0 + 1
        self._ntj = (self._box[3] >> _SHIFT) - self._tj0 + 1
        self._slot_of = np.full(self._nti * self._ntj, -1, np.int64)  # dense tile -> slot
        self._tiles: list[tuple[int, int]] = []  # slot -> (ti, tj)
        self._s = _Slots(8)
        self._queue: list[tuple[tuple[CellSummary, ...], float]] = []
        self._queued = 0
        self._holidays: list[Holiday] | None = None
        self.stats = {
            "merged": 0,
            "refused_outside": 0,
            "refused_invalid": 0,
            "refused_lattice": 0,
        }

    # ------------------------------------------------------------- input
    def add(
        self,
        cells: Iterable[CellSummary],
        horizontal_sigma_m: float = 0.0,
        cell_m: float | None = None,
    ) -> int:
        """Queue one report's cell summaries, sent when the vessel's fused horizontal 1σ was
        ``horizontal_sigma_m`` (m); ``cell_m`` is the lattice the boat gridded with (a report of
        another lattice is refused and counted). Returns how many were queued; :meth:`flush`
        merges them."""
        cells = tuple(cells)
        if cell_m is not None and not (
            isinstance(cell_m, (int, float)) and abs(cell_m - self.cell_m) <= 1e-6 * self.cell_m
        ):
            self.stats["refused_lattice"] += len(cells)
            return 0
        hs = float(horizontal_sigma_m)
        if not (math.isfinite(hs) and 0.0 <= hs <= MAX_HSIGMA_M):
            self.stats["refused_invalid"] += len(cells)
            return 0
        self._queue.append((cells, hs))
        self._queued += len(cells)
        if self._queued >= MAX_QUEUED:
            self.flush()
        return len(cells)

    def flush(self) -> set[tuple[int, int]]:
        """Merge every queued summary; the tiles ``(ti, tj)`` whose cells' published values
        (depth, u95, hits, min, max, ok, flag) changed."""
        if not self._queue:
            return set()
        queue, self._queue, self._queued = self._queue, [], 0
        rows = [_FIELDS(c) for cells, _ in queue for c in cells]
        if not rows:
            return set()
        a = np.array(rows, dtype=float)
        hs = np.repeat([h for _, h in queue], [len(cells) for cells, _ in queue])
        return self.merge_arrays(
            a[:, 0].astype(np.int64),
            a[:, 1].astype(np.int64),
            a[:, 2],
            a[:, 3],
            a[:, 4].astype(np.int64),
            a[:, 5],
            a[:, 6],
            hs,
        )

    def merge_arrays(
        self,
        i: NDArray[np.int64],
        j: NDArray[np.int64],
        depth_m: NDArray[np.float64],
        sigma_m: NDArray[np.float64],
        hits: NDArray[np.int64],
        min_m: NDArray[np.float64],
        max_m: NDArray[np.float64],
        hsigma_m: NDArray[np.float64],
    ) -> set[tuple[int, int]]:
        """Merge summaries given as arrays (shape (K,) each; units as :class:`CellSummary`);
        the tiles whose published values changed."""
        valid = (
            np.isfinite(depth_m)
            & (depth_m >= DEPTH_RANGE_M[0])
            & (depth_m <= DEPTH_RANGE_M[1])
            & np.isfinite(sigma_m)
            & (sigma_m > 0)
            & (sigma_m <= MAX_SIGMA_M)
            & (hits >= 1)
            & np.isfinite(min_m)
            & np.isfinite(max_m)
            & (min_m <= max_m)
            & np.isfinite(hsigma_m)
            & (hsigma_m >= 0)
        )
        b = self._box
        inside = (i >= b[0]) & (i <= b[2]) & (j >= b[1]) & (j <= b[3])
        self.stats["refused_invalid"] += int((~valid).sum())
        self.stats["refused_outside"] += int((valid & ~inside).sum())
        keep = valid & inside
        if not keep.all():
            i, j, depth_m, sigma_m = i[keep], j[keep], depth_m[keep], sigma_m[keep]
            hits, min_m, max_m, hsigma_m = hits[keep], min_m[keep], max_m[keep], hsigma_m[keep]
        if not len(i):
            return set()
        self.stats["merged"] += len(i)
        tcode = ((i >> _SHIFT) - self._ti0) * self._ntj + ((j >> _SHIFT) - self._tj0)
        slot = self._slot_of[tcode]
        if (slot < 0).any():
            for t in np.unique(tcode[slot < 0]).tolist():
                self._new_slot(int(t))
            slot = self._slot_of[tcode]
        g = slot * _TILE_N + (j & (TILE_CELLS - 1)) * TILE_CELLS + (i & (TILE_CELLS - 1))
        s = self._s
        w = 1.0 / (sigma_m * sigma_m)
        np.add.at(s.w.reshape(-1), g, w)
        np.add.at(s.s1.reshape(-1), g, w * depth_m)
        np.add.at(s.s2.reshape(-1), g, w * depth_m * depth_m)
        np.add.at(s.sh.reshape(-1), g, w * hsigma_m * hsigma_m)
        np.add.at(s.ww.reshape(-1), g, w * w)
        np.add.at(s.n.reshape(-1), g, 1)
        np.add.at(s.hits.reshape(-1), g, hits)
        np.minimum.at(s.mn.reshape(-1), g, min_m)
        np.maximum.at(s.mx.reshape(-1), g, max_m)
        s.unsent.reshape(-1)[g] = True  # their hits, min or max moved, if not their depth
        self._holidays = None
        return self._derive(set(np.unique(slot).tolist()))

    def _new_slot(self, tcode: int) -> int:
        k = len(self._tiles)
        if k >= self._s.cap:
            self._s.grow(2 * self._s.cap)
        ti, tj = tcode // self._ntj + self._ti0, tcode % self._ntj + self._tj0
        self._slot_of[tcode] = k
        self._tiles.append((ti, tj))
        # which of the tile's cells are area cells (the dense area mask, clipped to the tile)
        ii = ti * TILE_CELLS + np.arange(TILE_CELLS) - self._ai0
        jj = tj * TILE_CELLS + np.arange(TILE_CELLS) - self._aj0
        ny, nx = self._area_mask.shape
        okj, oki = (jj >= 0) & (jj < ny), (ii >= 0) & (ii < nx)
        block = np.zeros((TILE_CELLS, TILE_CELLS), bool)
        block[np.ix_(okj, oki)] = self._area_mask[np.ix_(jj[okj], ii[oki])]
        self._s.area[k] = block.reshape(-1)
        return k

    # ------------------------------------------------------------- layers
    def _derive(self, slots: set[int]) -> set[tuple[int, int]]:
        """Recompute the layers of ``slots`` and of their neighbours (the flier test looks one
        cell across a tile's edge); mark the cells whose values changed as unsent."""
        todo = set(slots)
        for k in slots:
            ti, tj = self._tiles[k]
            for di in (-1, 0, 1):
                for dj in (-1, 0, 1):
                    nb = self._slot(ti + di, tj + dj)
                    if nb >= 0:
                        todo.add(nb)
        idx = np.fromiter(sorted(todo), np.int64)
        s = self._s
        W, n = s.w[idx], s.n[idx]
        has = n > 0
        depth, sigma, red, _ = depth_sigma(W, s.s1[idx], s.s2[idx], s.ww[idx], n)
        u95 = np.where(has, Z95_1D * sigma, np.nan)
        with np.errstate(divide="ignore", invalid="ignore"):
            thu = np.where(has, Z95_2D * np.sqrt(s.sh[idx] / W), np.nan)
        neighbours = self._neighbour_range(idx, depth)
        flag, ok = judge(depth, u95, thu, s.hits[idx], n, red, neighbours, self.order)
        changed = has & (
            _differs(depth, s.depth[idx])
            | _differs(u95, s.u95[idx])
            | (ok != s.ok[idx])
            | (flag != s.flag[idx])
        )
        s.depth[idx], s.u95[idx], s.thu[idx], s.ok[idx], s.flag[idx] = depth, u95, thu, ok, flag
        s.unsent[idx] |= changed
        changed |= s.unsent[idx]  # the merged cells were marked by the merge (hits, min, max)
        return {self._tiles[k] for k, row in zip(idx.tolist(), changed) if row.any()}

    def _slot(self, ti: int, tj: int) -> int:
        a, b = ti - self._ti0, tj - self._tj0
        if 0 <= a < self._nti and 0 <= b < self._ntj:
            return int(self._slot_of[a * self._ntj + b])
        return -1

    def _neighbour_range(
        self, idx: NDArray[np.int64], depth: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
        """Min, max and count of the 8 neighbours' depths of every cell of slots ``idx``."""
        m = len(idx)
        pad = np.full((m, TILE_CELLS + 2, TILE_CELLS + 2), np.nan)
        pad[:, 1:-1, 1:-1] = depth.reshape(m, TILE_CELLS, TILE_CELLS)
        row_of = {int(k): r for r, k in enumerate(idx.tolist())}
        for r, k in enumerate(idx.tolist()):
            ti, tj = self._tiles[k]
            for di in (-1, 0, 1):
                for dj in (-1, 0, 1):
                    if di == dj == 0:
                        continue
                    nb = self._slot(ti + di, tj + dj)
                    if nb < 0:
                        continue
                    src = (depth[row_of[nb]] if nb in row_of else self._s.depth[nb]).reshape(
                        TILE_CELLS, TILE_CELLS
                    )  # [j_local, i_local]
                    ys = slice(1, -1) if dj == 0 else (slice(0, 1) if dj < 0 else slice(-1, None))
                    xs = slice(1, -1) if di == 0 else (slice(0, 1) if di < 0 else slice(-1, None))
                    sy = slice(None) if dj == 0 else (slice(-1, None) if dj < 0 else slice(0, 1))
                    sx = slice(None) if di == 0 else (slice(-1, None) if di < 0 else slice(0, 1))
                    pad[r, ys, xs] = src[sy, sx]
        views = np.stack(
            [
                pad[:, 1 + dy : 1 + dy + TILE_CELLS, 1 + dx : 1 + dx + TILE_CELLS]
                for dy in (-1, 0, 1)
                for dx in (-1, 0, 1)
                if dx or dy
            ]
        ).reshape(8, m, _TILE_N)
        count = np.isfinite(views).sum(axis=0)
        with np.errstate(all="ignore"):
            lo = np.where(count > 0, np.fmin.reduce(views, axis=0), np.nan)
            hi = np.where(count > 0, np.fmax.reduce(views, axis=0), np.nan)
        return lo, hi, count

    # ------------------------------------------------------------- readers
    def tiles(self) -> list[tuple[int, int]]:
        """Every tile ``(ti, tj)`` with data."""
        self.flush()
        return list(self._tiles)

    def tile_cells(self, ti: int, tj: int, only_unsent: bool = False) -> dict[str, NDArray]:
        """The cells with data of tile ``(ti, tj)`` (all, or those changed since
        :meth:`mark_sent`): ``k`` (``j_local·32 + i_local``), ``depth_m``, ``u95_m``, ``hits``,
        ``min_m``, ``max_m``, ``ok``, ``flag``."""
        self.flush()
        k = self._slot(ti, tj)
        if k < 0:
            return {"k": np.empty(0, np.int64)}
        s = self._s
        sel = (s.n[k] > 0) & (s.unsent[k] if only_unsent else True)
        cells = np.flatnonzero(sel)
        return {
            "k": cells,
            "depth_m": s.depth[k, cells],
            "u95_m": s.u95[k, cells],
            "hits": s.hits[k, cells],
            "min_m": s.mn[k, cells],
            "max_m": s.mx[k, cells],
            "ok": s.ok[k, cells],
            "flag": s.flag[k, cells],
        }

    def unsent_tiles(self) -> list[tuple[int, int]]:
        """Tiles with cells changed since they were last marked sent."""
        self.flush()
        n = len(self._tiles)
        rows = np.flatnonzero(self._s.unsent[:n].any(axis=1))
        return [self._tiles[k] for k in rows.tolist()]

    def mark_sent(self, ti: int, tj: int) -> None:
        k = self._slot(ti, tj)
        if k >= 0:
            self._s.unsent[k] = False

    def _where(
        self, i: NDArray[np.int64], j: NDArray[np.int64]
    ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.bool_]]:
        """Each cell's tile slot and index in it, and whether its tile exists."""
        self.flush()
        i, j = np.asarray(i, np.int64), np.asarray(j, np.int64)
        a, b = (i >> _SHIFT) - self._ti0, (j >> _SHIFT) - self._tj0
        inside = (a >= 0) & (a < self._nti) & (b >= 0) & (b < self._ntj)
        slot = np.full(i.shape, -1, np.int64)
        slot[inside] = self._slot_of[a[inside] * self._ntj + b[inside]]
        k = (j & (TILE_CELLS - 1)) * TILE_CELLS + (i & (TILE_CELLS - 1))
        return slot, k, slot >= 0

    def ok_at(self, i: NDArray[np.int64], j: NDArray[np.int64]) -> NDArray[np.bool_]:
        """Whether cells ``(i, j)`` (arrays) are compliant (False where no data or outside)."""
        slot, k, has = self._where(i, j)
        out = np.zeros(slot.shape, bool)
        out[has] = self._s.ok[slot[has], k[has]]
        return out

    def shallowest_at(self, i: NDArray[np.int64], j: NDArray[np.int64]) -> NDArray[np.float64]:
        """Each cell's shallowest believed sounding (m; NaN where no data, outside, or the cell is
        flagged a flier): what under-keel safety reads (:mod:`gcs.survey.keel`)."""
        slot, k, has = self._where(i, j)
        out = np.full(slot.shape, np.nan)
        sl, kk = slot[has], k[has]
        mn = self._s.mn[sl, kk]
        good = (self._s.n[sl, kk] > 0) & (self._s.flag[sl, kk] != 1) & np.isfinite(mn)
        out[np.flatnonzero(has)[good]] = mn[good]
        return out

    @property
    def with_data(self) -> int:
        """Area cells with data."""
        self.flush()
        n = len(self._tiles)
        return int(((self._s.n[:n] > 0) & self._s.area[:n]).sum())

    @property
    def compliant(self) -> int:
        """Area cells compliant with the order."""
        self.flush()
        n = len(self._tiles)
        return int((self._s.ok[:n] & self._s.area[:n]).sum())

    def compliant_share(self) -> float:
        """Compliant area cells over the area's cells (0..1)."""
        return self.compliant / self.area_cells if self.area_cells else 0.0

    def layers(self) -> GridLayers:
        """The grid over the area's cells as dense arrays (see :class:`GridLayers`)."""
        self.flush()
        ny, nx = self._area_mask.shape
        shape = (ny, nx)
        out = {
            "depth": np.full(shape, np.nan),
            "u95": np.full(shape, np.nan),
            "thu": np.full(shape, np.nan),
            "hits": np.zeros(shape, np.int64),
            "mn": np.full(shape, np.nan),
            "mx": np.full(shape, np.nan),
            "ok": np.zeros(shape, bool),
            "flag": np.zeros(shape, np.int8),
        }
        s = self._s
        for k, (ti, tj) in enumerate(self._tiles):
            jj = tj * TILE_CELLS + np.arange(TILE_CELLS) - self._aj0
            ii = ti * TILE_CELLS + np.arange(TILE_CELLS) - self._ai0
            okj, oki = (jj >= 0) & (jj < ny), (ii >= 0) & (ii < nx)
            if not (okj.any() and oki.any()):
                continue
            has = (s.n[k] > 0).reshape(TILE_CELLS, TILE_CELLS)[np.ix_(okj, oki)]
            dst = np.ix_(jj[okj], ii[oki])
            for name, src in (
                ("depth", s.depth),
                ("u95", s.u95),
                ("thu", s.thu),
                ("hits", s.hits),
                ("mn", s.mn),
                ("mx", s.mx),
                ("ok", s.ok),
                ("flag", s.flag),
            ):
                block = src[k].reshape(TILE_CELLS, TILE_CELLS)[np.ix_(okj, oki)]
                target = out[name][dst]
                target[has] = block[has]
                out[name][dst] = target
        return GridLayers(
            self._ai0,
            self._aj0,
            self.cell_m,
            out["depth"],
            out["u95"],
            out["thu"],
            out["hits"],
            out["mn"],
            out["mx"],
            out["ok"],
            out["flag"],
            self._area_mask.copy(),
        )

    def holidays(self) -> list[Holiday]:
        """The area's holidays: 4-connected groups of area cells empty or not compliant, the
        largest first; the :data:`MAX_HOLIDAY_POLYGONS` largest with their outline."""
        self.flush()
        if self._holidays is not None:
            return self._holidays
        lay = self.layers()
        out = holidays_of(lay.in_area & ~lay.ok, lay.i0, lay.j0, self.cell_m, MAX_HOLIDAY_POLYGONS)
        self._holidays = out
        return out

    def least_depth(self) -> tuple[float, tuple[float, float]] | None:
        """The shallowest unflagged area cell's depth (m) and centre (local ENU, m), or None."""
        lay = self.layers()
        d = np.where(lay.in_area & (lay.flag == FLAG_NONE), lay.depth_m, np.nan)
        if not np.isfinite(d).any():
            return None
        r, col = np.unravel_index(int(np.nanargmin(d)), d.shape)
        return float(d[r, col]), (
            (lay.i0 + int(col) + 0.5) * self.cell_m,
            (lay.j0 + int(r) + 0.5) * self.cell_m,
        )

    def depth_range(self) -> tuple[float, float] | None:
        """Shallowest and deepest area cell depth, m, or None without data."""
        lay = self.layers()
        d = np.where(lay.in_area, lay.depth_m, np.nan)
        if not np.isfinite(d).any():
            return None
        return float(np.nanmin(d)), float(np.nanmax(d))

    # ------------------------------------------------------------- durability
    def to_record(self) -> dict:
        """The grid's sums as a compact record (:mod:`gcs.survey.grid_record`), so a restored
        grid goes on merging exactly."""
        self.flush()
        n = len(self._tiles)
        s = self._s
        has = s.n[:n] > 0
        slot, k = np.nonzero(has)
        tiles = np.asarray(self._tiles, np.int64).reshape(-1, 2)
        rec = np.zeros(len(slot), grid_record.RECORD_DTYPE)
        if len(slot):
            rec["i"] = tiles[slot, 0] * TILE_CELLS + (k & (TILE_CELLS - 1))
            rec["j"] = tiles[slot, 1] * TILE_CELLS + (k >> _SHIFT)
        for name in grid_record.SUMS:
            rec[name] = getattr(s, name)[:n][has]
        return grid_record.pack(self.cell_m, self.order.name, rec, self.stats)

    @classmethod
    def from_record(cls, doc: object, area: Region, where: str = "grid") -> LiveGrid:
        """A grid from :meth:`to_record`'s record, every field checked; raises
        :class:`~gcs.errors.GridRecordError` naming ``where`` and the field."""
        cell_m, order, rec = grid_record.unpack(doc, MAX_AREA_CELLS, where)
        try:
            grid = cls(cell_m, order, area)  # type: ignore[arg-type]
        except GridError as exc:
            raise GridRecordError(f"{where}: {exc}") from None
        b = grid._box
        i, j = rec["i"].astype(np.int64), rec["j"].astype(np.int64)
        if not ((i >= b[0]) & (i <= b[2]) & (j >= b[1]) & (j <= b[3])).all():
            raise GridRecordError(f"{where}: data: a cell out of the area")
        if len(rec):
            tcode = ((i >> _SHIFT) - grid._ti0) * grid._ntj + ((j >> _SHIFT) - grid._tj0)
            for t in np.unique(tcode).tolist():
                grid._new_slot(int(t))
            g = grid._slot_of[tcode] * _TILE_N + (j & 31) * TILE_CELLS + (i & 31)
            for name in grid_record.SUMS:
                getattr(grid._s, name).reshape(-1)[g] = rec[name]
            grid._derive(set(range(len(grid._tiles))))
        assert isinstance(doc, dict)  # unpack checked it
        grid.stats = grid_record.stats_of(doc, grid.stats)
        return grid


def _differs(new: NDArray[np.float64], old: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Where two layers differ at the payloads' cm (NaN equal to NaN)."""
    out: NDArray[np.bool_] = (np.round(new, 2) != np.round(old, 2)) & ~(
        np.isnan(new) & np.isnan(old)
    )
    return out


__all__ = [
    "FLAG_FLIER",
    "FLAG_INCONSISTENT",
    "FLAG_NONE",
    "FLIER_MIN_NEIGHBOURS",
    "INCONSISTENT_K",
    "MAX_HOLIDAY_POLYGONS",
    "MIN_HITS",
    "RECORD_SCHEMA",
    "TILE_CELLS",
    "GridLayers",
    "Holiday",
    "LiveGrid",
]
