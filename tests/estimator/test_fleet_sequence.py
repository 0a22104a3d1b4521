"""FleetFilter.step_sequence: several samples per vessel in one call, as steps in order."""

from __future__ import annotations

import numpy as np
import pytest

from estimator import EstimatorConfig, FleetFilter, ModelConfig
from estimator.errors import EstimatorConfigError

CONFIGS = {"drag": EstimatorConfig(), "paper": EstimatorConfig(model=ModelConfig(kind="paper"))}


def _fleet(config, backend, n, rng):
    ff = FleetFilter(config, capacity=4, backend=backend)
    for i in range(n):
        if i % 3:
            ff.add(
                rng.normal(size=9) * [20, 1, 0.1, 20, 1, 0.1, 2, 0.1, 0.01], np.eye(9) * 0.5, 0.0
            )
        else:
            ff.add()  # initialises from its first usable sample, inside the sequence
    return ff


def _burst(rng, n, t0):
    """Every vessel 0-6 samples in time order, interleaved across vessels; gaps, late, defects."""
    keyed = []
    for i in range(n):
        t = t0 + rng.uniform(0.0, 0.1)
        for k in range(rng.integers(0, 7)):
            t += rng.choice(
                [0.2, 0.2, 0.2, 0.0, -0.3, 4.0]
            )  # 0 and -0.3: late; 4 s: beyond the series
            keyed.append(
                (k + rng.uniform(0.0, 0.9), i, t)
            )  # sorting on the key keeps each vessel's order
    keyed.sort()
    idx = np.array([i for _, i, _ in keyed], dtype=np.intp)
    t_s = np.array([t for _, _, t in keyed])
    B = idx.size
    z = rng.normal(size=(B, 8)) * [5, 0.3, 0.05, 5, 0.3, 0.05, 0.3, 0.02]
    valid = rng.random((B, 8)) > 0.1
    z[rng.random((B, 8)) < 0.02] = np.nan
    z[rng.random(B) < 0.05, 0] += 300.0  # position outliers: the gate
    lost = rng.random(B) < 0.05
    return idx, t_s, z, valid, lost


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_a_sequence_gives_the_numbers_of_one_step_per_sample(name, backend) -> None:
    rng = np.random.default_rng(7)
    n = 40
    seq = _fleet(CONFIGS[name], backend, n, np.random.default_rng(1))
    ref = _fleet(CONFIGS[name], "numpy", n, np.random.default_rng(1))
    repeats = 0
    for burst in range(6):
        idx, t_s, z, valid, lost = _burst(rng, n, 1.0 * burst * 5)
        repeats += idx.size - np.unique(idx).size
        r = seq.step_sequence(idx, t_s, z, valid, lost)
        for b in range(idx.size):
            one = ref.step(
                idx[b : b + 1], t_s[b : b + 1], z[b : b + 1], valid[b : b + 1], lost[b : b + 1]
            )
            assert r.accepted[b] == one.accepted[0] and r.late[b] == one.late[0], (burst, b)
            np.testing.assert_array_equal(r.mask[b], one.mask[0])
            np.testing.assert_array_equal(r.reason[b], one.reason[0])
            if one.accepted[0]:
                x, var, _t = ref.summary(idx[b : b + 1])
                np.testing.assert_allclose(r.x[b], x[0], rtol=1e-12, atol=1e-12)
                np.testing.assert_allclose(r.var[b], var[0], rtol=1e-9, atol=1e-12)
            else:
                assert np.isnan(r.x[b]).all() and np.isnan(r.var[b]).all()
    assert repeats > 100  # the bursts did repeat vessels
    for i in range(n):
        assert seq.counts(i) == ref.counts(i)
        xs, Ps, ts = seq.state(i)
        xr, Pr, tr = ref.state(i)
        assert ts == tr
        np.testing.assert_allclose(xs, xr, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(Ps, Pr, rtol=1e-9, atol=1e-12)
    totals = {
        k: sum(seq.counts(i)[k] for i in range(n))
        for k in ("late", "uninitialised", "gate", "lost")
    }
    assert all(v > 0 for v in totals.values()), totals  # every path was taken


def test_an_infinite_time_is_refused_and_changes_nothing(backend) -> None:
    ff = FleetFilter(backend=backend)
    i = ff.add(np.zeros(9), np.eye(9), 0.0)
    with pytest.raises(EstimatorConfigError, match="finite"):
        ff.step_sequence(
            np.array([i, i]), np.array([0.2, np.inf]), np.zeros((2, 8)), np.ones((2, 8), bool)
        )
    assert ff.time(i) == (0.2 if backend == "numpy" else 0.0)  # numpy steps round by round
