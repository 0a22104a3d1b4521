"""The compiled (numba) fleet step gives the numpy reference's numbers.

States and covariances agree to rounding; accepted/late flags, masks, reason codes and
counters are identical, on random sequences that hit every branch of the step.
"""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import estimator.models
from estimator import EstimatorConfig, FleetFilter, ModelConfig, NoiseConfig
from estimator.errors import EstimatorConfigError
from estimator.fleet import BACKEND_ENV

pytest.importorskip("numba")

CONFIGS = {
    "drag": EstimatorConfig(),
    "paper": EstimatorConfig(model=ModelConfig(kind="paper")),
    # the isotropic bound max(σ²) of unequal body σ, and no χ² gate
    "drag-anisotropic-ungated": EstimatorConfig(
        noise=NoiseConfig(accel_sigma_mps2=(0.05, 0.09)), gate_probability=None
    ),
    # strong drag: kT > 2 already after a 0.6 s gap on the yaw axis
    "drag-strong": EstimatorConfig(
        model=ModelConfig(drag_per_s=(1.5, 1.0, 4.0)), max_heading_sigma_rad=0.05
    ),
}


def _pair(config, n):
    a = FleetFilter(config, capacity=8, backend="numba")  # capacity 8: also grows
    b = FleetFilter(config, capacity=8, backend="numpy")
    rng = np.random.default_rng(n)
    for i in range(n):
        if i % 2:  # a prior given; the others initialise from their first usable sample
            x0 = rng.normal(size=9) * [50, 2, 0.2, 50, 2, 0.2, 3, 0.2, 0.05]
            P0 = np.diag(rng.uniform(0.01, 4.0, 9))
            t0 = rng.uniform(-1.0, 0.0)
            assert a.add(x0, P0, t0) == b.add(x0, P0, t0) == i
        else:
            assert a.add() == b.add() == i
    return a, b


def _samples(rng, k, truth, n):
    """Noisy samples of the vessels' straight, turning tracks, with every kind of defect."""
    p0, v, th0, om = truth
    tt = 0.2 * k
    heading = np.angle(np.exp(1j * (th0 + om * tt)))  # crosses ±π on some vessels
    z = np.column_stack(
        [
            p0[:, 0] + v[:, 0] * tt,
            v[:, 0],
            np.zeros(n),
            p0[:, 1] + v[:, 1] * tt,
            v[:, 1],
            np.zeros(n),
            heading,
            om,
        ]
    ) + rng.normal(size=(n, 8)) * [0.5, 0.05, 0.05, 0.5, 0.05, 0.05, 0.02, 0.005]
    valid = rng.random((n, 8)) > 0.08
    if k < 4:  # no heading at first on a third of the vessels: σθ stays large, no_heading
        valid[::3, 6] = False
    z[rng.random((n, 8)) < 0.02] = np.nan
    z[rng.random((n, 8)) < 0.01] = np.inf
    z[rng.random((n, 8)) < 0.02] += 1e3  # gate failures
    hbad = rng.random(n) < 0.06
    z[hbad, 6] += 1.0  # the measured heading fails its own gate: the predicted one rotates
    lost = rng.random(n) < 0.05
    return z, valid, lost


def _batch(rng, k, n):
    """Slots of step k: all (contiguous, B > 1024), a random non-contiguous subset in
    random order, a contiguous sub-range, a single vessel, or none."""
    kind = k % 5
    if kind == 0:
        return np.arange(n)
    if kind == 1:
        return rng.permutation(n)[: int(0.7 * n)]
    if kind == 2:
        lo = int(rng.integers(1, n // 4))
        return np.arange(lo, n - lo)
    if kind == 3:
        return np.array([int(rng.integers(n))])
    return np.array([], dtype=int) if k % 10 == 4 else rng.choice(n, 40, replace=False)


def _assert_same_fleets(a, b, n):
    for i in range(n):
        xa, Pa, ta = a.state(i)
        xb, Pb, tb = b.state(i)
        assert ta == tb
        np.testing.assert_allclose(xa, xb, rtol=0, atol=1e-12 * (1 + np.abs(xb).max()))
        np.testing.assert_allclose(Pa, Pb, rtol=0, atol=1e-12 * np.abs(Pb).max())
        assert a.counts(i) == b.counts(i)


@pytest.mark.parametrize("name", CONFIGS)
def test_numba_and_numpy_backends_agree_on_random_sequences(name, monkeypatch):
    expm_calls = []
    van_loan = estimator.models.van_loan_block
    monkeypatch.setattr(
        estimator.models, "van_loan_block", lambda *args: expm_calls.append(args) or van_loan(*args)
    )
    n = 1100
    a, b = _pair(CONFIGS[name], n)
    rng = np.random.default_rng(7)
    truth = (
        rng.uniform(-100, 100, (n, 2)),
        rng.normal(0, 1.5, (n, 2)),
        rng.uniform(-np.pi, np.pi, n),
        rng.normal(0, 0.3, n),
    )
    t_sent = np.zeros(n)
    gaps = 3.0 if name != "drag-strong" else 0.6
    expm_a = 0
    for k in range(40):
        idx = _batch(rng, k, n)
        t_new = t_sent[idx] + 0.2 + rng.uniform(-0.01, 0.01, idx.size)
        t_new[rng.random(idx.size) < 0.03] += gaps  # outages: F, Q by expm for the drag models
        late = rng.random(idx.size)
        t_new[late < 0.03] -= 1.0  # out of order
        t_new[late > 0.98] = t_sent[idx][late > 0.98]  # duplicate time
        t_sent[idx] = np.maximum(t_sent[idx], t_new)
        z, valid, lost = _samples(rng, k, truth, n)
        z, valid, lost = z[idx], valid[idx], lost[idx]
        if k == 0:
            valid[:50, 0] = False  # no position: cannot initialise yet
        before = len(expm_calls)
        ra = a.step(idx, t_new, z, valid, lost)
        expm_a += len(expm_calls) - before
        rb = b.step(idx, t_new, z, valid, lost)
        for field in ("accepted", "late", "mask", "reason"):
            np.testing.assert_array_equal(
                getattr(ra, field), getattr(rb, field), err_msg=f"step {k}: {field}"
            )
    _assert_same_fleets(a, b, n)
    total = {key: sum(b.counts(i)[key] for i in range(n)) for key in b.counts(0)}
    ungated = CONFIGS[name].gate_probability is None
    assert total.pop("gate") == 0 if ungated else total.pop("gate") > 0
    assert min(total.values()) > 0, (
        total
    )  # every other reason, late and uninitialised samples occurred
    if name.startswith("drag"):  # the same long steps went through expm in both backends
        assert expm_a > 0 and len(expm_calls) == 2 * expm_a


@pytest.mark.parametrize("kind", ["drag", "paper"])
def test_prediction_is_the_model_transition(backend, kind):
    """A lost frame from ``P = 0`` leaves ``x = F x0`` and ``P = Q``: every entry of the
    step's F and Q, on the series (u up to 2, both sides of its term-count steps) and on the
    expm path beyond, to 1e-14 relative."""
    config = EstimatorConfig(model=ModelConfig(kind=kind, drag_per_s=(0.5, 0.3, 1.0)))
    model = estimator.models.make_model(config.model)
    dts = np.array([1e-3, 0.05, 0.2, 0.61, 0.9, 1.5, 1.99, 2.0, 2.01, 4.0])
    f = FleetFilter(config, backend=backend)
    for _dt in dts:
        for c in range(3):  # x0 = 0.1 × unit component c on every axis: x = 0.1 × column c of F
            x0 = np.zeros(9)
            x0[c::3] = 0.1
            f.add(x0, np.zeros((9, 9)), 0.0)
    n = 3 * dts.size
    f.step(
        np.arange(n),
        np.repeat(dts, 3),
        np.full((n, 8), np.nan),
        np.zeros((n, 8), bool),
        np.ones(n, bool),
    )
    F, Q = model.blocks(dts)
    for d in range(dts.size):
        for c in range(3):
            x, P, _ = f.state(3 * d + c)
            for a in range(3):
                blk = slice(3 * a, 3 * a + 3)
                np.testing.assert_allclose(x[blk], 0.1 * F[:, c, a, d], rtol=1e-14, atol=0)
                np.testing.assert_allclose(P[blk, blk], Q[:, :, a, d], rtol=1e-14, atol=0)
        assert f.counts(3 * d)["lost"] == 8


def _one_vessel(backend, **config):
    f = FleetFilter(EstimatorConfig(**config), backend=backend)
    f.add()
    return f


def _row(t, heading=0.0, ax_body=0.0, valid=0xFF):
    """One sample of a vessel accelerating north from rest at ``ax_body`` m/s² (surge, as
    long as ``heading`` is π/2)."""
    z = np.array([[0.0, 0.0, ax_body, 0.5 * ax_body * t * t, ax_body * t, 0.0, heading, 0.0]])
    bits = np.array([[(valid >> c) & 1 for c in range(8)]], dtype=bool)
    return np.array([0]), np.array([t]), z, bits


def test_rotation_heading_rules(backend):
    """Measured heading if it passes its gate, else the predicted one if its σ is small,
    else the accelerations are masked (no_heading)."""
    f = _one_vessel(backend)
    f.step(*_row(0.0, heading=np.pi / 2))
    for k in range(1, 40):  # converge on heading 90°, surge 0.3 m/s² (north)
        f.step(*_row(0.2 * k, heading=np.pi / 2, ax_body=0.3))
    x, P, _ = f.state(0)
    assert abs(x[5] - 0.3) < 0.03 and abs(x[2]) < 0.03 and P[6, 6] < 0.1**2
    # a heading outlier is gated; the accelerations are rotated by the predicted heading
    res = f.step(*_row(8.0, heading=np.pi / 2 + 1.0, ax_body=0.3))
    assert list(res.reason[0]) == [0, 0, 0, 0, 0, 0, 5, 0] and res.mask[0, 2] and res.mask[0, 5]
    assert abs(f.state(0)[0][5] - 0.3) < 0.03
    # without heading at the start (σθ = π) the accelerations cannot be rotated
    g = _one_vessel(backend)
    g.step(*_row(0.0, valid=0xFF & ~(1 << 6)))
    res = g.step(*_row(0.2, valid=0xFF & ~(1 << 6)))
    assert list(res.reason[0]) == [0, 0, 4, 0, 0, 4, 2, 0]
    # an invalid sway component masks surge too, under the sway's reason
    res = f.step(*_row(8.2, heading=np.pi / 2, ax_body=0.3, valid=0xFF & ~(1 << 5)))
    assert list(res.reason[0]) == [0, 0, 2, 0, 0, 2, 0, 0]
    assert (
        g.counts(0)["no_heading"] == 2 and f.counts(0)["invalid"] == 2 and f.counts(0)["gate"] == 1
    )


def test_inputs_of_any_layout_and_read_only(backend):
    rng = np.random.default_rng(2)
    ref = FleetFilter(backend="numpy")
    f = FleetFilter(backend=backend)
    for fleet in (ref, f):
        for _ in range(6):
            fleet.add(np.zeros(9), np.eye(9), 0.0)
    z = np.asfortranarray(rng.normal(size=(6, 8)) * 0.1)
    valid = np.ones((8, 6), dtype=bool).T  # transposed view
    t = np.full(12, 0.2)[::2]  # strided
    idx = [5, 3, 1, 0, 2, 4]  # a list
    for a in (z, valid, t):
        a.setflags(write=False)
    r1 = ref.step(
        np.array(idx), np.ascontiguousarray(t), np.ascontiguousarray(z), np.ascontiguousarray(valid)
    )
    r2 = f.step(idx, t, z, valid, lost=np.zeros(6, dtype=bool)[::1])
    np.testing.assert_array_equal(r1.mask, r2.mask)
    for i in range(6):
        np.testing.assert_allclose(f.state(i)[0], ref.state(i)[0], rtol=0, atol=1e-15)
        assert f.state(i)[0][0] != 0.0


def test_non_finite_step_raises_and_writes_nothing(backend):
    f = FleetFilter(backend=backend)
    f.add(np.zeros(9), np.eye(9), 0.0)
    f.add(np.zeros(9), np.eye(9), 0.0)
    x, _P, t = f.state(0)
    with pytest.raises(EstimatorConfigError, match="finite"):
        f.step(np.array([0, 1]), np.array([0.2, np.inf]), np.zeros((2, 8)), np.ones((2, 8), bool))
    np.testing.assert_array_equal(f.state(0)[0], x)
    assert f.state(0)[2] == t and f.counts(0)["updates"] == 0


def test_backend_choice(monkeypatch):
    assert FleetFilter(backend="numpy").backend == "numpy"
    assert FleetFilter(backend="numba").backend == "numba"
    monkeypatch.setenv(BACKEND_ENV, "numpy")
    assert FleetFilter().backend == "numpy"
    assert FleetFilter(backend="auto").backend == "numba"  # the argument wins
    monkeypatch.setenv(BACKEND_ENV, "NUMBA")
    assert FleetFilter().backend == "numba"
    monkeypatch.setenv(BACKEND_ENV, "fortran")
    with pytest.raises(EstimatorConfigError, match=BACKEND_ENV):
        FleetFilter()
    with pytest.raises(EstimatorConfigError, match="backend="):
        FleetFilter(backend="cuda")
    monkeypatch.delenv(BACKEND_ENV)
    monkeypatch.setitem(sys.modules, "estimator._kernel", None)  # as if numba were missing
    assert FleetFilter().backend == "numpy"
    with pytest.raises(EstimatorConfigError, match="not available"):
        FleetFilter(backend="numba")


_CACHE_PROBE = textwrap.dedent("""
    import warnings
    import numpy as np
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        from estimator import FleetFilter, _kernel
    f = FleetFilter(backend="numba")
    f.add(np.zeros(9), np.eye(9), 0.0)
    f.step(np.array([0]), np.array([0.2]), np.zeros((1, 8)), np.ones((1, 8), bool))
    stats = _kernel.fleet_step.stats
    print(
        sum(stats.cache_hits.values()), sum(stats.cache_misses.values()), len(caught),
        f.state(0)[2],
    )
""")


def test_kernel_cache_outside_a_read_only_package(tmp_path):
    """With the package directory unusable the cache goes to the user cache directory;
    with no cache directory at all the kernel compiles in memory, with a warning."""
    pkg = tmp_path / "site"
    (pkg / "estimator").mkdir(parents=True)
    src = Path(estimator.models.__file__).parent
    for py in src.glob("*.py"):
        (pkg / "estimator" / py.name).write_bytes(py.read_bytes())
    (pkg / "estimator" / "__pycache__").write_text("")  # in-tree cache impossible, even for root
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "OCEANO_"))}
    env.update(
        PYTHONPATH=str(pkg), PYTHONDONTWRITEBYTECODE="1", XDG_CACHE_HOME=str(tmp_path / "cache")
    )

    def probe(**extra):
        out = subprocess.run(
            [sys.executable, "-c", _CACHE_PROBE],
            env=env | extra,
            cwd=tmp_path,
            capture_output=True,
            text=True,
            check=True,
        )
        return out.stdout.split()

    assert probe() == ["0", "1", "0", "0.2"]  # compiled, saved to the user cache
    assert list((tmp_path / "cache" / "numba").rglob("*fleet_step*.nbi"))
    assert probe() == ["1", "0", "0", "0.2"]  # loaded from it
    assert probe(XDG_CACHE_HOME=os.devnull + "/cache") == [
        "0",
        "1",
        "1",
        "0.2",
    ]  # in memory, warned
