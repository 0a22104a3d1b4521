"""Accuracy on simulated truth (eq. 19 boat), packet loss, outage recovery, model choice."""

import numpy as np
import pytest

from estimator import EstimatorConfig, Measurement, ModelConfig, VesselFilter

from .truth import SIGMA, boat_run


@pytest.fixture(scope="module")
def run():
    return boat_run(240.0, seed=3)


def _filter(run, kind="drag", loss=0.0, zeros=False, gate=0.999, outage=None, seed=1):
    rng = np.random.default_rng(seed)
    f = VesselFilter(EstimatorConfig(model=ModelConfig(kind=kind), gate_probability=gate))
    lost = rng.random(run.t_s.size) < loss
    if outage is not None:
        lost |= (run.t_s >= outage[0]) & (run.t_s < outage[1])
    lost[0] = False
    ones = np.ones(8, bool)
    err = np.empty(run.t_s.size)
    for k, (t, z) in enumerate(zip(run.t_s, run.z)):
        if lost[k]:
            m = Measurement(t, np.zeros(8), ones) if zeros else Measurement.lost_frame(t)
        else:
            m = Measurement(t, z, ones)
        f.step(m)
        err[k] = np.hypot(f.x[0] - run.truth[k, 0], f.x[3] - run.truth[k, 3])
    return err, f


def _rmse_per_axis(err, t, start=5.0):
    return float(np.sqrt(np.mean(err[t >= start] ** 2) / 2.0))


def test_rmse_below_half_the_gnss_sigma_and_loss_costs_little(run):
    base, _ = _filter(run)
    lossy, f = _filter(run, loss=0.05)
    r0 = _rmse_per_axis(base, run.t_s)
    r5 = _rmse_per_axis(lossy, run.t_s)
    assert r0 <= 0.5 * SIGMA[0]
    assert r5 <= 1.1 * r0
    assert f.counts["lost"] > 0


def test_lost_packets_fed_as_zeros_are_clearly_worse(run):
    base, _ = _filter(run, gate=None)
    zeros, _ = _filter(run, loss=0.05, zeros=True, gate=None)
    assert _rmse_per_axis(zeros, run.t_s) > 10 * _rmse_per_axis(base, run.t_s)
    # the χ² gate catches the zeros even without the mask
    gated, f = _filter(run, loss=0.05, zeros=True)
    assert _rmse_per_axis(gated, run.t_s) <= 1.1 * _rmse_per_axis(base, run.t_s)
    assert f.counts["gate"] > 0


def test_outage_error_bounded_and_recovers_within_5_s(run):
    t0, t1 = 120.0, 123.0
    t = run.t_s
    err, _ = _filter(run, loss=0.2, outage=(t0, t1))
    ref, _ = _filter(run, loss=0.2)  # same loss pattern, no outage
    band = ref[t >= 5.0].max()  # the steady band at 20 % loss
    # dead reckoning over 3 s: velocity error plus the worst manoeuvre, a_max T² / 2
    bound = band + 3 * SIGMA[1] * 3.0 + 0.5 * 0.5 * 3.0**2
    during = err[(t >= t0) & (t < t1 + 5.0)]
    assert during.max() > band  # the outage does hurt ...
    assert during.max() < bound  # ... but stays bounded
    assert err[t >= t1 + 5.0].max() <= band


def test_drag_model_beats_the_paper_model(run):
    drag, _ = _filter(run, kind="drag", gate=None)
    paper, _ = _filter(run, kind="paper", gate=None)
    assert _rmse_per_axis(drag, run.t_s) < 0.5 * _rmse_per_axis(paper, run.t_s)
