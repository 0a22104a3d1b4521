"""The map's geometry (sans-IO): a vessel's position ellipse, web-mercator tiles in the map's frame.

The page's map is the fleet's local ENU frame (m, x east, y north) around the map's origin (the
``--mission``'s, the frame the GCS's payloads carry when it runs with that mission). Two things are
placed in it here, once, so that the page only draws:

- **The 2σ position ellipse** of a state (:func:`position_ellipse`): the eigen-decomposition of the
  2 × 2 position covariance ``C = [[σx², cxy], [cxy, σy²]]`` (m², local ENU), its semi-axes
  ``2·sqrt(λ)`` (m) and the angle of its major axis from east, counter-clockwise (rad), in
  ``(-π/2, π/2]``. The payload gives ``sigma_x_m``, ``sigma_y_m`` and, where its source knows it,
  the cross term ``cov_xy_m2`` (0 without it: the GCS's fusion runs the axes as independent
  blocks, :mod:`estimator.models`, so its ``C`` is diagonal and the ellipse axis-aligned);
  ``sigma_pos_m`` alone (``hypot(σx, σy)``) is a circle of ``σ = sigma_pos_m / √2`` per axis.
- **Raster chart tiles** (the XYZ scheme of OpenStreetMap and OpenSeaMap: spherical web mercator on
  WGS-84 degrees, tile ``(z, x, y)`` with ``y`` growing south). :func:`tile_bounds_deg` is a tile's
  box in degrees; :func:`view_tiles` picks the zoom for the page's scale and lists the tiles that
  cover the page's view, each with three corners (north-west, north-east, south-west) in the local
  frame (:func:`planner.geodesy.to_local`, pymap3d): the page draws the tile's image by the affine
  map through them. Over a tile the map is affine to well under a pixel at the zooms a survey is
  watched at (z ≥ 14: tiles under 1.3 km at 57° N); coarser tiles are drawn as overviews.

Every bound a request could stretch is here: zoom in ``[0, MAX_ZOOM]``, ``x``, ``y`` in
``[0, 2^z)`` (:func:`check_tile`), a view of at most :data:`MAX_VIEW_M` a side, at most
:data:`MAX_VIEW_TILES` tiles an answer (a coarser zoom, else none and ``too_wide``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from planner import GeoOrigin
from planner.geodesy import to_geodetic, to_local

#: The deepest zoom a chart may have (OpenStreetMap's tiles stop at 19; 24 is 2 cm pixels).
MAX_ZOOM = 24
#: Web mercator's latitude limit (deg): the square world of zoom 0.
MAX_LAT_DEG = 85.0511287798066
#: The sphere of web mercator (m): the scale of a tile's pixel (EPSG:3857's radius).
MERCATOR_RADIUS_M = 6378137.0
#: Most tiles one view lists (a 2 560 × 1 440 px screen of 256 px tiles needs 66 with a margin).
MAX_VIEW_TILES = 96
#: The widest view a request may name (m a side); beyond, the chart is not drawn.
MAX_VIEW_M = 2.0e6
#: A local coordinate a view may reach (m), as :data:`gcs.operator.depth.MAX_XY_M`.
MAX_XY_M = 4.0e6


class TileRequestError(ValueError):
    """A tile or view asked for that is outside what a chart can hold (the server answers 400)."""


# ------------------------------------------------------------------ the position ellipse
@dataclass(frozen=True)
class Ellipse:
    """A 2σ ellipse in the local ENU frame: semi-axes (m) and the major axis' angle from east,
    counter-clockwise (rad, in ``(-π/2, π/2]``)."""

    major_m: float
    minor_m: float
    angle_rad: float

    def to_json(self) -> list[float]:
        return [round(self.major_m, 3), round(self.minor_m, 3), round(self.angle_rad, 4)]


def _number(value: object) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def position_ellipse(state: dict, n_sigma: float = 2.0) -> Ellipse | None:
    """The ``n_sigma`` ellipse of a state payload's position covariance (module docstring); None
    when the payload has no usable σ (missing, negative, or a cross term no covariance can have)."""
    sx, sy, cxy = (_number(state.get(k)) for k in ("sigma_x_m", "sigma_y_m", "cov_xy_m2"))
    if sx is None or sy is None:
        sp = _number(state.get("sigma_pos_m"))
        if sp is None:
            return None
        sx = sy = sp / math.sqrt(2.0)
    if sx < 0 or sy < 0:
        return None
    sxx, syy, sxy = sx * sx, sy * sy, 0.0 if cxy is None else cxy
    if sxy * sxy > sxx * syy * (1.0 + 1e-9):  # not positive semi-definite: not a covariance
        return None
    # Closed form of the symmetric 2 x 2 eigenproblem: λ = m ± r; the major axis at
    # θ = atan2(2 cxy, σx² - σy²) / 2.
    m, r = 0.5 * (sxx + syy), math.hypot(0.5 * (sxx - syy), sxy)
    theta = 0.5 * math.atan2(2.0 * sxy, sxx - syy)
    if theta <= -math.pi / 2:
        theta += math.pi
    return Ellipse(n_sigma * math.sqrt(m + r), n_sigma * math.sqrt(max(m - r, 0.0)), theta)


# ------------------------------------------------------------------ web-mercator tiles
def check_tile(z: int, x: int, y: int) -> None:
    """Raises :class:`TileRequestError` unless ``(z, x, y)`` is a tile of the XYZ scheme."""
    if not 0 <= z <= MAX_ZOOM:
        raise TileRequestError(f"zoom {z}: must be in [0, {MAX_ZOOM}]")
    n = 1 << z
    if not (0 <= x < n and 0 <= y < n):
        raise TileRequestError(f"tile {z}/{x}/{y}: x and y must be in [0, {n}) at zoom {z}")


def lon_to_tile_x(lon_deg: np.ndarray | float, z: int) -> np.ndarray:
    """Fractional tile column of a longitude (deg) at zoom ``z``."""
    return (np.asarray(lon_deg, dtype=float) + 180.0) / 360.0 * (1 << z)


def lat_to_tile_y(lat_deg: np.ndarray | float, z: int) -> np.ndarray:
    """Fractional tile row of a latitude (deg, clamped to web mercator's) at zoom ``z``."""
    phi = np.radians(np.clip(np.asarray(lat_deg, dtype=float), -MAX_LAT_DEG, MAX_LAT_DEG))
    return (1.0 - np.arcsinh(np.tan(phi)) / math.pi) / 2.0 * (1 << z)


def tile_x_to_lon(x: np.ndarray | float, z: int) -> np.ndarray:
    return np.asarray(x, dtype=float) / (1 << z) * 360.0 - 180.0


def tile_y_to_lat(y: np.ndarray | float, z: int) -> np.ndarray:
    return np.degrees(np.arctan(np.sinh(math.pi * (1.0 - 2.0 * np.asarray(y, float) / (1 << z)))))


def tile_bounds_deg(z: int, x: int, y: int) -> tuple[float, float, float, float]:
    """``(west, south, east, north)`` of tile ``z/x/y`` in WGS-84 degrees."""
    check_tile(z, x, y)
    return (
        float(tile_x_to_lon(x, z)),
        float(tile_y_to_lat(y + 1, z)),
        float(tile_x_to_lon(x + 1, z)),
        float(tile_y_to_lat(y, z)),
    )


def zoom_for_scale(m_per_px: float, lat_deg: float, tile_px: int = 256) -> float:
    """The (fractional) zoom whose tile pixels are ``m_per_px`` on the ground at ``lat_deg``."""
    ground = 2.0 * math.pi * MERCATOR_RADIUS_M * math.cos(math.radians(lat_deg)) / tile_px
    return math.log2(ground / m_per_px)


@dataclass(frozen=True)
class ViewTiles:
    """The tiles of one view: the zoom drawn and, per tile, ``[x, y, nw_x, nw_y, ne_x, ne_y, sw_x,
    sw_y]`` (tile indices, then corners in the local frame, m); ``too_wide`` when the view needs
    more than :data:`MAX_VIEW_TILES` tiles even at the chart's coarsest zoom (none listed)."""

    z: int
    tiles: list[list[float]]
    too_wide: bool = False

    def to_json(self) -> dict:
        return {"z": self.z, "tiles": self.tiles, "too_wide": self.too_wide}


def _finite_in(name: str, value: float, lo: float, hi: float) -> float:
    if not (math.isfinite(value) and lo <= value <= hi):
        raise TileRequestError(f"{name}={value!r}: must be a number in [{lo:g}, {hi:g}]")
    return value


def view_tiles(
    box_m: tuple[float, float, float, float],
    m_per_px: float,
    origin: GeoOrigin,
    zooms: tuple[int, int],
    bounds_deg: tuple[float, float, float, float] | None = None,
    exists: Callable[[int, int, int], bool] | None = None,
) -> ViewTiles:
    """The tiles covering the local box ``(x0, y0, x1, y1)`` (m) at the zoom nearest the page's
    scale ``m_per_px`` (m a device pixel), within the chart's ``zooms`` (min, max) and
    ``bounds_deg`` (west, south, east, north), those ``exists`` says the chart holds.

    Raises :class:`TileRequestError` for a box or scale out of bounds (module docstring).
    """
    x0, y0, x1, y1 = (
        _finite_in(n, float(v), -MAX_XY_M, MAX_XY_M)
        for n, v in zip(("x0", "y0", "x1", "y1"), box_m)
    )
    _finite_in("mpp", float(m_per_px), 1e-4, 1e6)
    if not (x0 < x1 and y0 < y1 and x1 - x0 <= MAX_VIEW_M and y1 - y0 <= MAX_VIEW_M):
        raise TileRequestError(
            f"view {x0:g}..{x1:g} m east, {y0:g}..{y1:g} m north: must be a box of at most "
            f"{MAX_VIEW_M:g} m a side"
        )
    lo_z, hi_z = zooms
    # The box's edges in degrees (corners and midpoints: the ENU box is not a degree box).
    ex = np.array([x0, (x0 + x1) / 2, x1, x1, x1, (x0 + x1) / 2, x0, x0])
    ey = np.array([y0, y0, y0, (y0 + y1) / 2, y1, y1, y1, (y0 + y1) / 2])
    lat, lon = to_geodetic(ex, ey, origin)
    west, east = float(lon.min()), float(lon.max())
    south, north = float(lat.min()), float(lat.max())
    if bounds_deg is not None:
        west, south = max(west, bounds_deg[0]), max(south, bounds_deg[1])
        east, north = min(east, bounds_deg[2]), min(north, bounds_deg[3])
        if west >= east or south >= north:
            return ViewTiles(lo_z, [])
    # The coarsest zoom whose pixels are at most the page's (up to 2^0.25 = 1.19 x coarser: a tile
    # drawn a little enlarged rather than one of nearly half-size pixels, four times the tiles).
    want = math.ceil(zoom_for_scale(m_per_px, float(lat.mean())) - 0.25)
    z = min(max(want, lo_z), hi_z)
    while True:
        tx0, tx1 = (int(math.floor(float(lon_to_tile_x(v, z)))) for v in (west, east))
        ty0, ty1 = (int(math.floor(float(lat_to_tile_y(v, z)))) for v in (north, south))
        n = (1 << z) - 1
        tx0, tx1, ty0, ty1 = max(tx0, 0), min(tx1, n), max(ty0, 0), min(ty1, n)
        count = (tx1 - tx0 + 1) * (ty1 - ty0 + 1)
        if count <= MAX_VIEW_TILES:
            break
        if z <= lo_z:
            return ViewTiles(z, [], too_wide=True)
        z -= 1
    # Every corner of the block of tiles at once: (rows + 1) x (columns + 1) points.
    cx = np.arange(tx0, tx1 + 2)
    cy = np.arange(ty0, ty1 + 2)
    glon, glat = np.meshgrid(tile_x_to_lon(cx, z), tile_y_to_lat(cy, z))
    gx, gy = to_local(glat.ravel(), glon.ravel(), origin)
    gx = np.round(gx.reshape(glat.shape), 2)
    gy = np.round(gy.reshape(glat.shape), 2)
    tiles = []
    for j, ty in enumerate(range(ty0, ty1 + 1)):
        for i, tx in enumerate(range(tx0, tx1 + 1)):
            if exists is not None and not exists(z, tx, ty):
                continue
            tiles.append(
                [
                    tx,
                    ty,
                    float(gx[j, i]),
                    float(gy[j, i]),
                    float(gx[j, i + 1]),
                    float(gy[j, i + 1]),
                    float(gx[j + 1, i]),
                    float(gy[j + 1, i]),
                ]
            )
    return ViewTiles(z, tiles)
