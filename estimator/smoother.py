"""Fixed-interval Rauch–Tung–Striebel smoothing over a Kalman filter's recorded history.

A filter's estimate at step k uses the samples up to k; after the run every sample is known,
and the smoothed estimate ``x_{k|N}`` uses all N of them (forward and backward). The RTS
recursion needs, per step, what the forward pass already computed: the prior ``x_{k|k-1}``,
``P_{k|k-1}`` (after :func:`~estimator.kalman.predict`), the posterior ``x_{k|k}``,
``P_{k|k}`` (after :func:`~estimator.kalman.update`) and the transition ``F_k`` that led from
step k-1 to k. :class:`FilterHistory` records them (a :class:`~estimator.vessel.VesselFilter`
built with ``history=`` fills one), :func:`rts_smooth` runs the backward pass:

.. math::

    C_k = P_{k|k} F_{k+1}^T P_{k+1|k}^{-1}, \\quad
    x_{k|N} = x_{k|k} + C_k (x_{k+1|N} - x_{k+1|k}), \\quad
    P_{k|N} = P_{k|k} + C_k (P_{k+1|N} - P_{k+1|k}) C_k^T,

from ``x_{N|N}``, ``P_{N|N}`` backwards. The gains ``C_k`` depend on the forward pass alone, so
they are solved all at once (one batched solve against ``P_{k+1|k}``, never an inverse); only
the means and covariances recurse. Angular state entries (the
heading) have their differences wrapped to (-π, π] and the result wrapped too, so a track that
crosses ±π smooths as one.

The recursion is sequential in k (two 9×9 products per step): a boat's hour at 5 Hz is
18 000 steps, a fraction of a second. With the same model it gives filterpy's ``rts_smoother``
(``tests/estimator/test_smoother.py``).

References
----------
H. E. Rauch, F. Tung, C. T. Striebel, "Maximum likelihood estimates of linear dynamic systems",
AIAA Journal 3(8), 1965; Bar-Shalom, Li, Kirubarajan, *Estimation with Applications to
Tracking and Navigation*, Wiley 2001, §8.6; R. Labbe, filterpy ``KalmanFilter.rts_smoother``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dialect.angles import wrap_angle
from estimator.errors import EstimatorShapeError

# t_s, F, Q, x_prior, P_prior, x_post, P_post
_Row = tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


@dataclass(frozen=True)
class FilterRun:
    """A forward pass as arrays (N steps, n states).

    Attributes
    ----------
    t_s : ndarray, (N,)
        Step times, s (the samples' own clock).
    x_prior, x_post : ndarray, (N, n)
        Means before and after each update; equal at the first step (the initial state).
    P_prior, P_post : ndarray, (N, n, n)
        Their covariances.
    F, Q : ndarray, (N, n, n)
        Transition and process noise from step k-1 to k (identity and zero at k = 0).
    """

    t_s: np.ndarray
    x_prior: np.ndarray
    P_prior: np.ndarray
    x_post: np.ndarray
    P_post: np.ndarray
    F: np.ndarray
    Q: np.ndarray

    def __len__(self) -> int:
        return int(self.t_s.shape[0])


class FilterHistory:
    """Recorder of a filter's per-step priors, posteriors and transitions.

    :meth:`append` once per fused step (a :class:`~estimator.vessel.VesselFilter` built with
    ``history=FilterHistory()`` does), :meth:`run` for the arrays, :meth:`clear` to start a new
    interval (after a restart of the filter, whose steps do not chain to the old ones).
    """

    def __init__(self) -> None:
        self._rows: list[_Row] = []

    def __len__(self) -> int:
        return len(self._rows)

    def append(
        self,
        t_s: float,
        F: np.ndarray,
        Q: np.ndarray,
        x_prior: np.ndarray,
        P_prior: np.ndarray,
        x_post: np.ndarray,
        P_post: np.ndarray,
    ) -> None:
        """Record one step (arrays are copied: the filter may reuse its buffers)."""
        self._rows.append(
            (float(t_s), F, Q, x_prior.copy(), P_prior.copy(), x_post.copy(), P_post.copy())
        )

    def start(self, t_s: float, x0: np.ndarray, P0: np.ndarray) -> None:
        """Record the initial state (prior = posterior, ``F = I``, ``Q = 0``)."""
        n = x0.shape[0]
        self.append(t_s, np.eye(n), np.zeros((n, n)), x0, P0, x0, P0)

    def clear(self) -> None:
        self._rows.clear()

    def run(self) -> FilterRun:
        """The recorded steps as a :class:`FilterRun`."""
        if not self._rows:
            raise EstimatorShapeError("the history is empty: no step was recorded")
        t, F, Q, xp, Pp, xu, Pu = zip(*self._rows)
        return FilterRun(
            np.array(t),
            np.array(xp),
            np.array(Pp),
            np.array(xu),
            np.array(Pu),
            np.array(F),
            np.array(Q),
        )


def rts_smooth(
    x_post: np.ndarray,
    P_post: np.ndarray,
    x_prior: np.ndarray,
    P_prior: np.ndarray,
    F: np.ndarray,
    *,
    angular: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fixed-interval RTS smoothing of a forward pass.

    Parameters
    ----------
    x_post : ndarray, (N, n)
        Filtered means ``x_{k|k}``.
    P_post : ndarray, (N, n, n)
        Filtered covariances ``P_{k|k}``.
    x_prior : ndarray, (N, n)
        Predicted means ``x_{k|k-1}`` (row 0 unused).
    P_prior : ndarray, (N, n, n)
        Predicted covariances ``P_{k|k-1}`` (row 0 unused).
    F : ndarray, (N, n, n)
        ``F[k]`` the transition from step k-1 to k (row 0 unused).
    angular : ndarray of bool, (n,), optional
        State entries that are angles (wrapped differences and results).

    Returns
    -------
    x, P : ndarray
        Smoothed means (N, n) and covariances (N, n, n).
    C : ndarray, (N, n, n)
        Smoother gains (``C[N-1]`` is zero).
    """
    x_post = np.asarray(x_post, dtype=float)
    N, n = x_post.shape if x_post.ndim == 2 else (-1, -1)
    shapes = {
        "x_post": (np.shape(x_post), (N, n)),
        "P_post": (np.shape(P_post), (N, n, n)),
        "x_prior": (np.shape(x_prior), (N, n)),
        "P_prior": (np.shape(P_prior), (N, n, n)),
        "F": (np.shape(F), (N, n, n)),
    }
    bad = [f"{k}{got} (expected {want})" for k, (got, want) in shapes.items() if got != want]
    if N < 1 or bad:
        raise EstimatorShapeError("rts_smooth: " + (", ".join(bad) or "no step"))
    ang = np.zeros(n, dtype=bool) if angular is None else np.asarray(angular, dtype=bool)
    if ang.shape != (n,):
        raise EstimatorShapeError(f"angular has shape {ang.shape}, expected ({n},)")
    wrap = bool(ang.any())
    x = x_post.copy()
    P = np.array(P_post, dtype=float)
    C = np.zeros((N, n, n))
    if N > 1:
        # The gains depend on the forward pass only, so all are solved at once:
        # C_k = P_k|k F_k+1ᵀ P_k+1|k⁻¹, i.e. C_kᵀ = P_k+1|k⁻¹ (F_k+1 P_k|k) (P's symmetric).
        C[:-1] = np.linalg.solve(P_prior[1:], F[1:] @ P_post[:-1]).transpose(0, 2, 1)
    P_prior = np.asarray(P_prior, dtype=float)
    x_prior = np.asarray(x_prior, dtype=float)
    for k in range(N - 2, -1, -1):
        Ck = C[k]
        dx = x[k + 1] - x_prior[k + 1]
        if wrap:
            dx[ang] = wrap_angle(dx[ang])
        x[k] += Ck @ dx
        P[k] += Ck @ (P[k + 1] - P_prior[k + 1]) @ Ck.T
    if wrap:
        x[:, ang] = wrap_angle(x[:, ang])
    P = 0.5 * (P + P.transpose(0, 2, 1))
    return x, P, C


def smooth_run(run: FilterRun, angular: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`rts_smooth` of a recorded :class:`FilterRun`: smoothed ``(x (N, n), P (N, n, n))``."""
    x, P, _ = rts_smooth(run.x_post, run.P_post, run.x_prior, run.P_prior, run.F, angular=angular)
    return x, P


__all__ = ["FilterHistory", "FilterRun", "rts_smooth", "smooth_run"]
