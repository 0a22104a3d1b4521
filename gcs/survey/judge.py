"""What a live-grid cell's sums say: its depth and σ, its flags, its S-44 verdict (pure numpy).

:class:`gcs.survey.grid.LiveGrid` keeps per cell the sums of its summaries ``k`` (weights
``w_k = 1/σ_k²``): ``W = Σw``, ``S1 = Σw·d``, ``S2 = Σw·d²``, ``WW = Σw²``, the count ``n``; this
module turns them into the published layers, for a block of tiles at a time (arrays of shape
``(tiles, cells)``), so the merge stays addition and the judgement stays in one place.

*Depth* ``d = S1/W``, the inverse-variance weighted mean (the fixed-effect estimate: the
summaries are honest, so their own weights are the efficient ones).

*Its σ: a random-effects variance between summaries.* Two summaries of one cell can disagree by
more than their σ say: a pass's error that no sounding of it averages away (a tide or sound-speed
error, a boat's position bias on a slope). With ``τ²`` that between-summary variance, each
summary's error variance is ``σ_k² + τ²`` and the weighted mean's is exactly

    var(d) = Σ w_k² (σ_k² + τ²) / W² = 1/W + τ² · WW / W²

(the fixed-effect weights kept, so the sums still add). ``τ²`` is DerSimonian–Laird's moment
estimate, ``τ² = max(0, (Q − (n − 1)) / (W − WW/W))`` with ``Q = S2 − S1²/W = Σ w_k (d_k − d)²``,
**pooled over the consistent cells of a tile** (ΣQ, Σ(n − 1), Σ(W − WW/W)): one cell's two
summaries give it one degree of freedom, whose truncated estimate would widen a cell of two
honest, agreeing summaries by 40 % on average (the Birge ratio ``max(1, Q/(n − 1))`` this
replaced did the same: 0.77 RMS error over RMS σ on twice-sounded cells of
``tests/simulator/test_honest_sigma.py``'s run, 1.05 with ``τ² = 0``). A tile of honest
summaries pools to ``τ² ≈ 0``: the σ of one over √2 for two that agree. A cell of one summary
has no spread to be widened by; its σ is the boat's (measured honest: RMS error/σ 1.00 on them).

An **inconsistent** cell (flag 2: ``n ≥ 2`` and ``Q/(n − 1) > K²``, :data:`INCONSISTENT_K` = 3;
for two summaries, their difference beyond 3 σ of the difference) is left out of its tile's pool
(a flier must not widen its neighbours) and takes its own DerSimonian–Laird ``τ²``: two
summaries that disagree by Δ get σ = Δ/2. ``u95 = 1.96 σ``.

**Flier** (flag 1): fewer than :data:`MIN_HITS` soundings, at least
:data:`FLIER_MIN_NEIGHBOURS` neighbours (of its 8) with data, and its depth outside their range
``[min, max]`` by more than the order's TVU at its depth plus its own u95: a spike, not a slope
(a plane slope always lies inside its neighbours' range). A cell of :data:`MIN_HITS` or more
soundings the boat accepted (its gridder already rejected fliers among them) is never a flier
here: a shoal's crest is shallower than all of its neighbours, and it is the least depth a chart
exists to show (shoal-biased, as hydrographic practice is). Inconsistent wins over flier.

**Compliant** (``ok``): ``u95 ≤ TVU(d)``, ``THU ≤ THU_max(d)`` (:mod:`gcs.survey.s44`),
``hits ≥`` :data:`MIN_HITS` (NOAA's Hydrographic Surveys Specifications: 5 soundings a node of a
complete-coverage grid) and no flag.

**Holidays** (:func:`holidays_of`): 4-connected groups of area cells that are empty or not
compliant, the largest first, each with its outline as a polygon in local ENU (m).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import MultiPolygon, Polygon

from .s44 import S44Order, thu_m, tvu_m

#: Soundings a cell needs to be compliant (NOAA HSSD: 5 a node for complete coverage).
MIN_HITS = 5
#: Summaries that scatter beyond this many σ flag their cell ``inconsistent``.
INCONSISTENT_K = 3.0
#: A cell is judged a flier against its neighbours only with at least this many of them.
FLIER_MIN_NEIGHBOURS = 3
#: Flags of a cell.
FLAG_NONE, FLAG_FLIER, FLAG_INCONSISTENT = 0, 1, 2
#: The 95 % factors: 1-D (depth) and 2-D (horizontal, √χ²₂(0.95)).
Z95_1D, Z95_2D = 1.96, 2.448
#: Holidays described as polygons (the largest first); the others are counted.
MAX_HOLIDAY_POLYGONS = 50

F64 = NDArray[np.float64]


def depth_sigma(
    W: F64, S1: F64, S2: F64, WW: F64, n: NDArray[np.int32]
) -> tuple[F64, F64, F64, F64]:
    """Depth (m), σ (m), reduced χ² ``Q/(n − 1)`` and the pooled ``τ²`` (m², one a row) of cells
    given by their sums (shape ``(tiles, cells)``: a row is a tile, its τ² pooled over it).

    NaN depth and σ where ``n = 0``; see the module docstring for the formulas.
    """
    has = n > 0
    dof = np.maximum(n - 1, 0).astype(float)
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = np.where(has, S1 / W, np.nan)
        q = np.where(has, np.maximum(S2 - S1 * depth, 0.0), 0.0)
        red = np.where(n >= 2, q / np.maximum(dof, 1.0), 0.0)
        d_den = np.where(n >= 2, np.maximum(W - WW / W, 0.0), 0.0)
        wfac = np.where(has, WW / (W * W), np.nan)  # Σw²/W²: how τ² reaches the mean
    bad = red > INCONSISTENT_K**2
    pool = (n >= 2) & ~bad
    sq = np.sum(np.where(pool, q, 0.0), axis=-1)
    sd = np.sum(np.where(pool, dof, 0.0), axis=-1)
    sden = np.sum(np.where(pool, d_den, 0.0), axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        tau2 = np.where(sden > 0, np.maximum(sq - sd, 0.0) / sden, 0.0)
        own = np.where(d_den > 0, np.maximum(q - dof, 0.0) / d_den, 0.0)
        tau_cell = np.where(bad, own, np.where(n >= 2, tau2[..., None], 0.0))
        sigma = np.where(has, np.sqrt(1.0 / W + tau_cell * wfac), np.nan)
    return depth, sigma, red, tau2


def judge(
    depth: F64,
    u95: F64,
    thu: F64,
    hits: NDArray[np.int64],
    n: NDArray[np.int32],
    red: F64,
    neighbours: tuple[F64, F64, NDArray[np.int64]],
    order: S44Order,
) -> tuple[NDArray[np.int8], NDArray[np.bool_]]:
    """Each cell's flag and whether it is compliant (see the module docstring); ``neighbours`` is
    the min, max and count of the depths of each cell's 8 neighbours with data."""
    has = n > 0
    flag = np.zeros(depth.shape, np.int8)
    flag[has & (n >= 2) & (red > INCONSISTENT_K**2)] = FLAG_INCONSISTENT
    nbmin, nbmax, nbn = neighbours
    tvu = tvu_m(depth, order)
    tol = tvu + u95
    with np.errstate(invalid="ignore"):
        spike = (
            has
            & (hits < MIN_HITS)
            & (nbn >= FLIER_MIN_NEIGHBOURS)
            & ((depth < nbmin - tol) | (depth > nbmax + tol))
        )
        flag[spike & (flag == FLAG_NONE)] = FLAG_FLIER
        ok = (
            has
            & (u95 <= tvu)
            & (thu <= thu_m(depth, order))
            & (hits >= MIN_HITS)
            & (flag == FLAG_NONE)
        )
    return flag, ok


@dataclass(frozen=True)
class Holiday:
    """A connected group of area cells without compliant data: its cell count, area (m²) and
    outline (local ENU, m; None past the :data:`MAX_HOLIDAY_POLYGONS` largest)."""

    cells: int
    area_m2: float
    polygon: Polygon | MultiPolygon | None


def holidays_of(
    bad: NDArray[np.bool_], i0: int, j0: int, cell_m: float, max_polygons: int
) -> list[Holiday]:
    """The 4-connected groups of ``bad`` cells (rows ``j = j0 + r``, columns ``i = i0 + c``),
    the largest first; the ``max_polygons`` largest with their outline."""
    from scipy import ndimage

    labels, count = ndimage.label(bad)
    out: list[Holiday] = []
    if count:
        sizes = np.bincount(labels.ravel(), minlength=count + 1)[1:]
        order = np.argsort(-sizes, kind="stable")
        # Each outline from its group's bounding box, not the whole grid: 50 masks of the whole
        # grid were most of the cost (48 -> 10 ms for 238 holidays on a 400 x 300 grid).
        boxes = ndimage.find_objects(labels, max_label=count)
        for rank, lab in enumerate(order.tolist()):
            n = int(sizes[lab])
            poly = None
            if rank < max_polygons:
                rows, cols = boxes[lab]
                mask = labels[rows, cols] == lab + 1
                poly = _cells_polygon(mask, i0 + cols.start, j0 + rows.start, cell_m)
            out.append(Holiday(n, n * cell_m * cell_m, poly))
    return out


def _cells_polygon(
    mask: NDArray[np.bool_], i0: int, j0: int, cell_m: float
) -> Polygon | MultiPolygon:
    """The union of the cells of ``mask`` (rows j, columns i, from ``(i0, j0)``) as one polygon:
    each row's runs, the same run in consecutive rows as one box, the boxes unioned (fewer boxes
    for GEOS: a lane's block of 7 rows is one box, not 7)."""
    padded = np.pad(mask, ((0, 0), (1, 1))).astype(np.int8)
    d = np.diff(padded, axis=1)
    r0, c0 = np.nonzero(d == 1)
    _, c1 = np.nonzero(d == -1)  # the same rows, in the same order
    order = np.lexsort((r0, c1, c0))  # by run (c0, c1), then row
    r0, c0, c1 = r0[order], c0[order], c1[order]
    first = np.ones(len(r0), bool)  # a run that does not continue the one in the row below
    first[1:] = (c0[1:] != c0[:-1]) | (c1[1:] != c1[:-1]) | (r0[1:] != r0[:-1] + 1)
    start = np.flatnonzero(first)
    rows = np.diff(np.append(start, len(r0)))  # rows each box spans
    x0 = (i0 + c0[start]) * cell_m
    x1 = (i0 + c1[start]) * cell_m
    y0 = (j0 + r0[start]) * cell_m
    geom = shapely.union_all(shapely.box(x0, y0, x1, y0 + rows * cell_m))
    if isinstance(geom, (Polygon, MultiPolygon)):
        return geom
    return Polygon()


__all__ = [
    "FLAG_FLIER",
    "FLAG_INCONSISTENT",
    "FLAG_NONE",
    "FLIER_MIN_NEIGHBOURS",
    "INCONSISTENT_K",
    "MAX_HOLIDAY_POLYGONS",
    "MIN_HITS",
    "Z95_1D",
    "Z95_2D",
    "Holiday",
    "depth_sigma",
    "holidays_of",
    "judge",
]
