"""The speed-only fast paths give the same numbers as the general paths."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from estimator import FleetFilter, H, update, wrap_angle
from estimator.config import EstimatorConfig
from estimator.measurement import sensor_variances


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(["subset", "paper"]), st.booleans())
def test_selector_H_equals_generic_matmul_path(seed, gain, masked):
    rng = np.random.default_rng(seed)
    R = np.diag(sensor_variances(EstimatorConfig().noise))
    A = rng.normal(size=(9, 9))
    P = A @ A.T + 1e-3 * np.eye(9)
    x = rng.normal(size=9)
    z = rng.normal(size=8)
    mask = (rng.random(8) > 0.4) if masked else np.ones(8, bool)
    ang = np.zeros(8, bool)
    ang[6] = True
    H_generic = np.array(H)  # same values, a different (writeable) object: matmul path
    x1, P1, i1 = update(x, P, z, R, H, mask, angular=ang, gain=gain)
    x2, P2, i2 = update(x, P, z, R, H_generic, mask, angular=ang, gain=gain)
    np.testing.assert_allclose(x1, x2, rtol=0, atol=1e-12 * (1 + np.abs(x2).max()))
    np.testing.assert_allclose(P1, P2, rtol=0, atol=1e-12 * np.abs(P2).max())
    assert abs(i1.nis - i2.nis) <= 1e-9 * (1 + i2.nis) and i1.dof == i2.dof


def test_wrap_angle_fast_path_matches_formula():
    rng = np.random.default_rng(5)
    a = np.concatenate(
        [rng.uniform(-3.1, 3.1, 500), rng.uniform(-50, 50, 500), [np.pi, -np.pi, 0.0]]
    )
    ref = np.pi - np.remainder(np.pi - a, 2.0 * np.pi)
    for arr in (a[:500], a):  # all inside (fast path) and mixed
        w = wrap_angle(arr)
        np.testing.assert_allclose(w, ref[: arr.size], rtol=0, atol=1e-14)
        assert np.all((w > -np.pi) & (w <= np.pi))
    assert wrap_angle(-np.pi) == np.pi


def _run(fleet, slots, rng_seed, steps, order):
    rng = np.random.default_rng(rng_seed)
    n = slots.size
    t = np.zeros(n)
    for k in range(steps):
        t = t + 0.2 + rng.uniform(-0.01, 0.01, n)
        z = rng.normal(size=(n, 8)) * np.sqrt(sensor_variances(EstimatorConfig().noise))
        z[:, 0] += 0.4 * k
        valid = rng.random((n, 8)) > 0.1
        lost = rng.random(n) < 0.05
        fleet.step(slots[order], t[order], z[order], valid[order], lost[order])


def test_contiguous_chunked_and_gathered_steps_agree(backend):
    n = 2100  # > 2 chunks
    a, b = FleetFilter(capacity=n, backend=backend), FleetFilter(capacity=n, backend=backend)
    sa = np.array([a.add() for _ in range(n)])
    sb = np.array([b.add() for _ in range(n)])
    perm = np.random.default_rng(0).permutation(n)  # not contiguous: gather/scatter path
    _run(a, sa, 11, 12, np.arange(n))
    _run(b, sb, 11, 12, perm)
    for i in (0, 1, 1023, 1024, 1500, n - 1):
        xa, Pa, ta = a.state(int(sa[i]))
        xb, Pb, tb = b.state(int(sb[i]))
        # the model's series length follows each batch's largest dt, so batches of other
        # composition may differ in the last ulp
        np.testing.assert_allclose(xa, xb, rtol=0, atol=1e-12 * (1 + np.abs(xb).max()))
        np.testing.assert_allclose(Pa, Pb, rtol=0, atol=1e-12 * np.abs(Pb).max())
        assert ta == tb and a.counts(int(sa[i])) == b.counts(int(sb[i]))
    assert sum(a.counts(int(s))["lost"] for s in sa[:50]) > 0
