"""Angles: the one wrapping convention of the project, (-π, π] in radians.

Every package wraps headings and heading errors the same way (the estimator's innovations, the
planner's turn angles, the simulator's guidance, a stock boat's mission yaw), so the convention
lives at the bottom of the house, here. ``estimator._kernel`` keeps a numba twin of it (compiled
code cannot call this one), tested equal to it. The other conventions (compass <-> ENU, degrees
x 1e7, gravity, the radio's framing) are in :mod:`dialect.units`, which re-exports this one.
"""

from __future__ import annotations

import math

import numpy as np

TAU = 2.0 * math.pi


def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    """Wrap angles (rad) to (-π, π]: a float for a scalar, an array (a copy) otherwise.

    Angles already inside (-π, π) come back exactly as they are (the formula can move them by
    an ulp); ``np.remainder`` is slow (~10 ns per element), so it runs only where needed.
    """
    if isinstance(a, (float, int)) or np.ndim(a) == 0:
        x = float(a)
        return x if -math.pi < x < math.pi else math.pi - (math.pi - x) % TAU
    arr = np.asarray(a, dtype=float)
    inside = np.abs(arr) < np.pi
    if inside.all():
        return arr.copy()
    # remainder is in [0, 2π), so π - remainder(π - a) is in (-π, π] as the convention wants.
    return np.where(inside, arr, np.pi - np.remainder(np.pi - arr, TAU))


__all__ = ["TAU", "wrap_angle"]
