"""The fleet filter: every vessel's state in one array, predicted and updated together.

The nine-state model is block-diagonal over three axes (x, y, yaw), each a 3×3 block of
(position, rate, acceleration); ``H`` observes each block separately and, with the
isotropic acceleration noise bound (see :mod:`estimator.measurement`), ``R`` is
diagonal. So the fleet stores, per vessel and axis, the three state entries and the six
unique entries of the 3×3 covariance, entry-major: ``x[comp, axis, slot]`` and
``P[entry, axis, slot]``. Every operation then is an elementwise numpy op on contiguous
``(3, B)`` arrays, with no batched small-matrix products (which numpy runs slowly). The
layout and the numpy predict/update written for it are :mod:`estimator.fleet_numpy`; this
module is the filter itself: its slots, :meth:`~FleetFilter.step` and
:meth:`~FleetFilter.step_sequence`, and the glue of the compiled backend.

The update processes the (at most three) scalar measurements of each block in
sequence, which for a diagonal ``R`` is algebraically the batch update. Per scalar
measurement ``j`` with gain ``k = w P e_j`` the Joseph form
``(I - k e_jᵀ) P (I - k e_jᵀ)ᵀ + r k kᵀ`` reduces to the symmetric rank-one update
``P - w (2 - s w) (P e_j)(P e_j)ᵀ`` with ``s = P_jj + r``; it keeps Joseph's property that
a gain error changes ``P`` only to second order, and symmetry holds by construction.

Same numbers as N :class:`~estimator.vessel.VesselFilter` (to rounding) when the body
acceleration noise is isotropic (``σ_surge = σ_sway``, the default); otherwise the fleet
uses the conservative bound ``max(σ²) I`` where the vessel filter rotates exactly.
Time policy as the vessel filter: samples not strictly after the slot's last time are
dropped and counted as late.

Two backends compute the step. The numpy code (:mod:`estimator.fleet_numpy`) is the
reference (and the fallback): about 250 array operations per step, whatever the batch size,
so a small batch costs about as much as a thousand vessels. The compiled backend
(:mod:`estimator._kernel`, numba) runs the same arithmetic as one loop over the batch, first
samples included; only drag-model steps beyond the series' range (scipy's expm) stay in numpy.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from estimator.config import EstimatorConfig
from estimator.errors import EstimatorConfigError, EstimatorShapeError, EstimatorVesselError
from estimator.fleet_numpy import DIAG, UI, UNIQUE, FleetArrays, NumpyStep
from estimator.measurement import REASONS, sensor_variances
from estimator.models import DragModel, make_model

#: Environment variable choosing the default backend of :class:`FleetFilter`.
BACKEND_ENV = "OCEANO_ESTIMATOR_BACKEND"
BACKENDS = ("auto", "numba", "numpy")


@dataclass(frozen=True)
class FleetStepResult:
    """Outcome of one :meth:`FleetFilter.step` for a batch of B samples.

    Attributes
    ----------
    accepted : ndarray of bool, (B,)
        Sample fused (or used to initialise its vessel).
    late : ndarray of bool, (B,)
        Sample dropped because it was not after the vessel's last time.
    mask : ndarray of bool, (B, 8)
        Components used.
    reason : ndarray of int8, (B, 8)
        0 where used, else ``REASONS[code - 1]``.
    x, var : ndarray, (B, 9), or None
        From :meth:`FleetFilter.step_sequence`: each accepted sample's posterior state and
        marginal variances (state order), NaN where not accepted.
    """

    accepted: np.ndarray
    late: np.ndarray
    mask: np.ndarray
    reason: np.ndarray
    x: np.ndarray | None = None
    var: np.ndarray | None = None


_CHUNK = 1024  # vessels per pass of the fleet step (keeps temporaries in L2)


def _outputs(
    n: int, alloc: Callable[..., np.ndarray] = np.empty
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(accepted, late, mask, reason)`` arrays for ``n`` samples."""
    return (
        alloc(n, dtype=bool),
        alloc(n, dtype=bool),
        alloc((n, 8), dtype=bool),
        alloc((n, 8), dtype=np.int8),
    )


_NO_FQ = np.zeros((0, 3, 15))  # the compiled kernel evaluates the model itself
_NO_OUT = np.zeros((0, 9))  # no per-sample posteriors wanted

_UNIQUE_ROWS, _UNIQUE_COLS = (list(ix) for ix in zip(*UNIQUE))  # Q's unique entries, gathered


def _load_kernel(backend: str | None) -> ModuleType | None:
    """The compiled kernel module for ``backend``, or None for the numpy path.

    ``None`` reads :data:`BACKEND_ENV` (default ``"auto"``); ``"auto"`` is numba when it
    imports, else numpy.
    """
    choice = os.environ.get(BACKEND_ENV, "auto").strip().lower() if backend is None else backend
    if choice not in BACKENDS:
        source = f"{BACKEND_ENV}={choice!r}" if backend is None else f"backend={choice!r}"
        raise EstimatorConfigError(f"{source} must be one of {', '.join(BACKENDS)}")
    if choice == "numpy":
        return None
    try:
        return importlib.import_module("estimator._kernel")
    except ImportError as exc:
        if choice == "numba":
            raise EstimatorConfigError(f"the numba backend is not available: {exc}") from exc
        return None


class FleetFilter:
    """Vectorised masked Kalman filter over many vessels.

    Parameters
    ----------
    config : EstimatorConfig, optional
        Shared tuning of every vessel.
    capacity : int
        Initial number of slots; grows as vessels are added.
    backend : {"auto", "numba", "numpy"}, optional
        Who computes :meth:`step`: the compiled kernel (``"numba"``), the numpy reference
        (``"numpy"``), or numba when it is importable (``"auto"``). Default: the
        environment variable ``OCEANO_ESTIMATOR_BACKEND``, else ``"auto"``.

    Attributes
    ----------
    backend : str
        The backend in use, ``"numba"`` or ``"numpy"``.
    """

    def __init__(
        self, config: EstimatorConfig | None = None, capacity: int = 16, backend: str | None = None
    ) -> None:
        self.config = config or EstimatorConfig()
        self.model = make_model(self.config.model)
        self.gate_threshold = self.config.gate_threshold
        # the compiled module, loaded by name: its functions are numba's, typed by their signature
        self._kernel: Any = _load_kernel(backend)
        self.backend = "numpy" if self._kernel is None else "numba"
        if self._kernel is not None:
            self._kernel_args = self._kernel_constants()
        cap = max(1, int(capacity))
        self._x = np.zeros((3, 3, cap))
        self._P = np.zeros((6, 3, cap))
        self._t = np.zeros(cap)
        self._active = np.zeros(cap, dtype=bool)
        self._init = np.zeros(cap, dtype=bool)
        self._masked = np.zeros((cap, len(REASONS)), dtype=np.int64)
        self._samples = np.zeros((cap, 3), dtype=np.int64)  # updates, late, uninitialised
        self._stamp = np.zeros(cap, dtype=np.intp)
        self._numpy = NumpyStep(self.model, self.config)  # the reference backend

    # ----------------------------------------------------------------- slots
    def _grow(self, need: int) -> None:
        cap = self._t.size
        if need <= cap:
            return
        new = max(need, 2 * cap)

        def pad(a: np.ndarray, axis: int) -> np.ndarray:
            shape = list(a.shape)
            shape[axis] = new - cap
            return np.concatenate([a, np.zeros(shape, dtype=a.dtype)], axis=axis)

        self._x = pad(self._x, 2)
        self._P = pad(self._P, 2)
        self._t = pad(self._t, 0)
        self._active = pad(self._active, 0)
        self._init = pad(self._init, 0)
        self._masked = pad(self._masked, 0)
        self._samples = pad(self._samples, 0)
        self._stamp = pad(self._stamp, 0)

    def add(
        self, x0: np.ndarray | None = None, P0: np.ndarray | None = None, t0_s: float | None = None
    ) -> int:
        """Add a vessel; return its slot index.

        Without ``x0`` the vessel initialises from its first sample with a valid
        position. ``P0`` (9, 9) must be block-diagonal over the three axes.
        """
        free = np.flatnonzero(~self._active)
        if free.size:
            i = int(free[0])
        else:
            i = self._t.size
            self._grow(i + 1)
        self._active[i] = True
        self._init[i] = False
        self._masked[i] = 0
        self._samples[i] = 0
        if x0 is not None:
            x0 = np.asarray(x0, dtype=float).reshape(9)
            P0 = (
                np.diag(np.asarray(self.config.init.sigma) ** 2)
                if P0 is None
                else np.asarray(P0, float)
            )
            if P0.shape != (9, 9):
                raise EstimatorShapeError(f"P0 has shape {P0.shape}, expected (9, 9)")
            blockmask = np.kron(np.eye(3), np.ones((3, 3))).astype(bool)
            if np.any(P0[~blockmask] != 0.0):
                raise EstimatorShapeError("P0 must be block-diagonal over the (x, y, yaw) axes")
            for a in range(3):
                self._x[:, a, i] = x0[3 * a : 3 * a + 3]
                for n, (r, c) in enumerate(UNIQUE):
                    self._P[n, a, i] = P0[3 * a + r, 3 * a + c]
            self._t[i] = 0.0 if t0_s is None else float(t0_s)
            self._init[i] = True
        return i

    def remove(self, index: int) -> None:
        """Free slot ``index``."""
        self._check_one(index)
        self._active[index] = False
        self._init[index] = False

    @property
    def indices(self) -> np.ndarray:
        """Active slot indices, (N,)."""
        return np.flatnonzero(self._active)

    def _check_one(self, index: int) -> None:
        if not (0 <= index < self._t.size and self._active[index]):
            self._check(np.array([index]))  # raises, naming the slot

    def _check(self, idx: np.ndarray) -> None:
        if idx.ndim != 1:
            raise EstimatorShapeError(f"indices has shape {idx.shape}, expected (B,)")
        if idx.size and (
            idx.min() < 0 or idx.max() >= self._t.size or not np.all(self._active[idx])
        ):
            bad = [int(i) for i in idx if not (0 <= i < self._t.size and self._active[i])]
            raise EstimatorVesselError(f"indices {bad[:5]} are not active vessel slots")

    def state(self, index: int) -> tuple[np.ndarray, np.ndarray, float]:
        """``(x (9,), P (9, 9), t_s)`` of one vessel (P assembled from its blocks)."""
        self._check_one(index)
        x = self._x[:, :, index].T.reshape(9).copy()
        P = np.zeros((9, 9))
        for a in range(3):
            for (r, c), n in UI.items():
                P[3 * a + r, 3 * a + c] = self._P[n, a, index]
        return x, P, float(self._t[index])

    def time(self, index: int) -> float:
        """Time of one vessel's last fused sample, s."""
        self._check_one(index)
        return float(self._t[index])

    def summary(self, indices: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(x (B, 9), variances (B, 9), t_s (B,))`` of several vessels at once.

        The variances are the diagonal of each vessel's P (the state's marginal σ²), which
        is what a published estimate carries; :meth:`state` gives the whole P of one vessel.
        """
        idx = np.asarray(indices, dtype=np.intp)
        self._check(idx)
        x = self._x[:, :, idx].transpose(2, 1, 0).reshape(idx.size, 9)
        var = self._P[DIAG][:, :, idx].transpose(2, 1, 0).reshape(idx.size, 9)
        return x, var, self._t[idx]

    def counts(self, index: int) -> dict[str, int]:
        """Masked components per reason and sample counters of one vessel."""
        self._check_one(index)
        out = dict(zip(REASONS, self._masked[index].tolist()))
        out.update(zip(("updates", "late", "uninitialised"), self._samples[index].tolist()))
        return out

    # ------------------------------------------------------------------ step
    def step(
        self,
        indices: np.ndarray,
        t_s: np.ndarray,
        z: np.ndarray,
        valid: np.ndarray,
        lost: np.ndarray | None = None,
    ) -> FleetStepResult:
        """Predict each listed vessel to its sample time and fuse its sample.

        Parameters
        ----------
        indices : ndarray of int, (B,)
            Distinct slot indices.
        t_s : ndarray, (B,)
            Sample times, s.
        z : ndarray, (B, 8)
            Components as in :class:`~estimator.measurement.Measurement` (body accelerations).
        valid : ndarray of bool, (B, 8)
        lost : ndarray of bool, (B,), optional
            Frames lost (all components masked, time still advances).
        """
        idx, t_s, z, valid, lost = self._batch(indices, t_s, z, valid, lost)
        B = idx.size
        if self._kernel is not None:
            return self._step_compiled(idx, t_s, z, valid, lost)
        # Contiguous ascending slots (the GCS steps its whole fleet) are distinct by
        # construction and are read and written through slices instead of gathers.
        contiguous = B > 0 and (B == 1 or bool(np.all(idx[1:] - idx[:-1] == 1)))
        if (
            contiguous
            and idx[0] >= 0
            and idx[-1] < self._t.size
            and self._active[idx[0] : idx[-1] + 1].all()
        ):
            pass
        else:
            contiguous = False
            self._check(idx)
            # Distinctness in O(B): with a repeated index the earlier write is overwritten.
            order = np.arange(B)
            self._stamp[idx] = order
            if not np.array_equal(self._stamp[idx], order):
                raise EstimatorShapeError("indices must be distinct within one step")
        accepted = np.zeros(B, dtype=bool)
        late = np.zeros(B, dtype=bool)
        mask = np.zeros((8, B), dtype=bool)
        reason = np.zeros((8, B), dtype=np.int8)
        # component-major and C-contiguous: every later op then runs on contiguous rows
        # (on the transposed views numpy's elementwise loops are several times slower)
        zT = np.ascontiguousarray(z.T)
        vT = np.ascontiguousarray(valid.T)
        # Chunks keep the ~100 temporaries of one chunk in L2; vessels are independent, so
        # the numbers do not depend on the chunking.
        store = FleetArrays(self._x, self._P, self._t, self._init, self._masked, self._samples)
        for lo in range(0, B, _CHUNK):
            hi = min(lo + _CHUNK, B)
            c = slice(lo, hi)
            self._numpy.chunk(
                store,
                self.gate_threshold,
                slice(int(idx[lo]), int(idx[hi - 1]) + 1) if contiguous else idx[c],
                idx[c],
                t_s[c],
                zT[:, c],
                vT[:, c],
                lost[c],
                accepted[c],
                late[c],
                mask[:, c],
                reason[:, c],
            )
        return FleetStepResult(accepted=accepted, late=late, mask=mask.T, reason=reason.T)

    @staticmethod
    def _batch(
        indices: ArrayLike, t_s: ArrayLike, z: ArrayLike, valid: ArrayLike, lost: ArrayLike | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        idx = np.asarray(indices, dtype=np.intp)
        B = idx.size
        t_s = np.asarray(t_s, dtype=float)
        z = np.asarray(z, dtype=float)
        valid = np.asarray(valid, dtype=bool)
        lost = np.zeros(B, dtype=bool) if lost is None else np.asarray(lost, dtype=bool)
        if idx.ndim != 1:
            raise EstimatorShapeError(f"indices has shape {idx.shape}, expected (B,)")
        if t_s.shape != (B,) or z.shape != (B, 8) or valid.shape != (B, 8) or lost.shape != (B,):
            raise EstimatorShapeError(
                f"t_s{t_s.shape} z{z.shape} valid{valid.shape} lost{lost.shape} do not match B={B}"
            )
        return idx, t_s, z, valid, lost

    def step_sequence(
        self,
        indices: np.ndarray,
        t_s: np.ndarray,
        z: np.ndarray,
        valid: np.ndarray,
        lost: np.ndarray | None = None,
    ) -> FleetStepResult:
        """Fuse B samples in the order given, where a vessel may appear several times.

        The same numbers as one :meth:`step` per sample, in order (each vessel's samples
        should be in time order: one not after the sample before is late). This is how a
        GCS fuses a burst of telemetry batches, several samples per vessel, in one call.
        Parameters as :meth:`step`, except that ``indices`` may repeat.

        Returns
        -------
        FleetStepResult
            With ``x`` and ``var`` (B, 9): each accepted sample's posterior state and the
            diagonal of its covariance (state order; NaN where not accepted).
        """
        idx, t_s, z, valid, lost = self._batch(indices, t_s, z, valid, lost)
        B = idx.size
        if self._kernel is None:
            outs = _outputs(B, np.zeros)
            x_out, var_out = np.full((B, 9), np.nan), np.full((B, 9), np.nan)
            # the numpy step takes distinct vessels: the k-th sample of every vessel together
            order = np.argsort(idx, kind="stable")
            starts = np.flatnonzero(np.r_[True, idx[order][1:] != idx[order][:-1]])
            occurrence = np.empty(B, dtype=np.intp)
            occurrence[order] = np.arange(B) - np.repeat(starts, np.diff(np.r_[starts, B]))
            for k in range(int(occurrence.max(initial=-1)) + 1):
                self._step_into(
                    np.flatnonzero(occurrence == k), idx, t_s, z, valid, lost, outs, x_out, var_out
                )
        else:
            # the kernel writes every output of every sample it is given (NaN posteriors for
            # those it does not fuse): the first pass fills the result arrays directly
            outs = _outputs(B)
            x_out, var_out, was_left = np.empty((B, 9)), np.empty((B, 9)), np.empty(B, dtype=bool)
            idx, t_s, z, valid, lost = map(np.ascontiguousarray, (idx, t_s, z, valid, lost))
            flags = self._run_kernel(
                idx,
                t_s,
                z,
                valid,
                lost,
                _NO_FQ,
                *outs,
                was_left,
                ordered=True,
                x_out=x_out,
                var_out=var_out,
            )
            if flags < 0:
                self._raise_kernel_error(flags, idx, t_s)
            pending = np.arange(B)  # samples the last kernel pass was given
            while flags:
                # Left by the kernel: per vessel, the first such sample (a step beyond the drag
                # series) goes through step(), the later ones through the kernel again.
                left = pending[was_left]
                _, first = np.unique(idx[left], return_index=True)
                head = np.sort(left[first])
                self._step_into(head, idx, t_s, z, valid, lost, outs, x_out, var_out)
                pending = left[~np.isin(left, head)]
                if not pending.size:
                    break
                part = _outputs(pending.size)
                xo, vo, was_left = (
                    np.empty((pending.size, 9)),
                    np.empty((pending.size, 9)),
                    np.empty(pending.size, dtype=bool),
                )
                flags = self._run_kernel(
                    idx[pending],
                    t_s[pending],
                    z[pending],
                    valid[pending],
                    lost[pending],
                    _NO_FQ,
                    *part,
                    was_left,
                    ordered=True,
                    x_out=xo,
                    var_out=vo,
                )
                for full, p in zip(outs, part):
                    full[pending] = p
                x_out[pending], var_out[pending] = xo, vo
        accepted, late, mask, reason = outs
        return FleetStepResult(
            accepted=accepted, late=late, mask=mask, reason=reason, x=x_out, var=var_out
        )

    def _step_into(
        self,
        sel: np.ndarray,
        idx: np.ndarray,
        t_s: np.ndarray,
        z: np.ndarray,
        valid: np.ndarray,
        lost: np.ndarray,
        outs: Sequence[np.ndarray],
        x_out: np.ndarray,
        var_out: np.ndarray,
    ) -> None:
        """:meth:`step` on the samples ``sel`` (distinct vessels), written into ``outs``."""
        r = self.step(idx[sel], t_s[sel], z[sel], valid[sel], lost[sel])
        for full, p in zip(outs, (r.accepted, r.late, r.mask, r.reason)):
            full[sel] = p
        acc = sel[r.accepted]
        if acc.size:
            x_out[acc], var_out[acc], _ = self.summary(idx[acc])

    # ------------------------------------------------------- compiled backend
    def _kernel_constants(self) -> tuple[tuple[Any, ...], tuple[Any, ...]]:
        """Model and measurement arguments of :func:`estimator._kernel.fleet_step`."""
        kern, model, cfg = self._kernel, self.model, self.config
        if isinstance(model, DragModel):
            tab = model.series()
            series = (kern.DRAG, tab.coef, tab.terms, tab.per_u, tab.max_u, tab.kmax)
        else:  # the paper model: closed-form entries, no series
            series = (kern.PAPER, np.zeros((1, 27)), np.zeros(1, dtype=np.int64), 0.0, np.inf, 0.0)
        r_acc = max(s * s for s in cfg.noise.accel_sigma_mps2)  # the isotropic bound
        noise = (
            sensor_variances(cfg.noise),
            r_acc,
            cfg.max_heading_sigma_rad**2,
            np.asarray(cfg.init.sigma, dtype=float) ** 2,
        )
        return series + (model.k, model.q), noise

    def _run_kernel(
        self,
        idx: np.ndarray,
        t_s: np.ndarray,
        z: np.ndarray,
        valid: np.ndarray,
        lost: np.ndarray,
        fq: np.ndarray,
        accepted: np.ndarray,
        late: np.ndarray,
        mask: np.ndarray,
        reason: np.ndarray,
        left: np.ndarray,
        ordered: bool = False,
        x_out: np.ndarray = _NO_OUT,
        var_out: np.ndarray = _NO_OUT,
    ) -> int:
        (kind, series, terms, per_u, max_u, kmax, k, q), (var, r_acc, max_hvar, init_var) = (
            self._kernel_args
        )
        flags: int = self._kernel.fleet_step(
            self._x,
            self._P,
            self._t,
            self._active,
            self._init,
            self._masked,
            self._samples,
            self._stamp,
            idx,
            t_s,
            z,
            valid,
            lost,
            kind,
            series,
            terms,
            per_u,
            max_u,
            kmax,
            k,
            q,
            fq,
            var,
            r_acc,
            max_hvar,
            self.gate_threshold,
            init_var,
            ordered,
            accepted,
            late,
            mask,
            reason,
            left,
            x_out,
            var_out,
        )
        return flags

    def _step_compiled(
        self, idx: np.ndarray, t_s: np.ndarray, z: np.ndarray, valid: np.ndarray, lost: np.ndarray
    ) -> FleetStepResult:
        """:meth:`step` by the compiled kernel (vessels without a prior initialise in it)."""
        idx, t_s, z, valid, lost = map(np.ascontiguousarray, (idx, t_s, z, valid, lost))
        accepted, late, mask, reason = _outputs(idx.size)
        left = np.empty(idx.size, dtype=bool)
        flags = self._run_kernel(
            idx, t_s, z, valid, lost, _NO_FQ, accepted, late, mask, reason, left
        )
        if flags < 0:
            self._raise_kernel_error(flags, idx, t_s)
        if flags & self._kernel.HAS_DEFERRED:
            self._step_deferred(
                np.flatnonzero(left), idx, t_s, z, valid, lost, accepted, late, mask, reason
            )
        return FleetStepResult(accepted=accepted, late=late, mask=mask, reason=reason)

    def _step_deferred(
        self,
        sel: np.ndarray,
        idx: np.ndarray,
        t_s: np.ndarray,
        z: np.ndarray,
        valid: np.ndarray,
        lost: np.ndarray,
        accepted: np.ndarray,
        late: np.ndarray,
        mask: np.ndarray,
        reason: np.ndarray,
    ) -> None:
        """Second kernel pass over the samples ``sel`` it deferred (steps beyond the drag
        series' range) with the model's expm F and Q blocks."""
        F, Q = self.model.blocks(t_s[sel] - self._t[idx[sel]])  # (3, 3, axis, n)
        fq = np.concatenate([F.reshape(9, 3, -1), Q[_UNIQUE_ROWS, _UNIQUE_COLS]])  # (15, axis, n)
        fq = np.ascontiguousarray(fq.transpose(2, 1, 0))
        out = _outputs(sel.size)
        self._run_kernel(
            idx[sel],
            t_s[sel],
            z[sel],
            valid[sel],
            lost[sel],
            fq,
            *out,
            np.empty(sel.size, dtype=bool),
        )
        for full, part in zip((accepted, late, mask, reason), out):
            full[sel] = part

    def _raise_kernel_error(self, code: int, idx: np.ndarray, t_s: np.ndarray) -> None:
        kern = self._kernel
        if code == kern.BAD_SLOT:
            self._check(idx)
        if code == kern.REPEATED_SLOT:
            raise EstimatorShapeError("indices must be distinct within one step")
        dt = t_s - self._t[idx]
        bad = dt[self._init[idx] & (t_s > self._t[idx]) & ~np.isfinite(dt)]
        if not bad.size:  # step_sequence: a time of +inf for any vessel
            raise EstimatorConfigError(f"t_s={t_s[t_s == np.inf][:3]} must be finite")
        raise EstimatorConfigError(f"dt={bad[:3]} must be finite and >= 0")
