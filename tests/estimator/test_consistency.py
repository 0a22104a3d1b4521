"""NEES and NIS of a correctly tuned filter lie inside their 95 % χ² bands."""

import numpy as np

from estimator import EstimatorConfig, Measurement, VesselFilter, make_model
from estimator.consistency import chi2_band, nees

from .truth import model_runs

RUNS, STEPS, BURN = 50, 150, 30


def test_nees_and_nis_inside_95_percent_band():
    cfg = EstimatorConfig()
    model = make_model(cfg.model)
    t, truth, z, x0, P0 = model_runs(model, RUNS, STEPS, seed=11)
    rng = np.random.default_rng(5)
    eps = np.empty((RUNS, STEPS))
    nis_sum = np.zeros(STEPS)
    dof_sum = np.zeros(STEPS)
    for r in range(RUNS):
        f = VesselFilter(cfg, x0=x0[r], P0=P0, t0_s=0.0)
        for k in range(STEPS):
            info = f.step(Measurement(t[r, k], z[r, k], rng.random(8) > 0.05))
            eps[r, k] = nees(truth[r, k], f.x, f.P)
            nis_sum[k] += info.nis
            dof_sum[k] += info.dof
    anees = eps[:, BURN:].mean(axis=0)
    lo, hi = chi2_band(9, RUNS)
    # time-averaged ANEES against the band of one step (conservative: samples correlate)
    assert lo < anees.mean() < hi
    assert np.mean((anees > lo) & (anees < hi)) > 0.85
    nis_avg = nis_sum[BURN:].sum() / RUNS / (STEPS - BURN)
    dof_avg = dof_sum[BURN:].sum() / RUNS / (STEPS - BURN)
    lo_n, hi_n = chi2_band(1, int(RUNS * dof_avg))
    assert lo_n * dof_avg < nis_avg < hi_n * dof_avg
