"""Compiled conversion of fused states into the numbers a state payload shows.

The GCS publishes every fused sample (thousands a second). Rounded for display and with its
geodetic position, a state is fourteen numbers; computed one ``round`` at a time they were
most of a payload's cost, and as numpy expressions the per-call overhead of a dozen small
array operations cost as much again. One compiled pass does all the states of a flush.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import types

#: Columns of the input rows: :class:`gcs.core.fusion.FusedState` as floats.
VID, T, X, Y, VX, VY, AX, AY, HDG, YAW, SX, SY, SHDG, MASKED = range(14)
#: Columns of the output: metres, m/s and seconds to 1 mm (ms), radians to 1e-4, degrees to 1e-8.
OUT = (
    "t_s",
    "x_m",
    "y_m",
    "vx_mps",
    "vy_mps",
    "speed_mps",
    "sigma_x_m",
    "sigma_y_m",
    "sigma_pos_m",
    "heading_rad",
    "yaw_rate_radps",
    "sigma_heading_rad",
    "lat_deg",
    "lon_deg",
)


@numba.njit(
    types.float64[:, ::1](types.float64[:, ::1], types.float64[::1]), cache=True, nogil=True
)
def display_rows(states: np.ndarray, geo: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """``states`` (n, 14) → (n, 14) in :data:`OUT` order; ``geo`` is
    ``(lat0_deg, lon0_deg, deg_lat_per_m, deg_lon_per_m, tan(lat0) / 2R, cos(lat0))``.

    Rounding is numpy's (``rint(v * 10**d) / 10**d``); NaN and inf pass through.
    """
    n = states.shape[0]
    out = np.empty((n, 14))
    lat0, lon0, dlat, dlon, curv, cos0 = geo[0], geo[1], geo[2], geo[3], geo[4], geo[5]
    for i in range(n):
        s = states[i]
        x, y = s[X], s[Y]
        out[i, 0] = np.rint(s[T] * 1e3) / 1e3
        out[i, 1] = np.rint(x * 1e3) / 1e3
        out[i, 2] = np.rint(y * 1e3) / 1e3
        out[i, 3] = np.rint(s[VX] * 1e3) / 1e3
        out[i, 4] = np.rint(s[VY] * 1e3) / 1e3
        out[i, 5] = np.rint(math.hypot(s[VX], s[VY]) * 1e3) / 1e3
        out[i, 6] = np.rint(s[SX] * 1e3) / 1e3
        out[i, 7] = np.rint(s[SY] * 1e3) / 1e3
        out[i, 8] = np.rint(math.hypot(s[SX], s[SY]) * 1e3) / 1e3
        out[i, 9] = np.rint(s[HDG] * 1e4) / 1e4
        out[i, 10] = np.rint(s[YAW] * 1e4) / 1e4
        out[i, 11] = np.rint(s[SHDG] * 1e4) / 1e4
        # Linearised at the origin: see gcs.core.payloads.Payloads.geo.
        lat = lat0 + (y - x * x * curv) * dlat
        out[i, 12] = np.rint(lat * 1e8) / 1e8
        out[i, 13] = np.rint((lon0 + x * dlon * (cos0 / math.cos(math.radians(lat)))) * 1e8) / 1e8
    return out
