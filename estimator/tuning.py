"""Estimate measurement noise (``R``) from a recorded run.

For a component sampled at a steady rate, the second difference
``z[k+1] - 2 z[k] + z[k-1]`` of white noise of σ has variance ``6 σ²``, while a smooth
signal contributes only ``≈ (acceleration of the signal) · ts²``; at 5 Hz that is
negligible for every sensor of the survey boat. A robust scale (1.4826 · median absolute
deviation) of the second differences, over triples of consecutive valid samples, gives σ
without a reference trajectory and without being pulled by outliers.
"""

from __future__ import annotations

import math

import numpy as np

from dialect.angles import wrap_angle
from estimator.config import NoiseConfig
from estimator.errors import EstimatorShapeError


def estimate_sigma(
    z: np.ndarray, valid: np.ndarray | None = None, angular: tuple[int, ...] = (6,)
) -> np.ndarray:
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


def estimate_gauss_markov(
    t_s: np.ndarray, err: np.ndarray, max_lag_s: float = 30.0
) -> tuple[float, float]:
    """σ and correlation time of an error modelled as a first-order Gauss–Markov process.

    A stationary first-order Gauss–Markov error ``ḃ = -b / τ + w`` has autocorrelation
    ``ρ(Δt) = exp(-Δt / τ)``. From a recorded run of the error (e.g. what a stock autopilot
    reported minus the truth) this gives σ as the per-axis RMS of the error (about zero) and τ
    as the least-squares fit of ``-Δt / ln ρ(Δt)`` over the lags where ``ρ`` is still above
    0.2 (below it the estimate is mostly noise). Samples go onto a regular grid at the median
    interval; missing ones are left out of every sum, so lost messages do not bias ρ.

    Parameters
    ----------
    t_s : ndarray, (K,)
        Sample times, s, increasing.
    err : ndarray, (K,) or (K, m)
        Error per sample (m axes are pooled: one σ and one τ for all).
    max_lag_s : float
        Longest lag considered, s.

    Returns
    -------
    sigma, tau_s : float
        Per-axis σ (error units) and correlation time (s); ``tau_s`` is NaN when ρ drops
        below 0.2 within one interval (an error that is white at this sampling).
    """
    t = np.asarray(t_s, float)
    e = np.asarray(err, float)
    e = e[:, None] if e.ndim == 1 else e
    if t.ndim != 1 or e.shape[0] != t.size or t.size < 10:
        raise EstimatorShapeError(
            f"t_s {t.shape} and err {np.shape(err)}: need (K >= 10,) and (K, ...) alike"
        )
    dt = float(np.median(np.diff(t)))
    if not dt > 0:
        raise EstimatorShapeError(f"t_s must increase (median interval {dt!r} s)")
    k = np.round((t - t[0]) / dt).astype(np.int64)
    grid = np.full((int(k[-1]) + 1, e.shape[1]), np.nan)
    grid[k] = e  # a Gauss–Markov error has zero mean: a run's mean is its slowest part, kept in σ
    ok = np.isfinite(grid)
    g = np.where(ok, grid, 0.0)
    var = float(np.sum(g * g) / ok.sum())
    lags, rho = [], []
    for lag in range(1, min(int(max_lag_s / dt), grid.shape[0] - 1) + 1):
        n = np.sum(ok[lag:] & ok[:-lag])
        if n < 10:
            break
        r = float(np.sum(g[lag:] * g[:-lag]) / n / var)
        if r < 0.2:
            break
        lags.append(lag * dt)
        rho.append(r)
    if not lags:
        return float(np.sqrt(var)), math.nan
    x, y = np.array(lags), -np.log(np.array(rho))
    return float(np.sqrt(var)), float(np.sum(x * x) / np.sum(x * y))  # y = x / τ through the origin
