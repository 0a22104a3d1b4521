"""The stock autopilot's error model and its tuning from a recorded run."""

import math

import numpy as np
import pytest

from estimator import EstimatorConfig, EstimatorConfigError
from estimator.autopilot import AutopilotNoise, autopilot_config
from estimator.errors import EstimatorShapeError
from estimator.tuning import estimate_gauss_markov


def _gauss_markov(
    n: int, dt_s: float, sigma: float, tau_s: float, seed: int, axes: int = 2
) -> np.ndarray:
    rng = np.random.default_rng(seed)
    phi = math.exp(-dt_s / tau_s)
    b = np.empty((n, axes))
    b[0] = sigma * rng.standard_normal(axes)
    w = sigma * math.sqrt(1 - phi * phi) * rng.standard_normal((n, axes))
    for k in range(1, n):
        b[k] = phi * b[k - 1] + w[k]
    return b


def test_new_variance_is_the_discrete_gauss_markov_driving_noise():
    noise = AutopilotNoise(sigma_m=0.1, corr_time_s=8.0)
    assert noise.new_variance_m2(0.5) == pytest.approx(0.01 * (1 - math.exp(-1.0 / 8.0)))
    # a report long after the last is all new; one right after it carries almost nothing new
    assert noise.new_variance_m2(1e3) == pytest.approx(noise.floor_variance_m2)
    assert noise.new_variance_m2(1e-3) < 1e-3 * noise.floor_variance_m2


def test_autopilot_config_changes_only_the_position_noise():
    base = EstimatorConfig()
    cfg = autopilot_config(base, AutopilotNoise(0.08, 8.0), 0.5)
    assert cfg.noise.position_sigma_m == pytest.approx(math.sqrt(0.08**2 * (1 - math.exp(-1 / 8))))
    assert cfg.noise.velocity_sigma_mps == base.noise.velocity_sigma_mps
    assert cfg.model == base.model and cfg.gate_probability == base.gate_probability


@pytest.mark.parametrize("kwargs", [{"sigma_m": 0.0}, {"corr_time_s": -1.0}, {"sigma_m": math.nan}])
def test_bad_autopilot_noise_is_refused_naming_the_field(kwargs):
    with pytest.raises(EstimatorConfigError, match=next(iter(kwargs))):
        AutopilotNoise(**kwargs)
    with pytest.raises(EstimatorConfigError, match="interval_s"):
        AutopilotNoise().new_variance_m2(0.0)


def test_gauss_markov_fit_recovers_sigma_and_tau_despite_lost_samples():
    dt = 0.5
    b = _gauss_markov(6000, dt, sigma=0.08, tau_s=8.0, seed=3)
    t = np.arange(b.shape[0]) * dt
    keep = np.random.default_rng(4).random(t.size) > 0.05  # 5 % lost
    sigma, tau = estimate_gauss_markov(t[keep], b[keep])
    assert sigma == pytest.approx(0.08, rel=0.1)
    assert tau == pytest.approx(8.0, rel=0.2)


def test_white_error_has_no_correlation_time():
    rng = np.random.default_rng(5)
    t = np.arange(500) * 0.5
    sigma, tau = estimate_gauss_markov(t, 0.3 * rng.standard_normal(500))
    assert sigma == pytest.approx(0.3, rel=0.1)
    assert math.isnan(tau)


def test_gauss_markov_fit_refuses_too_short_a_run():
    with pytest.raises(EstimatorShapeError):
        estimate_gauss_markov(np.arange(5.0), np.zeros(5))


def test_white_equivalent_sigma_matches_the_summed_autocovariance():
    noise = AutopilotNoise(sigma_m=0.08, corr_time_s=8.0)
    dt = 0.5
    phi = math.exp(-dt / 8.0)
    summed = 0.08**2 * (1 + 2 * sum(phi**k for k in range(1, 2000)))
    assert noise.white_equivalent_sigma_m(dt) == pytest.approx(math.sqrt(summed), rel=1e-6)
    assert noise.white_equivalent_sigma_m(dt) > 5 * noise.sigma_m  # ~0.45 m: about the old 0.5 m
