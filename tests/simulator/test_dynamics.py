"""Dynamics: eq. (19) behaviour, RK4 accuracy, vectorisation, limits, environment."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from dialect.angles import wrap_angle
from simulator.dynamics import BoatParams, Environment, f, integrate, rk4_step, saturate
from simulator.errors import SimulatorError, SimulatorParameterError

P = BoatParams()


def test_steady_surge_and_yaw_rate_follow_eq19():
    u = np.array([100.0, 5.0])
    x = integrate(f, 0.0, np.zeros(5), u, 0.05, 600, P)  # 30 s, many time constants
    assert x[2] == pytest.approx(100.0 / P.surge_drag_nspm, rel=1e-6)
    assert x[4] == pytest.approx(5.0 / P.yaw_drag_nmspr, rel=1e-6)


def test_rk4_matches_solve_ivp():
    x0 = np.array([1.0, -2.0, 0.5, 0.3, 0.1])
    u = np.array([150.0, -8.0])
    ours = integrate(f, 0.0, x0, u, 0.05, 200, P)
    ref = solve_ivp(lambda t, x: f(t, x, u, P), (0.0, 10.0), x0, rtol=1e-10, atol=1e-10).y[:, -1]
    assert np.max(np.abs(ours - ref)) < 1e-4


def test_fleet_shape_equals_single_boats():
    rng = np.random.default_rng(4)
    X = rng.normal(size=(7, 5))
    U = rng.normal(scale=50.0, size=(7, 2))
    env = Environment.with_gusts(current_enu_mps=(0.1, 0.2), wind_enu_mps=(5, -3), seed=2)
    fleet = rk4_step(f, 1.0, X, U, 0.05, P, env)
    for i in range(7):
        np.testing.assert_allclose(fleet[i], rk4_step(f, 1.0, X[i], U[i], 0.05, P, env), rtol=1e-12)


def test_limits_reach_planner_envelope_with_margin():
    # 2 m/s cruise, 8 m turn radius at 2 m/s (0.25 rad/s), 0.1 rad/s^2 yaw acceleration.
    thrust_cruise = P.surge_drag_nspm * 2.0
    torque_turn = P.yaw_drag_nmspr * 0.25 + P.yaw_inertia_kgm2 * 0.1
    assert thrust_cruise < 0.8 * P.thrust_max_n
    assert torque_turn < 0.5 * P.torque_max_nm
    assert P.top_speed_mps > 3.0


def test_inputs_are_clipped_in_the_physics():
    big = f(0.0, np.zeros(5), np.array([1e6, 1e6]), P)
    assert big[2] == pytest.approx(P.thrust_max_n / P.mass_kg)
    assert big[4] == pytest.approx(P.torque_max_nm / P.yaw_inertia_kgm2)
    s = saturate(np.array([[-1e6, -1e6]]), P)
    assert s[0, 0] == P.thrust_min_n and s[0, 1] == -P.torque_max_nm


def test_current_drifts_a_boat_at_rest():
    env = Environment(current_enu_mps=np.array([0.3, -0.1]))
    x = integrate(f, 0.0, np.zeros(5), np.zeros(2), 0.1, 100, P, env)
    np.testing.assert_allclose(x[:2], [3.0, -1.0], atol=1e-9)


def test_gusts_are_seeded_and_have_the_asked_spread():
    a = Environment.with_gusts(wind_enu_mps=(8, 0), gust_std=0.25, seed=11)
    b = Environment.with_gusts(wind_enu_mps=(8, 0), gust_std=0.25, seed=11)
    c = Environment.with_gusts(wind_enu_mps=(8, 0), gust_std=0.25, seed=12)
    t = np.arange(0, 3000, 0.5)
    wa = np.array([a.wind_at(s)[0] for s in t])
    assert np.array_equal(wa, [b.wind_at(s)[0] for s in t])
    assert not np.array_equal(wa, [c.wind_at(s)[0] for s in t])
    assert np.std(wa / 8.0) == pytest.approx(0.25, rel=0.2)


def test_side_wind_pushes_to_leeward():
    env = Environment(wind_enu_mps=np.array([0.0, 10.0]))  # wind towards north
    x = integrate(f, 0.0, np.zeros(5), np.zeros(2), 0.1, 100, P, env)
    assert x[1] > 1.0  # boat heading east drifts north


def test_bad_params_raise_typed_errors():
    with pytest.raises(SimulatorParameterError, match="mass_kg"):
        BoatParams(mass_kg=-1.0)
    with pytest.raises(SimulatorError):
        Environment(current_enu_mps=np.zeros(3))


@settings(max_examples=200, deadline=None)
@given(st.floats(-1e4, 1e4, allow_nan=False))
def test_wrap_angle_range_and_equivalence(a):
    w = wrap_angle(a)
    assert -np.pi < w <= np.pi
    assert np.cos(w) == pytest.approx(np.cos(a), abs=1e-6)
    assert np.sin(w) == pytest.approx(np.sin(a), abs=1e-6)
