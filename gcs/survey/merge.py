"""After recovery: the final grid from the boats' full-rate sounding logs, re-georeferenced with
the GCS's smoothed fused track.

The boats log every sounding with their own navigation position; the GCS fused every sample it
heard into a better track (the paper's point: 0.11 m against raw GNSS's 0.70 m), and after the
run the whole track is known, so it can be smoothed forward and backward. The merge:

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
3. **Re-georeferences** every sounding (:func:`georeference`, vectorised: ``searchsorted`` and a
   cubic Hermite between the two smoothed states around its time, on their positions and
   velocities): position = smoothed position + the across-track offset ``range·sin(angle)``
   perpendicular to the smoothed heading, starboard to the right of it; horizontal 1σ = the
   larger axis of the smoothed position covariance plus the heading's σ times the offset
   (a heading error swings the offset along-track).
4. **Grids** (:func:`grid_soundings`, one function so the survey's own grid can replace it) on
   the survey lattice (:mod:`dialect.soundings`): per cell the inverse-variance mean depth, its
   95 % uncertainty, hits, min and max; writes ``bathymetry.tif`` (bands depth, u95, hits; the
   CRS the fleet's local ENU tangent plane, ``+proj=ortho`` at the origin) and ``merge.json``.
5. **Compares** with a live grid GeoTIFF if given (:func:`compare_live`): RMS difference and the
   cells that differ by more than twice their combined u95.

A sounding's vertical 1σ is the sounder's data sheet as the boat's sonar models it
(:meth:`simulator.sonar.SonarSpec.sigma_m`: ``(a + b·depth) / cos(angle)``, outer beams
noisier), ``a``/``b`` from the log's ``sonar`` metadata (``sigma_a_m``, ``sigma_b``) or
:data:`DEFAULT_SIGMA_A_M`, :data:`DEFAULT_SIGMA_B`. Depth is not tide-reduced.
"""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from dialect.messages import GCS_SYSTEM_ID, VesselSample
from dialect.soundings import DEFAULT_CELL_M
from estimator import Measurement, VesselFilter
from estimator.smoother import FilterHistory, smooth_run
from simulator.errors import SimulatorParameterError, SoundingLogError
from simulator.sonar import SonarSpec
from simulator.vehicle import soundings as boatlog
from simulator.vehicle.soundings import MAGIC, SOUNDING_DTYPE

from ..core import CoreConfig, GcsCore, Publish
from ..core.fusion import FusedState, Fusion, to_estimator
from ..errors import SurveyError, TlogError
from ..records.replay import source_system
from ..records.tlog import read_tlogs

DEFAULT_SIGMA_A_M = 0.01
DEFAULT_SIGMA_B = 0.001
MAX_CELLS = 50_000_000  # a raster larger than this is an error (a stray position, not a survey)
_ANGULAR = np.arange(9) == 6  # the heading, in the estimator's state order
_IX, _IVX, _IY, _IVY, _IH = 0, 1, 3, 4, 6
#: The log's metadata length, a u4 at byte 12 (simulator/vehicle/soundings.py's docstring); read
#: only to count the cut bytes of a log without one whole record (no memory map to ask).
_META_LENGTH = struct.Struct("<12xI")


class MergeError(SurveyError):
    """A sounding log, a tlog or a live grid that cannot be merged; names the file and why."""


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


# ------------------------------------------------------------------------------- fused tracks
class Track(NamedTuple):
    """A vessel's smoothed fused track (local ENU, m; the vessel's boot clock, s).

    ``segment`` numbers the smoothing intervals: no interpolation crosses two. ``P_xy`` is the
    smoothed (2, 2) position covariance, m²; ``var_heading`` the heading's variance, rad².
    ``filtered_xy`` the forward pass's (filtered) positions at the same times, for comparison.
    """

    t_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    vx_mps: np.ndarray
    vy_mps: np.ndarray
    heading_rad: np.ndarray
    P_xy: np.ndarray
    var_heading: np.ndarray
    segment: np.ndarray
    filtered_xy: np.ndarray


class _KeepingFusion(Fusion):
    """The GCS's fusion, keeping every vessel's samples as it fuses them (split at reboots)."""

    def __init__(self) -> None:
        super().__init__()
        self.kept: dict[int, list[list[VesselSample]]] = {}
        self._fusing = False

    def reset(self, vid: int) -> None:
        super().reset(vid)
        # A restart from outside (a reboot: the clock went back) starts a new interval; the
        # fusion's own gap restarts are found again from the samples' times.
        if not self._fusing and self.kept.get(vid, [[]])[-1]:
            self.kept[vid].append([])

    def fuse(self, batches: Mapping[int, Sequence[VesselSample]]) -> list[FusedState]:
        for vid, samples in batches.items():
            self.kept.setdefault(vid, [[]])[-1].extend(samples)
        self._fusing = True
        try:
            return super().fuse(batches)
        finally:
            self._fusing = False


def _smooth(samples: Sequence[VesselSample], config: Any) -> tuple[np.ndarray, ...] | None:
    t, z, valid = to_estimator(samples)
    history = FilterHistory()
    f = VesselFilter(config, history=history)
    for k in range(t.size):
        f.step(Measurement(t[k], z[k], valid[k]))
    if len(history) < 2:
        return None
    run = history.run()
    x, P = smooth_run(run, _ANGULAR)
    return run.t_s, x, P, run.x_post


def tracks_from_tlog(
    path: str | Path, config: CoreConfig | None = None, max_gap_s: float | None = None
) -> dict[int, Track]:
    """Each vessel's smoothed fused track (keyed by vessel id) from a tlog (or a rotated log).

    :class:`MergeError` naming the file if it cannot be read or holds no fused state.
    """
    fusion = _KeepingFusion()
    gap = fusion.max_gap_s if max_gap_s is None else max_gap_s
    core = GcsCore(config or CoreConfig(), fusion=fusion)
    core.add_link("replay", datagram=True)
    states = 0
    try:
        for t_s, frame in read_tlogs(path):
            if source_system(frame) == GCS_SYSTEM_ID:
                continue  # what the GCS sent: not input to the fusion
            for action in core.receive("replay", "tlog", frame, t_s):
                states += isinstance(action, Publish) and action.what == "state"
    except (TlogError, OSError) as exc:
        raise MergeError(f"{path}: cannot replay the tlog ({exc})") from None
    if not states:
        raise MergeError(f"{path}: no fused state in the tlog (no vessel telemetry)")
    out: dict[int, Track] = {}
    for vid, segments in fusion.kept.items():
        parts: list[tuple[np.ndarray, ...]] = []
        for samples in segments:
            if not samples:
                continue
            ms = np.array([s.time_boot_ms for s in samples], dtype=np.int64)
            cuts = np.flatnonzero(np.diff(ms) > gap * 1e3) + 1
            for piece in np.split(np.arange(ms.size), cuts):
                got = _smooth([samples[i] for i in piece], fusion.filter.config)
                if got is not None:
                    parts.append(got)
        if not parts:
            continue
        t = np.concatenate([p[0] for p in parts])
        if np.any(np.diff(t) <= 0):
            raise MergeError(
                f"{path}: vessel {vid}'s clock went back (a reboot) and the intervals overlap; "
                "merge each boot's log against its own part of the tlog"
            )
        x = np.concatenate([p[1] for p in parts])
        P = np.concatenate([p[2] for p in parts])
        xf = np.concatenate([p[3] for p in parts])
        seg = np.concatenate([np.full(p[0].size, k) for k, p in enumerate(parts)])
        out[vid] = Track(
            t,
            x[:, _IX],
            x[:, _IY],
            x[:, _IVX],
            x[:, _IVY],
            x[:, _IH],
            P[:, [[_IX, _IX], [_IY, _IY]], [[_IX, _IY], [_IX, _IY]]],
            P[:, _IH, _IH],
            seg,
            xf[:, [_IX, _IY]],
        )
    return out


# -------------------------------------------------------------------------- re-georeferencing
class Placed(NamedTuple):
    """Soundings re-georeferenced (local ENU, m); ``inside`` False where the track does not cover
    the sounding's time (those rows are NaN)."""

    x_m: np.ndarray
    y_m: np.ndarray
    sigma_h_m: np.ndarray
    inside: np.ndarray


def georeference(
    t_s: np.ndarray, range_m: np.ndarray, angle_rad: np.ndarray, track: Track
) -> Placed:
    """Place soundings (times on the vessel's clock, s) with a smoothed track, vectorised.

    Position: a cubic Hermite between the two track states around each time (their positions
    and velocities), plus the across-track offset ``range·sin(angle)`` to starboard (right of
    the heading: ``(sin θ, −cos θ)`` for ENU yaw θ). Heading: linear on the wrapped difference.
    Covariance: linear between the two states.
    """
    t_s = np.asarray(t_s, dtype=float)
    tt = track.t_s
    n = tt.size
    if n < 2:
        nan = np.full(t_s.shape, np.nan)
        return Placed(nan, nan.copy(), nan.copy(), np.zeros(t_s.shape, bool))
    k = np.clip(np.searchsorted(tt, t_s, side="right") - 1, 0, n - 2)
    k1 = k + 1
    dt = tt[k1] - tt[k]
    u = (t_s - tt[k]) / dt
    inside = (u >= 0.0) & (u <= 1.0) & (track.segment[k] == track.segment[k1])
    u2, u3 = u * u, u * u * u
    h00, h10, h01, h11 = 2 * u3 - 3 * u2 + 1, u3 - 2 * u2 + u, 3 * u2 - 2 * u3, u3 - u2
    px = (
        h00 * track.x_m[k]
        + h10 * dt * track.vx_mps[k]
        + h01 * track.x_m[k1]
        + h11 * dt * track.vx_mps[k1]
    )
    py = (
        h00 * track.y_m[k]
        + h10 * dt * track.vy_mps[k]
        + h01 * track.y_m[k1]
        + h11 * dt * track.vy_mps[k1]
    )
    h0 = track.heading_rad[k]
    dh = track.heading_rad[k1] - h0
    dh -= 2 * np.pi * np.round(dh / (2 * np.pi))
    hdg = h0 + u * dh
    c, s = np.cos(hdg), np.sin(hdg)
    across = np.asarray(range_m, dtype=float) * np.sin(np.asarray(angle_rad, dtype=float))
    x = px + across * s
    y = py - across * c
    w0, w1 = 1.0 - u, u
    a = w0 * track.P_xy[k, 0, 0] + w1 * track.P_xy[k1, 0, 0]
    b = w0 * track.P_xy[k, 0, 1] + w1 * track.P_xy[k1, 0, 1]
    d = w0 * track.P_xy[k, 1, 1] + w1 * track.P_xy[k1, 1, 1]
    # a heading error δθ moves the offset by across·δθ along (cos θ, sin θ)
    sw = across * across * (w0 * track.var_heading[k] + w1 * track.var_heading[k1])
    a = a + sw * c * c
    b = b + sw * c * s
    d = d + sw * s * s
    half = 0.5 * (a + d)
    sigma = np.sqrt(np.maximum(half + np.sqrt(0.25 * (a - d) ** 2 + b * b), 0.0))
    x[~inside] = np.nan
    y[~inside] = np.nan
    sigma[~inside] = np.nan
    return Placed(x, y, sigma, inside)


def own_positions(records: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where the boat itself put its soundings: its position plus the across-track offset along
    its own heading (local ENU, m)."""
    across = records["range_m"].astype(float) * np.sin(records["angle_rad"].astype(float))
    h = records["heading_rad"].astype(float)
    return (
        records["x_m"] + across * np.sin(h),
        records["y_m"] - across * np.cos(h),
    )


def vertical_sigma_m(log: RecoveredLog) -> np.ndarray:
    """Each sounding's vertical 1σ, m: the sounder's data sheet as the boat's sonar states it
    (:meth:`simulator.sonar.SonarSpec.sigma_m`, ``(a + b·depth) / cos(angle)``), ``a``, ``b``
    from the log's ``sonar`` metadata."""
    try:
        spec = SonarSpec(
            sigma_a_m=float(log.sonar.get("sigma_a_m", DEFAULT_SIGMA_A_M)),
            sigma_b=float(log.sonar.get("sigma_b", DEFAULT_SIGMA_B)),
        )
    except (SimulatorParameterError, TypeError, ValueError) as exc:
        raise MergeError(f"{log.path}: the sonar's noise model: {exc}") from None
    return spec.sigma_m(log.records["depth_m"], log.records["angle_rad"])


# ------------------------------------------------------------------------------------ the grid
class GridArrays(NamedTuple):
    """A grid on the survey lattice: cell ``(i0 + col, j0 + row)`` at ``[row, col]``, row 0 the
    southernmost. Depth and u95 m (NaN where no hit), hits a count."""

    i0: int
    j0: int
    cell_m: float
    depth_m: np.ndarray
    u95_m: np.ndarray
    hits: np.ndarray
    min_m: np.ndarray
    max_m: np.ndarray


def grid_soundings(
    x_m: np.ndarray, y_m: np.ndarray, depth_m: np.ndarray, sigma_m: np.ndarray, cell_m: float
) -> GridArrays:
    """Grid soundings (local ENU m, depth m positive down, vertical 1σ m) into cells of
    ``cell_m`` on the survey lattice (:func:`dialect.soundings.cell_of`).

    Per cell: the inverse-variance mean depth; its 1σ the larger of the formal one
    (``1/√Σw``) and the weighted spread over √hits; u95 = 1.96 σ. Non-finite rows are ignored.
    """
    x_m, y_m = np.asarray(x_m, float), np.asarray(y_m, float)
    depth_m, sigma_m = np.asarray(depth_m, float), np.asarray(sigma_m, float)
    ok = np.isfinite(x_m) & np.isfinite(y_m) & np.isfinite(depth_m) & (sigma_m > 0)
    x_m, y_m, depth_m, sigma_m = x_m[ok], y_m[ok], depth_m[ok], sigma_m[ok]
    if not x_m.size:
        raise MergeError("no sounding to grid")
    i = np.floor(x_m / cell_m).astype(np.int64)
    j = np.floor(y_m / cell_m).astype(np.int64)
    i0, j0 = int(i.min()), int(j.min())
    nx, ny = int(i.max()) - i0 + 1, int(j.max()) - j0 + 1
    if nx * ny > MAX_CELLS:
        raise MergeError(
            f"the soundings span {nx} × {ny} cells of {cell_m} m (more than {MAX_CELLS}): "
            "a stray position?"
        )
    flat = (j - j0) * nx + (i - i0)
    size = nx * ny
    w = 1.0 / (sigma_m * sigma_m)
    hits = np.bincount(flat, minlength=size)
    sw = np.bincount(flat, w, size)
    swd = np.bincount(flat, w * depth_m, size)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = swd / sw
        res = depth_m - mean[flat]
        spread2 = np.bincount(flat, w * res * res, size) / sw  # weighted variance
        sigma = np.maximum(np.sqrt(1.0 / sw), np.sqrt(spread2 / np.maximum(hits, 1)))
    lo = np.full(size, np.inf)
    hi = np.full(size, -np.inf)
    np.minimum.at(lo, flat, depth_m)
    np.maximum.at(hi, flat, depth_m)
    empty = hits == 0
    for arr in (mean, sigma, lo, hi):
        arr[empty] = np.nan
    shape = (ny, nx)
    return GridArrays(
        i0,
        j0,
        float(cell_m),
        mean.reshape(shape),
        (1.96 * sigma).reshape(shape),
        hits.reshape(shape),
        lo.reshape(shape),
        hi.reshape(shape),
    )


# ------------------------------------------------------------------------------------- files
def local_proj(origin: tuple[float, float, float]) -> str:
    """The PROJ string of the fleet's local ENU tangent plane (orthographic at the origin)."""
    return f"+proj=ortho +lat_0={origin[0]!r} +lon_0={origin[1]!r} +ellps=WGS84 +units=m"


def local_crs(origin: tuple[float, float, float]) -> Any:
    """:func:`local_proj` as a pyproj CRS."""
    from pyproj import CRS

    return CRS.from_proj4(local_proj(origin))


def write_geotiff(path: str | Path, grid: GridArrays, origin: tuple[float, float, float]) -> None:
    """``bathymetry.tif``: float32 bands depth (m, positive down), u95 (m), hits; north up; the
    CRS :func:`local_crs`; NaN where no data."""
    import rasterio
    from affine import Affine
    from rasterio.crs import CRS as RioCRS

    c = grid.cell_m
    ny, nx = grid.depth_m.shape
    transform = Affine(c, 0.0, grid.i0 * c, 0.0, -c, (grid.j0 + ny) * c)  # west, north; north up
    bands = [grid.depth_m, grid.u95_m, grid.hits.astype(np.float32)]
    with rasterio.open(
        path,
        "w",
        driver="GTiff",
        width=nx,
        height=ny,
        count=3,
        dtype="float32",
        crs=RioCRS.from_wkt(local_crs(origin).to_wkt()),
        transform=transform,
        nodata=np.nan,
        compress="deflate",
    ) as dst:
        for b, (arr, name, unit) in enumerate(
            zip(bands, ("depth", "u95", "hits"), ("m", "m", "1")), start=1
        ):
            dst.write(np.flipud(arr).astype(np.float32), b)  # row 0 north
            dst.set_band_description(b, name)
            dst.update_tags(b, units=unit)
        dst.update_tags(
            positive="down", datum="water surface at the transducer's time (no tide reduction)"
        )


def compare_live(
    grid: GridArrays, origin: tuple[float, float, float], live: str | Path, worst: int = 20
) -> dict[str, Any]:
    """Where the final grid disagrees with a live grid GeoTIFF (band 1 depth, band 2 u95 if
    present): the RMS and mean difference (final - live, m) over the cells both have, and the
    cells whose difference is beyond twice their combined u95 (the ``worst`` largest listed)."""
    import rasterio
    import rasterio.errors
    import rasterio.transform
    from pyproj import CRS, Transformer

    c = grid.cell_m
    rows, cols = np.nonzero(grid.hits > 0)
    xc = (grid.i0 + cols + 0.5) * c
    yc = (grid.j0 + rows + 0.5) * c
    try:
        with rasterio.open(live) as src:
            if src.crs is None:
                raise MergeError(f"{live}: the live grid states no CRS")
            theirs = CRS.from_wkt(src.crs.to_wkt())
            ours = local_crs(origin)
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
    fd = grid.depth_m[rows, cols]
    fu = grid.u95_m[rows, cols]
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
                "i": int(grid.i0 + cols[k]),
                "j": int(grid.j0 + rows[k]),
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
) -> dict[str, Any]:
    """The final grid from ``logs`` re-georeferenced with ``tlog``'s smoothed track; writes
    ``out/bathymetry.tif`` and ``out/merge.json`` and returns the figures.

    Every log must share one origin (and ``gcs_origin``, the state DB's, when given), and every
    log must have soundings inside its vessel's track; else :class:`MergeError` naming the file.
    """
    if not cell_m > 0:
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
    tracks = tracks_from_tlog(tlog, config)
    xs, ys, ds, ss = [], [], [], []
    per_log = []
    for log in read:
        track = tracks.get(log.sysid)  # a single-network replay: the vessel id is the sysid
        if track is None:
            raise MergeError(
                f"{log.path}: vessel {log.sysid} has no fused track in {tlog} "
                f"(vessels there: {sorted(tracks) or 'none'})"
            )
        rec = log.records
        placed = georeference(rec["t_ms"] * 1e-3, rec["range_m"], rec["angle_rad"], track)
        n_in = int(placed.inside.sum())
        if rec.size and not n_in:
            raise MergeError(
                f"{log.path}: its {rec.size} soundings (t {rec['t_ms'].min() / 1e3:.3f}–"
                f"{rec['t_ms'].max() / 1e3:.3f} s) are outside vessel {log.sysid}'s fused track "
                f"in {tlog} ({track.t_s[0]:.3f}–{track.t_s[-1]:.3f} s)"
            )
        ox, oy = own_positions(rec)
        shift = np.hypot(placed.x_m - ox, placed.y_m - oy)
        sig = vertical_sigma_m(log)
        xs.append(placed.x_m[placed.inside])
        ys.append(placed.y_m[placed.inside])
        ds.append(rec["depth_m"][placed.inside].astype(float))
        ss.append(sig[placed.inside])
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
                "shift_m": _stats(shift),
                "mean_shift_xy_m": [
                    round(float(np.nanmean(placed.x_m - ox)), 4) if n_in else None,
                    round(float(np.nanmean(placed.y_m - oy)), 4) if n_in else None,
                ],
                "horizontal_sigma_m": _stats(placed.sigma_h_m),
                "track": {
                    "states": int(track.t_s.size),
                    "intervals": int(track.segment.max()) + 1,
                    "t_s": [round(float(track.t_s[0]), 3), round(float(track.t_s[-1]), 3)],
                    "smoothed_minus_filtered_m": _stats(np.hypot(dfx, dfy)),
                },
            }
        )
    grid = grid_soundings(
        np.concatenate(xs), np.concatenate(ys), np.concatenate(ds), np.concatenate(ss), cell_m
    )
    outdir = Path(out)
    outdir.mkdir(parents=True, exist_ok=True)
    tif = outdir / "bathymetry.tif"
    write_geotiff(tif, grid, origin)
    have = grid.hits > 0
    figures: dict[str, Any] = {
        "schema": "oceano.survey.merge/1",
        "tlog": str(tlog),
        "origin": {"lat_deg": origin[0], "lon_deg": origin[1], "alt_m": origin[2]},
        "crs": local_proj(origin),
        "cell_m": cell_m,
        "surveys": list(surveys),
        "grid": {
            "file": str(tif),
            "i0": grid.i0,
            "j0": grid.j0,
            "shape": list(grid.depth_m.shape),
            "cells": int(have.sum()),
            "soundings": int(grid.hits.sum()),
            "depth_m": {
                "min": round(float(np.nanmin(grid.depth_m)), 3),
                "max": round(float(np.nanmax(grid.depth_m)), 3),
            },
            "u95_m": _stats(grid.u95_m[have]),
            "least_depth_m": round(float(np.nanmin(grid.min_m)), 3),
        },
        "logs": per_log,
    }
    if live is not None:
        figures["live"] = compare_live(grid, origin, live)
    (outdir / "merge.json").write_text(json.dumps(figures, indent=1))
    return figures


__all__ = [
    "MAGIC",
    "SOUNDING_DTYPE",
    "GridArrays",
    "MergeError",
    "Placed",
    "RecoveredLog",
    "Track",
    "compare_live",
    "georeference",
    "grid_soundings",
    "local_crs",
    "local_proj",
    "merge",
    "own_positions",
    "read_sounding_log",
    "tracks_from_tlog",
    "vertical_sigma_m",
    "write_geotiff",
]
