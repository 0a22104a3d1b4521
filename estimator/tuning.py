"""Estimate measurement noise (``R``) from a recorded run.

For a component sampled at a steady rate, the second difference
``z[k+1] - 2 z[k] + z[k-1]`` of white noise of σ has variance ``6 σ²``, while a smooth
signal contributes only ``≈ (acceleration of the signal) · ts²``; at 5 Hz that is
negligible for every sensor of the survey boat. A robust scale (1.4826 · median absolute
deviation) of the second differences, over triples of consecutive valid samples, gives σ
without a reference trajectory and without being pulled by outliers.
"""

from __future__ import annotations

import numpy as np

from estimator.config import NoiseConfig
from estimator.errors import EstimatorShapeError
from estimator.kalman import wrap_angle


def estimate_sigma(z: np.ndarray, valid: np.ndarray | None = None, angular: tuple[int, ...] = (6,)) -> np.ndarray:
    """Per-component noise σ from a recorded run.

    Parameters
    ----------
    z : ndarray, (K, m)
        Samples in time order (e.g. the eight Measurement components).
    valid : ndarray of bool, (K, m), optional
    angular : tuple of int
        Components whose differences are wrapped.

    Returns
    -------
    ndarray, (m,)
        σ per component (NaN where fewer than 10 valid triples).
    """
    z = np.asarray(z, float)
    if z.ndim != 2 or z.shape[0] < 3:
        raise EstimatorShapeError(f"z has shape {z.shape}, expected (K >= 3, m)")
    valid = np.isfinite(z) if valid is None else (np.asarray(valid, bool) & np.isfinite(z))
    d1 = np.diff(z, axis=0)
    for i in angular:
        if i < z.shape[1]:
            d1[:, i] = wrap_angle(d1[:, i])
    d2 = np.diff(d1, axis=0)
    ok = valid[2:] & valid[1:-1] & valid[:-2]
    out = np.full(z.shape[1], np.nan)
    for i in range(z.shape[1]):
        v = d2[ok[:, i], i]
        if v.size >= 10:
            out[i] = 1.4826 * np.median(np.abs(v - np.median(v))) / np.sqrt(6.0)
    return out


def estimate_noise_config(z: np.ndarray, valid: np.ndarray | None = None) -> NoiseConfig:
    """:class:`NoiseConfig` from a recorded run of eight-component samples (K, 8)."""
    s = estimate_sigma(z, valid)
    if np.any(~np.isfinite(s)) or np.any(s <= 0):
        raise EstimatorShapeError(f"not enough valid samples to estimate every σ: {s}")
    return NoiseConfig(
        position_sigma_m=float(np.sqrt((s[0] ** 2 + s[3] ** 2) / 2)),
        velocity_sigma_mps=float(np.sqrt((s[1] ** 2 + s[4] ** 2) / 2)),
        accel_sigma_mps2=(float(s[2]), float(s[5])),
        heading_sigma_rad=float(s[6]),
        yaw_rate_sigma_radps=float(s[7]),
    )
