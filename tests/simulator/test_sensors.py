"""Sensor noise, validity bits, dropouts and determinism."""

import numpy as np
import pytest

from simulator.dynamics import BoatParams, f
from simulator.errors import SimulatorParameterError
from simulator.sensors import (
    FIELDS,
    VALID_ALL,
    VALID_GNSS,
    VALID_HEADING,
    SensorParams,
    SensorSuite,
)

P = BoatParams()


def _run(params, n_ticks, n_boats=4, seed=0, x=None):
    suite = SensorSuite(n_boats, params, np.random.default_rng(seed))
    x = np.tile([10.0, -5.0, 2.0, 0.4, 0.1], (n_boats, 1)) if x is None else x
    u = np.tile([P.surge_drag_nspm * 2.0, P.yaw_drag_nmspr * 0.1], (n_boats, 1))
    xdot = f(0.0, x, u, P)
    out = [suite.sample(k * params.dt_s, x, xdot) for k in range(n_ticks)]
    return x, xdot, out


def test_noise_matches_conventions():
    params = SensorParams(gnss_dropout_mean_interval_s=0.0)
    x, xdot, out = _run(params, 2000)
    vals = np.concatenate([r.values for r in out])
    truth = np.tile(np.r_[x[0, :2], xdot[0, :2], 0.0, 2.0 * 0.1, x[0, 3], x[0, 4]], (len(vals), 1))
    err = vals - truth
    std = np.std(err, axis=0)
    expected = [0.5, 0.5, 0.05, 0.05, 0.05, 0.05, 0.02, 0.005]
    np.testing.assert_allclose(std, expected, rtol=0.06)
    # Steady turn: body-frame lateral acceleration is v·ω to the left.
    assert np.mean(vals[:, 5]) == pytest.approx(0.2, abs=0.005)


def test_validity_bits_match_nan_and_dropouts_come_in_episodes():
    params = SensorParams(
        gnss_dropout_mean_interval_s=20.0, gnss_dropout_mean_duration_s=3.0, compass_fail_p=0.05
    )
    _, _, out = _run(params, 5000, n_boats=3)
    valid = np.stack([r.valid for r in out])
    vals = np.stack([r.values for r in out])
    for bit in range(8):
        assert np.array_equal(((valid >> bit) & 1) == 1, ~np.isnan(vals[:, :, bit]))
    gnss_ok = (valid & VALID_GNSS) == VALID_GNSS
    lost = ~gnss_ok[:, 0]
    starts = np.flatnonzero(lost[1:] & ~lost[:-1])
    assert len(starts) > 10
    mean_len_s = lost.sum() / len(starts) * params.dt_s
    assert 1.5 < mean_len_s < 5.0
    assert np.mean((valid & VALID_HEADING) == 0) == pytest.approx(0.05, abs=0.01)


def test_gnss_rate_below_tick_rate():
    params = SensorParams(gnss_rate_hz=1.0, gnss_dropout_mean_interval_s=0.0)
    _, _, out = _run(params, 50, n_boats=1)
    has_fix = [bool(r.valid[0] & VALID_GNSS) for r in out]
    assert sum(has_fix) == 10 and has_fix[0] and not has_fix[1]


def test_seeded_runs_repeat_and_reading_view():
    a = _run(SensorParams(), 100, seed=5)[2]
    b = _run(SensorParams(), 100, seed=5)[2]
    c = _run(SensorParams(), 100, seed=6)[2]
    assert all(np.array_equal(p.values, q.values, equal_nan=True) for p, q in zip(a, b))
    assert not np.array_equal(a[0].values, c[0].values)
    r = a[3].reading(2)
    assert r.sysid_index == 2 and r.t_s == pytest.approx(0.6)
    np.testing.assert_array_equal(r.as_array(), a[3].values[2])
    assert FIELDS[6] == "heading_rad" and VALID_ALL == 0xFF


def test_noiseless_sensors_read_truth():
    x, xdot, out = _run(SensorParams.noiseless(), 3, n_boats=1)
    np.testing.assert_allclose(out[1].values[0, :4], np.r_[x[0, :2], xdot[0, :2]])
    assert out[1].valid[0] == VALID_ALL


def test_bad_rates_raise():
    with pytest.raises(SimulatorParameterError, match="gnss_rate_hz"):
        SensorParams(gnss_rate_hz=3.0)
