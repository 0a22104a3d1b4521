"""Standalone truth generator for the estimator tests (until the SITL boat exists).

A boat following the paper's eq. (19): surge speed with linear drag, heading, yaw rate
with linear drag, driven by simple speed and heading controllers tracking a sawtooth
heading reference, integrated with RK4 between jittered 5 Hz sample times; sensors with
the project's noise figures. Also a generator that samples the filter's own linear model
(for NEES/NIS checks, where the truth must match the model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

K_V, K_W = 0.5, 1.0  # β_v/m, β_ω/I, 1/s
A_MAX, ALPHA_MAX = 0.5, 0.1
SIGMA = np.array([0.5, 0.05, 0.05, 0.5, 0.05, 0.05, 0.02, 0.005])
SAW_AMP = math.radians(60)  # the heading sawtooth's default amplitude, rad


@dataclass(frozen=True)
class Run:
    t_s: np.ndarray  # (K,)
    truth: np.ndarray  # (K, 9) [x, vx, ax, y, vy, ay, θ, ω, α] ENU
    z: np.ndarray  # (K, 8) sensor values, body accelerations


def _wrap(a):
    return np.pi - np.remainder(np.pi - a, 2 * np.pi)


def _accels(state, t, v_ref, saw_amp, saw_period):
    _x, _y, v, th, w = state
    frac = (t / saw_period) % 1.0
    th_ref = saw_amp * (2.0 * frac - 1.0)
    vdot = float(np.clip(1.0 * (v_ref - v), -0.3, 0.3))  # commanded net surge accel
    e = math.atan2(math.sin(th_ref - th), math.cos(th_ref - th))
    wdot = float(np.clip(0.04 * e - 0.4 * w, -ALPHA_MAX, ALPHA_MAX))
    # eq. (19): v̇ = -k_v v + u/m, ω̇ = -k_w ω + τ/I; the controller picks u, τ for vdot, wdot
    return vdot, wdot


def _f(state, vdot, wdot):
    _x, _y, v, th, w = state
    return np.array([v * math.cos(th), v * math.sin(th), vdot, w, wdot])


def boat_run(
    duration_s=120.0,
    seed=0,
    ts=0.2,
    jitter_s=0.01,
    v_ref=2.0,
    saw_amp=SAW_AMP,
    saw_period=60.0,
    substeps=8,
) -> Run:
    rng = np.random.default_rng(seed)
    K = int(duration_s / ts)
    t = np.arange(1, K + 1) * ts + rng.uniform(-jitter_s, jitter_s, K)
    state = np.array([0.0, 0.0, v_ref, 0.0, 0.0])
    tc = 0.0
    truth = np.empty((K, 9))
    body = np.empty((K, 2))
    for k in range(K):
        h = (t[k] - tc) / substeps
        for _ in range(substeps):
            vdot, wdot = _accels(state, tc, v_ref, saw_amp, saw_period)
            k1 = _f(state, vdot, wdot)
            k2 = _f(state + 0.5 * h * k1, vdot, wdot)
            k3 = _f(state + 0.5 * h * k2, vdot, wdot)
            k4 = _f(state + h * k3, vdot, wdot)
            state = state + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            tc += h
        vdot, wdot = _accels(state, tc, v_ref, saw_amp, saw_period)
        x, y, v, th, w = state
        c, s = math.cos(th), math.sin(th)
        surge, sway = vdot, v * w
        truth[k] = [
            x,
            v * c,
            c * surge - s * sway,
            y,
            v * s,
            s * surge + c * sway,
            _wrap(th),
            w,
            wdot,
        ]
        body[k] = [surge, sway]
    z = np.column_stack(
        [
            truth[:, 0],
            truth[:, 1],
            body[:, 0],
            truth[:, 3],
            truth[:, 4],
            body[:, 1],
            truth[:, 6],
            truth[:, 7],
        ]
    )
    z = z + rng.normal(size=z.shape) * SIGMA
    z[:, 6] = _wrap(z[:, 6])
    return Run(t_s=t, truth=truth, z=z)


def model_runs(model, runs, steps, seed=0, ts=0.2, jitter_s=0.01, theta0=3.0):
    """Sample ``runs`` trajectories from the filter's own model: truth (R, K, 9), z (R, K, 8)."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(ts + rng.uniform(-jitter_s, jitter_s, (runs, steps)), axis=1)
    x = np.zeros((runs, 9))
    x[:, 1] = 2.0
    x[:, 6] = theta0
    P0 = np.diag([1.0, 0.01, 0.01, 1.0, 0.01, 0.01, 0.01, 1e-4, 1e-4])
    x0_est = x + rng.normal(size=x.shape) * np.sqrt(np.diag(P0))
    truth = np.empty((runs, steps, 9))
    tprev = np.zeros(runs)
    for k in range(steps):
        for r in range(runs):
            F, Q = model.transition(t[r, k] - tprev[r])
            x[r] = F @ x[r] + rng.multivariate_normal(np.zeros(9), Q)
        tprev = t[:, k].copy()
        truth[:, k] = x
    th = truth[..., 6]
    c, s = np.cos(th), np.sin(th)
    ax, ay = truth[..., 2], truth[..., 5]
    surge = c * ax + s * ay
    sway = -s * ax + c * ay
    z = np.stack(
        [
            truth[..., 0],
            truth[..., 1],
            surge,
            truth[..., 3],
            truth[..., 4],
            sway,
            th,
            truth[..., 7],
        ],
        -1,
    )
    z = z + rng.normal(size=z.shape) * SIGMA
    z[..., 6] = _wrap(z[..., 6])
    truth[..., 6] = _wrap(truth[..., 6])
    return t, truth, z, x0_est, P0
