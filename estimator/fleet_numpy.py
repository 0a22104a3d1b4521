"""The fleet filter's storage layout and its numpy step: the reference backend of the fleet step.

:class:`~estimator.fleet.FleetFilter` keeps, per vessel and axis (x, y, yaw), the three state
entries and the six unique entries of the 3×3 covariance block, entry-major: ``x[comp, axis,
slot]`` and ``P[entry, axis, slot]`` (:data:`UNIQUE` orders the entries, :data:`UI` finds an
entry of either triangle, :data:`DIAG` the variances). :class:`NumpyStep` predicts and updates a
batch of vessels on those arrays with elementwise numpy ops on contiguous ``(3, B)`` rows:
``x = F x``, ``P = F P Fᵀ + Q`` skipping the model's structural zeros and ones
(:func:`lin`, :func:`lin_into`), then the sequential scalar Joseph updates within each block
(the formula is in :mod:`estimator.fleet`'s docstring; :data:`ORDER` is the order that lets the
first pass update ``P`` in place).

The seam is the backend: :mod:`estimator.fleet` is the filter's API (slots, ``step``,
``step_sequence``, the time policy's bookkeeping, the compiled kernel's glue), this module the
arithmetic the numpy backend runs and :mod:`estimator._kernel` mirrors line for line; it knows
nothing of slots being added or of the kernel. It writes into :class:`FleetArrays`, the filter's
own arrays, in place.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from dialect.angles import wrap_angle
from estimator.config import EstimatorConfig
from estimator.errors import EstimatorShapeError
from estimator.measurement import REASONS, initial_state, prepare
from estimator.models import DragModel, Entries, PaperModel

#: The six unique entries (row, column) of a 3×3 covariance block, in storage order.
UNIQUE = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
#: The storage index of entry (i, j) of a block, either triangle.
UI = {ij: n for n, ij in enumerate(UNIQUE)} | {(j, i): n for n, (i, j) in enumerate(UNIQUE)}
#: The storage indices of a block's variances (0, 0), (1, 1), (2, 2).
DIAG = np.array([0, 3, 5])
# measurement rows holding component j (position, rate, acceleration) of the x, y, yaw axes
ROWS = (np.array([0, 3, 6]), np.array([1, 4, 7]), np.array([2, 5]))
# Pass 0 of the update reads P[0, b] for entry (a, b): entries (1, 1), (1, 2), (2, 2)
# go before the row-0 entries they read; passes 1 and 2 read copies.
ORDER = (((1, 1), (1, 2), (2, 2), (0, 0), (0, 1), (0, 2)), UNIQUE, UNIQUE)

#: A term of :func:`lin`: (coefficient, value); a None coefficient is 1.
Term = tuple[np.ndarray | float | None, np.ndarray]


def lin(terms: Sequence[Term], *, acc: np.ndarray | None = None, own: bool = False) -> np.ndarray:
    """``acc + Σ coef * value`` (coef None means 1), accumulated in place.

    ``acc`` must be an array the caller owns. Without it, the result may alias an input
    value (a single coefficient-one term) unless ``own`` asks for a fresh array.
    """
    for coef, val in terms:
        if acc is None:
            if coef is None:
                acc = val.copy() if own or len(terms) > 1 else val
            else:
                acc = coef * val
        elif coef is None:
            acc += val
        else:
            t = coef * val
            acc += t
    if acc is None:  # no terms: the callers always pass some
        raise EstimatorShapeError("lin: no terms to add")
    return acc


def lin_into(terms: Sequence[Term], out: np.ndarray, tmp: np.ndarray) -> np.ndarray:
    """``out = Σ coef * value`` (coef None means 1), in the same order of operations as
    :func:`lin`; ``tmp`` is scratch of ``out``'s shape."""
    (coef, val), rest = terms[0], terms[1:]
    if coef is None:
        np.copyto(out, val)
    else:
        np.multiply(coef, val, out=out)
    for coef, val in rest:
        if coef is None:
            out += val
        else:
            np.multiply(coef, val, out=tmp)
            out += tmp
    return out


class FleetArrays(NamedTuple):
    """The fleet's storage (:class:`~estimator.fleet.FleetFilter`'s arrays), read and written in
    place by :class:`NumpyStep`: ``x`` (3 comp, 3 axis, slots), ``P`` (6 entries, 3 axis,
    slots), ``t`` (slots,) the last fused time, s; ``init`` (slots,) initialised; ``masked``
    (slots, reasons) and ``samples`` (slots, 3: updates, late, uninitialised) the counters."""

    x: np.ndarray
    P: np.ndarray
    t: np.ndarray
    init: np.ndarray
    masked: np.ndarray
    samples: np.ndarray


class NumpyStep:
    """The numpy fleet step for one process model and tuning (the model's structural pattern
    read once: which ``F`` entries are zero or one, which ``F P`` columns the update reads)."""

    def __init__(self, model: DragModel | PaperModel, config: EstimatorConfig) -> None:
        self.model = model
        self.config = config
        pat = model.pattern
        self._pattern = pat
        self._cols = [[j for j in range(3) if pat[i][j]] for i in range(3)]
        # FP[i, k] is read by the unique entries (i, j), j >= i, for k in cols[j]
        self._fp_cols = [sorted({k for j in range(i, 3) for k in self._cols[j]}) for i in range(3)]

    def chunk(
        self,
        store: FleetArrays,
        gate_threshold: float,
        slots: slice | np.ndarray,
        idx: np.ndarray,
        t_s: np.ndarray,
        zT: np.ndarray,
        vT: np.ndarray,
        lost: np.ndarray,
        accepted: np.ndarray,
        late: np.ndarray,
        mask: np.ndarray,
        reason: np.ndarray,
    ) -> None:
        """One chunk of :meth:`FleetFilter.step` on ``store``; ``slots`` is a slice (contiguous) or
        ``idx``."""
        ini = store.init[slots]
        if isinstance(slots, slice):
            ini = ini.copy()  # a view would see _initialise's writes
        all_ini = bool(ini.all())
        if not all_ini:
            self._initialise(store, idx, ~ini, zT, vT, lost, t_s, accepted)
        np.logical_and(ini, ~(t_s > store.t[slots]), out=late)
        if late.any():
            store.samples[idx[late], 1] += 1
            work = ini & ~late
        elif all_ini:
            work = None
        else:
            work = ini
        if work is None:
            self._predict_update(store, gate_threshold, slots, t_s, zT, vT, lost, mask, reason)
            accepted[:] = True
        else:
            sel = np.flatnonzero(work)
            if sel.size:
                m = np.zeros((8, sel.size), dtype=bool)
                r = np.zeros((8, sel.size), dtype=np.int8)
                self._predict_update(
                    store,
                    gate_threshold,
                    idx[sel],
                    t_s[sel],
                    zT[:, sel],
                    vT[:, sel],
                    lost[sel],
                    m,
                    r,
                )
                mask[:, sel] = m
                reason[:, sel] = r
                accepted[sel] = True

    def _initialise(
        self,
        store: FleetArrays,
        idx: np.ndarray,
        which: np.ndarray,
        zT: np.ndarray,
        vT: np.ndarray,
        lost: np.ndarray,
        t_s: np.ndarray,
        accepted: np.ndarray,
    ) -> None:
        sel = np.flatnonzero(which)
        ok, x0, pd0 = initial_state(zT[:, sel], vT[:, sel], lost[sel], self.config, isotropic=True)
        good = sel[ok]
        slots = idx[good]
        store.samples[idx[sel[~ok]], 2] += 1
        if not slots.size:
            return
        x0 = x0[:, ok]
        pd0 = pd0[:, ok]
        store.x[:, :, slots] = x0.reshape(3, 3, -1).transpose(1, 0, 2)
        P = np.zeros((6, 3, slots.size))
        P[DIAG] = pd0.reshape(3, 3, -1).transpose(1, 0, 2)
        store.P[:, :, slots] = P
        store.t[slots] = t_s[good]
        store.init[slots] = True
        store.samples[slots, 0] += 1
        accepted[good] = True

    def _predict_update(
        self,
        store: FleetArrays,
        gate_threshold: float,
        slots: slice | np.ndarray,
        t_s: np.ndarray,
        zT: np.ndarray,
        vT: np.ndarray,
        lost: np.ndarray,
        mask_out: np.ndarray,
        reason_out: np.ndarray,
    ) -> None:
        """Predict and fuse; ``slots`` is a slice (arrays are views) or an index array."""
        view = isinstance(slots, slice)
        X = store.x[:, :, slots]  # (3 comp, 3 axis, B)
        Pu = store.P[:, :, slots]  # (6, 3, B)
        B = X.shape[2]
        dt = t_s - store.t[slots]
        Fe, Qe = self.model.entries(dt)
        coef = self._coef_of(Fe)
        cols = self._cols

        # predict: x = F x ; P = F P Fᵀ + Q, skipping structural zeros and ones, into
        # fresh contiguous arrays (numpy is about twice as slow on strided views)
        tmp = np.empty((3, B))
        X3 = np.empty((3, 3, B))  # (comp, axis, B)
        for i in range(3):
            lin_into([(coef[i][j], X[j]) for j in cols[i]], X3[i], tmp)
        FP = {}
        for i in range(3):
            for k in self._fp_cols[i]:  # only the columns the unique entries of F P Fᵀ read
                FP[i, k] = lin([(coef[i][j], Pu[UI[j, k]]) for j in cols[i]])
        P6 = np.empty((6, 3, B))  # (unique entry, axis, B)
        for n, (i, j) in enumerate(UNIQUE):
            lin_into([(coef[j][k], FP[i, k]) for k in cols[j]], P6[n], tmp)
            P6[n] += Qe[i, j]

        # mask, gate and rotate against the prior (measurement order)
        hx = X3.transpose(1, 0, 2).reshape(9, B)[:8]
        pd = np.stack([P6[0], P6[3], P6[5]], axis=1).reshape(9, B)[:8]
        prep = prepare(zT, vT, lost, hx, pd, self.config, gate_threshold, isotropic=True)
        maskf = prep.mask.astype(float)

        # sequential scalar updates within each block (diagonal R); rows j::3 of the
        # measurement hold component j of the x, y, yaw axes (α is not measured, so the
        # third pass covers the x and y axes only). Pj[a] = P[a, j] of every axis; pass 0
        # updates P in place in an order that overwrites an entry only after its last
        # read, the later passes read copies.
        xs = [X3[a] for a in range(3)]
        Pn = {ij: P6[n] for n, ij in enumerate(UNIQUE)}
        t = tmp
        for j in range(3):
            na = 3 if j < 2 else 2
            Zj, Mj, Rj = prep.z[j::3], maskf[j::3], prep.r[j::3]
            if j == 0:
                Pj = [Pn[0, a] for a in range(3)]
            else:
                Pj = [Pn[(a, j) if a <= j else (j, a)][:na].copy() for a in range(3)]
                t = tmp[:na]
            s = Pj[j] + Rj
            w = Mj / s
            y = Zj - xs[j][:na]
            if j == 0:
                y[2] = wrap_angle(y[2])
            y *= w  # w y
            for a in range(3):
                np.multiply(Pj[a], y, out=t)
                xs[a][:na] += t
            c = s * w
            np.subtract(2.0, c, out=c)
            c *= w
            cP = [c * Pj[a] for a in range(3)]
            for a, b in ORDER[j]:
                np.multiply(cP[a], Pj[b], out=t)
                Pn[a, b][:na] -= t
        X3[0, 2] = wrap_angle(X3[0, 2])

        if view:
            X[...] = X3
            Pu[...] = P6
        else:
            store.x[:, :, slots] = X3
            store.P[:, :, slots] = P6
        store.samples[slots, 0] += 1
        store.t[slots] = t_s
        mask_out[...] = prep.mask
        if not prep.mask.all():
            reason_out[...] = prep.reason
            # masked components are few: count them sparsely per (vessel, reason)
            flat = np.flatnonzero(prep.reason != 0)  # bool input: several times faster
            code = prep.reason.reshape(-1)[flat].astype(np.intp)
            nr = len(REASONS)
            hist = np.bincount((flat % B) * nr + (code - 1), minlength=nr * B).reshape(B, nr)
            store.masked[slots] += hist

    def _coef_of(self, Fe: Entries) -> list[list[np.ndarray | None]]:
        pat = self._pattern
        return [[None if pat[i][j] == 1 else Fe.get((i, j)) for j in range(3)] for i in range(3)]


__all__ = ["DIAG", "ORDER", "UI", "UNIQUE", "FleetArrays", "NumpyStep", "lin", "lin_into"]
