"""Estimating R from a recorded run recovers the simulated sensor noise."""

import numpy as np

from estimator.tuning import estimate_noise_config, estimate_sigma

from .truth import SIGMA, boat_run


def test_estimated_sigma_matches_simulated_noise():
    run = boat_run(200.0, seed=9)
    s = estimate_sigma(run.z)
    np.testing.assert_allclose(s, SIGMA, rtol=0.15)
    cfg = estimate_noise_config(run.z)
    assert abs(cfg.position_sigma_m - 0.5) < 0.05
