"""Seeded consistency of the GCS's fusion for a stock boat and an oceano boat (simulator clock).

Three seeded 200 s runs of each kind on the Limfjord mission with 5 % of messages lost
(:mod:`gcs.standard.seeded`), fused by :class:`gcs.fusion.Fusion`: RMS |e| / RMS σ within
0.9–1.1 and the 2-D NEES averaged over the runs inside its 95 % χ² band. The 20-run figures
are ``benchmarks/stock_consistency.py``'s.
"""

import numpy as np
import pytest

from estimator.consistency import chi2_band
from gcs.standard.seeded import fuse, record

SEEDS = (0, 1, 2)
DURATION_S = 200.0


def _pooled(runs):
    e = np.concatenate([r.err_m for r in runs])
    s = np.concatenate([r.sigma_m for r in runs])
    e2 = np.sum(e * e, axis=1)
    rmse = float(np.sqrt(e2.mean()))
    return rmse, rmse / float(np.sqrt(np.sum(s * s, axis=1).mean())), float(np.mean(np.sum((e / s) ** 2, axis=1)))


@pytest.fixture(scope="module")
def stock():
    return [record(s, kind="standard", duration_s=DURATION_S) for s in SEEDS]


def test_stock_boat_sigma_is_honest_with_the_autopilot_model(stock):
    rmse, ratio, nees = _pooled([fuse(r, "autopilot") for r in stock])
    lo, hi = chi2_band(2, runs=len(SEEDS))
    assert 0.9 <= ratio <= 1.1
    assert lo <= nees <= hi
    # fusing the reports as white 0.5 m fixes (the old model) is both less accurate and off the band
    old_rmse, old_ratio, _ = _pooled([fuse(r, "white") for r in stock])
    assert rmse < 0.85 * old_rmse
    assert not 0.9 <= old_ratio <= 1.1


def test_stock_boat_sigma_includes_the_autopilots_own_error(stock):
    # however many reports are averaged, the published σ never drops below the autopilot's error
    from estimator.autopilot import AutopilotNoise

    run = fuse(stock[0], "autopilot")
    assert run.sigma_m.min() >= AutopilotNoise().sigma_m
    # ... while what the filter itself tracks (the autopilot's estimate) is known far better
    assert np.median(np.sqrt(run.sigma_m ** 2 - AutopilotNoise().sigma_m ** 2)) < 0.5 * AutopilotNoise().sigma_m


def test_oceano_boat_sigma_is_honest():
    runs = [fuse(record(s, kind="oceano", duration_s=DURATION_S)) for s in SEEDS]
    _, ratio, nees = _pooled(runs)
    lo, hi = chi2_band(2, runs=len(SEEDS))
    assert 0.9 <= ratio <= 1.1
    assert lo <= nees <= hi
