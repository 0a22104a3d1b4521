"""Vehicle limits (eq. 2-3) and the exact turn geometry against independent computations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from planner import PlannerInputError, VehicleLimits
from planner.turns import clothoid_xy, tangent_length_m, turn_shape


def test_defaults_follow_the_formulas():
    lim = VehicleLimits()
    v, a, alpha = lim.speed_mps, lim.lateral_accel_mps2, lim.yaw_accel_radps2
    assert lim.kappa_max_1pm() == pytest.approx(a / v**2)
    assert lim.sharpness_1pm2() == pytest.approx(alpha / v**2)
    assert lim.threshold_angle_rad() == pytest.approx((a / v**2) ** 2 / (2 * alpha / v**2))
    assert lim.kappa_max_1pm(1.0) == pytest.approx(a)


@pytest.mark.parametrize(
    "field",
    [
        "speed_mps",
        "lateral_accel_mps2",
        "yaw_accel_radps2",
        "min_speed_mps",
        "longitudinal_accel_mps2",
    ],
)
@pytest.mark.parametrize("value", [0.0, -1.0, math.nan, math.inf])
def test_limits_reject_bad_values_naming_the_field(field, value):
    with pytest.raises(PlannerInputError, match=field):
        VehicleLimits(**{field: value})


def test_min_speed_above_cruise_is_rejected():
    with pytest.raises(ValueError, match="min_speed_mps"):
        VehicleLimits(speed_mps=1.0, min_speed_mps=1.5)


@settings(max_examples=30, deadline=None)
@given(st.floats(0.0, 30.0), st.floats(0.001, 2.0))
def test_clothoid_matches_quadrature(length, sigma):
    x, y = clothoid_xy(np.array([length]), sigma)
    xq = quad(lambda u: math.cos(sigma * u * u / 2), 0, length, limit=200, epsabs=1e-12)[0]
    yq = quad(lambda u: math.sin(sigma * u * u / 2), 0, length, limit=200, epsabs=1e-12)[0]
    assert abs(x[0] - xq) < 1e-8 and abs(y[0] - yq) < 1e-8


def test_small_turn_is_two_clothoids_and_large_turn_has_the_arc():
    lim = VehicleLimits()
    thr = lim.threshold_angle_rad()
    eps = np.array([0.5 * thr, 1.999 * thr, 2.001 * thr, 2.5])
    sh = turn_shape(eps, lim.speed_mps, lim.lateral_accel_mps2, lim.yaw_accel_radps2)
    assert sh.has_arc.tolist() == [False, False, True, True]
    sig, kmax = lim.sharpness_1pm2(), lim.kappa_max_1pm()
    assert sh.kappa_peak_1pm[0] == pytest.approx(math.sqrt(sig * eps[0]))
    assert np.all(sh.kappa_peak_1pm <= kmax * (1 + 1e-12))
    # Heading change adds up: two clothoids of σL²/2 each plus the arc.
    turned = sig * sh.clothoid_m**2 + sh.arc_m * sh.kappa_peak_1pm
    np.testing.assert_allclose(turned, eps, rtol=1e-12)


def test_tangent_length_is_continuous_at_the_threshold():
    lim = VehicleLimits()
    thr2 = 2 * lim.threshold_angle_rad()
    t = tangent_length_m(
        np.array([thr2 * (1 - 1e-9), thr2 * (1 + 1e-9)]),
        lim.speed_mps,
        lim.lateral_accel_mps2,
        lim.yaw_accel_radps2,
    )
    assert abs(t[0] - t[1]) < 1e-6


@settings(max_examples=40, deadline=None)
@given(st.floats(0.01, 3.1), st.floats(0.3, 3.0), st.floats(0.3, 3.0))
def test_tangent_length_grows_with_speed(eps, v1, v2):
    lo, hi = sorted((v1, v2))
    t = tangent_length_m(np.array([eps, eps]), np.array([lo, hi]), 0.5, 0.1)
    assert t[0] <= t[1] * (1 + 1e-12)
