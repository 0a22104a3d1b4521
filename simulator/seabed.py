"""The simulated sea floor: depth (m, positive down) at local ENU points, from a file or a formula.

A :class:`Seabed` answers one question, vectorised: how deep is the water at these points of the
mission's local ENU frame (x east, y north, metres around a :class:`planner.GeoOrigin`)? Depth is
metres below the water surface, positive down, no tide; NaN where the seabed is unknown (land, or
outside the data), which a sounder reports as no bottom.

Files say where they are in their own CRS, so a query goes the way a GIS would take it: local ENU
→ WGS-84 latitude/longitude (:func:`planner.geodesy.to_geodetic`, pymap3d) → the file's CRS
(one pyproj ``Transformer``, ``always_xy``) → bilinear interpolation between the four nearest
grid nodes (NaN if any of them is NaN: unknown water is never invented). :func:`load_seabed`
reads, by extension:

* GeoTIFF (``.tif``, ``.tiff``; rasterio): one band (or the band described ``depth``), metres
  positive down, in any CRS the file states; nodata is NaN. North-up grids only (no rotation).
* netCDF-CF (``.nc``, ``.nc4``, ``.cdf``; xarray): a 2-D variable ``depth`` (positive down) or
  ``elevation`` (positive up: depth = −elevation), on 1-D ``lat``/``lon`` coordinates (degrees,
  WGS-84 unless a grid mapping says otherwise) or projected ``x``/``y`` coordinates whose CRS the
  variable's ``grid_mapping`` states (``crs_wkt`` or ``spatial_ref``).
* XYZ CSV (``.csv``, ``.xyz``, ``.txt``): rows ``lon,lat,depth`` (WGS-84 degrees, m positive
  down), an optional header line; scattered points, interpolated linearly on their Delaunay
  triangulation in the local frame (scipy ``LinearNDInterpolator``), NaN outside their hull.

A grid's nodes are its pixel centres, so the outer half pixel of a GeoTIFF is NaN. Bilinear
interpolation's error is at most ``h²/8 · max|∂²d|`` for node spacing ``h``: the tests state it
per file.

:func:`limfjord_seabed` is the bundled synthetic sea floor of the demo's survey area east of
Limfjordsbroen (``planner/data/limfjord_survey.geojson``): a formula, deterministic, 2–15 m, with
a dredged channel crossing the area and a shoal whose least depth and position are the constants
``LIMFJORD_SHOAL_*`` (a demo's summary checks the survey found them). Not for navigation.

The writers (:func:`write_geotiff`, :func:`write_netcdf`, :func:`write_xyz`) and :func:`grid_of`
(a seabed sampled on a grid in a CRS) make the files the tests and end-to-end runs load.
rasterio and xarray are imported where a file is read or written: a simulated boat that sails
the bundled seabed does not pay their import.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
from pyproj import CRS, Transformer

from planner.geodesy import GeoOrigin, to_geodetic, to_local
from simulator.errors import SeabedFileError, SimulatorParameterError, SimulatorShapeError

if TYPE_CHECKING:
    import xarray as xr

#: Depth as a function of local ENU points: ``depth_m = fn(x_m, y_m)`` (arrays of one shape).
DepthFunction = Callable[[np.ndarray, np.ndarray], np.ndarray]

GEOTIFF_SUFFIXES = (".tif", ".tiff")
NETCDF_SUFFIXES = (".nc", ".nc4", ".cdf")
XYZ_SUFFIXES = (".csv", ".xyz", ".txt")


class Seabed:
    """Depth (m, positive down) at points of one mission origin's local ENU frame.

    Parameters
    ----------
    depth_fn : callable
        ``depth_fn(x_m, y_m) -> depth_m`` on float arrays of one shape; NaN where unknown.
    origin : GeoOrigin
        The local frame's origin.
    name : str
        Where the seabed came from (a file's path, ``"limfjord (synthetic)"``), for messages.
    grid : SeabedGrid, optional
        The grid it was loaded from, if any.
    """

    __slots__ = ("_fn", "grid", "name", "origin")

    def __init__(
        self,
        depth_fn: DepthFunction,
        origin: GeoOrigin,
        name: str,
        grid: SeabedGrid | None = None,
    ) -> None:
        self._fn = depth_fn
        self.origin = origin
        self.name = name
        self.grid = grid

    def depth_m(self, x_m: npt.ArrayLike, y_m: npt.ArrayLike) -> np.ndarray:
        """Depth (m, positive down; NaN unknown) at local ENU points ``(x_m, y_m)`` (m)."""
        x = np.asarray(x_m, dtype=float)
        y = np.asarray(y_m, dtype=float)
        if x.shape != y.shape:
            raise SimulatorShapeError(f"seabed query: x_m {x.shape} and y_m {y.shape} differ")
        return np.asarray(self._fn(x, y), dtype=float).reshape(x.shape)

    @classmethod
    def from_grid(cls, grid: SeabedGrid, origin: GeoOrigin, name: str = "grid") -> Seabed:
        """A seabed sampled bilinearly from ``grid`` (in its CRS, or in ``origin``'s ENU)."""
        if grid.crs is None:
            return cls(grid.sample, origin, name, grid)
        crs = CRS.from_user_input(grid.crs)
        if crs.is_geographic and crs.equals(CRS.from_epsg(4326), ignore_axis_order=True):
            to_crs = None
        else:
            to_crs = Transformer.from_crs(CRS.from_epsg(4326), crs, always_xy=True)

        def depth(x: np.ndarray, y: np.ndarray) -> np.ndarray:
            lat, lon = to_geodetic(x, y, origin)
            if to_crs is None:
                return grid.sample(lon, lat)
            gx, gy = to_crs.transform(lon, lat)
            return grid.sample(np.asarray(gx, dtype=float), np.asarray(gy, dtype=float))

        local = _in_local_frame(grid, crs, origin, depth)
        return cls(depth if local is None else local.sample, origin, name, grid)

    def __repr__(self) -> str:
        return f"Seabed({self.name!r}, origin={self.origin})"


#: A file's grid is resampled into the local frame at this fraction of its own node spacing, and
#: only up to this many nodes (beyond: every query goes through the CRS, as exact and slower).
LOCAL_STEP_FRACTION = 0.5
LOCAL_MAX_NODES = 4_000_000


def _in_local_frame(grid, crs: CRS, origin: GeoOrigin, exact) -> SeabedGrid | None:
    """``grid`` (in its CRS) resampled once onto a regular grid of ``origin``'s local ENU frame,
    at :data:`LOCAL_STEP_FRACTION` of its node spacing: a sonar then pays a bilinear lookup a
    query instead of a local → lat/lon → CRS transform (1.36 ms against 0.43 ms a 64-beam ping,
    measured), within the file's own interpolation error. None: too large, or not in metres or
    degrees (then each query is transformed)."""
    units = {a.unit_name for a in crs.axis_info}
    lat0 = math.radians(origin.lat_deg)
    if crs.is_geographic:
        step = min(float(np.min(np.diff(grid.y))) * 111_320.0,
                   float(np.min(np.diff(grid.x))) * 111_320.0 * math.cos(lat0))  # fmt: skip
        to_geo = None
    elif units <= {"metre", "meter"}:
        step = float(min(np.min(np.diff(grid.x)), np.min(np.diff(grid.y))))
        to_geo = Transformer.from_crs(crs, CRS.from_epsg(4326), always_xy=True)
    else:
        return None
    step *= LOCAL_STEP_FRACTION
    # The grid's outline in the local frame (its edges, 64 points each).
    ex = np.concatenate([np.linspace(grid.x[0], grid.x[-1], 64)] * 2
                        + [np.full(64, grid.x[0]), np.full(64, grid.x[-1])])  # fmt: skip
    ey = np.concatenate([np.full(64, grid.y[0]), np.full(64, grid.y[-1])]
                        + [np.linspace(grid.y[0], grid.y[-1], 64)] * 2)  # fmt: skip
    lon, lat = (ex, ey) if to_geo is None else to_geo.transform(ex, ey)
    lx, ly = to_local(np.asarray(lat, float), np.asarray(lon, float), origin)
    nx = int(math.ceil((np.max(lx) - np.min(lx)) / step)) + 1
    ny = int(math.ceil((np.max(ly) - np.min(ly)) / step)) + 1
    if not (step > 0 and nx >= 2 and ny >= 2 and nx * ny <= LOCAL_MAX_NODES):
        return None
    x = np.min(lx) + step * np.arange(nx)
    y = np.min(ly) + step * np.arange(ny)
    gx, gy = np.meshgrid(x, y)
    return SeabedGrid(x, y, exact(gx, gy), None)


@dataclass(frozen=True, eq=False)
class SeabedGrid:
    """Depth on a rectilinear grid of nodes, in a stated CRS.

    Attributes
    ----------
    x, y : ndarray, shape (nx,), (ny,)
        Node coordinates along the CRS's first (easting/longitude) and second
        (northing/latitude) axis, strictly ascending; at least two each.
    depth_m : ndarray, shape (ny, nx)
        Depth at the nodes (m, positive down; NaN unknown), row ``k`` at ``y[k]``.
    crs : str or None
        The CRS (anything ``pyproj.CRS.from_user_input`` reads: ``"EPSG:32632"``, WKT); None: the
        local ENU frame of the seabed's origin (metres).
    """

    x: np.ndarray
    y: np.ndarray
    depth_m: np.ndarray
    crs: str | None

    def __post_init__(self) -> None:
        x = np.asarray(self.x, dtype=float)
        y = np.asarray(self.y, dtype=float)
        z = np.asarray(self.depth_m, dtype=float)
        if x.ndim != 1 or y.ndim != 1 or x.size < 2 or y.size < 2:
            raise SimulatorShapeError(
                f"seabed grid axes have shapes {x.shape}, {y.shape}: need 1-D, >= 2 nodes each"
            )
        if z.shape != (y.size, x.size):
            raise SimulatorShapeError(
                f"seabed grid depth_m has shape {z.shape}: need (ny, nx) = ({y.size}, {x.size})"
            )
        if not (np.all(np.diff(x) > 0) and np.all(np.diff(y) > 0)):
            raise SimulatorParameterError("seabed grid axes must be strictly ascending")
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "y", y)
        object.__setattr__(self, "depth_m", z)

    @property
    def regular(self) -> bool:
        """Whether both axes are evenly spaced (as a GeoTIFF must be)."""
        return all(
            np.allclose(np.diff(a), a[1] - a[0], rtol=1e-9, atol=0.0) for a in (self.x, self.y)
        )

    def sample(self, gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
        """Bilinear depth at points ``(gx, gy)`` of the grid's CRS; NaN outside, or next to NaN."""
        return bilinear(self.x, self.y, self.depth_m, gx, gy)


def bilinear(
    xa: np.ndarray, ya: np.ndarray, z: np.ndarray, xq: np.ndarray, yq: np.ndarray
) -> np.ndarray:
    """Bilinear interpolation of ``z[ya, xa]`` (ascending axes) at ``(xq, yq)``; NaN outside."""
    xq = np.asarray(xq, dtype=float)
    yq = np.asarray(yq, dtype=float)
    ix = np.clip(np.searchsorted(xa, xq, side="right") - 1, 0, xa.size - 2)
    iy = np.clip(np.searchsorted(ya, yq, side="right") - 1, 0, ya.size - 2)
    tx = (xq - xa[ix]) / (xa[ix + 1] - xa[ix])
    ty = (yq - ya[iy]) / (ya[iy + 1] - ya[iy])
    out = (1.0 - ty) * ((1.0 - tx) * z[iy, ix] + tx * z[iy, ix + 1]) + ty * (
        (1.0 - tx) * z[iy + 1, ix] + tx * z[iy + 1, ix + 1]
    )
    inside = (xq >= xa[0]) & (xq <= xa[-1]) & (yq >= ya[0]) & (yq <= ya[-1])
    return np.where(inside, out, np.nan)


# --- the bundled synthetic seabed --------------------------------------------------------------

#: The demo's mission origin (``planner/data/limfjord_mission.toml``); the formula's frame.
LIMFJORD_ORIGIN = GeoOrigin(57.0525, 9.9270, 0.0)
#: Where the formula is defined, local ENU around :data:`LIMFJORD_ORIGIN` (m): the fjord's water
#: polygon with a margin; NaN outside (``x_min, x_max, y_min, y_max``).
LIMFJORD_EXTENT_M = (-2000.0, 1800.0, -400.0, 800.0)
#: The shoal: its least depth (m) and where (local ENU around :data:`LIMFJORD_ORIGIN`, m, the
#: centre of a 5 m survey cell), and its Gaussian radius (m): shallower than 5 m over ~30 m.
LIMFJORD_SHOAL_LEAST_DEPTH_M = 2.5
LIMFJORD_SHOAL_X_M = 932.5
LIMFJORD_SHOAL_Y_M = 187.5
LIMFJORD_SHOAL_RADIUS_M = 15.0
#: The dredged channel: a straight centre line through two points (local ENU, m), a flat bottom
#: at :data:`LIMFJORD_CHANNEL_DEPTH_M` over ±:data:`LIMFJORD_CHANNEL_HALF_WIDTH_M`, cosine-tapered
#: sides to the natural bottom over :data:`LIMFJORD_CHANNEL_TAPER_M` (steepest ≈ 0.27 m/m).
LIMFJORD_CHANNEL_A_M = (546.0, -60.0)
LIMFJORD_CHANNEL_B_M = (1032.0, 20.0)
LIMFJORD_CHANNEL_DEPTH_M = 13.5
LIMFJORD_CHANNEL_HALF_WIDTH_M = 15.0
LIMFJORD_CHANNEL_TAPER_M = 30.0


def _limfjord_natural_m(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The natural bottom: 8 m, deepening 0.4 % to the north, long gentle undulations (±0.6 m)."""
    return (
        8.0
        + 0.004 * (y - 70.0)
        + 0.6 * np.sin(2.0 * np.pi * x / 420.0 + 0.7) * np.cos(2.0 * np.pi * y / 360.0 - 0.3)
    )


def limfjord_depth_m(x_m: npt.ArrayLike, y_m: npt.ArrayLike) -> np.ndarray:
    """The synthetic Limfjord seabed's depth (m, positive down) at local ENU points around
    :data:`LIMFJORD_ORIGIN` (m); NaN outside :data:`LIMFJORD_EXTENT_M`.

    ``natural(x, y)`` (8 m ± 3 m, slopes under 1.5 %), then the channel pulls it down to
    :data:`LIMFJORD_CHANNEL_DEPTH_M` across its width, then the shoal lifts it to
    ``least + (d − least)·(1 − exp(−r²/2R²))``, whose minimum is exactly the least depth at the
    shoal's centre (its gradient vanishes there and ``d > least`` around it).
    """
    x = np.asarray(x_m, dtype=float)
    y = np.asarray(y_m, dtype=float)
    d = _limfjord_natural_m(x, y)
    (ax, ay), (bx, by) = LIMFJORD_CHANNEL_A_M, LIMFJORD_CHANNEL_B_M
    length = math.hypot(bx - ax, by - ay)
    n = np.abs(((x - ax) * (by - ay) - (y - ay) * (bx - ax)) / length)  # off the centre line, m
    s = np.clip((n - LIMFJORD_CHANNEL_HALF_WIDTH_M) / LIMFJORD_CHANNEL_TAPER_M, 0.0, 1.0)
    w = 0.5 * (1.0 + np.cos(np.pi * s))  # 1 on the bottom, 0 beyond the taper
    d = d + (LIMFJORD_CHANNEL_DEPTH_M - d) * w
    r2 = (x - LIMFJORD_SHOAL_X_M) ** 2 + (y - LIMFJORD_SHOAL_Y_M) ** 2
    lift = np.exp(-r2 / (2.0 * LIMFJORD_SHOAL_RADIUS_M**2))
    d = LIMFJORD_SHOAL_LEAST_DEPTH_M + (d - LIMFJORD_SHOAL_LEAST_DEPTH_M) * (1.0 - lift)
    x0, x1, y0, y1 = LIMFJORD_EXTENT_M
    inside = (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)
    return np.where(inside, d, np.nan)


def limfjord_shoal_geodetic() -> tuple[float, float]:
    """The shoal's least-depth point, WGS-84 ``(lat_deg, lon_deg)``."""
    lat, lon = to_geodetic([LIMFJORD_SHOAL_X_M], [LIMFJORD_SHOAL_Y_M], LIMFJORD_ORIGIN)
    return float(lat[0]), float(lon[0])


def limfjord_seabed(origin: GeoOrigin = LIMFJORD_ORIGIN) -> Seabed:
    """The bundled synthetic seabed of the Limfjord survey area, in ``origin``'s local ENU frame.

    The formula lives in :data:`LIMFJORD_ORIGIN`'s frame; another origin's points are taken there
    through latitude/longitude, so the sea floor stays where it is on the globe.
    """
    name = "limfjord (synthetic)"
    if origin == LIMFJORD_ORIGIN:
        return Seabed(limfjord_depth_m, origin, name)

    def depth(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        lat, lon = to_geodetic(x, y, origin)
        return limfjord_depth_m(*to_local(lat, lon, LIMFJORD_ORIGIN))

    return Seabed(depth, origin, name)


# --- files -------------------------------------------------------------------------------------


def load_seabed(path: str | Path, origin: GeoOrigin) -> Seabed:
    """A seabed file (GeoTIFF, netCDF-CF or XYZ CSV, by extension) for ``origin``'s local frame.

    Raises
    ------
    FileNotFoundError
        No file at ``path``.
    SeabedFileError
        An unknown extension, or a file that does not hold a seabed as the module describes.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"seabed file {str(p)!r}: no such file")
    suffix = p.suffix.lower()
    if suffix in GEOTIFF_SUFFIXES:
        return Seabed.from_grid(_read_geotiff(p), origin, str(p))
    if suffix in NETCDF_SUFFIXES:
        return Seabed.from_grid(_read_netcdf(p), origin, str(p))
    if suffix in XYZ_SUFFIXES:
        return _read_xyz(p, origin)
    known = GEOTIFF_SUFFIXES + NETCDF_SUFFIXES + XYZ_SUFFIXES
    raise SeabedFileError(f"seabed file {str(p)!r}: unknown extension {suffix!r} (known: {known})")


def _read_geotiff(p: Path) -> SeabedGrid:
    import rasterio  # type: ignore[import-untyped]  # GDAL is heavy: only file seabeds pay it

    try:
        with rasterio.open(p) as src:
            if src.crs is None:
                raise SeabedFileError(f"seabed GeoTIFF {str(p)!r} states no CRS")
            band = 1
            if src.count != 1:
                named = [k + 1 for k, d in enumerate(src.descriptions) if d == "depth"]
                if not named:
                    raise SeabedFileError(
                        f"seabed GeoTIFF {str(p)!r} has {src.count} bands and none described "
                        "'depth': need one band of depth (m, positive down)"
                    )
                band = named[0]
            t = src.transform
            if t.b != 0.0 or t.d != 0.0:
                raise SeabedFileError(f"seabed GeoTIFF {str(p)!r} is rotated ({t}): need north-up")
            z = src.read(band, masked=True).astype(float).filled(np.nan)
            crs_wkt = src.crs.to_wkt()
    except rasterio.errors.RasterioIOError as exc:
        raise SeabedFileError(f"seabed GeoTIFF {str(p)!r} cannot be read: {exc}") from exc
    ny, nx = z.shape
    x = t.c + (np.arange(nx) + 0.5) * t.a
    y = t.f + (np.arange(ny) + 0.5) * t.e
    if t.a < 0:
        x, z = x[::-1], z[:, ::-1]
    if t.e < 0:
        y, z = y[::-1], z[::-1, :]
    return SeabedGrid(x, y, z, crs_wkt)


_LON_NAMES = ("lon", "longitude")
_LAT_NAMES = ("lat", "latitude")


def _read_netcdf(p: Path) -> SeabedGrid:
    import xarray as xr  # heavy: only file seabeds pay it

    try:
        ds = xr.open_dataset(p)
    except (OSError, ValueError) as exc:
        raise SeabedFileError(f"seabed netCDF {str(p)!r} cannot be read: {exc}") from exc
    with ds:
        if "depth" in ds.data_vars:
            var, sign = ds["depth"], 1.0
        elif "elevation" in ds.data_vars:
            var, sign = ds["elevation"], -1.0
        else:
            raise SeabedFileError(
                f"seabed netCDF {str(p)!r} has no variable 'depth' or 'elevation' "
                f"(has {sorted(map(str, ds.data_vars))})"
            )
        if var.ndim != 2:
            raise SeabedFileError(
                f"seabed netCDF {str(p)!r}: {var.name!r} has dims {var.dims}: need 2-D"
            )
        crs: str | None = None
        gm = var.attrs.get("grid_mapping")
        if gm is not None:
            if gm not in ds.variables:
                raise SeabedFileError(
                    f"seabed netCDF {str(p)!r}: grid_mapping {gm!r} names no variable"
                )
            attrs = ds[gm].attrs
            crs = attrs.get("crs_wkt") or attrs.get("spatial_ref")
            if crs is None:
                try:
                    crs = CRS.from_cf(dict(attrs)).to_wkt()
                except Exception as exc:  # pyproj raises CRSError and others
                    raise SeabedFileError(
                        f"seabed netCDF {str(p)!r}: grid mapping {gm!r} states no CRS ({exc})"
                    ) from exc
        dims = [str(d) for d in var.dims]
        kinds = [_axis_kind(ds, d) for d in dims]
        if sorted(kinds) == ["lat", "lon"]:
            crs = crs or "EPSG:4326"
        elif sorted(kinds) != ["x", "y"]:
            raise SeabedFileError(
                f"seabed netCDF {str(p)!r}: {var.name!r} dims {tuple(dims)} are not lat/lon or "
                "y/x coordinates"
            )
        elif crs is None:
            raise SeabedFileError(
                f"seabed netCDF {str(p)!r}: {var.name!r} is on projected x/y but states no CRS "
                "(a grid_mapping with crs_wkt)"
            )
        y_dim = dims[kinds.index("lat" if "lat" in kinds else "y")]
        x_dim = dims[kinds.index("lon" if "lon" in kinds else "x")]
        var = var.transpose(y_dim, x_dim)
        x = np.asarray(ds[x_dim].values, dtype=float)
        y = np.asarray(ds[y_dim].values, dtype=float)
        z = sign * np.asarray(var.values, dtype=float)
    if x.size >= 2 and x[1] < x[0]:
        x, z = x[::-1], z[:, ::-1]
    if y.size >= 2 and y[1] < y[0]:
        y, z = y[::-1], z[::-1, :]
    try:
        return SeabedGrid(x, y, z, crs)
    except (SimulatorShapeError, SimulatorParameterError) as exc:
        raise SeabedFileError(f"seabed netCDF {str(p)!r}: {exc}") from exc


def _axis_kind(ds: xr.Dataset, dim: str) -> str:
    """``lat``, ``lon``, ``x`` or ``y`` for a dimension's coordinate (CF attributes, then names)."""
    attrs = ds[dim].attrs if dim in ds.variables else {}
    units = str(attrs.get("units", "")).lower()
    std = str(attrs.get("standard_name", "")).lower()
    axis = str(attrs.get("axis", "")).upper()
    if std == "longitude" or units.startswith("degrees_e") or dim.lower() in _LON_NAMES:
        return "lon"
    if std == "latitude" or units.startswith("degrees_n") or dim.lower() in _LAT_NAMES:
        return "lat"
    if std == "projection_x_coordinate" or axis == "X" or dim.lower() in ("x", "easting"):
        return "x"
    if std == "projection_y_coordinate" or axis == "Y" or dim.lower() in ("y", "northing"):
        return "y"
    return "?"


def _read_xyz(p: Path, origin: GeoOrigin) -> Seabed:
    from scipy.interpolate import LinearNDInterpolator
    from scipy.spatial import QhullError

    with p.open(encoding="utf-8") as fh:
        first = fh.readline()
    try:
        [float(v) for v in first.split(",")]
        skip = 0
    except ValueError:
        skip = 1
    try:
        data = np.loadtxt(p, delimiter=",", skiprows=skip, ndmin=2, dtype=float)
    except ValueError as exc:
        raise SeabedFileError(f"seabed XYZ {str(p)!r} is not rows of lon,lat,depth: {exc}") from exc
    if data.shape[1] != 3 or data.shape[0] < 3:
        raise SeabedFileError(
            f"seabed XYZ {str(p)!r} has {data.shape[0]} rows of {data.shape[1]} columns: "
            "need >= 3 rows of lon,lat,depth"
        )
    lon, lat, depth = data.T
    if np.any(np.abs(lat) > 90.0) or np.any(np.abs(lon) > 180.0):
        raise SeabedFileError(f"seabed XYZ {str(p)!r}: lon/lat outside ±180/±90 degrees")
    x, y = to_local(lat, lon, origin)
    try:
        interp = LinearNDInterpolator(np.column_stack([x, y]), depth, fill_value=np.nan)
    except QhullError as exc:
        raise SeabedFileError(
            f"seabed XYZ {str(p)!r}: its points span no area (collinear?)"
        ) from exc

    def depth_at(xq: np.ndarray, yq: np.ndarray) -> np.ndarray:
        return np.asarray(interp(xq, yq), dtype=float)

    return Seabed(depth_at, origin, str(p))


def grid_of(
    seabed: Seabed,
    crs: str | None,
    bounds_m: tuple[float, float, float, float],
    step_m: float,
) -> SeabedGrid:
    """``seabed`` sampled on a regular grid in ``crs`` covering local ENU ``bounds_m``.

    ``bounds_m`` is ``(x_min, x_max, y_min, y_max)`` in the seabed's local frame (m); the grid
    spans that box's extent in ``crs`` (its edges projected), with nodes ``step_m`` metres
    apart (in degrees for a geographic CRS: ``step_m`` over the metres of a degree at the
    origin). ``crs`` None: the local frame itself.
    """
    if not step_m > 0:
        raise SimulatorParameterError(f"step_m = {step_m!r}: must be > 0")
    x0, x1, y0, y1 = bounds_m
    origin = seabed.origin
    if crs is None:
        gx = np.arange(x0, x1 + 0.5 * step_m, step_m)
        gy = np.arange(y0, y1 + 0.5 * step_m, step_m)
        gxx, gyy = np.meshgrid(gx, gy)
        return SeabedGrid(gx, gy, seabed.depth_m(gxx, gyy), None)
    c = CRS.from_user_input(crs)
    fwd = Transformer.from_crs(CRS.from_epsg(4326), c, always_xy=True)
    back = Transformer.from_crs(c, CRS.from_epsg(4326), always_xy=True)
    t = np.linspace(0.0, 1.0, 41)
    ex = np.concatenate([x0 + (x1 - x0) * t, np.full(t.size, x1), x1 - (x1 - x0) * t, [x0] * 41])
    ey = np.concatenate([[y0] * 41, y0 + (y1 - y0) * t, np.full(t.size, y1), y1 - (y1 - y0) * t])
    lat, lon = to_geodetic(ex, ey, origin)
    cx, cy = (np.asarray(v, dtype=float) for v in fwd.transform(lon, lat))
    if c.is_geographic:
        m_per_deg = 111_320.0
        dx = step_m / (m_per_deg * math.cos(math.radians(origin.lat_deg)))
        dy = step_m / m_per_deg
    else:
        dx = dy = step_m
    gx = np.arange(cx.min(), cx.max() + 0.5 * dx, dx)
    gy = np.arange(cy.min(), cy.max() + 0.5 * dy, dy)
    gxx, gyy = np.meshgrid(gx, gy)
    lon_n, lat_n = (np.asarray(v, dtype=float) for v in back.transform(gxx, gyy))
    lx, ly = to_local(lat_n.ravel(), lon_n.ravel(), origin)
    depth = seabed.depth_m(lx, ly).reshape(gxx.shape)
    return SeabedGrid(gx, gy, depth, c.to_wkt())


def write_geotiff(grid: SeabedGrid, path: str | Path) -> None:
    """``grid`` as a one-band float32 GeoTIFF (depth m positive down, nodata NaN, its CRS)."""
    import rasterio
    from rasterio import Affine

    if grid.crs is None:
        raise SimulatorParameterError("write_geotiff: the grid has no CRS (local frame)")
    if not grid.regular:
        raise SimulatorParameterError("write_geotiff: the grid's axes are not evenly spaced")
    dx = float(grid.x[1] - grid.x[0])
    dy = float(grid.y[1] - grid.y[0])
    transform = Affine(dx, 0.0, grid.x[0] - dx / 2, 0.0, -dy, grid.y[-1] + dy / 2)  # north-up
    ny, nx = grid.depth_m.shape
    with rasterio.open(
        path,
        "w",
        driver="GTiff",
        height=ny,
        width=nx,
        count=1,
        dtype="float32",
        crs=CRS.from_user_input(grid.crs).to_wkt(),
        transform=transform,
        nodata=np.nan,
    ) as dst:
        dst.write(grid.depth_m[::-1, :].astype(np.float32), 1)  # north-up: first row northmost
        dst.set_band_description(1, "depth")
        dst.update_tags(1, units="m", positive="down")


def write_netcdf(grid: SeabedGrid, path: str | Path, variable: str = "depth") -> None:
    """``grid`` as CF-1.8 netCDF: ``depth`` (positive down) or ``elevation`` (positive up)."""
    import xarray as xr

    if variable not in ("depth", "elevation"):
        raise SimulatorParameterError(f"variable = {variable!r}: must be 'depth' or 'elevation'")
    if grid.crs is None:
        raise SimulatorParameterError("write_netcdf: the grid has no CRS (local frame)")
    c = CRS.from_user_input(grid.crs)
    if c.is_geographic:
        xd, yd = "lon", "lat"
        xattrs = {"units": "degrees_east", "standard_name": "longitude"}
        yattrs = {"units": "degrees_north", "standard_name": "latitude"}
    else:
        xd, yd = "x", "y"
        xattrs = {"units": "m", "standard_name": "projection_x_coordinate", "axis": "X"}
        yattrs = {"units": "m", "standard_name": "projection_y_coordinate", "axis": "Y"}
    values = grid.depth_m if variable == "depth" else -grid.depth_m
    attrs = (
        {"units": "m", "positive": "down", "standard_name": "sea_floor_depth_below_sea_surface"}
        if variable == "depth"
        else {"units": "m", "positive": "up", "standard_name": "height_above_mean_sea_level"}
    )
    attrs["grid_mapping"] = "crs"
    ds = xr.Dataset(
        {
            variable: ((yd, xd), values.astype(np.float32), attrs),
            "crs": ((), np.int32(0), c.to_cf()),
        },
        coords={xd: (xd, grid.x, xattrs), yd: (yd, grid.y, yattrs)},
        attrs={"Conventions": "CF-1.8"},
    )
    ds.to_netcdf(path, encoding={variable: {"_FillValue": np.float32(np.nan)}})


def write_xyz(
    path: str | Path, lon_deg: npt.ArrayLike, lat_deg: npt.ArrayLike, depth_m: npt.ArrayLike
) -> None:
    """Points as an XYZ CSV: a header ``lon,lat,depth``, then one row a point (9 decimals)."""
    data = np.column_stack(
        [np.asarray(v, dtype=float).ravel() for v in (lon_deg, lat_deg, depth_m)]
    )
    np.savetxt(path, data, delimiter=",", header="lon,lat,depth", comments="", fmt="%.9f")


__all__ = [
    "LIMFJORD_CHANNEL_A_M",
    "LIMFJORD_CHANNEL_B_M",
    "LIMFJORD_CHANNEL_DEPTH_M",
    "LIMFJORD_CHANNEL_HALF_WIDTH_M",
    "LIMFJORD_CHANNEL_TAPER_M",
    "LIMFJORD_EXTENT_M",
    "LIMFJORD_ORIGIN",
    "LIMFJORD_SHOAL_LEAST_DEPTH_M",
    "LIMFJORD_SHOAL_RADIUS_M",
    "LIMFJORD_SHOAL_X_M",
    "LIMFJORD_SHOAL_Y_M",
    "DepthFunction",
    "Seabed",
    "SeabedGrid",
    "bilinear",
    "grid_of",
    "limfjord_depth_m",
    "limfjord_seabed",
    "limfjord_shoal_geodetic",
    "load_seabed",
    "write_geotiff",
    "write_netcdf",
    "write_xyz",
]
