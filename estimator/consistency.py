"""Filter consistency metrics: NEES and NIS with their χ² acceptance bands.

A consistent filter's normalised estimation error squared ``ε = eᵀ P⁻¹ e`` (``e`` the
true minus estimated state) is χ² with ``n`` degrees of freedom, and its normalised
innovation squared ``yᵀ S⁻¹ y`` is χ² with the number of measured components. Averaged
over ``M`` Monte-Carlo runs, ``M · mean`` is χ²(M n), which gives the two-sided band of
:func:`chi2_band` (Bar-Shalom, Li, Kirubarajan 2001, §5.4).
"""

from __future__ import annotations

import numpy as np
from scipy.stats import chi2

from dialect.angles import wrap_angle


def nees(
    x_true: np.ndarray, x_est: np.ndarray, P: np.ndarray, angular: tuple[int, ...] = (6,)
) -> np.ndarray:
    """Normalised estimation error squared.

    Parameters
    ----------
    x_true, x_est : ndarray, (..., n)
    P : ndarray, (..., n, n)
    angular : tuple of int
        State indices whose error is wrapped to (-π, π] (heading by default).

    Returns
    -------
    ndarray, (...)
    """
    e = np.asarray(x_true, float) - np.asarray(x_est, float)
    if angular:
        idx = list(angular)
        e[..., idx] = wrap_angle(e[..., idx])
    sol = np.linalg.solve(P, e[..., None])[..., 0]
    nis: np.ndarray = np.einsum("...i,...i->...", e, sol)
    return nis


def nis(
    y: np.ndarray, S: np.ndarray, mask: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Normalised innovation squared over the valid components.

    Parameters
    ----------
    y : ndarray, (..., m)
        Innovations.
    S : ndarray, (..., m, m)
        Innovation covariances.
    mask : ndarray of bool, (..., m), optional
        Valid components; masked ones are excluded.

    Returns
    -------
    nis : ndarray, (...)
    dof : ndarray of int, (...)
    """
    y = np.asarray(y, float)
    S = np.asarray(S, float)
    if mask is None:
        mask = np.ones(y.shape, dtype=bool)
    mf = mask.astype(float)
    S_v = S * mf[..., :, None] * mf[..., None, :] + np.eye(y.shape[-1]) * (1.0 - mf[..., None, :])
    y_v = y * mf
    sol = np.linalg.solve(S_v, y_v[..., None])[..., 0]
    return np.einsum("...i,...i->...", y_v, sol), mask.sum(axis=-1)


def chi2_band(dof: int, runs: int = 1, confidence: float = 0.95) -> tuple[float, float]:
    """Two-sided band for the mean of ``runs`` χ²(dof) statistics.

    Returns
    -------
    lo, hi : float
        ``chi2.ppf((1 ∓ confidence)/2, runs·dof) / runs``.
    """
    a = (1.0 - confidence) / 2.0
    total = runs * dof
    return float(chi2.ppf(a, total) / runs), float(chi2.ppf(1.0 - a, total) / runs)
