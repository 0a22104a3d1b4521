"""WGS-84 latitude/longitude ↔ the local ENU frame around a mission origin.

The project's local frame is east-north-up in metres around the mission origin (x east,
y north). Waypoints and sub-waypoints are taken to lie on the origin's altitude (sea level
for a boat), so only the horizontal coordinates matter. Conversions go through pymap3d.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pymap3d

from planner.errors import PlannerInputError


@dataclass(frozen=True)
class GeoOrigin:
    """Origin of the local ENU frame.

    Attributes
    ----------
    lat_deg, lon_deg : float
        WGS-84 geodetic latitude and longitude, degrees.
    alt_m : float
        Ellipsoidal height of the frame's origin, m.
    """

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0

    def __post_init__(self) -> None:
        for name, lo, hi in (
            ("lat_deg", -90.0, 90.0),
            ("lon_deg", -180.0, 180.0),
            ("alt_m", -1.0e4, 1.0e5),
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise PlannerInputError(f"origin {name} must be a number, got {value!r}")
            if not math.isfinite(value) or not lo <= value <= hi:
                raise PlannerInputError(f"origin {name} = {value!r} must be in [{lo}, {hi}]")


def to_local(
    lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike, origin: GeoOrigin
) -> tuple[np.ndarray, np.ndarray]:
    """Geodetic → local ENU.

    Parameters
    ----------
    lat_deg, lon_deg : array_like, shape (K,)
        WGS-84 coordinates, degrees.
    origin : GeoOrigin

    Returns
    -------
    x_m, y_m : ndarray, shape (K,)
        East and north of the origin, m.
    """
    lat = np.asarray(lat_deg, dtype=float)
    lon = np.asarray(lon_deg, dtype=float)
    e, n, _ = pymap3d.geodetic2enu(
        lat, lon, np.full(lat.shape, origin.alt_m), origin.lat_deg, origin.lon_deg, origin.alt_m
    )
    return np.asarray(e, dtype=float), np.asarray(n, dtype=float)


def to_geodetic(
    x_m: npt.ArrayLike, y_m: npt.ArrayLike, origin: GeoOrigin
) -> tuple[np.ndarray, np.ndarray]:
    """Local ENU (on the origin's tangent plane, up = 0) → geodetic latitude/longitude, degrees."""
    x = np.asarray(x_m, dtype=float)
    y = np.asarray(y_m, dtype=float)
    lat, lon, _ = pymap3d.enu2geodetic(
        x, y, np.zeros(x.shape), origin.lat_deg, origin.lon_deg, origin.alt_m
    )
    return np.asarray(lat, dtype=float), np.asarray(lon, dtype=float)
