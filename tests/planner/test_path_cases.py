"""The cases the paper leaves out: collinear, duplicate, U-turn, short legs, loops, Hermite."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner import (
    PlannerDuplicateWaypointError,
    PlannerGeometryError,
    PlannerInputError,
    PlannerLegTooShortError,
    VehicleLimits,
    plan_path,
)

LIM = VehicleLimits()


def test_collinear_waypoint_gives_a_straight_path():
    wp = np.array([[0.0, 0.0], [40.0, 30.0], [80.0, 60.0]])
    p = plan_path(wp, spacing_m=1.0)
    assert p.turns[0].kind == "none"
    assert p.length_m == pytest.approx(100.0, abs=1e-9)
    assert np.all(p.curvature_1pm == 0.0)
    assert any("collinear" in n for n in p.notes)
    np.testing.assert_allclose(p.y_m, 0.75 * p.x_m, atol=1e-9)


def test_duplicate_waypoints_are_a_clear_error():
    wp = np.array([[0.0, 0.0], [50.0, 0.0], [50.0, 0.0], [50.0, 50.0]])
    with pytest.raises(PlannerDuplicateWaypointError, match="waypoints 1 and 2 coincide") as info:
        plan_path(wp)
    assert info.value.index == 1
    assert isinstance(info.value, ValueError)


def test_exact_reversal_is_a_clear_error():
    wp = np.array([[0.0, 0.0], [100.0, 0.0], [20.0, 0.0]])
    with pytest.raises(PlannerGeometryError, match="waypoint 1 reverses"):
        plan_path(wp)


@pytest.mark.parametrize("defl_deg", [90.0, 150.0, 170.0, 179.0])
def test_turns_up_to_a_u_turn(defl_deg):
    d = math.radians(defl_deg)
    leg = 2000.0
    wp = np.array([[0.0, 0.0], [leg, 0.0], [leg + leg * math.cos(d), leg * math.sin(d)]])
    p = plan_path(wp, spacing_m=1.0)
    t = p.turns[0]
    assert t.kind == "clothoid-arc-clothoid" and not t.speed_lowered
    assert t.deflection_rad == pytest.approx(d)
    assert np.abs(p.curvature_1pm).max() <= LIM.kappa_max_1pm() * (1 + 1e-12)
    # An arc of R_min centred inside the corner: the tangent length grows like tan(ε/2).
    assert t.tangent_m > (1 / LIM.kappa_max_1pm()) * math.tan(d / 2)
    assert p.heading_rad[-1] == pytest.approx(d)


def test_right_turn_mirrors_left_turn():
    left = plan_path(np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 100.0]]))
    right = plan_path(np.array([[0.0, 0.0], [100.0, 0.0], [100.0, -100.0]]))
    np.testing.assert_allclose(left.x_m, right.x_m, atol=1e-9)
    np.testing.assert_allclose(left.y_m, -right.y_m, atol=1e-9)
    np.testing.assert_allclose(left.curvature_1pm, -right.curvature_1pm, atol=1e-12)


def test_short_leg_lowers_turn_speed_and_ramps_smoothly():
    # 90° turns 12 m apart: each needs ~10.6 m at 2 m/s, so they share the 12 m leg.
    wp = np.array([[0.0, 0.0], [200.0, 0.0], [200.0, 12.0], [0.0, 12.0]])
    p = plan_path(wp, spacing_m=0.5)
    lowered = [t for t in p.turns if t.speed_lowered]
    assert len(lowered) == 2
    assert sum("speed lowered" in n for n in p.notes) == 2
    for t in lowered:
        assert LIM.min_speed_mps <= t.speed_mps < LIM.speed_mps
        assert t.tangent_m <= 6.0 + 1e-9
        inside = (p.s_m >= t.s_start_m) & (p.s_m <= t.s_end_m)
        assert np.all(p.speed_mps[inside] <= t.speed_mps + 1e-12)
    assert np.abs(p.curvature_1pm).max() > LIM.kappa_max_1pm()  # tighter turn at lower speed
    assert np.all(np.abs(p.curvature_1pm) * p.speed_mps**2 <= LIM.lateral_accel_mps2 * (1 + 1e-9))
    # v dv/ds ≤ a_long: the speed reference ramps at the longitudinal acceleration limit.
    v = p.speed_mps
    accel = np.abs(np.diff(v**2)) / (2 * np.diff(p.s_m))
    assert accel.max() <= LIM.longitudinal_accel_mps2 * (1 + 1e-9)
    assert accel.max() > 0.5 * LIM.longitudinal_accel_mps2
    assert v[0] == LIM.speed_mps and v[-1] == LIM.speed_mps


def test_leg_too_short_for_any_speed_names_the_leg():
    wp = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 0.5], [0.0, 0.5]])
    with pytest.raises(PlannerLegTooShortError, match=r"leg 1 \(waypoint 1 → 2\)") as info:
        plan_path(wp)
    assert info.value.leg == 1
    assert info.value.needed_m > info.value.length_m == pytest.approx(0.5)


def test_first_and_last_legs_may_be_short():
    # The start and end hold no turn, so a last leg only has to hold one tangent length.
    wp = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 11.0]])
    p = plan_path(wp)
    assert not p.turns[0].speed_lowered
    assert (p.x_m[-1], p.y_m[-1]) == (100.0, 11.0)


def test_two_waypoints_and_spacing_longer_than_the_path():
    p = plan_path(np.array([[0.0, 0.0], [3.0, 4.0]]), spacing_m=10.0)
    assert p.s_m.tolist() == [0.0, 5.0]
    assert p.turns == ()


def test_closed_loop_with_repeated_first_waypoint():
    sq = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 100.0], [0.0, 100.0], [0.0, 0.0]])
    p = plan_path(sq, closed=True)
    assert len(p.turns) == 4 and p.waypoints_xy_m.shape == (4, 2)
    assert any("dropped" in n for n in p.notes)
    # Starts where the turn at waypoint 0 rejoins leg 0.
    assert p.y_m[0] == pytest.approx(0.0, abs=1e-12)
    assert p.x_m[0] == pytest.approx(p.turns[-1].tangent_m)
    assert (
        p.pieces.describe_element(p.length_m - 0.1)
        == "turn at waypoint 0 (between leg 3 and leg 0)"
    )


def test_hermite_mode_deviates_and_is_not_g2():
    wp = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 100.0], [10.0, 30.0]])
    exact = plan_path(wp, spacing_m=0.25)
    herm = plan_path(wp, spacing_m=0.25, turn_model="hermite")
    devs = [t.hermite_deviation_m for t in herm.turns]
    measured = np.hypot(herm.x_m - exact.x_m, herm.y_m - exact.y_m).max()
    assert max(devs) == pytest.approx(measured)
    assert 1e-4 < max(devs) < 1.0
    sigma_ds = LIM.sharpness_1pm2() * 0.25
    assert np.abs(np.diff(exact.curvature_1pm)).max() <= sigma_ds * (1 + 1e-9)
    # The fit's curvature jumps at the key points: more than the yaw-acceleration limit allows.
    assert np.abs(np.diff(herm.curvature_1pm)).max() > 1.5 * sigma_ds
    assert all(t.hermite_deviation_m is None for t in exact.turns)


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.zeros((3, 3)), "shape"),
        (np.array([[0.0, 0.0]]), "at least 2"),
        (np.array([[0.0, 0.0], [np.nan, 1.0]]), "waypoint 1"),
    ],
)
def test_bad_waypoints(bad, match):
    with pytest.raises(PlannerInputError, match=match):
        plan_path(bad)


@pytest.mark.parametrize("spacing", [0.0, -1.0, math.inf, math.nan])
def test_bad_spacing(spacing):
    with pytest.raises(PlannerInputError, match="spacing_m"):
        plan_path(np.array([[0.0, 0.0], [10.0, 0.0]]), spacing_m=spacing)


def test_arrays_are_read_only_and_shapes_agree():
    p = plan_path(np.array([[0.0, 0.0], [50.0, 0.0], [50.0, 50.0]]))
    cols = p.columns()
    assert {c.shape for c in cols.values()} == {(len(p),)}
    with pytest.raises(ValueError):
        p.x_m[0] = 1.0
