"""Compiled fleet step: the per-vessel work of :class:`~estimator.fleet.FleetFilter` as a loop.

:func:`fleet_step` walks the B samples of one :meth:`FleetFilter.step
<estimator.fleet.FleetFilter.step>` one vessel at a time and does, for each, what the numpy
path (:mod:`estimator.fleet_numpy`'s ``NumpyStep._predict_update`` with
:func:`estimator.measurement.prepare`) does for the whole batch:

1. a vessel without a prior initialises from its first sample with a position
   (:func:`estimator.measurement.initial_state`, isotropic); time policy: a sample not
   strictly after its vessel's last time is late (counted, dropped);
2. predict ``x = F x``, ``P = F P Fᵀ + Q`` per axis block, with ``F`` and ``Q`` of the
   drag model from its Taylor series (:meth:`DragModel.series
   <estimator.models.DragModel.series>`) or of the paper model in closed form;
3. masking, gating and rotation against the prior: lost frame, validity bit, NaN/inf,
   the χ²(1) gate per component, the heading that rotates the body accelerations
   (measured if it passes its own gate, else predicted if its variance is at most
   ``max_hvar``, else the accelerations are masked as ``no_heading``) with the isotropic
   acceleration noise bound, and the partner-reason rule of the acceleration pair;
4. the sequential scalar Joseph updates of each block (diagonal ``R``), the heading wrap,
   the write-back of state, covariance and time, and the per-reason counters.

The steps are written out in one loop body (small helpers taking arrays would cost
reference counting per vessel, about as much as the arithmetic).

The numpy implementation in :mod:`estimator.fleet` is the reference: the kernel performs
the same floating-point operations in the same order (structural zeros and ones of ``F``
included, which changes no rounding) except the model's series sums, ``pow``, ``cos`` and
``sin``, which may differ in the last bit. States and covariances agree to rounding, and
masks, reasons and counts are identical (unless an innovation lands within rounding of
its gate). ``tests/estimator/test_fleet_backends.py`` checks this.

Drag-model steps with ``k_max T`` beyond the series' range (long outages) are deferred:
nothing is written for their samples (neither accepted nor late); the caller computes their
``F``/``Q`` blocks with :meth:`DragModel.entries <estimator.models.DragModel.entries>`
(scipy's expm) and calls the kernel again on them with the blocks in ``fq``.

The function is compiled for one signature when this module is imported and cached on
disk (numba's ``cache=True``: next to this file, or in the user cache directory when the
package directory is read-only; ``NUMBA_CACHE_DIR`` overrides both). Without any writable
cache directory it compiles in memory, in every process, with a warning.
"""

from __future__ import annotations

import math
import warnings

import numba
import numpy as np
from numba import types

from estimator.measurement import COMPONENTS, GATE, INVALID, LOST, NO_HEADING, NONFINITE

#: Process model kinds.
DRAG, PAPER = 0, 1
#: Bits of a non-negative return value: some samples were left to the caller because their
#: step is beyond the drag series, or (``ordered``) because an earlier sample of their vessel
#: in the same batch was left for that reason.
HAS_DEFERRED, HAS_PENDING = 2, 4
#: Negative return values: nothing was written.
BAD_SLOT, REPEATED_SLOT, BAD_DT = -1, -2, -3

# Module constants are frozen into the compiled (and cached) code, which numba keys on this
# file only: the reason codes and component positions are spelled out here and checked
# against estimator.measurement at import.
_LOST, _INVALID, _NONFINITE, _NO_HEADING, _GATE = 1, 2, 3, 4, 5
_IAX, _IAY, _IHDG = 2, 5, 6  # body accelerations and heading in the measurement
if (_LOST, _INVALID, _NONFINITE, _NO_HEADING, _GATE) != (
    LOST,
    INVALID,
    NONFINITE,
    NO_HEADING,
    GATE,
) or [COMPONENTS[m] for m in (_IAX, _IAY, _IHDG)] != [
    "ax_body_mps2",
    "ay_body_mps2",
    "heading_rad",
]:
    raise RuntimeError(
        "estimator._kernel: reason codes or component positions differ from estimator.measurement"
    )
_TWO_PI = 2.0 * math.pi
# unique entries (i, j), i <= j, of a symmetric 3×3 block, and the entry index of any (i, j)
_UNIQUE_I = np.array([0, 0, 0, 1, 1, 2])
_UNIQUE_J = np.array([0, 1, 2, 1, 2, 2])
_UI = np.array([[0, 1, 2], [1, 3, 4], [2, 4, 5]])


def _jit(signature):
    """``numba.njit`` with the on-disk cache, compiled in memory when no cache dir is writable."""

    def decorate(fn):
        try:
            return numba.njit(signature, cache=True, error_model="numpy")(fn)
        except RuntimeError as exc:  # numba: "cannot cache function ...: no locator available"
            warnings.warn(
                f"{exc}; compiling {fn.__name__} in memory (set NUMBA_CACHE_DIR to a "
                "writable directory to keep it across processes)",
                RuntimeWarning,
                stacklevel=2,
            )
            return numba.njit(signature, error_model="numpy")(fn)

    return decorate


@numba.njit(error_model="numpy", inline="always")
def _wrap_angle(a):
    """``a`` (rad) wrapped to (-π, π], as :func:`estimator.kalman.wrap_angle`."""
    if abs(a) < math.pi:
        return a
    # float % is Python's modulo (the sign of the divisor), as np.remainder
    return math.pi - (math.pi - a) % _TWO_PI


def _array(dtype, ndim, readonly=False):
    return types.Array(dtype, ndim, "C", readonly=readonly)


_f8, _i8, _b1, _i1, _ip = types.float64, types.int64, types.boolean, types.int8, types.intp
_SIGNATURE = _i8(
    # fleet storage, updated in place: x, P, t, active, init, masked, samples, stamp
    _array(_f8, 3),
    _array(_f8, 3),
    _array(_f8, 1),
    _array(_b1, 1),
    _array(_b1, 1),
    _array(_i8, 2),
    _array(_i8, 2),
    _array(_ip, 1),
    # batch: idx, t_s, z, valid, lost
    _array(_ip, 1, True),
    _array(_f8, 1, True),
    _array(_f8, 2, True),
    _array(_b1, 2, True),
    _array(_b1, 1, True),
    # model: kind, series, terms, per_u, max_u, kmax, k, q, fq
    _i8,
    _array(_f8, 2, True),
    _array(_i8, 1, True),
    _f8,
    _f8,
    _f8,
    _array(_f8, 1, True),
    _array(_f8, 1, True),
    _array(_f8, 3, True),
    # measurement: var, r_acc, max_hvar, gate; prior: init_var
    _array(_f8, 1, True),
    _f8,
    _f8,
    _f8,
    _array(_f8, 1, True),
    # ordered (slots may repeat)
    _b1,
    # outputs: accepted, late, mask, reason, left, x_out, var_out
    _array(_b1, 1),
    _array(_b1, 1),
    _array(_b1, 2),
    _array(_i1, 2),
    _array(_b1, 1),
    _array(_f8, 2),
    _array(_f8, 2),
)


@_jit(_SIGNATURE)
def fleet_step(
    x,
    P,
    t,
    active,
    init,
    masked,
    samples,
    stamp,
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
    gate,
    init_var,
    ordered,
    accepted,
    late,
    mask,
    reason,
    left,
    x_out,
    var_out,
):
    """Predict and fuse B samples, one vessel after the other.

    Parameters
    ----------
    x, P, t, active, init, masked, samples : ndarray
        The fleet's storage (``FleetFilter._x`` … ``_samples``), updated in place.
    stamp : ndarray of intp, (capacity,)
        Scratch: the distinctness check, or (``ordered``) which slots' samples must wait.
    idx, t_s, z, valid, lost : ndarray
        The batch as :meth:`FleetFilter.step <estimator.fleet.FleetFilter.step>` takes it:
        (B,) slots, (B,) times in s, (B, 8) components, (B, 8) validity, (B,) lost frames.
    kind : int
        :data:`DRAG` or :data:`PAPER`.
    series, terms, per_u, max_u, kmax : ndarray, ndarray, float, float, float
        The drag model's :class:`~estimator.models.SeriesTables` (unused for the paper model).
    k, q : ndarray, (3,)
        Drag rates, 1/s, and jerk spectral densities per axis.
    fq : ndarray, (B, 3, 15) or (0, 3, 15)
        Per sample and axis the 9 entries of ``F`` (row-major) and the 6 unique entries of
        ``Q``, used instead of the model when given for every sample.
    var : ndarray, (8,)
        Sensor variances (body accelerations at 2 and 5).
    r_acc : float
        Isotropic variance bound of the rotated accelerations, (m/s²)².
    max_hvar : float
        Largest predicted heading variance that may rotate accelerations, rad².
    gate : float
        χ²(1) threshold (``inf``: no gate).
    init_var : ndarray, (9,)
        Prior variances of the state entries a first sample does not measure
        (:class:`~estimator.config.InitConfig`).
    ordered : bool
        Slots may repeat: the samples of one slot are fused in the order given, each
        predicted from the one before. Once a sample of a slot is left to the caller
        (deferred), the later samples of that slot are left too (pending). A time of +inf
        is then an error for any vessel.
    accepted, late : ndarray of bool, (B,)
        Out: sample fused (or the vessel initialised from it); sample late (dropped,
        counted). Neither for a first sample without a position (counted), nor for the
        samples left to the caller.
    mask, reason : ndarray, (B, 8)
        Out: components used and reason codes (all False / 0 unless fused: an initialising
        sample has none, as in the numpy path).
    left : ndarray of bool, (B,)
        Out: the sample was left to the caller (deferred, or pending behind one).
    x_out, var_out : ndarray, (B, 9) or (0, 9)
        Out, when B rows are given: each accepted sample's posterior state and marginal
        variances in state order (NaN for the others).

    Returns
    -------
    int
        Bits :data:`HAS_DEFERRED` (some drag steps are beyond the series) and
        :data:`HAS_PENDING`; or, with nothing written,
        :data:`BAD_SLOT`, :data:`REPEATED_SLOT` or :data:`BAD_DT` (non-finite step).
    """
    B = idx.size
    cap = t.size
    for b in range(B):
        i = idx[b]
        if i < 0 or i >= cap or not active[i]:
            return BAD_SLOT
        stamp[i] = 0 if ordered else b  # ordered: 1 once the slot's later samples must wait
    for b in range(B):
        i = idx[b]
        if ordered:
            if t_s[b] == math.inf:
                return BAD_DT
        elif stamp[i] != b:  # a repeated slot was overwritten by its later occurrence
            return REPEATED_SLOT
        elif init[i] and t_s[b] > t[i] and not math.isfinite(t_s[b] - t[i]):
            return BAD_DT
    given = fq.shape[0] == B
    outputs = x_out.shape[0] == B
    xa = np.empty((3, 3))  # state [comp, axis] of the vessel in hand: prior, then posterior
    Pa = np.empty((6, 3))  # covariance [unique entry, axis]
    zz = np.empty(8)  # measurement, accelerations rotated into ENU
    r = np.empty(8)  # diagonal of R
    used = np.empty(8, dtype=np.bool_)
    code = np.empty(8, dtype=np.int8)
    flags = 0
    for b in range(B):
        for m in range(8):
            mask[b, m] = False
            reason[b, m] = 0
        accepted[b] = late[b] = left[b] = False
        if outputs:
            for e in range(9):
                x_out[b, e] = var_out[b, e] = math.nan
        i = idx[b]
        if ordered and stamp[i] == 1:
            flags |= HAS_PENDING
            left[b] = True
            continue
        if not init[i]:
            # ---- the prior from the first sample with a position (measurement.initial_state,
            # isotropic): measured entries take the value and the sensor variance, the
            # accelerations only if the measured heading can rotate them, the rest 0 and
            # init_var; no mask or reason, as the numpy path
            for m in range(8):
                used[m] = valid[b, m] and math.isfinite(z[b, m]) and not lost[b]
            if not (used[0] and used[3]):
                samples[i, 2] += 1
                continue
            pair = used[_IAX] and used[_IAY] and used[_IHDG]
            used[_IAX] = pair
            used[_IAY] = pair
            for m in range(8):
                zz[m] = z[b, m] if used[m] else 0.0
                r[m] = var[m]
            ch, sh = math.cos(zz[_IHDG]), math.sin(zz[_IHDG])
            ax, ay = zz[_IAX], zz[_IAY]
            r[_IAX] = r[_IAY] = (ax * ax + ay * ay) * var[_IHDG] + r_acc
            zz[_IAX] = ch * ax - sh * ay
            zz[_IAY] = sh * ax + ch * ay
            zz[_IHDG] = _wrap_angle(zz[_IHDG])
            for a in range(3):
                for n in range(6):
                    P[n, a, i] = 0.0
                for c in range(3):
                    e = 3 * a + c
                    measured = e < 8 and used[e]
                    x[c, a, i] = zz[e] if measured else 0.0
                    P[_UI[c, c], a, i] = r[e] if measured else init_var[e]
                    if outputs:
                        x_out[b, e] = x[c, a, i]
                        var_out[b, e] = P[_UI[c, c], a, i]
            t[i] = t_s[b]
            init[i] = True
            samples[i, 0] += 1
            accepted[b] = True
            continue
        # ---- time policy (NumpyStep.chunk)
        if not t_s[b] > t[i]:
            late[b] = True
            samples[i, 1] += 1
            continue
        dt = t_s[b] - t[i]

        if not given and kind == DRAG and kmax * dt > max_u:
            flags |= HAS_DEFERRED  # beyond the series: F, Q by expm, in the caller
            stamp[i] = 1
            left[b] = True
            continue

        for a in range(3):
            # ---- F (row-major) and unique Q entries of axis a (models.*.entries)
            if given:
                f = (
                    fq[b, a, 0],
                    fq[b, a, 1],
                    fq[b, a, 2],
                    fq[b, a, 3],
                    fq[b, a, 4],
                    fq[b, a, 5],
                    fq[b, a, 6],
                    fq[b, a, 7],
                    fq[b, a, 8],
                )
                qu = (
                    fq[b, a, 9],
                    fq[b, a, 10],
                    fq[b, a, 11],
                    fq[b, a, 12],
                    fq[b, a, 13],
                    fq[b, a, 14],
                )
            elif kind == PAPER:  # [[1, T, 0], [0, 1, T], [0, -k, 0]], white-jerk Q
                f = (1.0, dt, 0.0, 0.0, 1.0, dt, 0.0, -k[a], 0.0)
                qu = (
                    q[a] * dt**5.0 / 20.0,
                    q[a] * dt**4.0 / 8.0,
                    q[a] * dt**3.0 / 6.0,
                    q[a] * dt**3.0 / 3.0,
                    q[a] * (dt * dt) / 2.0,
                    q[a] * dt,
                )
            else:  # drag: [[1, T, F02], [0, 1, F12], [0, 0, F22]]; entry e of axis a is
                # Σ_m series[m, 3 e + a] T^m over m < terms(k_max T) + 5
                nm = terms[min(int(math.ceil(kmax * dt * per_u)), terms.size - 1)] + 5
                f02 = f12 = f22 = q00 = q01 = q02 = q11 = q12 = q22 = 0.0
                p = 1.0
                for m in range(nm):
                    f02 += series[m, a] * p
                    f12 += series[m, 3 + a] * p
                    f22 += series[m, 6 + a] * p
                    q00 += series[m, 9 + a] * p
                    q01 += series[m, 12 + a] * p
                    q02 += series[m, 15 + a] * p
                    q11 += series[m, 18 + a] * p
                    q12 += series[m, 21 + a] * p
                    q22 += series[m, 24 + a] * p
                    p *= dt
                f = (1.0, dt, f02, 0.0, 1.0, f12, 0.0, 0.0, f22)
                qu = (q00, q01, q02, q11, q12, q22)

            # ---- predict x = F x, P = F P Fᵀ + Q (NumpyStep._predict_update)
            for c in range(3):
                xa[c, a] = (
                    f[3 * c] * x[0, a, i] + f[3 * c + 1] * x[1, a, i] + f[3 * c + 2] * x[2, a, i]
                )
            for c in range(3):  # row c of F P, then the entries (c, j), j >= c, of F P Fᵀ + Q
                fp0 = f[3 * c] * P[0, a, i] + f[3 * c + 1] * P[1, a, i] + f[3 * c + 2] * P[2, a, i]
                fp1 = f[3 * c] * P[1, a, i] + f[3 * c + 1] * P[3, a, i] + f[3 * c + 2] * P[4, a, i]
                fp2 = f[3 * c] * P[2, a, i] + f[3 * c + 1] * P[4, a, i] + f[3 * c + 2] * P[5, a, i]
                for j in range(c, 3):
                    n = _UI[c, j]
                    Pa[n, a] = f[3 * j] * fp0 + f[3 * j + 1] * fp1 + f[3 * j + 2] * fp2 + qu[n]

        # ---- mask, gate and rotate against the prior (measurement.prepare); measurement m
        # observes component m % 3 of axis m // 3
        for m in range(8):
            used[m] = valid[b, m] and math.isfinite(z[b, m]) and not lost[b]  # before the gate
            r[m] = var[m]
        pair = used[_IAX] and used[_IAY]  # ENU accelerations need both body components
        used[_IAX] = pair
        used[_IAY] = pair
        for m in range(8):
            zz[m] = z[b, m] if used[m] else 0.0
        h_prior, h_var = xa[0, 2], Pa[0, 2]
        y_h = _wrap_angle(zz[_IHDG] - h_prior)
        no_h = False
        if used[_IHDG] and y_h * y_h <= gate * (h_var + var[_IHDG]):
            heading, hvar = zz[_IHDG], var[_IHDG]  # the measured heading passes its gate
        else:
            heading, hvar = h_prior, h_var
            no_h = used[_IAX] and not h_var <= max_hvar
            if no_h:
                used[_IAX] = False
                used[_IAY] = False
        ch, sh = math.cos(heading), math.sin(heading)
        ax, ay = zz[_IAX], zz[_IAY]
        r[_IAX] = r[_IAY] = (ax * ax + ay * ay) * hvar + r_acc
        zz[_IAX] = ch * ax - sh * ay
        zz[_IAY] = sh * ax + ch * ay
        for m in range(8):
            a, c = m // 3, m % 3
            y = y_h if m == _IHDG else zz[m] - xa[c, a]
            used[m] = used[m] and y * y <= (Pa[_UI[c, c], a] + r[m]) * gate
            # first reason wins: lost, invalid, nonfinite, else the gate
            if lost[b]:
                code[m] = _LOST
            elif not valid[b, m]:
                code[m] = _INVALID
            elif not math.isfinite(z[b, m]):
                code[m] = _NONFINITE
            else:
                code[m] = _GATE
        # an acceleration masked only because of its partner takes the partner's reason
        ca, cb = code[_IAX], code[_IAY]
        code[_IAX] = cb if ca == _GATE else ca
        code[_IAY] = ca if cb == _GATE else cb
        if no_h:
            for m in (_IAX, _IAY):
                if code[m] == _GATE:
                    code[m] = _NO_HEADING

        # ---- sequential scalar Joseph updates of the used components (NumpyStep.
        # _predict_update): with p = P e_j, s = p_j + r, w = 1 / s:
        # x += p w y, P -= w (2 - s w) p pᵀ. Masked ones have gain 0 there and change nothing.
        for j in range(3):
            for a in range(3 if j < 2 else 2):  # the yaw acceleration is not measured
                m = 3 * a + j
                if not used[m]:
                    continue
                pj = (Pa[_UI[0, j], a], Pa[_UI[1, j], a], Pa[_UI[2, j], a])  # P e_j
                s = pj[j] + r[m]
                w = 1.0 / s
                y = zz[m] - xa[j, a]
                if m == _IHDG:
                    y = _wrap_angle(y)
                y *= w
                for c in range(3):
                    xa[c, a] += pj[c] * y
                g = (2.0 - s * w) * w
                for n in range(6):
                    Pa[n, a] -= (g * pj[_UNIQUE_I[n]]) * pj[_UNIQUE_J[n]]
        xa[0, 2] = _wrap_angle(xa[0, 2])

        # ---- write back and count
        for a in range(3):
            for c in range(3):
                x[c, a, i] = xa[c, a]
            for n in range(6):
                P[n, a, i] = Pa[n, a]
        t[i] = t_s[b]
        samples[i, 0] += 1
        if outputs:
            for a in range(3):
                for c in range(3):
                    x_out[b, 3 * a + c] = xa[c, a]
                    var_out[b, 3 * a + c] = Pa[_UI[c, c], a]
        for m in range(8):
            mask[b, m] = used[m]
            if not used[m]:
                reason[b, m] = code[m]
                masked[i, code[m] - 1] += 1
        accepted[b] = True
    return flags
