"""The fleet filter gives the same numbers as N per-vessel filters."""

import numpy as np
import pytest

from estimator import FleetFilter, Measurement, VesselFilter
from estimator.errors import EstimatorShapeError, EstimatorVesselError


def _sample(rng, k, n):
    th = np.angle(np.exp(1j * (3.0 + 0.05 * k + np.arange(n))))  # crosses ±π
    return np.column_stack(
        [
            0.4 * k + rng.normal(0, 0.5, n),
            2 + rng.normal(0, 0.05, n),
            rng.normal(0, 0.05, n),
            rng.normal(0, 0.5, n),
            rng.normal(0, 0.05, n),
            0.1 + rng.normal(0, 0.05, n),
            th + rng.normal(0, 0.02, n),
            0.25 + rng.normal(0, 0.005, n),
        ]
    )


def test_fleet_equals_per_vessel_filters(backend):
    rng = np.random.default_rng(3)
    n, steps = 12, 400
    fleet = FleetFilter(capacity=4, backend=backend)  # also exercises growth
    slots = np.array([fleet.add() for _ in range(n)])
    single = [VesselFilter() for _ in range(n)]
    t = np.zeros(n)
    worst = 0.0
    for k in range(steps):
        t = t + 0.2 + rng.uniform(-0.01, 0.01, n)
        if k % 50 == 7:
            t[0] += 3.0  # outage on vessel 0: a long, expm-path step
        z = _sample(rng, k, n)
        valid = rng.random((n, 8)) > 0.1
        lost = rng.random(n) < 0.05
        z[rng.random((n, 8)) < 0.01] = np.nan
        z[rng.random((n, 8)) < 0.01] = 1e4  # outliers for the gate
        tk = t.copy()
        tk[rng.random(n) < 0.03] -= 1.0  # late samples
        pick = rng.random(n) < 0.8  # not every vessel reports every tick
        res = fleet.step(slots[pick], tk[pick], z[pick], valid[pick], lost[pick])
        for b, i in enumerate(np.flatnonzero(pick)):
            info = single[i].step(Measurement(tk[i], z[i], valid[i], lost[i]))
            assert res.accepted[b] == info.accepted
            if info.accepted:
                np.testing.assert_array_equal(res.reason[b], info.reason)
        for i in range(n):
            if single[i].x is not None:
                x, P, ts = fleet.state(slots[i])
                # P relative to its largest entry (variances span ~1e-6 .. 1e4)
                worst = max(
                    worst,
                    np.abs(x - single[i].x).max(),
                    (np.abs(P - single[i].P) / np.abs(single[i].P).max()).max(),
                )
                assert ts == single[i].t_s
    assert worst < 1e-9
    for i in range(n):
        assert fleet.counts(slots[i]) == single[i].counts
    total = {key: sum(f.counts[key] for f in single) for key in single[0].counts}
    assert total["late"] > 0 and total["gate"] > 0 and total["nonfinite"] > 0 and total["lost"] > 0


def test_add_remove_and_errors(backend):
    fleet = FleetFilter(backend=backend)
    a, b = fleet.add(np.zeros(9), np.eye(9), 0.0), fleet.add()
    fleet.remove(a)
    assert list(fleet.indices) == [b]
    assert fleet.add() == a  # slot reused
    z = np.zeros((2, 8))
    v = np.ones((2, 8), bool)
    with pytest.raises(EstimatorShapeError, match="distinct"):
        fleet.step(np.array([a, a]), np.array([1.0, 1.0]), z, v)
    with pytest.raises(EstimatorVesselError):
        fleet.step(np.array([99]), np.array([1.0]), z[:1], v[:1])
    with pytest.raises(EstimatorShapeError, match="block-diagonal"):
        fleet.add(np.zeros(9), np.ones((9, 9)))
