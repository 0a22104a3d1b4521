"""The RTS smoother against filterpy's, and what smoothing buys on a simulated boat's track."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter, rts_smoother

from estimator import EstimatorShapeError, Measurement, VesselFilter
from estimator.smoother import FilterHistory, rts_smooth, smooth_run
from tests.estimator.truth import boat_run


def _run(duration_s: float = 120.0, seed: int = 3) -> tuple[FilterHistory, object]:
    run = boat_run(duration_s=duration_s, seed=seed)
    history = FilterHistory()
    f = VesselFilter(history=history)
    for t, z in zip(run.t_s, run.z):
        f.step(Measurement(t, z, 0xFF))
    return history, run


def test_equals_filterpy_rts_smoother_on_a_constant_velocity_model() -> None:
    rng = np.random.default_rng(11)
    dt = 0.2
    kf = KalmanFilter(dim_x=4, dim_z=2)
    kf.F = np.array([[1, dt, 0, 0], [0, 1, 0, 0], [0, 0, 1, dt], [0, 0, 0, 1]], float)
    q = 0.05
    block = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    kf.Q = np.zeros((4, 4))
    kf.Q[:2, :2] = kf.Q[2:, 2:] = block
    kf.H = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0]])
    kf.R = np.eye(2) * 0.25
    kf.x = np.array([0.0, 2.0, 0.0, 1.0])
    kf.P = np.eye(4)
    zs = np.column_stack([np.arange(300) * 0.4, np.arange(300) * 0.2]) + rng.normal(
        0, 0.5, (300, 2)
    )
    xs, Ps, xp, Pp = kf.batch_filter(zs)
    ref_x, ref_P, ref_K, _ = kf.rts_smoother(xs, Ps)
    F = np.broadcast_to(kf.F, (300, 4, 4))
    x, P, C = rts_smooth(xs, Ps, xp, Pp, F)
    assert np.max(np.abs(x - ref_x)) < 1e-9
    assert np.max(np.abs(P - ref_P)) < 1e-9
    assert np.max(np.abs(C - ref_K)) < 1e-9


def test_equals_filterpy_on_the_vessel_filters_recorded_history() -> None:
    history, _ = _run(60.0)
    r = history.run()
    assert len(r) == 300
    # filterpy recomputes the priors from F and Q; ours are the ones the filter recorded. Its
    # module-level rts_smoother takes Fs[k] as the step k -> k+1 (KalmanFilter.rts_smoother, the
    # method, takes Fs[k+1] as ours does): shift by one.
    Fs = np.concatenate([r.F[1:], r.F[:1]])
    Qs = np.concatenate([r.Q[1:], r.Q[:1]])
    ref_x, ref_P, _, _ = rts_smoother(r.x_post, r.P_post, Fs, Qs)
    x, P = smooth_run(r)  # no heading wrap: the run's heading stays inside ±60°
    assert np.max(np.abs(x - ref_x)) < 1e-9
    assert np.max(np.abs(P - ref_P)) < 1e-9
    # the last step is the filtered estimate, untouched
    assert np.array_equal(x[-1], r.x_post[-1])


def test_smoothing_reduces_position_rmse_against_the_truth() -> None:
    history, run = _run(300.0, seed=5)
    r = history.run()
    x, P = smooth_run(r, angular=np.arange(9) == 6)
    truth = run.truth
    keep = slice(25, None)  # past the initial transient
    err_f = np.hypot(*(r.x_post[keep][:, [0, 3]] - truth[keep][:, [0, 3]]).T)
    err_s = np.hypot(*(x[keep][:, [0, 3]] - truth[keep][:, [0, 3]]).T)
    rmse_f, rmse_s = np.sqrt(np.mean(err_f**2)), np.sqrt(np.mean(err_s**2))
    assert rmse_s < 0.8 * rmse_f, (rmse_s, rmse_f)
    # and the smoothed covariance says so: its position variance is below the filtered one
    var_f = r.P_post[keep][:, 0, 0] + r.P_post[keep][:, 3, 3]
    var_s = P[keep][:, 0, 0] + P[keep][:, 3, 3]
    assert np.all(var_s <= var_f + 1e-12)
    # honest: the smoothed position error is within its stated σ's scale
    ratio = rmse_s / np.sqrt(np.mean(var_s))
    assert 0.6 < ratio < 1.5, ratio


def test_heading_that_crosses_pi_is_smoothed_as_one() -> None:
    history, _ = _run(60.0)
    r = history.run()
    # the same run turned by π - 0.3 rad about the heading axis only: headings cross ±π
    shift = np.pi - 0.1
    xs_post, xs_prior = r.x_post.copy(), r.x_prior.copy()
    xs_post[:, 6] = np.angle(np.exp(1j * (xs_post[:, 6] + shift)))
    xs_prior[:, 6] = np.angle(np.exp(1j * (xs_prior[:, 6] + shift)))
    assert np.any(xs_post[:, 6] > 3.0) and np.any(xs_post[:, 6] < -3.0)
    ang = np.arange(9) == 6
    ref, _, _ = rts_smooth(r.x_post, r.P_post, r.x_prior, r.P_prior, r.F, angular=ang)
    got, _, _ = rts_smooth(xs_post, r.P_post, xs_prior, r.P_prior, r.F, angular=ang)
    d = np.angle(np.exp(1j * (got[:, 6] - ref[:, 6] - shift)))
    assert np.max(np.abs(d)) < 1e-9
    assert np.max(np.abs(got[:, [0, 3]] - ref[:, [0, 3]])) < 1e-9


def test_bad_shapes_and_an_empty_history_are_errors() -> None:
    with pytest.raises(EstimatorShapeError, match="P_post"):
        rts_smooth(
            np.zeros((3, 2)),
            np.zeros((3, 3, 3)),
            np.zeros((3, 2)),
            np.zeros((3, 2, 2)),
            np.zeros((3, 2, 2)),
        )
    with pytest.raises(EstimatorShapeError, match="empty"):
        FilterHistory().run()
