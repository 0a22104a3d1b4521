"""The sounder: swath geometry, noise as its data sheet says, fliers, dropouts, footprints."""

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from simulator.errors import SimulatorParameterError
from simulator.seabed import LIMFJORD_ORIGIN, Seabed
from simulator.sonar import Sonar, SonarSpec


def flat(depth_m):
    return Seabed(lambda x, y: np.full(np.shape(x), depth_m), LIMFJORD_ORIGIN, "flat")


#: No per-ping errors (heave, roll, sound speed): the sounder's own noise only.
STILL: dict[str, Any] = {"heave_sigma_m": 0.0, "roll_sigma_rad": 0.0, "sound_speed_sigma": 0.0}
QUIET: dict[str, Any] = {"sigma_a_m": 1e-9, "sigma_b": 0.0, "flier_p": 0.0, **STILL}


@settings(max_examples=60, deadline=None)
@given(
    depth=st.floats(2.0, 60.0),
    heading=st.floats(-math.pi, math.pi),
    x=st.floats(-500.0, 500.0),
    y=st.floats(-500.0, 500.0),
)
def test_swath_geometry_on_a_flat_seabed(depth, heading, x, y):
    spec = SonarSpec(**QUIET)
    p = Sonar(spec).ping(0.0, x, y, heading, 0.0, flat(depth), np.random.default_rng(0))
    assert p.valid.all() and p.angle_rad[-1] == pytest.approx(math.radians(60))
    h = depth - spec.draft_m
    np.testing.assert_allclose(p.range_m, h / np.cos(p.angle_rad), rtol=1e-6)
    np.testing.assert_allclose(p.depth_m, depth, atol=1e-6)
    # Swath width at depth d: 2·(d − draft)·tan 60°, across the heading, to starboard for + angles.
    width = math.hypot(p.x_m[-1] - p.x_m[0], p.y_m[-1] - p.y_m[0])
    assert width == pytest.approx(2 * h * math.tan(math.radians(60)), rel=1e-6)
    assert width == pytest.approx(spec.swath_width_m(depth), rel=1e-6)
    starboard = np.array([math.sin(heading), -math.cos(heading)])
    across = (p.x_m - x) * starboard[0] + (p.y_m - y) * starboard[1]
    np.testing.assert_allclose(across, h * np.tan(p.angle_rad), atol=1e-6 * h)


def test_beams_hit_a_sloping_seabed_where_it_is():
    seabed = Seabed(lambda x, y: 10.0 + 0.2 * x - 0.1 * y, LIMFJORD_ORIGIN, "slope")
    p = Sonar(SonarSpec(**QUIET)).ping(0.0, 3.0, -2.0, 0.4, 0.0, seabed, np.random.default_rng(0))
    assert p.valid.all()
    np.testing.assert_allclose(p.true_depth_m, seabed.depth_m(p.x_m, p.y_m), atol=2e-3)
    # On a plane the footprint's mean is its centre's depth but for the spot's asymmetry (mm).
    np.testing.assert_allclose(p.depth_m, p.true_depth_m, atol=5e-3)


def test_noise_matches_the_data_sheet_and_outer_beams_are_noisier():
    spec = SonarSpec(flier_p=0.0, **STILL)
    sonar, rng, sb = Sonar(spec), np.random.default_rng(11), flat(20.0)
    err = np.array([sonar.ping(0.1 * k, 0, 0, 0, 0, sb, rng).depth_m - 20.0 for k in range(3000)])
    rms = np.sqrt(np.mean(err**2, axis=0))  # per beam, 3000 pings: ±1.3 % (1σ)
    expected = spec.sigma_m(20.0, sonar.spec.angles_rad())
    np.testing.assert_allclose(rms, expected, rtol=0.05)
    assert np.sqrt(np.mean((rms / expected - 1) ** 2)) < 0.02
    centre = rms[31:33].mean()
    assert centre == pytest.approx(0.01 + 0.001 * 20.0, rel=0.05)
    assert rms[[0, -1]].mean() / centre == pytest.approx(2.0, rel=0.06)  # 1/cos 60°
    assert abs(err.mean()) < 0.001  # no bias on a flat seabed


def test_flier_rate_and_size():
    spec = SonarSpec()
    sonar, rng, sb = Sonar(spec), np.random.default_rng(5), flat(10.0)
    pings = [sonar.ping(0.1 * k, 0, 0, 0, 0, sb, rng) for k in range(2000)]
    fl = np.concatenate([p.flier for p in pings])
    err = np.concatenate([p.depth_m - p.true_depth_m for p in pings])
    # 128 000 soundings at 0.5 %: 640 ± 25 expected.
    assert 560 <= fl.sum() <= 720
    assert np.all(np.abs(err[fl]) >= 0.2 * 10.0 - 1e-6) and np.all(np.abs(err[fl]) <= 7.0 + 1e-6)
    assert np.abs(err[~fl]).max() < 6 * spec.tpu_sigma_m(10.0, math.radians(60))


def test_per_ping_errors_are_common_to_the_beams_and_correlated_in_time():
    """Heave, roll and sound speed: one draw a ping, shared by its beams, AR(1) between pings."""
    spec = SonarSpec(flier_p=0.0, sigma_a_m=1e-4, sigma_b=0.0, sound_speed_tau_s=2.0)
    sonar, rng, sb = Sonar(spec), np.random.default_rng(3), flat(10.0)
    err = np.array([sonar.ping(0.1 * k, 0, 0, 0, 0, sb, rng).depth_m - 10.0 for k in range(6000)])
    factors = spec.ping_factors(10.0, spec.angles_rad())  # (K, 3)
    # Each ping's error is factors @ (e_h, e_r, e_c): solve it back from the 64 beams.
    e, *_ = np.linalg.lstsq(factors, err.T, rcond=None)  # (3, pings)
    sig, tau = spec.ping_sigmas()
    np.testing.assert_allclose(e.std(axis=1), sig, rtol=0.15)  # 600 s over τ = 2 s: ±6 %
    resid = err - (factors @ e).T
    assert np.sqrt(np.mean(resid**2)) < 2e-4  # nothing else is common to the ping
    lag = 10  # one second
    for k in range(3):
        r = np.corrcoef(e[k, lag:], e[k, :-lag])[0, 1]
        assert r == pytest.approx(math.exp(-1.0 / tau[k]), abs=0.06)
    # The total 1σ of one sounding: the data sheet's and the ping's together.
    tpu = spec.tpu_sigma_m(10.0, spec.angles_rad())
    assert np.all(tpu >= spec.sigma_m(10.0, spec.angles_rad()))
    np.testing.assert_allclose(np.sqrt(np.mean(err**2, axis=0)), tpu, rtol=0.2)
    assert tpu[32] == pytest.approx(math.hypot(0.03, 10.0 * 0.0007), rel=0.01)


def test_tight_turns_drop_out_and_land_gives_no_bottom():
    spec = SonarSpec()
    sonar, rng = Sonar(spec), np.random.default_rng(0)
    assert not sonar.ping(0, 0, 0, 0, 0.2, flat(10.0), rng).valid.any()
    assert sonar.ping(0, 0, 0, 0, 0.1, flat(10.0), rng).valid.all()
    coast = Seabed(lambda x, y: np.where(y > -5.0, 8.0, np.nan), LIMFJORD_ORIGIN, "coast")
    p = sonar.ping(0, 0, 0, 0.0, 0.0, coast, rng)  # heading east: starboard is south, on land
    assert p.valid[:32].all() and not p.valid[-10:].any()
    assert not sonar.ping(0, 0, -20.0, 0, 0, coast, rng).valid.any()  # over land: nothing


def test_single_beam_reports_its_first_return():
    spec = SonarSpec.single_beam(**QUIET)
    assert spec.beams == 1 and spec.footprint_rad == pytest.approx(math.radians(8))
    # A 20 % slope under the boat: the cone's near edge is shallower than its axis.
    sb = Seabed(lambda x, y: 10.0 + 0.2 * x, LIMFJORD_ORIGIN, "slope")
    p = Sonar(spec).ping(0.0, 0.0, 0.0, math.pi / 2, 0.0, sb, np.random.default_rng(0))
    assert p.true_depth_m[0] == pytest.approx(10.0, abs=1e-3)
    assert 9.8 < p.depth_m[0] < 10.0 - 0.1  # ~ 0.2 · 9.7 m · tan 4° ≈ 0.14 m shallower
    multi = Sonar(SonarSpec(**QUIET)).ping(
        0.0, 0.0, 0.0, math.pi / 2, 0.0, sb, np.random.default_rng(0)
    )
    np.testing.assert_allclose(multi.depth_m, multi.true_depth_m, atol=5e-3)


def test_ping_schedule_latency_temperature_and_determinism():
    spec = SonarSpec(ping_rate_hz=10.0, latency_s=0.04)
    sonar = Sonar(spec)
    np.testing.assert_allclose(sonar.ping_times(0.2, 0.4), [0.2, 0.3])
    assert sonar.ping_times(0.25, 0.25).size == 0
    a = sonar.ping(1.0, 5.0, 6.0, 0.3, 0.0, flat(9.0), np.random.default_rng(42))
    b = sonar.ping(1.0, 5.0, 6.0, 0.3, 0.0, flat(9.0), np.random.default_rng(42))
    assert a.ready_s == pytest.approx(1.04)
    np.testing.assert_array_equal(a.range_m, b.range_m)
    temps = [
        sonar.ping(0, 0, 0, 0, 0, flat(9.0), np.random.default_rng(k)).temp_c for k in range(400)
    ]
    assert np.mean(temps) == pytest.approx(12.0, abs=0.005) and np.std(temps) == pytest.approx(
        0.02, rel=0.15
    )


@pytest.mark.parametrize(
    "kw",
    [
        {"kind": "dual"},
        {"beams": 1},
        {"kind": "single", "beams": 4},
        {"swath_rad": math.radians(170)},
        {"latency_s": -0.01},
        {"flier_p": 0.9},
        {"sigma_a_m": 0.0, "sigma_b": 0.0},
        {"heave_sigma_m": -0.01},
        {"roll_tau_s": 0.0},
        {"sound_speed_sigma": 0.2},
    ],
)
def test_spec_refuses_what_no_sounder_is(kw):
    with pytest.raises(SimulatorParameterError):
        SonarSpec(**kw)
