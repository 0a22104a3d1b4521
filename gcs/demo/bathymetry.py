"""``oceano demo --survey``'s chart: the live grid the GCS built over the radio, the final grid
merged from the boats' logs, both held against the seabed the boats sailed over.

The demo's boats carry a multibeam over a known seabed (``--seabed FILE``, or the bundled
synthetic Limfjord seabed), grid on board and send their cells over the radio; each logs every
sounding (``soundings/boat_<id>.snd``). At the end :func:`write_bathymetry` writes, beside the
survey's coverage report:

- ``bathymetry_live.tif`` and ``bathymetry_live.nc``: the GCS's live grid as its state DB holds
  it (GeoTIFF bands depth, u95, hits; netCDF CF-1.8), in the fleet's local tangent plane;
- ``bathymetry.tif``, ``bathymetry.nc`` and ``merge.json``: the final grid, every logged
  sounding re-georeferenced with the GCS's fused track smoothed forward and backward and gridded
  as on board (:func:`gcs.survey.merge.merge`), and where it disagrees with the live one;
- ``bathymetry.png``: the live grid's depth with contours, its holidays and the boats' tracks;

and returns the summary's ``bathymetry``: per grid the cells with data, the RMS error against
the true seabed at the cells' centres, the share within half the Order 1a TVU, the honesty of
the stated uncertainty (RMS error over RMS σ), the compliant share, and the least depth found
against the true one; plus the order and the infill the desk gave the boats.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from .config import DemoConfig

#: Where the boats' sounding logs go in the demo's output folder.
SOUNDINGS_DIR = "soundings"


def seabed_of(cfg: DemoConfig, origin):
    """The seabed the demo's boats sail over, in ``origin``'s local frame."""
    from simulator.seabed import limfjord_seabed, load_seabed

    if cfg.seabed in (None, "limfjord"):
        return limfjord_seabed(origin)
    return load_seabed(cfg.seabed, origin)


def true_least_depth(seabed, layers) -> tuple[float, tuple[float, float]]:
    """The seabed's least depth (m) over the cells of ``layers`` in the survey area and where."""
    x, y = np.meshgrid(layers.x_m(), layers.y_m())
    # Sampled at 1 m: a shoal's top is a point, not a cell's centre.
    xs = np.arange(x.min() - layers.cell_m / 2, x.max() + layers.cell_m / 2, 1.0)
    ys = np.arange(y.min() - layers.cell_m / 2, y.max() + layers.cell_m / 2, 1.0)
    gx, gy = np.meshgrid(xs, ys)
    inside = _in_area(layers, gx, gy)
    d = np.where(inside, seabed.depth_m(gx, gy), np.nan)
    k = int(np.nanargmin(d))
    return float(d.flat[k]), (float(gx.flat[k]), float(gy.flat[k]))


def _in_area(layers, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    c = layers.cell_m
    col = np.floor(x / c).astype(int) - layers.i0
    row = np.floor(y / c).astype(int) - layers.j0
    ok = (col >= 0) & (row >= 0) & (col < layers.in_area.shape[1]) & (row < layers.in_area.shape[0])
    out = np.zeros(x.shape, bool)
    out[ok] = layers.in_area[row[ok], col[ok]]
    return out


def grid_figures(
    depth: np.ndarray,
    u95: np.ndarray,
    hits: np.ndarray,
    x_m: np.ndarray,
    y_m: np.ndarray,
    in_area: np.ndarray,
    seabed,
    order: str = "1a",
) -> dict[str, Any]:
    """One grid against the truth: ``depth``, ``u95`` (m), ``hits`` on rows ``y_m`` and columns
    ``x_m`` (cell centres, local ENU m), ``in_area`` the survey area's cells."""
    from gcs.survey.s44 import tvu_m

    gx, gy = np.meshgrid(x_m, y_m)
    truth = seabed.depth_m(gx, gy)
    has = in_area & np.isfinite(depth) & (hits > 0) & np.isfinite(truth)
    n_area = int(in_area.sum())
    if not has.any():
        return {"cells": n_area, "with_data": 0}
    err = depth[has] - truth[has]
    sigma = u95[has] / 1.96
    tvu = tvu_m(truth[has], order)
    compliant = (u95[has] <= tvu_m(depth[has], order)) & (hits[has] >= 5)
    least = int(np.argmin(depth[has]))
    return {
        "cells": n_area,
        "with_data": int(has.sum()),
        "rmse_m": round(float(np.sqrt(np.mean(err**2))), 4),
        "max_abs_error_m": round(float(np.max(np.abs(err))), 3),
        "within_half_tvu_share": round(float(np.mean(np.abs(err) <= 0.5 * tvu)), 4),
        "honesty": round(float(np.sqrt(np.mean(err**2)) / np.sqrt(np.mean(sigma**2))), 3)
        if np.all(np.isfinite(sigma)) and np.any(sigma > 0)
        else None,
        "compliant_share": round(float(compliant.sum()) / n_area, 4),
        "least_depth_m": round(float(depth[has][least]), 3),
        "least_depth_xy_m": [round(float(gx[has][least]), 1), round(float(gy[has][least]), 1)],
    }


def _final_layers(path: Path, layers):
    """The final GeoTIFF's depth, u95 and hits on the live grid's cells (None: no file)."""
    import rasterio

    if not path.exists():
        return None
    with rasterio.open(path) as src:
        depth, u95, hits = (src.read(k).astype(float) for k in (1, 2, 3))
        t = src.transform
    c = layers.cell_m
    # The file's rows run north to south from its top-left corner; the live layers' south to north.
    cols = np.round((layers.x_m() - t.c) / t.a - 0.5).astype(int)
    rows = np.round((layers.y_m() - t.f) / t.e - 0.5).astype(int)
    if abs(t.a - c) > 1e-6:
        return None  # another lattice: not comparable cell by cell
    out = [np.full(layers.depth_m.shape, np.nan) for _ in range(3)]
    rr, cc = np.meshgrid(rows, cols, indexing="ij")
    ok = (rr >= 0) & (cc >= 0) & (rr < depth.shape[0]) & (cc < depth.shape[1])
    for o, band in zip(out, (depth, u95, hits)):
        o[ok] = band[rr[ok], cc[ok]]
    out[2] = np.nan_to_num(out[2]).astype(int)
    return out


def write_bathymetry(cfg: DemoConfig, book, log) -> dict[str, Any] | None:
    """The chart's files in ``cfg.out`` and the summary's ``bathymetry`` (None: no soundings)."""
    from gcs.survey.exports import write_geotiff, write_netcdf, write_report_png
    from gcs.survey.merge import merge
    from planner import bundled_mission_path, load_mission

    grid = getattr(book, "grid", None)
    if grid is None or grid.with_data == 0:
        log("bathymetry: the GCS's live grid has no soundings")
        return None
    origin = load_mission(bundled_mission_path()).origin
    out = cfg.out
    layers = grid.layers()
    seabed = seabed_of(cfg, origin)
    write_geotiff(grid, origin, out / "bathymetry_live.tif")
    write_netcdf(grid, origin, out / "bathymetry_live.nc")
    try:
        write_report_png(
            grid, out / "bathymetry.png", holidays=grid.holidays(), title="live bathymetry"
        )
    except Exception as exc:  # a plot is a convenience
        log(f"bathymetry plot failed: {exc}")
    order = grid.order.name
    live = grid_figures(
        layers.depth_m,
        layers.u95_m,
        layers.hits,
        layers.x_m(),
        layers.y_m(),
        layers.in_area,
        seabed,
        order,
    )
    live["compliant_share"] = round(grid.compliant_share(), 4)  # the GCS's own judgement
    figures: dict[str, Any] = {"order": order, "cell_m": grid.cell_m, "live": live}
    logs = sorted((out / SOUNDINGS_DIR).glob("boat_*.snd"))
    if logs:
        try:
            m = merge(
                logs,
                out / "gcs.tlog",
                out,
                cell_m=grid.cell_m,
                live=out / "bathymetry_live.tif",
                area=book.area,
                order=grid.order.name,
            )
            figures["merge"] = {k: m[k] for k in ("soundings", "live") if k in m}
        except Exception as exc:  # the live chart stands without the final one
            log(f"bathymetry: final merge failed: {exc}")
        final = _final_layers(out / "bathymetry.tif", layers)
        if final is not None:
            figures["final"] = grid_figures(
                *final, layers.x_m(), layers.y_m(), layers.in_area, seabed, order
            )
    true_min, true_xy = true_least_depth(seabed, layers)
    figures["true_least_depth_m"] = round(true_min, 3)
    figures["true_least_depth_xy_m"] = [round(true_xy[0], 1), round(true_xy[1], 1)]
    figures["infill"] = dict(getattr(book, "infill_stats", {}) or {})
    (out / "bathymetry.json").write_text(json.dumps(figures, indent=1))
    log(
        f"bathymetry: live grid {live['with_data']} of {live['cells']} cells, "
        f"{100 * live['compliant_share']:.1f} % S-44 {order} compliant, RMSE "
        f"{live.get('rmse_m', float('nan')):.3f} m against the seabed; files in {out}"
    )
    return figures


__all__ = ["SOUNDINGS_DIR", "grid_figures", "seabed_of", "true_least_depth", "write_bathymetry"]
