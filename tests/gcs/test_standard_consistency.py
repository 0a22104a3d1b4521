"""Seeded consistency of the GCS's fusion for a stock boat and an oceano boat (simulator clock).

Three seeded 200 s runs of each kind on the Limfjord mission with 5 % of messages lost
(:mod:`gcs.sitl.seeded`), fused by :class:`gcs.core.fusion.Fusion`: RMS |e| / RMS σ within
0.9–1.1 and the 2-D NEES averaged over the runs inside its 95 % χ² band. The 20-run figures
are ``benchmarks/stock_consistency.py``'s.
"""

import numpy as np
import pytest

from estimator.consistency import chi2_band
from gcs.sitl.seeded import fuse, record

SEEDS = (0, 1, 2)
DURATION_S = 200.0


def _pooled(runs):
    e = np.concatenate([r.err_m for r in runs])
    s = np.concatenate([r.sigma_m for r in runs])
    e2 = np.sum(e * e, axis=1)
    rmse = float(np.sqrt(e2.mean()))
    return (
        rmse,
        rmse / float(np.sqrt(np.sum(s * s, axis=1).mean())),
        float(np.mean(np.sum((e / s) ** 2, axis=1))),
    )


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
    assert (
        np.median(np.sqrt(run.sigma_m**2 - AutopilotNoise().sigma_m ** 2))
        < 0.5 * AutopilotNoise().sigma_m
    )


def test_oceano_boat_sigma_is_honest():
    runs = [fuse(record(s, kind="oceano", duration_s=DURATION_S)) for s in SEEDS]
    _, ratio, nees = _pooled(runs)
    lo, hi = chi2_band(2, runs=len(SEEDS))
    assert 0.9 <= ratio <= 1.1
    assert lo <= nees <= hi


def _report(t_s: float, x_m: float, vx_mps: float):
    from dialect.messages import Valid, VesselSample

    return VesselSample.from_readings(
        int(round(t_s * 1000)), [x_m, 0.0, vx_mps, 0.0, np.nan, np.nan, 0.0, 0.0], Valid.ALL
    )


def test_stock_boat_that_stops_abruptly_is_followed_from_its_first_gated_report():
    # 2 m/s east, then stopped within one report (an ArduPilot boat holding at a waypoint): the
    # process model cannot predict that, the gate rejects the report, and the estimate restarts
    # from it rather than coasting on for ten reports.
    from gcs.core.fusion import Fusion

    fusion = Fusion()
    fusion.set_kind(7, "standard")
    t = np.arange(0.5, 30.0, 0.5)
    x = np.where(t < 20.0, 2.0 * t, 40.0)
    v = np.where(t < 20.0, 2.0, 0.0)
    states = fusion.fuse({7: [_report(tk, xk, vk) for tk, xk, vk in zip(t, x, v)]})
    assert len({s.t_s for s in states}) == len(states) == t.size  # one state per report, none twice
    assert fusion.gate_restarts >= 1
    err = np.array([abs(s.x_m - xk) for s, xk in zip(states, x)])
    assert err[t >= 20.0].max() < 0.3
