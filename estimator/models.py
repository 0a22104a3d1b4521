"""Process models for the nine-state filter ``[x, ẋ, ẍ, y, ẏ, ÿ, θ, ω, α]``.

Both models are block-diagonal over three decoupled axes (x, y, yaw), each block acting
on (position, rate, acceleration). They share one interface, :meth:`ProcessModel.blocks`,
which returns the 3×3 blocks of ``F`` and ``Q`` for a whole batch of time steps at once,
laid out entry-major (``F[i, j, axis, b]``) so that the fleet filter can work on
contiguous arrays; :meth:`ProcessModel.transition` returns the dense 9×9 pair.

- :class:`DragModel` (default) is the exact discretisation of the continuous model
  ``ṗ = v, v̇ = a, ȧ = -k a + w`` with ``k = β/m`` and white ``w`` of spectral density
  ``q``. It follows from linear drag ``v̇ = -k v + u`` with a random-walk thrust ``u``
  (differentiate: ``ȧ = -k v̇ + u̇ = -k a + w``), i.e. the Singer manoeuvre model whose
  time constant is the boat's drag time constant ``m/β``. ``F = expm(A T)`` and
  ``Q = ∫ expm(Aτ) G q Gᵀ expm(Aτ)ᵀ dτ`` (Van Loan) are evaluated by their Taylor series
  (in ``T``, with as many of up to 32 terms as ``u = k T <= 2`` needs for a truncation error
  below 1e-17 relative) and by
  :func:`scipy.linalg.expm` of the Van Loan matrix beyond that (long outages).
- :class:`PaperModel` is eq. (13)-(14) verbatim: ``[[1, T, 0], [0, 1, T], [0, -k, 0]]``.
  Its third row makes the acceleration an algebraic, one-step-delayed function of the
  velocity; the block's eigenvalues are 1 and ``(1 ± sqrt(1 - 4 k T)) / 2``, complex (an
  oscillating, lightly damped mode) when ``k T > 1/4``. The paper gives no ``Q``; this
  model uses the white-jerk ``Q`` (the drag model's ``Q`` at ``k = 0``) with the same
  spectral density, so the two models differ only in ``F``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import scipy.linalg

from estimator.config import ModelConfig
from estimator.errors import EstimatorConfigError, EstimatorShapeError

# Structural pattern of a 3×3 block of F: 0 = always zero, 1 = always one, 2 = varies.
Pattern = tuple[tuple[int, int, int], tuple[int, int, int], tuple[int, int, int]]
#: Matrix entries by (row, column) of the 3 x 3 per-axis block, each (3 axes, B).
Entries = dict[tuple[int, int], np.ndarray]

_N_TERMS = 32
_SERIES_MAX_U = 2.0
_P = (2, 1, 0)  # power of τ in the impulse response of (position, rate, acceleration)
_Q_ENTRIES = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


def _series_coefficients() -> np.ndarray:
    """Taylor coefficients in ``(-u)`` of the normalised F and Q entries, (N_TERMS, 9).

    Columns: F13/T², F23/T, F33, then Q_ij / (q T^(p_i+p_j+1)) for the six unique
    entries. ``Q_ij = q ∫ f_i f_j`` with ``f_i(τ) = Σ (-k)^a τ^(a+p_i) / (a+p_i)!``.
    """
    c = np.zeros((_N_TERMS, 9))
    fact = [math.factorial(n) for n in range(_N_TERMS + 8)]
    for n in range(_N_TERMS):
        c[n, 0] = 1.0 / fact[n + 2]
        c[n, 1] = 1.0 / fact[n + 1]
        c[n, 2] = 1.0 / fact[n]
        for col, (i, j) in enumerate(_Q_ENTRIES, start=3):
            pi, pj = _P[i], _P[j]
            c[n, col] = sum(
                1.0 / (fact[a + pi] * fact[n - a + pj] * (n + pi + pj + 1)) for a in range(n + 1)
            )
    return c


_COEF = _series_coefficients()


def van_loan_block(k: float, q: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ``(F, Q)`` 3×3 block of the drag model via :func:`scipy.linalg.expm`.

    Parameters
    ----------
    k : float
        Drag rate ``β/m``, 1/s.
    q : float
        Jerk spectral density.
    dt : float
        Time step, s.
    """
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -k]])
    GQG = np.zeros((3, 3))
    GQG[2, 2] = q
    M = np.zeros((6, 6))
    M[:3, :3] = -A
    M[:3, 3:] = GQG
    M[3:, 3:] = A.T
    E = scipy.linalg.expm(M * dt)
    F = E[3:, 3:].T
    Q = F @ E[:3, 3:]
    return F, 0.5 * (Q + Q.T)


@dataclass(frozen=True)
class SeriesTables:
    """The drag model's F and Q entries as power series in the time step ``T`` (s).

    Attributes
    ----------
    coef : ndarray, (N_TERMS + 5, 27)
        Entry ``e`` of axis ``a`` is ``Σ_m coef[m, 3 e + a] T**m``; entries ``e`` are F02,
        F12, F22, then the unique Q entries Q00, Q01, Q02, Q11, Q12, Q22.
    terms : ndarray of int, (201,)
        Series terms that bring the truncation error below 1e-17 relative at
        ``u = kmax T``, at index ``ceil(u * per_u)``; summing ``m < terms + 5`` covers them
        for every entry (its leading power is at most 5).
    per_u : float
        Table entries per unit of ``u``.
    max_u : float
        Largest ``u`` the series serves; beyond it :meth:`DragModel.entries` uses expm.
    kmax : float
        Largest drag rate of the three axes, 1/s.
    """

    coef: np.ndarray
    terms: np.ndarray
    per_u: float
    max_u: float
    kmax: float


class ProcessModel(Protocol):
    """What the filters need from a process model."""

    name: str
    pattern: Pattern

    def blocks(self, dt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """F and Q blocks for time steps ``dt`` (B,), s; both shaped (3, 3, 3, B)."""
        ...

    def entries(self, dt: np.ndarray) -> tuple[Entries, Entries]:
        """Non-constant F entries and unique Q entries, each (3, B); see DragModel."""
        ...

    def transition(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Dense ``(F, Q)``, each (9, 9), for one step of ``dt`` seconds."""
        ...


class _BlockModel:
    name = "base"
    pattern: Pattern = ((2, 2, 2), (2, 2, 2), (2, 2, 2))

    def __init__(
        self, drag_per_s: tuple[float, float, float], jerk_psd: tuple[float, float, float]
    ):
        self.k = np.asarray(drag_per_s, dtype=float).reshape(3)
        self.q = np.asarray(jerk_psd, dtype=float).reshape(3)
        if np.any(self.k < 0) or np.any(self.q <= 0):
            raise EstimatorConfigError(
                f"drag_per_s={tuple(self.k)} must be >= 0 and jerk_psd={tuple(self.q)} > 0"
            )

    @staticmethod
    def _check_dt(dt: np.ndarray) -> np.ndarray:
        dt = np.asarray(dt, dtype=float)
        if dt.ndim != 1:
            raise EstimatorShapeError(f"dt has shape {dt.shape}, expected (B,)")
        if dt.size and not (dt.min() >= 0.0 and np.isfinite(dt.max())):
            raise EstimatorConfigError(
                f"dt={dt[~(np.isfinite(dt) & (dt >= 0))][:3]} must be finite and >= 0"
            )
        return dt

    def entries(self, dt: np.ndarray) -> tuple[Entries, Entries]:
        raise NotImplementedError

    def blocks(self, dt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """F and Q blocks for time steps ``dt`` (B,), s; both shaped (3, 3, 3, B)."""
        Fe, Qe = self.entries(dt)
        B = np.asarray(dt).size
        F = np.zeros((3, 3, 3, B))
        for i in range(3):
            for j in range(3):
                if self.pattern[i][j] == 1:
                    F[i, j] = 1.0
        for ij, arr in Fe.items():
            F[ij] = arr
        Q = np.empty((3, 3, 3, B))
        for (i, j), arr in Qe.items():
            Q[i, j] = arr
            Q[j, i] = arr
        return F, Q

    def transition(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        F3, Q3 = self.blocks(np.array([float(dt)]))
        F = np.zeros((9, 9))
        Q = np.zeros((9, 9))
        for a in range(3):
            s = slice(3 * a, 3 * a + 3)
            F[s, s] = F3[:, :, a, 0]
            Q[s, s] = Q3[:, :, a, 0]
        return F, Q

    def _white_jerk_Q(self, dt: np.ndarray) -> Entries:
        T = dt[None, :]
        q = self.q[:, None]
        return {
            (0, 0): q * T**5 / 20.0,
            (0, 1): q * T**4 / 8.0,
            (0, 2): q * T**3 / 6.0,
            (1, 1): q * T**3 / 3.0,
            (1, 2): q * T**2 / 2.0,
            (2, 2): q * T,
        }


class DragModel(_BlockModel):
    """Exactly discretised linear-drag (Singer) model; see the module docstring.

    Parameters
    ----------
    drag_per_s : tuple of float
        ``(β_x/m, β_y/m, β_ω/I)``, 1/s.
    jerk_psd : tuple of float
        White-noise spectral density on ``ȧ`` per axis.
    """

    name = "drag"
    pattern: Pattern = ((1, 2, 2), (0, 1, 2), (0, 0, 2))

    def __init__(
        self, drag_per_s: tuple[float, float, float], jerk_psd: tuple[float, float, float]
    ):
        super().__init__(drag_per_s, jerk_psd)
        # Series in T (not in u = kT) so that one Vandermonde matrix of dt serves all three
        # axes: column (entry, axis) holds coef_en (-k_axis)^n times q for the Q entries.
        n = np.arange(_N_TERMS)[:, None]
        negk = (-self.k)[None, :] ** n  # (N_TERMS, 3)
        cols = []
        for e in range(9):
            scale = 1.0 if e < 3 else self.q[None, :]
            cols.append(_COEF[:, e : e + 1] * negk * scale)
        self._At = np.ascontiguousarray(
            np.concatenate(cols, axis=1).T
        )  # (27, N_TERMS), row = entry*3 + axis
        self._base_power9 = np.array([2, 1, 0, 5, 4, 3, 3, 2, 1])
        # terms needed for relative truncation error < 1e-17 at a given max u (series of e^{-2u})
        us = np.linspace(0.0, _SERIES_MAX_U, 201)
        need = []
        for u in us:
            m = 1
            while m < _N_TERMS and (2.0 * u) ** m / math.factorial(m) > 1e-17:
                m += 1
            need.append(min(m + 1, _N_TERMS))
        self._terms_u = us
        self._kmax = float(self.k.max())
        self._terms_n = np.array(need)
        self._shifted: dict[int, np.ndarray] = {}

    def series(self) -> SeriesTables:
        """The Taylor series :meth:`entries` evaluates for ``k_max T <= 2``, as tables.

        For a compiled evaluator of the same entries (:mod:`estimator._kernel`).
        """
        coef = np.zeros((_N_TERMS + 5, 27))
        for e in range(9):
            p = int(self._base_power9[e])
            coef[p : p + _N_TERMS, 3 * e : 3 * e + 3] = self._At[3 * e : 3 * e + 3].T
        terms = self._terms_n.astype(np.int64)
        return SeriesTables(
            coef=coef,
            terms=terms,
            per_u=(terms.size - 1) / _SERIES_MAX_U,
            max_u=_SERIES_MAX_U,
            kmax=self._kmax,
        )

    def entries(self, dt: np.ndarray) -> tuple[Entries, Entries]:
        """Non-constant entries of the F and Q blocks, each a (3, B) array (axis, b).

        Returns
        -------
        F : dict
            ``{(i, j): (3, B)}`` for the entries of :attr:`pattern` marked 2.
        Q : dict
            ``{(i, j): (3, B)}`` for the six unique entries ``i <= j``.
        """
        dt = self._check_dt(dt)
        B = dt.size
        kmax = self._kmax
        dtmax = float(dt.max()) if B else 0.0
        any_big = kmax * dtmax > _SERIES_MAX_U
        if any_big:
            big = (kmax * dt) > _SERIES_MAX_U
            umax = kmax * float(np.max(dt, initial=0.0, where=~big))
        else:
            umax = kmax * dtmax
        nt = int(self._terms_n[min(int(np.ceil(umax * 100.0)), 200)])
        # The base power T^p of each entry is folded into the coefficient matrix (row e
        # shifted right by p_e), so one matmul against T^0..T^(nt+4) gives the entries.
        A = self._shifted.get(nt)
        if A is None:
            A = np.zeros((27, nt + 5))
            for e in range(9):
                p = int(self._base_power9[e])
                A[3 * e : 3 * e + 3, p : p + nt] = self._At[3 * e : 3 * e + 3, :nt]
            A = self._shifted[nt] = A
        nv = nt + 5
        Vt = np.empty((nv, B))  # powers of T, row n = T**n, filled by doubling
        Vt[0] = 1.0
        Vt[1] = dt
        have = 2
        while have < nv:
            take = min(have - 1, nv - have)
            np.multiply(Vt[1 : take + 1], Vt[have - 1], out=Vt[have : have + take])
            have += take
        S = (A @ Vt).reshape(9, 3, B)
        Fe = {(0, 1): np.broadcast_to(dt, (3, B)), (0, 2): S[0], (1, 2): S[1], (2, 2): S[2]}
        Qe = {ij: S[e] for e, ij in enumerate(_Q_ENTRIES, start=3)}
        if any_big:
            Fe[0, 1] = Fe[0, 1].copy()
            for b in np.flatnonzero(big):
                for a in range(3):
                    Fb, Qb = van_loan_block(float(self.k[a]), float(self.q[a]), float(dt[b]))
                    for (i, j), arr in Fe.items():
                        arr[a, b] = Fb[i, j]
                    for (i, j), arr in Qe.items():
                        arr[a, b] = Qb[i, j]
        return Fe, Qe


class PaperModel(_BlockModel):
    """The paper's eq. (13)-(14) block ``[[1, T, 0], [0, 1, T], [0, -k, 0]]``.

    Parameters
    ----------
    drag_per_s : tuple of float
        ``(β_x/m, β_y/m, β_ω/I)``, 1/s.
    jerk_psd : tuple of float
        Spectral density of the white-jerk ``Q`` (the paper gives none).
    """

    name = "paper"
    pattern: Pattern = ((1, 2, 0), (0, 1, 2), (0, 2, 0))

    def entries(self, dt: np.ndarray) -> tuple[Entries, Entries]:
        dt = self._check_dt(dt)
        B = dt.size
        T = np.broadcast_to(dt, (3, B))
        Fe = {(0, 1): T, (1, 2): T, (2, 1): np.broadcast_to(-self.k[:, None], (3, B))}
        return Fe, self._white_jerk_Q(dt)

    def eigenvalues(self, dt: float) -> np.ndarray:
        """Eigenvalues of each axis block for step ``dt``, (3, 3) complex (axis, λ)."""
        F, _ = self.blocks(np.array([float(dt)]))
        return np.stack([np.linalg.eigvals(F[:, :, a, 0]) for a in range(3)])


def make_model(config: ModelConfig) -> DragModel | PaperModel:
    """Build the process model named by ``config.kind``."""
    cls = DragModel if config.kind == "drag" else PaperModel
    return cls(config.drag_per_s, config.jerk_psd)
