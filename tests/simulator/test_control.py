"""LQR design (eq. 20-21) and the tracking law."""

import numpy as np
import pytest

from simulator.control import LqrWeights, control_law, design_lqr, feedforward
from simulator.dynamics import BoatParams, f, integrate

P = BoatParams()
G = design_lqr(P)


def test_riccati_solution_and_gain():
    A, B, Q, R = G.A, G.B, LqrWeights().Q, LqrWeights().R
    residual = A.T @ G.P + G.P @ A - G.P @ B @ np.linalg.solve(R, B.T @ G.P) + Q
    assert np.max(np.abs(residual)) < 1e-6 * np.max(np.abs(Q))
    np.testing.assert_allclose(G.F_opt, np.linalg.solve(R, B.T @ G.P))
    assert np.all(G.closed_loop_poles.real < -0.5)


def test_reference_gain_gives_unit_dc_gain():
    Acl = G.A - G.B @ G.F_opt
    dc = G.C @ np.linalg.solve(-Acl, G.B @ G.N)
    np.testing.assert_allclose(dc, np.eye(2), atol=1e-9)


def test_error_form_equals_paper_form_for_constant_reference():
    rng = np.random.default_rng(0)
    for _ in range(20):
        x = rng.normal(scale=[0.3, 0.2, 0.05])
        r = np.array([rng.uniform(0, 2.5), rng.uniform(-0.5, 0.5)])
        ours = control_law(x, np.array([r[0], r[1], 0.0]), G, P)
        paper = np.clip(
            G.N @ r - G.F_opt @ x,
            [P.thrust_min_n, -P.torque_max_nm],
            [P.thrust_max_n, P.torque_max_nm],
        )
        np.testing.assert_allclose(ours, paper, atol=1e-9)


def test_heading_error_is_wrapped():
    u1 = control_law(np.array([0, np.pi - 0.05, 0]), np.array([0, -np.pi + 0.05, 0]), G, P)
    assert u1[1] > 0  # the short way round is counter-clockwise


def test_closed_loop_tracks_speed_and_heading_with_saturation():
    x = np.zeros(5)
    ref = np.array([2.0, 1.0, 0.0])
    peak = 0.0
    for _ in range(150):  # 30 s at 5 Hz, ZOH
        u = control_law(x[2:], ref, G, P)
        peak = max(peak, abs(u[1]))
        x = integrate(f, 0.0, x, u, 0.05, 4, P)
    assert x[2] == pytest.approx(2.0, abs=1e-3)
    assert x[3] == pytest.approx(1.0, abs=1e-3)
    assert peak <= P.torque_max_nm


def test_feedforward_holds_a_steady_turn():
    u = feedforward(np.array([2.0, 0.0, 0.25]), P)
    xdot = f(0.0, np.array([0, 0, 2.0, 0.0, 0.25]), u, P)
    assert xdot[2] == pytest.approx(0.0, abs=1e-12) and xdot[4] == pytest.approx(0.0, abs=1e-12)
