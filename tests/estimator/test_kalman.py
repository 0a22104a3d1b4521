"""Pure predict/update against filterpy, Joseph form, masking and invalid data."""

import numpy as np
from filterpy.kalman import KalmanFilter
from hypothesis import given, settings
from hypothesis import strategies as st

from estimator import DragModel, H, predict, update
from estimator.config import EstimatorConfig
from estimator.measurement import sensor_variances


def _model():
    cfg = EstimatorConfig()
    return DragModel(cfg.model.drag_per_s, cfg.model.jerk_psd), np.diag(sensor_variances(cfg.noise))


def test_matches_filterpy_over_1000_masked_steps():
    rng = np.random.default_rng(7)
    model, R = _model()
    kf = KalmanFilter(dim_x=9, dim_z=8)
    kf.x = np.zeros((9, 1))
    kf.P = np.eye(9)
    x, P = np.zeros(9), np.eye(9)
    worst = 0.0
    for _ in range(1000):
        F, Q = model.transition(0.2 + rng.uniform(-0.01, 0.01))
        kf.predict(F=F, Q=Q)
        x, P = predict(x, P, F, Q)
        z = rng.normal(size=8) * np.sqrt(np.diag(R)) + H @ x
        mask = rng.random(8) > 0.3
        z_in = np.where(mask, z, np.nan)  # masked values must not matter
        if mask.any():
            kf.update(
                z[mask][:, None], R=R[np.ix_(mask, mask)], H=H[mask]
            )  # column z: H overridden
        x, P, _ = update(x, P, z_in, R, H, mask)
        worst = max(worst, np.abs(x - kf.x[:, 0]).max(), np.abs(P - kf.P).max())
    assert worst < 1e-9


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(["subset", "paper"]))
def test_masked_update_keeps_P_spd_and_ignores_invalid(seed, gain):
    rng = np.random.default_rng(seed)
    _, R = _model()
    A = rng.normal(size=(9, 9))
    P = A @ A.T + 1e-3 * np.eye(9)
    x = rng.normal(size=9)
    mask = rng.random(8) > 0.5
    z = rng.normal(size=8)
    z_bad = z.copy()
    z_bad[~mask] = rng.choice([np.nan, np.inf, 1e12], size=(~mask).sum())
    x1, P1, info = update(x, P, z, R, H, mask, gain=gain)
    x2, P2, _ = update(x, P, z_bad, R, H, mask, gain=gain)
    np.testing.assert_array_equal(x1, x2)
    np.testing.assert_array_equal(P1, P2)
    assert np.all(np.isfinite(x2))
    np.testing.assert_array_equal(P1, P1.T)
    assert np.linalg.eigvalsh(P1).min() > 0
    assert np.all(info.K[:, ~mask] == 0)
    if gain == "subset":  # the optimal gain never increases a variance; the paper's may
        assert np.all(np.diag(P1) <= np.diag(P) * (1 + 1e-9))


def test_paper_gain_differs_from_subset_when_lost_rows_correlate():
    model, R = _model()
    F, Q = model.transition(0.2)
    x, P = predict(np.zeros(9), np.eye(9) + 0.5 * np.ones((9, 9)), F, Q)
    mask = np.array([1, 0, 1, 1, 1, 1, 1, 1], bool)
    z = np.ones(8)
    xs, Ps, _ = update(x, P, z, R, H, mask, gain="subset")
    xp, Pp, _ = update(x, P, z, R, H, mask, gain="paper")
    assert np.abs(xs - xp).max() > 1e-6
    # subset gain is the minimum-variance one given what arrived
    assert np.trace(Ps) <= np.trace(Pp)


def test_heading_innovation_wraps():
    R = np.diag(sensor_variances(EstimatorConfig().noise))
    x = np.zeros(9)
    x[6] = np.pi - 0.01
    P = np.eye(9) * 0.01
    mask = np.zeros(8, bool)
    mask[6] = True
    ang = np.zeros(8, bool)
    ang[6] = True
    z = np.zeros(8)
    z[6] = -np.pi + 0.01  # 0.02 rad ahead across the ±π cut
    _, _, info = update(x, P, z, R, H, mask, angular=ang)
    assert abs(info.y[6] - 0.02) < 1e-12
