"""Coverage of a survey: the swath footprint of tracks, per-line holidays and cross-track figures.

The sensor maps a band ``swath_m`` wide centred on the boat while it runs straight: samples
whose curvature (planned, or estimated from the change of heading along a fused track) is
above ``max_curvature_1pm`` are turns and map nothing. The footprint is the union of those
bands with flat ends. Each line owns its *cell*: the band ``spacing_m`` wide centred on it,
cut to the area. What of a cell the footprint leaves uncovered is a holiday; holidays larger
than ``min_holiday_m2`` are projected onto the line as intervals, which become partial lines
to sail again. Pure geometry (shapely, numpy): the GCS feeds it fused tracks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely import affinity
from shapely.geometry import LineString, Polygon, box
from shapely.ops import unary_union

from planner.survey_area import Region, SurveyLines

#: A sample maps the sea floor while the boat turns less than this (1/m): a 200 m radius.
MAX_CURVATURE_1PM = 5e-3
#: Holidays smaller than this are noise of the polygon arithmetic, m².
MIN_HOLIDAY_M2 = 1.0


def track_curvature_1pm(xy_m: np.ndarray, baseline_m: float = 15.0) -> np.ndarray:
    """Unsigned curvature along a sampled track, 1/m, shape (M,), robust to position noise.

    At each sample, the change of direction between two consecutive chords ``baseline_m`` long
    behind it, and the same ahead of it, over the baseline; the smaller of the two. Long chords
    average the position noise out (0.3 m of noise reads as ~0.003 1/m), and the one-sided
    estimates keep the end of a line straight although a turn follows it. Where a side has not
    two chords' worth of track, that side counts as straight.
    """
    xy = np.asarray(xy_m, float)
    n = len(xy)
    if n < 3:
        return np.zeros(n)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])

    def at(offset: float) -> np.ndarray:
        index: np.ndarray = np.clip(
            np.searchsorted(s, s + offset, side="left" if offset > 0 else "right")
            - (0 if offset > 0 else 1),
            0,
            n - 1,
        )
        return index

    def bend(i0: np.ndarray, i1: np.ndarray, i2: np.ndarray) -> np.ndarray:
        d1, d2 = xy[i1] - xy[i0], xy[i2] - xy[i1]
        l1, l2 = np.hypot(*d1.T), np.hypot(*d2.T)
        ok = (l1 > 0.5 * baseline_m) & (l2 > 0.5 * baseline_m)
        ang = np.abs(np.arctan2(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0], (d1 * d2).sum(axis=1)))
        curvature: np.ndarray = np.where(ok, ang / np.maximum(0.5 * (l1 + l2), 1e-9), 0.0)
        return curvature

    here = np.arange(n)
    behind = bend(at(-2 * baseline_m), at(-baseline_m), here)
    ahead = bend(here, at(baseline_m), at(2 * baseline_m))
    least: np.ndarray = np.minimum(behind, ahead)
    return least


def swath_footprint(
    xy_m: np.ndarray,
    swath_m: float,
    curvature_1pm: np.ndarray | None = None,
    max_curvature_1pm: float = MAX_CURVATURE_1PM,
) -> Region | Polygon:
    """Union of the swath bands along the straight runs of a track (local frame, m).

    Parameters
    ----------
    xy_m : ndarray, shape (M, 2)
        Track positions in order, m.
    swath_m : float
        Swath width, m.
    curvature_1pm : ndarray, shape (M,), optional
        Curvature at each sample (default :func:`track_curvature_1pm`).
    """
    xy = np.asarray(xy_m, float)
    if len(xy) < 2:
        return Polygon()
    k = (
        track_curvature_1pm(xy)
        if curvature_1pm is None
        else np.abs(np.asarray(curvature_1pm, float))
    )
    ok = k <= max_curvature_1pm
    # a step with one straight end counts: the turn beyond it has barely begun (the samples are
    # metres apart, a clothoid leaves the line by sigma s^3 / 6: centimetres)
    seg_ok = ok[1:] | ok[:-1]
    runs: list[LineString] = []
    start = None
    for t, good in enumerate(seg_ok.tolist() + [False]):
        if good and start is None:
            start = t
        elif not good and start is not None:
            pts = xy[start : t + 1]
            if len(pts) >= 2 and np.hypot(*(pts[-1] - pts[0])) > 1e-6:
                runs.append(LineString(pts))
            start = None
    if not runs:
        return Polygon()
    return unary_union(
        shapely.buffer(
            np.array(runs, dtype=object), 0.5 * swath_m, cap_style="flat", join_style="round"
        )
    )


def coverage_fraction(area: Region, footprint: Region | Polygon) -> float:
    """Fraction of ``area`` inside ``footprint`` (0..1)."""
    return float(area.intersection(footprint).area / area.area) if area.area > 0 else 0.0


def line_cells(lines: SurveyLines, area: Region) -> list[Region | Polygon]:
    """Each line's cell: the band ``spacing_m`` wide centred on it, along it, cut to ``area``."""
    out = []
    for a, b in lines.xy_m:
        d = b - a
        length = float(np.hypot(*d))
        ang = math.atan2(d[1], d[0])
        rect = box(0.0, -0.5 * lines.spacing_m, length, 0.5 * lines.spacing_m)
        cell = affinity.translate(
            affinity.rotate(rect, ang, origin=(0.0, 0.0), use_radians=True), a[0], a[1]
        )
        out.append(cell.intersection(area))
    return out


@dataclass(frozen=True)
class LineCoverage:
    """Coverage of one line's cell.

    Attributes
    ----------
    covered : float
        Fraction of the cell's area in the footprint (1 for an empty cell).
    holidays_m : tuple of (float, float)
        Uncovered intervals along the line, metres from its start, merged and sorted.
    holiday_m2 : float
        Uncovered area of the cell (holidays over ``min_holiday_m2`` only), m².
    """

    covered: float
    holidays_m: tuple[tuple[float, float], ...]
    holiday_m2: float


def line_coverage(
    lines: SurveyLines,
    cells: list[Polygon],
    footprint: Region | Polygon,
    min_holiday_m2: float = MIN_HOLIDAY_M2,
    indices: list[int] | None = None,
) -> list[LineCoverage]:
    """Coverage of each line's cell (of ``indices``, default all) by ``footprint``."""
    out = []
    for i in range(len(lines)) if indices is None else indices:
        cell = cells[i]
        if cell.is_empty or cell.area <= 0:
            out.append(LineCoverage(1.0, (), 0.0))
            continue
        gap = cell.difference(footprint)
        parts = [
            g
            for g in getattr(gap, "geoms", [gap])
            if isinstance(g, Polygon) and g.area > min_holiday_m2
        ]
        a, b = lines.xy_m[i]
        d = b - a
        length = float(np.hypot(*d))
        u = d / max(length, 1e-12)
        spans = []
        for g in parts:
            c = np.asarray(g.exterior.coords) - a
            s = c @ u
            spans.append((max(0.0, float(s.min())), min(length, float(s.max()))))
        merged: list[tuple[float, float]] = []
        for lo, hi in sorted(spans):
            if merged and lo <= merged[-1][1]:
                merged[-1] = (merged[-1][0], max(merged[-1][1], hi))
            else:
                merged.append((lo, hi))
        hol = float(sum(g.area for g in parts))
        out.append(LineCoverage(1.0 - float(gap.area) / cell.area, tuple(merged), hol))
    return out


def holiday_polygons(
    area: Region, footprint: Region | Polygon, min_holiday_m2: float = MIN_HOLIDAY_M2
) -> list[Polygon]:
    """The parts of ``area`` the footprint misses, larger than ``min_holiday_m2``."""
    gap = area.difference(footprint)
    return [
        g
        for g in getattr(gap, "geoms", [gap])
        if isinstance(g, Polygon) and g.area > min_holiday_m2
    ]


#: :func:`cross_track_stats` counts a track sample as sailing the line when the track there runs
#: within this angle of the line (either way, rad): a turn onto it or a transit across it is not.
ALONG_LINE_RAD = float(np.radians(25.0))


def cross_track_stats(
    line_xy_m: np.ndarray,
    track_xy_m: np.ndarray,
    half_width_m: float,
    max_off_rad: float = ALONG_LINE_RAD,
) -> dict[str, float]:
    """Signed cross-track distance (left of the line positive, m) of the track samples sailing a
    line (within ``half_width_m`` of it, between its ends, the track running within
    ``max_off_rad`` of its direction either way): count, mean, rms, largest absolute.

    Without the direction test a turn onto the line, or a transit across its cell to a piece
    further on, counted as the line sailed 15-17 m off (the survey demo's report, issue 18)."""
    a, b = np.asarray(line_xy_m, float)
    d = b - a
    length = float(np.hypot(*d))
    u = d / max(length, 1e-12)
    n = np.array([-u[1], u[0]])
    xy = np.asarray(track_xy_m, float).reshape(-1, 2)
    rel = xy - a
    s, c = rel @ u, rel @ n
    m = (s >= 0) & (s <= length) & (np.abs(c) <= half_width_m)
    if len(xy) >= 2:
        step = np.asarray(np.gradient(xy, axis=0))  # the track's direction at each sample
        norm = np.hypot(step[:, 0], step[:, 1])
        m &= np.abs(step @ u) >= np.cos(max_off_rad) * np.maximum(norm, 1e-9)
    if not m.any():
        return {"n": 0, "mean_m": 0.0, "rms_m": 0.0, "max_m": 0.0}
    x = c[m]
    return {
        "n": int(m.sum()),
        "mean_m": float(x.mean()),
        "rms_m": float(np.sqrt(np.mean(x * x))),
        "max_m": float(np.abs(x).max()),
    }


def _interval(
    f0: np.ndarray, f1: np.ndarray, lo: np.ndarray | float, hi: np.ndarray | float
) -> np.ndarray:
    """Where ``lo <= f0 + t f1 <= hi`` for t in [0, 1]: (..., 2) ``[t0, t1]`` (t0 > t1: nowhere)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        ta, tb = (lo - f0) / f1, (hi - f0) / f1
    flat = np.abs(f1) < 1e-12
    inside = (f0 >= lo) & (f0 <= hi)
    t0 = np.where(flat, np.where(inside, 0.0, 1.0), np.minimum(ta, tb))
    t1 = np.where(flat, np.where(inside, 1.0, 0.0), np.maximum(ta, tb))
    return np.stack([np.maximum(t0, 0.0), np.minimum(t1, 1.0)], axis=-1)


def along_lines_m(
    line_xy_m: np.ndarray,
    a_m: np.ndarray,
    b_m: np.ndarray,
    half_width_m: float,
    max_off_rad: float = ALONG_LINE_RAD,
) -> np.ndarray:
    """Metres of each straight segment ``a[e] → b[e]`` sailed along each line: the part of it
    within ``half_width_m`` of the line, between its ends, when it runs within ``max_off_rad``
    of the line's direction (either way), measured along the line; shape (E, K).

    The measure of :func:`cross_track_stats` (and of the survey e2e) on segments instead of
    samples, exact and vectorised: what a transit re-sails of lines already covered.
    """
    ln = np.asarray(line_xy_m, float).reshape(-1, 2, 2)
    a = np.asarray(a_m, float).reshape(-1, 1, 2)
    b = np.asarray(b_m, float).reshape(-1, 1, 2)
    d = ln[:, 1] - ln[:, 0]
    length = np.hypot(d[:, 0], d[:, 1])
    u = d / np.maximum(length, 1e-12)[:, None]
    n = np.stack([-u[:, 1], u[:, 0]], axis=1)
    seg = b - a  # (E, 1, 2)
    s1 = seg[..., 0] * u[:, 0] + seg[..., 1] * u[:, 1]  # (E, K)
    seg_len = np.hypot(seg[..., 0], seg[..., 1])
    along = np.abs(s1) >= math.cos(max_off_rad) * seg_len - 1e-12
    out: np.ndarray = np.zeros(s1.shape)
    rows = np.flatnonzero(along.any(axis=1))
    if not len(rows):  # most joins run across the lines: nothing to measure
        return out
    a, seg, s1, along = a[rows], seg[rows], s1[rows], along[rows]
    rel = a - ln[None, :, 0]  # (E', K, 2)
    s0 = (rel * u).sum(-1)
    c0, c1 = (rel * n).sum(-1), (seg * n).sum(-1)
    ts = _interval(s0, s1, np.zeros_like(s0), np.broadcast_to(length, s0.shape))
    tc = _interval(c0, c1, -half_width_m, half_width_m)
    t = np.clip(np.minimum(ts[..., 1], tc[..., 1]) - np.maximum(ts[..., 0], tc[..., 0]), 0, None)
    out[rows] = np.where(along, t * np.abs(s1), 0.0)
    return out


__all__ = [
    "ALONG_LINE_RAD",
    "MAX_CURVATURE_1PM",
    "MIN_HOLIDAY_M2",
    "LineCoverage",
    "along_lines_m",
    "coverage_fraction",
    "cross_track_stats",
    "holiday_polygons",
    "line_cells",
    "line_coverage",
    "swath_footprint",
    "track_curvature_1pm",
]
