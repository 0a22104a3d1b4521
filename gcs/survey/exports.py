"""The live grid as chart files: GeoTIFF, netCDF-CF 1.8 and a report PNG (I/O, at the edge).

The CRS of every file is the fleet's own local ENU tangent plane, written as the orthographic
projection centred on the mission origin, ``+proj=ortho +lat_0=LAT +lon_0=LON +datum=WGS84
+units=m`` (its WKT from pyproj): PROJ's ellipsoidal orthographic maps a point of the ellipsoid to
its east and north on the origin's tangent plane, which is the frame the boats grid in (the
difference from :func:`planner.geodesy.to_local` is the drop of the tangent plane below the
ellipsoid, micrometres of horizontal position at a few km). So the cells are written exactly as
they were merged, squares of ``cell_m`` on the lattice of :mod:`dialect.soundings`, with no
resampling; reprojecting to the origin's UTM zone would rotate the lattice by the meridian
convergence (about 1.6° at the Limfjord) and resample depth and hit counts. GDAL, QGIS and
xarray read the projection; any of them can warp to UTM or EPSG:4326 afterwards.

Depth is metres positive down; uncertainty is the 95 % vertical uncertainty (``u95``); hits the
soundings merged into each cell. Cells without data are the nodata value (NaN; 0 hits).
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from planner.geodesy import GeoOrigin

from ..errors import ExportError
from .grid import GridLayers, LiveGrid

NODATA = np.nan


def local_crs_wkt(origin: GeoOrigin) -> str:
    """WKT of the local ENU tangent plane at ``origin`` (orthographic, WGS 84, metres)."""
    from pyproj import CRS

    return str(
        CRS.from_proj4(
            f"+proj=ortho +lat_0={origin.lat_deg!r} +lon_0={origin.lon_deg!r} +x_0=0 +y_0=0 "
            "+datum=WGS84 +units=m +no_defs"
        ).to_wkt()
    )


def _layers(grid: LiveGrid | GridLayers) -> GridLayers:
    return grid.layers() if isinstance(grid, LiveGrid) else grid


def write_geotiff(grid: LiveGrid | GridLayers, origin: GeoOrigin, path: str | os.PathLike) -> Path:
    """A GeoTIFF of three float32 bands, ``depth`` (m), ``uncertainty`` (u95, m) and ``hits``,
    over the area's cells, north up, nodata NaN, in the local tangent plane's CRS."""
    import rasterio  # type: ignore[import-untyped]
    from rasterio.transform import Affine  # type: ignore[import-untyped]

    lay = _layers(grid)
    ny, nx = lay.depth_m.shape
    c = lay.cell_m
    transform = Affine(c, 0.0, lay.i0 * c, 0.0, -c, (lay.j0 + ny) * c)  # north-up rows
    bands = [
        ("depth", lay.depth_m),
        ("uncertainty", lay.u95_m),
        ("hits", np.where(lay.hits > 0, lay.hits, np.nan)),
    ]
    out = Path(path)
    try:
        with rasterio.open(
            out,
            "w",
            driver="GTiff",
            width=nx,
            height=ny,
            count=len(bands),
            dtype="float32",
            crs=local_crs_wkt(origin),
            transform=transform,
            nodata=NODATA,
            compress="deflate",
        ) as dst:
            for b, (name, arr) in enumerate(bands, start=1):
                dst.write(np.flipud(arr).astype(np.float32), b)  # row 0 is the north edge
                dst.set_band_description(b, name)
            dst.update_tags(units="m", depth_positive="down", uncertainty="95 % vertical (u95), m")
    except (OSError, rasterio.errors.RasterioError) as exc:
        raise ExportError(f"GeoTIFF {out}: {exc}") from exc
    return out


def write_netcdf(
    grid: LiveGrid | GridLayers,
    origin: GeoOrigin,
    path: str | os.PathLike,
    source: str = "live grid of the boats' cell summaries (oceano.gcs.survey.grid)",
) -> Path:
    """A CF-1.8 netCDF: projected ``x``/``y`` cell centres (m), a ``crs`` grid mapping (with
    ``crs_wkt``), ``depth`` (positive down), ``uncertainty`` (u95) and ``hits``; ``lat``/``lon``
    of the centres as auxiliary coordinates."""
    import xarray as xr
    from pyproj import CRS, Transformer

    lay = _layers(grid)
    wkt = local_crs_wkt(origin)
    crs = CRS.from_wkt(wkt)
    x, y = lay.x_m(), lay.y_m()
    gx, gy = np.meshgrid(x, y)
    lon, lat = Transformer.from_crs(crs, CRS.from_epsg(4326), always_xy=True).transform(gx, gy)
    mapping = crs.to_cf()
    mapping["crs_wkt"] = wkt
    ds = xr.Dataset(
        {
            "depth": (
                ("y", "x"),
                lay.depth_m.astype(np.float32),
                {
                    "standard_name": "sea_floor_depth_below_sea_surface",
                    "long_name": "depth of the sea floor at the cell's centre (boats' plane fits, "
                    "merged by inverse variance)",
                    "units": "m",
                    "positive": "down",
                    "grid_mapping": "crs",
                    "ancillary_variables": "uncertainty hits",
                    "coordinates": "lat lon",
                },
            ),
            "uncertainty": (
                ("y", "x"),
                lay.u95_m.astype(np.float32),
                {
                    "long_name": "95 % total vertical uncertainty of depth (1.96 sigma)",
                    "units": "m",
                    "grid_mapping": "crs",
                    "coordinates": "lat lon",
                },
            ),
            "hits": (
                ("y", "x"),
                lay.hits.astype(np.int32),
                {
                    "long_name": "soundings merged into the cell",
                    "units": "1",
                    "grid_mapping": "crs",
                    "coordinates": "lat lon",
                },
            ),
            "crs": ((), np.int32(0), mapping),
        },
        coords={
            "x": (
                "x",
                x,
                {
                    "standard_name": "projection_x_coordinate",
                    "long_name": "east of the origin (cell centre)",
                    "units": "m",
                    "axis": "X",
                },
            ),
            "y": (
                "y",
                y,
                {
                    "standard_name": "projection_y_coordinate",
                    "long_name": "north of the origin (cell centre)",
                    "units": "m",
                    "axis": "Y",
                },
            ),
            "lat": (("y", "x"), lat, {"standard_name": "latitude", "units": "degrees_north"}),
            "lon": (("y", "x"), lon, {"standard_name": "longitude", "units": "degrees_east"}),
        },
        attrs={
            "Conventions": "CF-1.8",
            "title": "Oceano survey bathymetry",
            "source": source,
            "cell_m": lay.cell_m,
            "origin_lat_deg": origin.lat_deg,
            "origin_lon_deg": origin.lon_deg,
        },
    )
    out = Path(path)
    enc: dict[str, dict[str, Any]] = {
        "depth": {"_FillValue": np.float32(np.nan), "zlib": True},
        "uncertainty": {"_FillValue": np.float32(np.nan), "zlib": True},
        "hits": {"zlib": True},
    }
    try:
        ds.to_netcdf(out, engine="netcdf4", encoding=enc)
    except (OSError, ValueError, RuntimeError) as exc:
        raise ExportError(f"netCDF {out}: {exc}") from exc
    return out


def write_report_png(
    grid: LiveGrid | GridLayers,
    path: str | os.PathLike,
    holidays: Iterable = (),
    tracks: dict[int, np.ndarray] | None = None,
    title: str = "",
) -> Path:
    """A PNG: depth (colours, legend), contours, holidays (red outlines, local ENU polygons) and
    tracks (``vessel -> (N, 2)`` local ENU, m) if given."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lay = _layers(grid)
    c = lay.cell_m
    ny, nx = lay.depth_m.shape
    extent = (lay.i0 * c, (lay.i0 + nx) * c, lay.j0 * c, (lay.j0 + ny) * c)
    fig, ax = plt.subplots(figsize=(9, 6))
    try:
        depth = np.where(lay.in_area, lay.depth_m, np.nan)
        im = ax.imshow(depth, origin="lower", extent=extent, cmap="viridis_r", interpolation="none")
        fig.colorbar(im, ax=ax, label="depth, m (positive down)")
        if np.isfinite(depth).sum() >= 4 and np.nanmax(depth) > np.nanmin(depth):
            cs = ax.contour(lay.x_m(), lay.y_m(), depth, colors="k", linewidths=0.5)
            ax.clabel(cs, fontsize=7, fmt="%.1f")
        for poly in holidays:
            for g in getattr(poly, "geoms", [poly]):
                if hasattr(g, "exterior"):
                    ax.plot(*g.exterior.xy, color="#d62728", lw=1.0)
        for vid, t in sorted((tracks or {}).items()):
            t = np.asarray(t, float).reshape(-1, 2)
            if len(t):
                ax.plot(t[:, 0], t[:, 1], lw=0.8, label=f"boat {vid}")
        if tracks:
            ax.legend(loc="best", fontsize=8)
        ax.set_aspect("equal")
        ax.set_xlabel("east, m")
        ax.set_ylabel("north, m")
        ok = lay.ok & lay.in_area
        share = ok.sum() / max(int(lay.in_area.sum()), 1)
        ax.set_title(title or f"bathymetry: {100 * share:.1f} % of the area's cells compliant")
        out = Path(path)
        try:
            fig.savefig(out, dpi=120, bbox_inches="tight")
        except OSError as exc:
            raise ExportError(f"report PNG {out}: {exc}") from exc
    finally:
        plt.close(fig)
    return out


__all__ = ["local_crs_wkt", "write_geotiff", "write_netcdf", "write_report_png"]
