"""FleetFilter.summary and time: the gathered means and variances are those of state()."""

from __future__ import annotations

import numpy as np

from estimator.fleet import FleetFilter


def test_summary_gathers_the_means_and_marginal_variances_of_state() -> None:
    rng = np.random.default_rng(0)
    ff = FleetFilter()
    for i in range(5):
        P = np.zeros((9, 9))
        for a in range(3):
            M = rng.normal(size=(3, 3))
            P[3 * a : 3 * a + 3, 3 * a : 3 * a + 3] = M @ M.T + np.eye(3)
        ff.add(rng.normal(size=9), P, 10.0 + i)
    order = np.array([3, 0, 4])
    x, var, t = ff.summary(order)
    assert x.shape == var.shape == (3, 9)
    for row, i in enumerate(order):
        xi, Pi, ti = ff.state(int(i))
        np.testing.assert_array_equal(x[row], xi)
        np.testing.assert_array_equal(var[row], np.diag(Pi))
        assert t[row] == ti == ff.time(int(i)) == 10.0 + i
