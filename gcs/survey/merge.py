"""After recovery: the final grid from the boats' full-rate sounding logs, gridded by the boat's own
gridder on the GCS's smoothed fused track, and merged by the live grid's own code.

The boats log every sounding with their own navigation pose; the GCS fused every sample it heard
into a better track (the paper's point: 0.11 m against raw GNSS's 0.70 m), and after the run the
whole track is known, so it can be smoothed forward and backward. The final grid is the live
grid made again from everything, with that track: **one gridding code** (the boat's
:class:`simulator.vehicle.soundings.OnboardGrid`: a plane fit per cell, its depth at the cell's
centre, two-stage flier rejection, an honest σ, as :mod:`dialect.soundings` has it) and **one
merging code** (the GCS's :class:`gcs.survey.grid.LiveGrid`: boats combined by inverse variance
with its consistency term, fliers and inconsistent cells flagged, S-44 per cell), so the final
and the live grids differ only by what the radio lost and by the positions. The merge:

1. **Reads each log** (:func:`read_sounding_log`) in the boat's one format, through the boat's
   own reader (:func:`simulator.vehicle.soundings.read_sounding_log`; the layout is in
   :mod:`simulator.vehicle.soundings`' docstring: magic :data:`MAGIC`, a version, JSON metadata,
   packed :data:`SOUNDING_DTYPE` records). Per record: ``t_ms`` the vessel's boot clock (the
   telemetry's), ``range_m`` slant range, ``angle_rad`` across-track from nadir (+ starboard),
   ``x_m, y_m`` the boat's own position (local ENU), ``heading_rad`` ENU yaw,
   ``depth_m = range·cos(angle) + draft``. A log cut short (power lost) is read up to its last
   whole record and the cut bytes are counted (``cut_bytes`` per log in ``merge.json``); a cut
   header, another magic or version, or records of another layout are a :class:`MergeError`.
2. **Rebuilds the fused track** from the tlog (:func:`tracks_from_tlog`): the frames go through a
   fresh :class:`~gcs.core.GcsCore` exactly as ``oceano replay`` does, with a :class:`Fusion` that
   also keeps each vessel's samples (on the vessel's boot clock, as the GCS fused them). Those are
   run again through the per-vessel filter (:class:`estimator.VesselFilter`, the GCS's tuning)
   with its history recorded, and smoothed (:func:`estimator.smoother.smooth_run`). A silence
   longer than the fusion's ``max_gap_s`` or a reboot starts a new interval, smoothed apart; no
   sounding is placed across two intervals.
3. **Re-georeferences** the records (:func:`regeoreference`, vectorised): the smoothed pose at
   each ping's time (:func:`track_at`: ``searchsorted`` and a cubic Hermite between the two
   smoothed states around it, on their positions and velocities; the heading linear on its
   wrapped difference), computed once a ping and repeated over its beams, replaces the record's
   ``x_m``, ``y_m``, ``heading_rad``; records outside the track are left out. The gridder puts
   each sounding across track itself, ``range·sin(angle)`` to starboard of the heading
   (:func:`simulator.vehicle.soundings.georeference`, the formula of :func:`georeference` here).
   Each sounding's horizontal 1σ is the larger axis of the smoothed position covariance plus the
   heading's σ times the offset (a heading error swings the offset along-track).
4. **Grids each log** (:func:`grid_log`): its re-georeferenced records in time order, a second of
   pings at a time, into a fresh :class:`~simulator.vehicle.soundings.OnboardGrid` with the
   boat's settings and the log's sonar noise model (:func:`sonar_spec`,
   :meth:`simulator.sonar.SonarSpec.sigma_m`), polled on the log's clock after each chunk (so
   cells close as they did on the boat and the open-cell cap holds) and flushed at the end: the
   log's :class:`~dialect.soundings.CellSummary` s, each with the RMS horizontal σ of the log's
   soundings in its cell (the THU's input, as the fused σ is for a live summary).
5. **Merges** every log's summaries in one :class:`~gcs.survey.grid.LiveGrid`
   (:func:`final_grid`) over the survey's area (``area``: from the state DB's survey record,
   :func:`gcs.survey.record.from_record`) or, without one, the bounding box of the cells; writes
   ``bathymetry.tif`` and ``bathymetry.nc`` with :mod:`gcs.survey.exports` (the live grid's
   files: bands depth, uncertainty (u95), hits; the CRS the fleet's local ENU tangent plane) and
   ``merge.json`` (per log: soundings gridded and rejected as fliers, cells; per grid: cells,
   compliance, flags).
6. **Compares** with a live grid GeoTIFF if given (:func:`compare_live`): RMS difference and the
   cells that differ by more than twice their combined u95.

A sounding's vertical 1σ is the sounder's data sheet as the boat's sonar models it
(:meth:`simulator.sonar.SonarSpec.sigma_m`: ``(a + b·depth) / cos(angle)``, outer beams
noisier), from the log's ``sonar`` metadata (:class:`~simulator.sonar.SonarSpec`'s defaults
where a field is missing). Depth is not tide-reduced.

Steps 2 and 3 (the positions: the smoothed track and where it puts each sounding) live in
:mod:`gcs.survey.regeo`; this module keeps the logs, the gridding, the files and the merge that
runs them all, and re-exports the track's names so that ``gcs.survey.merge`` stays the one
import of a caller. :class:`~gcs.errors.MergeError` lives in :mod:`gcs.errors` with the rest of
the tree, since both modules raise it.
"""

from __future__ import annotations

import dataclasses
import json
import math
import struct
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from operator import attrgetter
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from dialect.soundings import DEFAULT_CELL_M, CellSummary
from planner.geodesy import GeoOrigin
from planner.survey_area import Region
from simulator.errors import SimulatorParameterError, SoundingLogError
from simulator.sonar import SonarSpec
from simulator.vehicle import soundings as boatlog
from simulator.vehicle.soundings import MAGIC, SOUNDING_DTYPE, OnboardGrid

from ..core import CoreConfig
from ..errors import ExportError, GridError, MergeError
from .grid import FLAG_FLIER, FLAG_INCONSISTENT, MAX_AREA_CELLS, GridLayers, LiveGrid
from .regeo import (
    Placed,
    Regeo,
    Track,
    TrackAt,
    georeference,
    own_positions,
    regeoreference,
    track_at,
    tracks_from_tlog,
)

#: The soundings fed to the gridder between two polls, s of the log's clock (whole pings).
CHUNK_S = 1.0
#: The S-44 order the final grid is judged against when no survey names one.
DEFAULT_ORDER = "1a"
#: The log's metadata length, a u4 at byte 12 (simulator/vehicle/soundings.py's docstring); read
#: only to count the cut bytes of a log without one whole record (no memory map to ask).
_META_LENGTH = struct.Struct("<12xI")
_SUMMARY = attrgetter("i", "j", "depth_m", "sigma_m", "hits", "min_m", "max_m")
_SPEC_FIELDS = frozenset(f.name for f in dataclasses.fields(SonarSpec))


# ------------------------------------------------------------------------------ sounding logs
@dataclass(frozen=True)
class RecoveredLog:
    """One boat's sounding log as the merge reads it back (the boat's writer is
    :class:`simulator.vehicle.soundings.SoundingLog`): its metadata and its records
    (:data:`SOUNDING_DTYPE`, in file order, memory-mapped read-only); ``cut_bytes`` the bytes
    after its last whole record (a log cut short when the boat lost power), not read."""

    path: Path
    sysid: int
    origin: tuple[float, float, float]  # lat_deg, lon_deg, alt_m
    sonar: dict[str, Any]
    draft_m: float
    records: np.ndarray
    cut_bytes: int = 0


def read_sounding_log(path: str | Path) -> RecoveredLog:
    """Read a boat's sounding log (:func:`simulator.vehicle.soundings.read_sounding_log`).

    A log cut short is read up to its last whole record (the rest counted in ``cut_bytes``);
    :class:`MergeError` naming the file on a file that cannot be read, another magic or version,
    a header cut short, metadata without a valid ``sysid`` and ``origin``, or records of another
    layout than :data:`SOUNDING_DTYPE`.
    """
    p = Path(path)
    try:
        meta, records = boatlog.read_sounding_log(p)
        size = p.stat().st_size
        if isinstance(records, np.memmap):
            header = int(records.offset)
        else:  # no whole record: the header is its fixed 16 bytes and the metadata
            with p.open("rb") as fh:
                header = _META_LENGTH.size + _META_LENGTH.unpack(fh.read(_META_LENGTH.size))[0]
    except OSError as exc:
        raise MergeError(f"{p}: cannot read the sounding log ({exc.strerror or exc})") from None
    except SoundingLogError as exc:
        why = str(exc).removeprefix(f"sounding log {str(p)!r}: ")
        raise MergeError(f"{p}: not a sounding log this merge reads: {why}") from None
    if records.dtype != SOUNDING_DTYPE:
        raise MergeError(f"{p}: records of dtype {records.dtype}, need SOUNDING_DTYPE")
    fields = [[name, SOUNDING_DTYPE[name].str] for name in SOUNDING_DTYPE.names or ()]
    if meta.get("fields", fields) != fields:
        raise MergeError(f"{p}: records with fields {meta['fields']!r}, need {fields!r}")
    try:
        sysid = int(meta["sysid"])
        o = meta["origin"]
        origin = (float(o["lat_deg"]), float(o["lon_deg"]), float(o.get("alt_m", 0.0)))
        sonar = dict(meta.get("sonar") or {})
        draft = float(sonar.get("draft_m", meta.get("draft_m", 0.0)))
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        raise MergeError(f"{p}: bad metadata ({type(exc).__name__}: {exc})") from None
    if not 1 <= sysid <= 254 or not (abs(origin[0]) <= 90 and abs(origin[1]) <= 180):
        raise MergeError(f"{p}: metadata sysid {sysid} or origin {origin[:2]} out of range")
    cut = size - header - records.size * SOUNDING_DTYPE.itemsize
    return RecoveredLog(p, sysid, origin, sonar, draft, records, cut)


# ---------------------------------------------------------------------------------- gridding
class GriddedLog(NamedTuple):
    """One log's cell summaries as arrays (the fields of :class:`CellSummary`, units as there)
    and ``hsigma_m``, the RMS horizontal 1σ (m) of the log's soundings in each cell; ``counts``
    the gridder's: ``soundings`` taken in, ``gridded`` (accepted), ``rejected_fliers`` (across
    the swath and in the cell), ``off_lattice``, ``cells`` (summaries), ``forced`` (closed early
    by the open-cell cap)."""

    i: np.ndarray
    j: np.ndarray
    depth_m: np.ndarray
    sigma_m: np.ndarray
    hits: np.ndarray
    min_m: np.ndarray
    max_m: np.ndarray
    hsigma_m: np.ndarray
    counts: dict[str, int]


def sonar_spec(log: RecoveredLog) -> SonarSpec:
    """The log's sounder as its metadata states it (``sonar``: :meth:`SonarSpec.to_json`'s
    fields; the defaults where one is missing); :class:`MergeError` naming the file if it is not
    a valid spec."""
    fields = {k: v for k, v in log.sonar.items() if k in _SPEC_FIELDS}
    try:
        return SonarSpec(**fields)
    except (SimulatorParameterError, TypeError, ValueError) as exc:
        raise MergeError(f"{log.path}: the sonar's metadata: {exc}") from None


def _cell_hsigma(i: np.ndarray, j: np.ndarray, regeo: Regeo, cell_m: float) -> np.ndarray:
    """The RMS horizontal σ (m) of ``regeo``'s soundings in each cell ``(i, j)``; the log's RMS
    for a cell none of them lands in by the placed positions (the gridder moves a sounding a
    little along its beam)."""
    s2 = regeo.sigma_h_m * regeo.sigma_h_m
    overall = float(np.sqrt(np.mean(s2))) if s2.size else 0.0
    ci = np.floor(regeo.x_m / cell_m).astype(np.int64)
    cj = np.floor(regeo.y_m / cell_m).astype(np.int64)
    if not ci.size or not i.size:
        return np.full(i.shape, overall)
    i0, j0 = int(ci.min()), int(cj.min())
    nx, ny = int(ci.max()) - i0 + 1, int(cj.max()) - j0 + 1
    if nx * ny <= 4 * MAX_AREA_CELLS:
        size = nx * ny
        flat = (cj - j0) * nx + (ci - i0)
        n = np.bincount(flat, minlength=size)
        sums = np.bincount(flat, s2, size)
        on = (i >= i0) & (i < i0 + nx) & (j >= j0) & (j < j0 + ny)
        q = np.where(on, (j - j0) * nx + (i - i0), 0)
        got = on & (n[q] > 0)
        rms = np.sqrt(sums[q] / np.maximum(n[q], 1))
    else:  # a stray position spans the bounding box: the sparse way
        key = ci * (1 << 32) + cj
        uniq, inv = np.unique(key, return_inverse=True)
        n = np.bincount(inv)
        sums = np.bincount(inv, s2)
        q = np.clip(np.searchsorted(uniq, i * (1 << 32) + j), 0, uniq.size - 1)
        got = uniq[q] == i * (1 << 32) + j
        rms = np.sqrt(sums[q] / n[q])
    return np.where(got, rms, overall)


def grid_log(
    regeo: Regeo, spec: SonarSpec, cell_m: float = DEFAULT_CELL_M, chunk_s: float = CHUNK_S
) -> GriddedLog:
    """Grid a log's re-georeferenced records with the boat's gridder (:class:`OnboardGrid`, its
    settings, ``spec``'s noise model): ``chunk_s`` of pings at a time in time order, polled on
    the log's clock after each, flushed at the end."""
    # The boat's gridder with the sonar's whole uncertainty model (per-beam noise and the errors a
    # ping's beams share), and the smoothed track's horizontal σ, chunk by chunk, as the slope's
    # share of a cell's depth error.
    grid = OnboardGrid(cell_m, spec=spec)
    rec = regeo.records
    cells: list[CellSummary] = []
    if rec.size:
        t = np.asarray(rec["t_ms"], dtype=np.int64)
        step = max(int(round(chunk_s * 1000)), 1)
        edges = np.arange(int(t[0]) + step, int(t[-1]) + 1, step)
        cuts = np.searchsorted(t, edges, side="left")  # a ping's records share t: whole pings
        lo = 0
        for hi in [*np.unique(cuts).tolist(), t.size]:
            if hi <= lo:
                continue
            grid.horizontal_sigma_m = float(np.sqrt(np.mean(regeo.sigma_h_m[lo:hi] ** 2)))
            grid.add(rec[lo:hi])
            cells.extend(grid.poll(int(t[hi - 1])))
            lo = hi
    cells.extend(grid.flush())
    a = np.array([_SUMMARY(c) for c in cells], dtype=float).reshape(-1, 7)
    i, j = a[:, 0].astype(np.int64), a[:, 1].astype(np.int64)
    counts = {
        "soundings": grid.soundings,
        "gridded": grid.accepted,
        "rejected_fliers": grid.rejected,
        "off_lattice": grid.off_lattice,
        "cells": len(cells),
        "forced": grid.forced,
    }
    return GriddedLog(
        i,
        j,
        a[:, 2],
        a[:, 3],
        a[:, 4].astype(np.int64),
        a[:, 5],
        a[:, 6],
        _cell_hsigma(i, j, regeo, cell_m),
        counts,
    )


def final_grid(
    logs: Sequence[GriddedLog],
    cell_m: float = DEFAULT_CELL_M,
    order: str = DEFAULT_ORDER,
    area: Region | None = None,
) -> LiveGrid:
    """Every log's summaries merged in one :class:`LiveGrid` over ``area`` (local ENU, m), or the
    bounding box of the cells when None; :class:`MergeError` when there is no cell, or the area
    (or the box: a stray position) is larger than the grid holds."""
    if not any(g.i.size for g in logs):
        raise MergeError("no sounding to grid (no cell summary from any log)")
    if area is None:
        from shapely.geometry import box

        i = np.concatenate([g.i for g in logs])
        j = np.concatenate([g.j for g in logs])
        c = cell_m
        area = box(
            int(i.min()) * c, int(j.min()) * c, (int(i.max()) + 1) * c, (int(j.max()) + 1) * c
        )
        where = "the cells' bounding box"
    else:
        where = "the survey's area"
    try:
        grid = LiveGrid(cell_m, order, area)
    except GridError as exc:
        raise MergeError(f"{where}: {exc}") from None
    for g in logs:
        grid.merge_arrays(g.i, g.j, g.depth_m, g.sigma_m, g.hits, g.min_m, g.max_m, g.hsigma_m)
    return grid


# ------------------------------------------------------------------------------------- files
def compare_live(
    layers: GridLayers, origin: GeoOrigin, live: str | Path, worst: int = 20
) -> dict[str, Any]:
    """Where the final grid disagrees with a live grid GeoTIFF (band 1 depth, band 2 u95 if
    present, any CRS it states): the RMS and mean difference (final - live, m) over the cells
    both have, and the cells whose difference is beyond twice their combined u95 (the ``worst``
    largest listed)."""
    import rasterio
    import rasterio.errors
    import rasterio.transform
    from pyproj import CRS, Transformer

    from .exports import local_crs_wkt

    c = layers.cell_m
    rows, cols = np.nonzero(layers.hits > 0)
    xc = (layers.i0 + cols + 0.5) * c
    yc = (layers.j0 + rows + 0.5) * c
    try:
        with rasterio.open(live) as src:
            if src.crs is None:
                raise MergeError(f"{live}: the live grid states no CRS")
            theirs = CRS.from_wkt(src.crs.to_wkt())
            ours = CRS.from_wkt(local_crs_wkt(origin))
            if theirs != ours:
                to = Transformer.from_crs(ours, theirs, always_xy=True)
                xl, yl = to.transform(xc, yc)
            else:
                xl, yl = xc, yc
            r, q = rasterio.transform.rowcol(src.transform, xl, yl, op=math.floor)
            r, q = np.asarray(r), np.asarray(q)
            on = (r >= 0) & (r < src.height) & (q >= 0) & (q < src.width)
            depth = src.read(1).astype(float)
            u95 = src.read(2).astype(float) if src.count >= 2 else np.full(depth.shape, np.nan)
            nod = src.nodata
    except rasterio.errors.RasterioIOError as exc:
        raise MergeError(f"{live}: cannot read the live grid ({exc})") from None
    ld = np.full(xc.shape, np.nan)
    lu = np.full(xc.shape, np.nan)
    ld[on] = depth[r[on], q[on]]
    lu[on] = u95[r[on], q[on]]
    if nod is not None and np.isfinite(nod):
        ld[ld == nod] = np.nan
    fd = layers.depth_m[rows, cols]
    fu = layers.u95_m[rows, cols]
    both = np.isfinite(ld) & np.isfinite(fd)
    diff = fd - ld
    comb = np.sqrt(fu**2 + np.where(np.isfinite(lu), lu, 0.0) ** 2)
    beyond = both & (np.abs(diff) > 2.0 * comb)
    order = np.argsort(-np.abs(np.where(beyond, diff, 0.0)))[: min(worst, int(beyond.sum()))]
    return {
        "file": str(live),
        "cells_compared": int(both.sum()),
        "final_only": int((np.isfinite(fd) & ~np.isfinite(ld)).sum()),
        "rms_m": float(np.sqrt(np.mean(diff[both] ** 2))) if both.any() else None,
        "mean_m": float(np.mean(diff[both])) if both.any() else None,
        "beyond_2x_u95": int(beyond.sum()),
        "worst": [
            {
                "i": int(layers.i0 + cols[k]),
                "j": int(layers.j0 + rows[k]),
                "final_m": round(float(fd[k]), 3),
                "live_m": round(float(ld[k]), 3),
                "diff_m": round(float(diff[k]), 3),
                "u95_m": round(float(comb[k]), 3),
            }
            for k in order
        ],
    }


# ------------------------------------------------------------------------------------ the merge
def _stats(a: np.ndarray) -> dict[str, float | None]:
    a = a[np.isfinite(a)]
    if not a.size:
        return {"mean": None, "rms": None, "p95": None, "max": None}
    return {
        "mean": round(float(a.mean()), 4),
        "rms": round(float(np.sqrt(np.mean(a * a))), 4),
        "p95": round(float(np.percentile(a, 95)), 4),
        "max": round(float(a.max()), 4),
    }


def _grid_figures(grid: LiveGrid, tif: Path, nc: Path, area_from: str) -> dict[str, Any]:
    lay = grid.layers()
    have = lay.hits > 0
    least = grid.least_depth()
    unflagged = have & (lay.flag == 0)
    return {
        "file": str(tif),
        "netcdf": str(nc),
        "order": grid.order.name,
        "area": area_from,
        "i0": lay.i0,
        "j0": lay.j0,
        "shape": list(lay.depth_m.shape),
        "area_cells": grid.area_cells,
        "cells": int(have.sum()),
        "soundings": int(lay.hits.sum()),
        "compliant": grid.compliant,
        "compliant_share": round(grid.compliant_share(), 4),
        "flagged": {
            "flier": int((lay.flag == FLAG_FLIER).sum()),
            "inconsistent": int((lay.flag == FLAG_INCONSISTENT).sum()),
        },
        "summaries": {k: int(v) for k, v in grid.stats.items()},
        "depth_m": {
            "min": round(float(np.nanmin(lay.depth_m)), 3) if have.any() else None,
            "max": round(float(np.nanmax(lay.depth_m)), 3) if have.any() else None,
        },
        "u95_m": _stats(lay.u95_m[have]),
        "thu95_m": _stats(lay.thu95_m[have]),
        "least_depth_m": round(least[0], 3) if least else None,
        "least_depth_xy_m": [round(v, 1) for v in least[1]] if least else None,
        "shallowest_sounding_m": (
            round(float(np.min(lay.min_m[unflagged])), 3) if unflagged.any() else None
        ),
    }


def merge(
    logs: Iterable[str | Path],
    tlog: str | Path,
    out: str | Path,
    *,
    config: CoreConfig | None = None,
    cell_m: float = DEFAULT_CELL_M,
    live: str | Path | None = None,
    gcs_origin: tuple[float, float] | None = None,
    surveys: Sequence[str] = (),
    area: Region | None = None,
    order: str = DEFAULT_ORDER,
) -> dict[str, Any]:
    """The final grid from ``logs`` re-georeferenced with ``tlog``'s smoothed track, over
    ``area`` (local ENU, m; None: the cells' bounding box) judged to S-44 ``order``; writes
    ``out/bathymetry.tif``, ``out/bathymetry.nc`` and ``out/merge.json`` and returns the figures.

    Every log must share one origin (and ``gcs_origin``, the state DB's, when given), and every
    log must have soundings inside its vessel's track; else :class:`MergeError` naming the file.
    """
    if not (math.isfinite(cell_m) and cell_m > 0):
        raise MergeError(f"cell size {cell_m!r} m: must be positive")
    read = [read_sounding_log(p) for p in logs]
    if not read:
        raise MergeError("no sounding log given")
    origin = read[0].origin
    for log in read:
        if abs(log.origin[0] - origin[0]) > 1e-7 or abs(log.origin[1] - origin[1]) > 1e-7:
            raise MergeError(
                f"{log.path}: origin {log.origin[:2]} differs from {read[0].path}'s {origin[:2]}: "
                "the logs are in different local frames"
            )
    if gcs_origin is not None and (
        abs(gcs_origin[0] - origin[0]) > 1e-6 or abs(gcs_origin[1] - origin[1]) > 1e-6
    ):
        raise MergeError(
            f"{read[0].path}: origin {origin[:2]} is not the GCS's {tuple(gcs_origin)} (state DB)"
        )
    specs = [sonar_spec(log) for log in read]
    tracks = tracks_from_tlog(tlog, config)
    gridded: list[GriddedLog] = []
    per_log: list[dict[str, Any]] = []
    for log, spec in zip(read, specs):
        track = tracks.get(log.sysid)  # a single-network replay: the vessel id is the sysid
        if track is None:
            raise MergeError(
                f"{log.path}: vessel {log.sysid} has no fused track in {tlog} "
                f"(vessels there: {sorted(tracks) or 'none'})"
            )
        rec = log.records
        regeo = regeoreference(rec, track)
        n_in = regeo.records.size
        if rec.size and not n_in:
            raise MergeError(
                f"{log.path}: its {rec.size} soundings (t {rec['t_ms'].min() / 1e3:.3f}–"
                f"{rec['t_ms'].max() / 1e3:.3f} s) are outside vessel {log.sysid}'s fused track "
                f"in {tlog} ({track.t_s[0]:.3f}–{track.t_s[-1]:.3f} s)"
            )
        g = grid_log(regeo, spec, cell_m)
        gridded.append(g)
        dfx = track.x_m - track.filtered_xy[:, 0]
        dfy = track.y_m - track.filtered_xy[:, 1]
        per_log.append(
            {
                "file": str(log.path),
                "sysid": log.sysid,
                "soundings": int(rec.size),
                "cut_bytes": log.cut_bytes,
                "placed": n_in,
                "outside_track": int(rec.size - n_in),
                **{k: g.counts[k] for k in ("gridded", "rejected_fliers", "off_lattice")},
                "cells": g.counts["cells"],
                "cells_closed_by_cap": g.counts["forced"],
                "shift_m": _stats(np.hypot(regeo.dx_m, regeo.dy_m)),
                "mean_shift_xy_m": [
                    round(float(np.mean(regeo.dx_m)), 4) if n_in else None,
                    round(float(np.mean(regeo.dy_m)), 4) if n_in else None,
                ],
                "horizontal_sigma_m": _stats(regeo.sigma_h_m),
                "track": {
                    "states": int(track.t_s.size),
                    "intervals": int(track.segment.max()) + 1,
                    "t_s": [round(float(track.t_s[0]), 3), round(float(track.t_s[-1]), 3)],
                    "smoothed_minus_filtered_m": _stats(np.hypot(dfx, dfy)),
                },
            }
        )
    grid = final_grid(gridded, cell_m, order, area)
    from .exports import local_crs_wkt, write_geotiff, write_netcdf

    geo = GeoOrigin(*origin)
    outdir = Path(out)
    tif, nc = outdir / "bathymetry.tif", outdir / "bathymetry.nc"
    try:
        outdir.mkdir(parents=True, exist_ok=True)
        write_geotiff(grid, geo, tif)
        write_netcdf(
            grid,
            geo,
            nc,
            source="final grid: every logged sounding re-georeferenced with the smoothed fused "
            "track, gridded as on board (oceano survey --merge)",
        )
    except (ExportError, OSError) as exc:
        raise MergeError(f"{outdir}: cannot write the final grid ({exc})") from None
    figures: dict[str, Any] = {
        "schema": "oceano.survey.merge/2",
        "tlog": str(tlog),
        "origin": {"lat_deg": origin[0], "lon_deg": origin[1], "alt_m": origin[2]},
        "crs": local_crs_wkt(geo),
        "cell_m": cell_m,
        "surveys": list(surveys),
        "soundings": {
            k: sum(int(p[k]) for p in per_log)
            for k in ("soundings", "placed", "gridded", "rejected_fliers", "cells")
        },
        "grid": _grid_figures(
            grid, tif, nc, "survey" if area is not None else "bounding box of the cells"
        ),
        "logs": per_log,
    }
    if live is not None:
        figures["live"] = compare_live(grid.layers(), geo, live)
    (outdir / "merge.json").write_text(json.dumps(figures, indent=1))
    return figures


__all__ = [
    "CHUNK_S",
    "DEFAULT_ORDER",
    "MAGIC",
    "SOUNDING_DTYPE",
    "GriddedLog",
    "MergeError",
    "Placed",
    "RecoveredLog",
    "Regeo",
    "Track",
    "TrackAt",
    "compare_live",
    "final_grid",
    "georeference",
    "grid_log",
    "merge",
    "own_positions",
    "read_sounding_log",
    "regeoreference",
    "sonar_spec",
    "track_at",
    "tracks_from_tlog",
]
