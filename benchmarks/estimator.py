"""Estimator speed against filterpy, measured in the same run.

1. Per-vessel latency of one predict+update cycle on the same 9-state model (same F, Q,
   H, R): filterpy's ``KalmanFilter`` vs estimator's pure ``predict``/``update``, and the
   full ``VesselFilter.step`` (timestamps, F/Q for that dt, rotation, masking, gating).
2. Fleet throughput in vessel-updates per second for N = 1 … 10 000: ``FleetFilter.step``
   with each backend (the compiled numba kernel and the numpy reference) vs a Python loop
   of N filterpy filters (N ≤ 1000 for filterpy; it is linear in N).
3. Latency of one ``FleetFilter.step`` with a single sample (B = 1) in a fleet of 1000,
   what the GCS pays per received sample, for each backend.

Run: ``taskset -c 0 python benchmarks/estimator.py`` (one core). The numba kernel is
compiled, or loaded from numba's cache, before anything is timed.
"""

from __future__ import annotations

import os
import sys
import time

# Run as a script, this file's folder is sys.path[0] and its name would shadow the package: the
# repository root goes before it.
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np
from filterpy.kalman import KalmanFilter

from estimator import (
    EstimatorConfig,
    FleetFilter,
    H,
    Measurement,
    VesselFilter,
    make_model,
    predict,
    update,
)
from estimator.measurement import sensor_variances


def _best(fn, n, repeat=5):
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def per_vessel():
    cfg = EstimatorConfig()
    F, Q = make_model(cfg.model).transition(0.2)
    R = np.diag(sensor_variances(cfg.noise))
    rng = np.random.default_rng(0)
    zs = rng.normal(size=(4096, 8)) * 0.01
    kf = KalmanFilter(9, 8)
    kf.F, kf.Q, kf.H, kf.R, kf.P = F, Q, H.copy(), R, np.eye(9)
    i = iter(range(10**9))

    def fp():
        kf.predict()
        kf.update(zs[next(i) % 4096][:, None])

    st = {"x": np.zeros(9), "P": np.eye(9)}
    mask = np.ones(8, bool)

    def ours():
        x, P = predict(st["x"], st["P"], F, Q)
        st["x"], st["P"], _ = update(x, P, zs[next(i) % 4096], R, H, mask)

    vf = VesselFilter(cfg, x0=np.zeros(9), P0=np.eye(9), t0_s=0.0)
    ms = [
        Measurement(0.2 * (k + 1) + rng.uniform(-0.01, 0.01) // 0.001 * 0.001, zs[k % 4096], mask)
        for k in range(60000)
    ]
    it = iter(ms)

    def step():
        vf.step(next(it))

    t_fp, t_ours, t_step = _best(fp, 2000), _best(ours, 2000), _best(step, 2000)
    print("per-vessel predict+update latency (µs)")
    print(f"  filterpy KalmanFilter          {t_fp * 1e6:8.1f}")
    print(
        f"  estimator predict+update       {t_ours * 1e6:8.1f}   "
        f"ratio filterpy/ours {t_fp / t_ours:5.2f}"
    )
    print(
        f"  estimator VesselFilter.step    {t_step * 1e6:8.1f}   "
        f"ratio filterpy/ours {t_fp / t_step:5.2f}"
        "  (full pipeline, ms timestamps)"
    )
    return t_fp


_BACKENDS = ("numba", "numpy")


def _fleet_rate(cfg, backend, N, rng):
    """Vessel-updates/s of ``FleetFilter.step`` over all N vessels (contiguous slots)."""
    ff = FleetFilter(cfg, capacity=N, backend=backend)
    ids = np.array([ff.add(np.zeros(9), np.eye(9) * 0.1, 0.0) for _ in range(N)])
    z = rng.normal(size=(N, 8)) * np.sqrt(sensor_variances(cfg.noise))
    valid = rng.random((N, 8)) > 0.05
    t = np.zeros(N)
    steps = max(20, min(2000, 200000 // N))
    dts = 0.2 + rng.uniform(-0.01, 0.01, (steps, N))
    k = iter(range(10**9))

    def go():
        nonlocal t
        t = t + dts[next(k) % steps]
        ff.step(ids, t, z, valid)

    return N / _best(go, steps, repeat=3)


def _filterpy_loop(kfs, zc):
    """One predict+update of each of the filterpy filters ``kfs`` on its measurement in ``zc``."""

    def loop():
        for kf, zz in zip(kfs, zc):
            kf.predict()
            kf.update(zz)

    return loop


def fleet(t_fp):
    cfg = EstimatorConfig()
    print("fleet throughput (vessel-updates/s)")
    print(
        f"  {'N':>6}  {'numba':>10}  {'numpy':>10}  {'filterpy loop':>13}  "
        f"{'numba/fp':>8}  {'numpy/fp':>8}"
    )
    for N in (1, 10, 100, 1000, 10000):
        rates = {be: _fleet_rate(cfg, be, N, np.random.default_rng(1)) for be in _BACKENDS}
        rng = np.random.default_rng(1)
        z = rng.normal(size=(N, 8)) * np.sqrt(sensor_variances(cfg.noise))
        if N <= 1000:
            F, Q = make_model(cfg.model).transition(0.2)
            R = np.diag(sensor_variances(cfg.noise))
            kfs = []
            for _ in range(N):
                kf = KalmanFilter(9, 8)
                kf.F, kf.Q, kf.H, kf.R, kf.P = F, Q, H.copy(), R, np.eye(9)
                kfs.append(kf)
            zc = [zz[:, None] for zz in z]
            theirs = N / _best(_filterpy_loop(kfs, zc), max(3, 2000 // N), repeat=3)
            note = ""
        else:
            theirs = 1.0 / t_fp
            note = " (filterpy: per-vessel latency, linear in N)"
        print(
            f"  {N:>6}  {rates['numba']:10.0f}  {rates['numpy']:10.0f}  {theirs:13.0f}"
            f"  {rates['numba'] / theirs:8.1f}  {rates['numpy'] / theirs:8.1f}{note}"
        )


def single_sample():
    """Latency of a step with one sample (B = 1), a random vessel of 1000 each time."""
    cfg = EstimatorConfig()
    N = 1000
    print("FleetFilter.step with one sample (B = 1) in a fleet of 1000 (µs)")
    for backend in _BACKENDS:
        print(f"  {backend:<6} {_single_sample_s(cfg, backend, N) * 1e6:8.1f}")


def _single_sample_s(cfg, backend, N):
    """Seconds of one ``FleetFilter.step`` with one sample (best of 5), a random vessel of N."""
    rng = np.random.default_rng(2)
    ff = FleetFilter(cfg, capacity=N, backend=backend)
    for _ in range(N):
        ff.add(np.zeros(9), np.eye(9) * 0.1, 0.0)
    n = 4000
    who = rng.integers(0, N, n)
    z = rng.normal(size=(n, 1, 8)) * np.sqrt(sensor_variances(cfg.noise))
    valid = np.ones((1, 8), dtype=bool)
    t = np.zeros(N)
    k = iter(range(10**9))

    def one():
        j = next(k) % n
        i = who[j]
        t[i] += 0.2
        ff.step(np.array([i]), t[i : i + 1], z[j], valid)

    return _best(one, n, repeat=5)


if __name__ == "__main__":
    FleetFilter(backend="numba")  # compile or load the kernel before timing
    fleet(per_vessel())
    single_sample()
