"""Missions from files, geodetic conversion, survey patterns and the geofence."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Polygon

from planner import (
    GeofenceViolationError,
    GeoOrigin,
    MissionFileError,
    PlannerLegTooShortError,
    to_local,
)
from planner.geofence import check_geofence
from planner.mission import bundled_mission_path, load_mission, plan_mission
from planner.path import plan_path
from planner.survey import survey_lines, survey_waypoints

ORIGIN = GeoOrigin(57.0525, 9.9270)


def test_limfjord_demo_plans_inside_the_water():
    m = load_mission(bundled_mission_path("limfjord"))
    assert m.geofence is not None and m.geofence.area > 1e6
    p = plan_mission(m)
    assert 600 <= p.length_m <= 1200
    assert 300 <= p.length_m / m.limits.speed_mps <= 600
    # lat/lon of the first and last sub-waypoints are the first and last waypoints.
    x, y = to_local(p.lat_deg[[0, -1]], p.lon_deg[[0, -1]], m.origin)
    np.testing.assert_allclose(x, p.x_m[[0, -1]], atol=1e-3)
    np.testing.assert_allclose(y, p.y_m[[0, -1]], atol=1e-3)
    assert abs(p.lat_deg[0] - 57.0515) < 1e-9 and abs(p.lon_deg[0] - 9.9255) < 1e-9


def _write(tmp_path, name, text):
    f = tmp_path / name
    f.write_text(text, encoding="utf-8")
    return f


def test_toml_with_local_waypoints_and_limits(tmp_path):
    f = _write(
        tmp_path,
        "m.toml",
        """
spacing_m = 2.0
[origin]
lat_deg = 57.05
lon_deg = 9.92
[limits]
speed_mps = 1.5
[[waypoint]]
x_m = 0.0
y_m = 0.0
[[waypoint]]
x_m = 100.0
y_m = 0.0
[[waypoint]]
x_m = 100.0
y_m = 80.0
""",
    )
    m = load_mission(f)
    assert m.limits.speed_mps == 1.5 and m.spacing_m == 2.0
    p = plan_mission(m)
    assert np.all(np.diff(p.s_m)[:-1] == pytest.approx(2.0))
    assert p.turns[0].kappa_max_1pm == pytest.approx(0.5 / 1.5**2)


@pytest.mark.parametrize(
    "body, match",
    [
        ("[[waypoint]]\nx_m = 0\ny_m = 0\n", "missing table \\[origin\\]"),
        (
            "[origin]\nlat_deg = 57.0\nlon_deg = 9.9\n"
            "[[waypoint]]\nx_m = 0\ny_m = 0\n[[waypoint]]\nx_m = 5\n",
            "waypoint\\[1\\]: missing key 'y_m'",
        ),
        ("[origin]\nlat_deg = 95.0\nlon_deg = 9.9\n", "lat_deg"),
        ("[origin]\nlat_deg = 57.0\nlon_deg = 9.9\n[limits]\nspeed_mps = -1\n", "speed_mps"),
        ("[origin]\nlat_deg = 57.0\nlon_deg = 9.9\n[limits]\nsped = 1\n", "unknown key"),
        ("[origin\nlat_deg = 57.0\n", "line 1"),
    ],
)
def test_toml_errors_name_file_and_key(tmp_path, body, match):
    f = _write(tmp_path, "bad.toml", body)
    with pytest.raises(MissionFileError, match=match) as info:
        load_mission(f)
    assert "bad.toml" in str(info.value)


def test_geojson_linestring_mission_and_json_error_line(tmp_path):
    coords = [[9.9270, 57.0525], [9.9290, 57.0525], [9.9290, 57.0535]]
    f = _write(
        tmp_path,
        "m.geojson",
        json.dumps(
            {
                "type": "Feature",
                "properties": {"spacing_m": 0.5, "limits": {"speed_mps": 1.0}},
                "geometry": {"type": "LineString", "coordinates": coords},
            }
        ),
    )
    m = load_mission(f)
    assert m.origin == GeoOrigin(57.0525, 9.9270)
    assert m.waypoints_xy_m[0].tolist() == [0.0, 0.0]
    assert m.waypoints_xy_m[1, 0] == pytest.approx(
        0.002 * math.radians(1) * 6.39e6 * math.cos(math.radians(57.05)), rel=0.01
    )
    p = plan_mission(m)
    assert p.spacing_m == 0.5 and p.limits.speed_mps == 1.0
    g = _write(tmp_path, "bad.geojson", '{"type": "Feature",\n "geometry": }')
    with pytest.raises(MissionFileError, match=r"bad\.geojson: line 2"):
        load_mission(g)


def test_geofence_violation_names_the_leg_and_position():
    fence = Polygon([(-10, -10), (80, -10), (80, 200), (-10, 200)])
    wp = np.array([[0.0, 0.0], [50.0, 0.0], [50.0, 100.0], [100.0, 100.0]])
    p = plan_path(wp).with_geodetic(ORIGIN)
    with pytest.raises(GeofenceViolationError, match=r"leg 2 \(waypoint 2 → 3\)") as info:
        check_geofence(p, fence)
    assert info.value.x_m == pytest.approx(80.0, abs=1e-3)
    assert info.value.y_m == pytest.approx(100.0, abs=1e-3)
    assert "lat" in str(info.value)


def test_geofence_violation_on_a_turn():
    # The fence edge runs through the turn at waypoint 1 (corner cut, but the arc bulges out).
    wp = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 100.0]])
    p = plan_path(wp)
    fence = Polygon([(-10, -10), (95, -10), (95, 2), (97, 2), (97, 200), (-10, 200)])
    with pytest.raises(GeofenceViolationError, match="turn at waypoint 1"):
        check_geofence(p, fence)
    check_geofence(p, Polygon([(-10, -10), (110, -10), (110, 110), (-10, 110)]))


def test_survey_lines_cover_a_rectangle():
    rect = Polygon([(0, 0), (200, 0), (200, 90), (0, 90)])
    lines = survey_lines(rect, 20.0, 0.0)
    assert lines.shape == (math.ceil(90 / 20), 2, 2)
    ys = lines[:, 0, 1]
    np.testing.assert_allclose(np.diff(ys), 20.0)
    assert ys.min() - 10 <= 0 and ys.max() + 10 >= 90  # strips cover the width
    np.testing.assert_allclose(lines[:, 0, 0], 0.0, atol=1e-9)
    np.testing.assert_allclose(lines[:, 1, 0], 200.0, atol=1e-9)
    wp = survey_waypoints(lines, run_out_m=5.0)
    assert wp.shape == (2 * len(lines), 2)
    assert wp[0, 0] == pytest.approx(-5.0) and wp[1, 0] == pytest.approx(205.0)
    assert wp[2, 0] == pytest.approx(205.0) and wp[3, 0] == pytest.approx(-5.0)


@settings(max_examples=25, deadline=None)
@given(st.floats(100, 400), st.floats(40, 200), st.floats(12, 40), st.floats(-math.pi, math.pi))
def test_survey_pattern_plans_with_feasible_turns(length, width, spacing, angle):
    c, s = math.cos(angle), math.sin(angle)
    rect = np.array([[0, 0], [length, 0], [length, width], [0, width]]) @ np.array(
        [[c, s], [-s, c]]
    )
    lines = survey_lines(rect, spacing, angle)
    assume(len(lines) >= 2)
    for ln in lines:
        assert Polygon(rect).buffer(1e-6).covers(LineString(ln))
    wp = survey_waypoints(lines)
    try:
        p = plan_path(wp, spacing_m=1.0)
    except PlannerLegTooShortError:
        pytest.fail("survey connector too short at every speed")
    v = p.speed_mps
    assert np.all(np.abs(p.curvature_1pm) * v**2 <= p.limits.lateral_accel_mps2 * (1 + 1e-9))
    vmin = np.minimum(v[1:], v[:-1])
    assert np.all(
        np.abs(np.diff(p.curvature_1pm))
        <= p.limits.yaw_accel_radps2 / vmin**2 * np.diff(p.s_m) * (1 + 1e-9) + 1e-12
    )
    # Lines narrower than the cruise-speed turn are flown at a lowered speed, and said so.
    assert any(t.speed_lowered for t in p.turns) == any("lowered" in n for n in p.notes)
    # The boat alternates direction on every line.
    heads = [t.deflection_rad for t in p.turns]
    assert all(abs(abs(h) - math.pi / 2) < 1e-6 for h in heads)
