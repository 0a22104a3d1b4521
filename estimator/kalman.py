"""Pure Kalman-filter functions in filterpy's spirit, with the paper's measurement mask.

``predict(x, P, F, Q)`` and ``update(x, P, z, R, H, mask)`` take and return plain arrays
(``x`` shaped (n,), ``P`` (n, n), ``z`` (m,), ``R`` (m, m), ``H`` (m, n), ``mask`` (m,)
bool). The update uses the Joseph form, so ``P`` stays symmetric positive-definite for
any gain, including a masked one.

Masking (paper eq. 17-18, ``K ← K Λ``): a masked component contributes nothing. Two gain
variants exist:

- ``gain="subset"`` (default): the gain is that of the valid components alone,
  ``K_v = P H_vᵀ (H_v P H_vᵀ + R_vv)⁻¹`` with zero columns for the masked ones. This is the
  minimum-variance gain given what actually arrived, and equals filterpy's update with
  ``H``, ``R`` and ``z`` reduced to the valid rows.
- ``gain="paper"``: the literal eq. (17): ``K = P Hᵀ S⁻¹`` from the full ``S`` (masked
  rows included), then ``K Λ``. Valid columns then still depend on the cross terms of
  ``S`` with the lost rows, so it is suboptimal; Joseph keeps ``P`` consistent with it.

In both, masked and non-finite entries of ``z`` never reach ``x`` or ``P``: their
innovations are replaced by zero before any arithmetic.

References
----------
Bar-Shalom, Li, Kirubarajan, *Estimation with Applications to Tracking and Navigation*,
Wiley 2001, §5.2 (Joseph form); R. Labbe, filterpy ``kalman.KalmanFilter``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dposv as _dposv

from dialect.angles import wrap_angle
from estimator.errors import EstimatorConfigError, EstimatorShapeError

_EYES: dict[int, np.ndarray] = {}


def _eye(n: int) -> np.ndarray:
    e = _EYES.get(n)
    if e is None:
        e = _EYES[n] = np.eye(n)
        e.setflags(write=False)
    return e


@dataclass(frozen=True)
class UpdateInfo:
    """Byproducts of one :func:`update`.

    Attributes
    ----------
    y : ndarray, (m,)
        Innovation ``z - H x`` (angular components wrapped), zero where masked.
    S : ndarray, (m, m)
        Innovation covariance of the valid components; masked rows/columns are identity.
    K : ndarray, (n, m)
        Gain actually applied (masked columns are zero).
    mask : ndarray, (m,) bool
        Components used (caller's mask and finite ``z``).
    nis : float
        Normalised innovation squared ``y_vᵀ S_vv⁻¹ y_v`` over the valid components.
    dof : int
        Number of valid components (degrees of freedom of ``nis``).
    """

    y: np.ndarray
    S: np.ndarray
    K: np.ndarray
    mask: np.ndarray
    nis: float
    dof: int


def predict(
    x: np.ndarray, P: np.ndarray, F: np.ndarray, Q: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Propagate state and covariance: ``x ← F x``, ``P ← F P Fᵀ + Q``.

    Parameters
    ----------
    x : ndarray, (n,)
    P : ndarray, (n, n)
    F : ndarray, (n, n)
    Q : ndarray, (n, n)

    Returns
    -------
    x, P : ndarray
        Prior state (n,) and covariance (n, n).
    """
    # F P Fᵀ + Q is symmetric up to rounding; the update symmetrises once per cycle.
    P = F.dot(P).dot(F.T)
    P += Q
    return F.dot(x), P


#: Measurement matrix ``[I₈ | 0]`` of the nine-state filter: component i observes state i.
H_SELECT: np.ndarray = np.hstack([np.eye(8), np.zeros((8, 1))])
H_SELECT.setflags(write=False)


def _selects_leading(H: np.ndarray) -> bool:
    # Identity test only: a content test would cost as much as the matmuls it saves, and
    # H_SELECT is read-only, so its contents cannot have changed.
    return H is H_SELECT


def _spd_solve(S: np.ndarray, rhs: np.ndarray) -> np.ndarray | None:
    """``S⁻¹ rhs`` by Cholesky (LAPACK ``dposv``); None if ``S`` is not positive-definite.

    ``np.linalg.inv`` costs ~7 µs on an 8×8 through its gufunc machinery; ``dposv`` ~1.5 µs.
    """
    _, sol, info = _dposv(S, rhs)
    return sol if info == 0 else None


def update(
    x: np.ndarray,
    P: np.ndarray,
    z: np.ndarray,
    R: np.ndarray,
    H: np.ndarray,
    mask: np.ndarray | None = None,
    *,
    angular: np.ndarray | None = None,
    gain: str = "subset",
) -> tuple[np.ndarray, np.ndarray, UpdateInfo]:
    """Masked measurement update with the Joseph-form covariance.

    Parameters
    ----------
    x : ndarray, (n,)
        Prior state.
    P : ndarray, (n, n)
        Prior covariance (symmetric positive-definite).
    z : ndarray, (m,)
        Measurement; entries that are masked or non-finite are ignored.
    R : ndarray, (m, m)
        Measurement noise covariance.
    H : ndarray, (m, n)
        Measurement matrix. :data:`H_SELECT` (``[I₈ | 0]``) takes a fast path that
        indexes instead of multiplying; any other ``H`` gives the same numbers generically.
    mask : ndarray of bool, (m,), optional
        ``True`` where the component is valid (``λ_i = 1``); default all valid.
    angular : ndarray of bool, (m,), optional
        Components whose innovation is an angle, wrapped to (-π, π].
    gain : {"subset", "paper"}
        Gain variant, see the module docstring.

    Returns
    -------
    x, P : ndarray
        Posterior state (n,) and covariance (n, n).
    info : UpdateInfo
    """
    z = np.asarray(z, dtype=float)
    n = x.shape[0]
    m = z.shape[0]
    if z.shape != (m,) or H.shape != (m, n) or R.shape != (m, m) or P.shape != (n, n):
        raise EstimatorShapeError(
            f"shapes x{x.shape} P{P.shape} z{z.shape} R{R.shape} H{H.shape} are inconsistent"
        )
    if mask is None:
        mask = np.isfinite(z)
    else:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != (m,):
            raise EstimatorShapeError(f"mask has shape {mask.shape}, expected ({m},)")
        mask = mask & np.isfinite(z)
    # Byte test instead of mask.all(): a bool array's bytes are 0/1, and the reduction
    # machinery costs ~1 µs on 8 elements.
    every = b"\x00" not in mask.tobytes()
    select = _selects_leading(H)
    PHT = P[:, :m] if select else P.dot(H.T)
    if every:
        y = z - (x[:m] if select else H.dot(x))
        S = (P[:m, :m] + R) if select else (H.dot(PHT) + R)
    else:
        y = np.where(mask, z, 0.0) - (x[:m] if select else H.dot(x))
        y[~mask] = 0.0
    if angular is not None:
        y[angular] = wrap_angle(y[angular])
    SI = None
    if every or gain == "subset":
        if not every:
            # Zero the masked rows of H and decouple them in S: S⁻¹ is then block-diagonal
            # and its valid block is exactly (H_v P H_vᵀ + R_vv)⁻¹, so K's masked columns
            # vanish.
            mf = mask.astype(float)
            PHT = PHT * mf
            S = (
                (mf[:, None] * (PHT[:m] if select else H.dot(PHT)))
                + R * np.outer(mf, mf)
                + np.diag(1.0 - mf)
            )
        # One Cholesky solve gives both Kᵀ = S⁻¹ (P Hᵀ)ᵀ and S⁻¹ y (for the NIS).
        rhs = np.empty((n + 1, m))
        rhs[:n] = PHT
        rhs[n] = y
        sol = _spd_solve(S, rhs.T)
        if sol is None:  # not positive-definite: the general inverse (raises if singular)
            SI = np.linalg.inv(S)
            K = PHT.dot(SI)
            Siy = SI.dot(y)
        else:
            K = sol[:, :n].T
            Siy = sol[:, n]
    elif gain == "paper":
        mf = mask.astype(float)
        S_full = (P[:m, :m] + R) if select else (H.dot(PHT) + R)
        K = PHT.dot(np.linalg.inv(S_full)) * mf
        S = S_full * np.outer(mf, mf) + np.diag(1.0 - mf)
        SI = np.linalg.inv(S)
        Siy = SI.dot(y)
    else:
        raise EstimatorConfigError(f"gain={gain!r} must be 'subset' or 'paper'")
    x = x + K.dot(y)
    # Joseph form: P = (I - K H) P (I - K H)ᵀ + K R Kᵀ, valid for any K.
    I_KH = _eye(n) - K.dot(H)
    P = I_KH.dot(P).dot(I_KH.T)
    P += K.dot(R).dot(K.T)
    # Not ``P += P.T``: the overlap forces numpy to copy P.T first, which costs more.
    P = P + P.T
    P *= 0.5
    dof = m if every else int(mask.sum())
    nis = float(y.dot(Siy)) if dof else 0.0
    # Frozen-dataclass __init__ sets each field through object.__setattr__ (~1 µs here);
    # filling __dict__ directly builds the identical object.
    info = object.__new__(UpdateInfo)
    info.__dict__.update(y=y, S=S, K=K, mask=mask, nis=nis, dof=dof)
    return x, P, info
