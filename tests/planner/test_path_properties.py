"""Property tests of planned paths over random missions (hypothesis)."""

from __future__ import annotations

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from planner import PlannerLegTooShortError, VehicleLimits, plan_path
from tests.planner._planner_helpers import missions, unwrap_steps

LIM = VehicleLimits()


def _plan(wp, spacing=1.0, closed=False, limits=LIM):
    try:
        return plan_path(wp, limits=limits, spacing_m=spacing, closed=closed)
    except PlannerLegTooShortError:
        assume(False)


@settings(max_examples=60, deadline=None)
@given(missions(), st.floats(0.2, 3.0))
def test_curvature_limits_and_g2(wp, spacing):
    p = _plan(wp, spacing)
    v = p.speed_mps
    k = p.curvature_1pm
    # Lateral acceleration v²κ ≤ a_max everywhere; at cruise speed that is κ_max.
    assert np.all(np.abs(k) * v**2 <= LIM.lateral_accel_mps2 * (1 + 1e-9))
    if not any(t.speed_lowered for t in p.turns):
        assert np.all(np.abs(k) <= LIM.kappa_max_1pm() * (1 + 1e-12))
        assert np.allclose(v, LIM.speed_mps)
    # Curvature changes by at most σ·ds between neighbours, also where a straight meets a turn.
    dk = np.abs(np.diff(k))
    ds = np.diff(p.s_m)
    vmin = np.minimum(v[1:], v[:-1])
    assert np.all(dk <= LIM.yaw_accel_radps2 / vmin**2 * ds * (1 + 1e-9) + 1e-12)


@settings(max_examples=60, deadline=None)
@given(missions(), st.floats(0.2, 3.0))
def test_heading_spacing_and_end_points(wp, spacing):
    p = _plan(wp, spacing)
    ds = np.diff(p.s_m)
    np.testing.assert_allclose(ds[:-1], spacing, rtol=1e-9)
    assert 0 < ds[-1] <= spacing * (1 + 1e-6)
    # Heading is continuous: it changes by no more than the curvature allows.
    dth = np.abs(unwrap_steps(p.heading_rad))
    kpeak = max([t.kappa_peak_1pm for t in p.turns], default=0.0)
    assert np.all(dth <= kpeak * ds + 1e-9)
    assert (p.x_m[0], p.y_m[0]) == (wp[0, 0], wp[0, 1])
    assert (p.x_m[-1], p.y_m[-1]) == (wp[-1, 0], wp[-1, 1])
    assert np.all(np.abs(p.heading_rad) <= np.pi)
    # Start heading is along the first leg, end heading along the last.
    d0, d1 = wp[1] - wp[0], wp[-1] - wp[-2]
    assert abs(np.angle(np.exp(1j * (p.heading_rad[0] - np.arctan2(d0[1], d0[0]))))) < 1e-9
    assert abs(np.angle(np.exp(1j * (p.heading_rad[-1] - np.arctan2(d1[1], d1[0]))))) < 1e-9


@settings(max_examples=60, deadline=None)
@given(missions(min_leg=30.0), st.floats(0.3, 2.5))
def test_chord_spacing_within_one_percent_at_cruise(wp, spacing):
    p = _plan(wp, spacing)
    assume(not any(t.speed_lowered for t in p.turns))
    chord = np.hypot(np.diff(p.x_m), np.diff(p.y_m))
    np.testing.assert_allclose(chord[:-1], spacing, rtol=0.01)


@settings(max_examples=60, deadline=None)
@given(missions())
def test_turns_leave_and_rejoin_their_legs_tangentially(wp):
    p = _plan(wp)
    for t in p.turns:
        k = t.waypoint_index
        d_in = (wp[k] - wp[k - 1]) / np.linalg.norm(wp[k] - wp[k - 1])
        d_out = (wp[k + 1] - wp[k]) / np.linalg.norm(wp[k + 1] - wp[k])
        if t.kind == "none":
            continue
        names = list(t.key_points)
        a, e = np.array(t.key_points[names[0]]), np.array(t.key_points[names[-1]])
        # A on the incoming leg, E on the outgoing leg, both T from the corner.
        assert abs(d_in[0] * (a - wp[k])[1] - d_in[1] * (a - wp[k])[0]) < 1e-7
        assert abs(d_out[0] * (e - wp[k])[1] - d_out[1] * (e - wp[k])[0]) < 1e-7
        assert abs(np.linalg.norm(a - wp[k]) - t.tangent_m) < 1e-7
        assert abs(np.linalg.norm(e - wp[k]) - t.tangent_m) < 1e-7
        x, y, th, kap = p.evaluate(np.array([t.s_start_m, t.s_end_m]))
        assert abs(x[0] - a[0]) < 1e-7 and abs(y[0] - a[1]) < 1e-7
        assert abs(x[1] - e[0]) < 1e-7 and abs(y[1] - e[1]) < 1e-7
        assert abs(np.angle(np.exp(1j * (th[0] - np.arctan2(d_in[1], d_in[0]))))) < 1e-9
        assert abs(np.angle(np.exp(1j * (th[1] - np.arctan2(d_out[1], d_out[0]))))) < 1e-9
        assert abs(kap[0]) < 1e-12 and abs(kap[1]) < 1e-12


def _integrate_curvature(p):
    """Independent check: integrate dθ/ds = κ(s), dx/ds = cos θ, dy/ds = sin θ with an
    adaptive Runge-Kutta method, piece by piece of the piecewise-linear curvature profile."""
    s_k, k_k = p.pieces.curvature_knots()
    state = np.array([p.x_m[0], p.y_m[0], p.heading_rad[0]])
    out = np.full((len(p.s_m), 2), np.nan)
    out[0] = state[:2]
    for i in range(len(s_k) // 2):
        s0, s1, k0, k1 = s_k[2 * i], s_k[2 * i + 1], k_k[2 * i], k_k[2 * i + 1]
        sel = (p.s_m >= s0) & (p.s_m <= s1)
        t_eval = np.unique(np.concatenate([p.s_m[sel], [s1]]))

        def rhs(s, z, k0=k0, k1=k1, s0=s0, s1=s1):
            return [np.cos(z[2]), np.sin(z[2]), k0 + (k1 - k0) * (s - s0) / (s1 - s0)]

        sol = solve_ivp(
            rhs, (s0, s1), state, method="DOP853", rtol=1e-11, atol=1e-11, t_eval=t_eval
        )
        out[sel] = sol.y[:2, : int(sel.sum())].T
        state = sol.y[:, -1]
    return out


@settings(max_examples=15, deadline=None)
@given(missions(max_n=6, max_leg=150.0), st.floats(0.5, 3.0))
def test_matches_numerical_integration_of_curvature_to_1mm(wp, spacing):
    p = _plan(wp, spacing)
    ref = _integrate_curvature(p)
    err = np.hypot(ref[:, 0] - p.x_m, ref[:, 1] - p.y_m)
    assert err.max() < 1e-3


@st.composite
def loops(draw):
    n = draw(st.integers(3, 7))
    ang = np.sort(
        np.array(draw(st.lists(st.floats(0, 2 * np.pi), min_size=n, max_size=n, unique=True)))
    )
    assume(np.min(np.diff(np.append(ang, ang[0] + 2 * np.pi))) > 0.3)
    r = np.array(draw(st.lists(st.floats(80, 300), min_size=n, max_size=n)))
    return np.column_stack([r * np.cos(ang), r * np.sin(ang)])


@settings(max_examples=40, deadline=None)
@given(loops(), st.floats(0.5, 3.0))
def test_closed_loops_close_with_g2_continuity(wp, spacing):
    p = _plan(wp, spacing, closed=True)
    assert abs(p.x_m[0] - p.x_m[-1]) < 1e-9 and abs(p.y_m[0] - p.y_m[-1]) < 1e-9
    assert abs(np.angle(np.exp(1j * (p.heading_rad[0] - p.heading_rad[-1])))) < 1e-9
    assert abs(p.curvature_1pm[0]) < 1e-12 and abs(p.curvature_1pm[-1]) < 1e-12
    assert len(p.turns) == len(wp)
    # Going once round turns the heading by the sum of the deflections, a multiple of 2π
    # (±2π for a simple loop, 0 for a figure of eight).
    total = np.sum(unwrap_steps(p.heading_rad))
    assert abs(total - sum(t.deflection_rad for t in p.turns)) < 1e-6
    assert abs(total / (2 * np.pi) - round(total / (2 * np.pi))) < 1e-6
    dk = np.abs(np.diff(p.curvature_1pm))
    vmin = np.minimum(p.speed_mps[1:], p.speed_mps[:-1])
    assert np.all(dk <= LIM.yaw_accel_radps2 / vmin**2 * np.diff(p.s_m) * (1 + 1e-9) + 1e-12)
