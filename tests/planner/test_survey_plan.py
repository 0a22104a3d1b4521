"""Fleet survey planning: lines cover random areas, every line goes to one boat, every path is
feasible and stays in the water; the balanced allocation against the equal split; run-line
import."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.geometry import MultiPoint, Point, box

from planner import GeoOrigin, VehicleLimits, check_geofence
from planner.errors import MissionFileError, PlannerInputError
from planner.survey_alloc import Boat, allocate, equal_split
from planner.survey_area import (
    line_spacing_m,
    min_width_heading_rad,
    plan_lines,
    run_out_m,
    swath_from_depth_m,
)
from planner.survey_cover import coverage_fraction, swath_footprint
from planner.survey_io import import_run_lines, lines_geodetic, load_area

LIMITS = VehicleLimits()
MARGIN = run_out_m(LIMITS) + 2.0  # run-out + the default clearance


@st.composite
def areas(draw):
    """(area, water, boats): a random convex or notched area, maybe an island, boats around it."""
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    size = draw(st.floats(250.0, 500.0))
    pts = rng.uniform(0.0, size, (draw(st.integers(4, 9)), 2)) * [1.0, draw(st.floats(0.4, 1.0))]
    area = MultiPoint([tuple(p) for p in pts]).convex_hull
    if area.geom_type != "Polygon" or area.area < 0.05 * size * size:
        area = box(0.0, 0.0, size, 0.6 * size)
    water = area.buffer(MARGIN + 20.0)
    minx, miny, maxx, maxy = area.bounds
    # (bays and islands failed now and then before issue 28's route builder: now all three)
    kind = draw(st.sampled_from(["convex", "concave", "island"]))
    if kind == "concave":  # a bay of land cut into one side
        notch = box(
            minx + 0.4 * (maxx - minx),
            miny - 50.0,
            minx + 0.6 * (maxx - minx),
            miny + 0.5 * (maxy - miny),
        )
        water = water.difference(notch)
        area = area.difference(notch.buffer(MARGIN + 1.0))
    elif kind == "island":
        c = area.centroid
        isle = Point(c.x, c.y).buffer(0.08 * size)
        water = water.difference(isle)
        area = area.difference(isle.buffer(MARGIN + 1.0))
    if area.geom_type == "MultiPolygon":
        area = max(area.geoms, key=lambda g: g.area)
    n = draw(st.integers(1, 5))
    ring = area.buffer(MARGIN + 12.0).exterior.intersection(water.buffer(-0.5 * MARGIN))
    ring = max(getattr(ring, "geoms", [ring]), key=lambda g: g.length)  # off land (the bay)
    boats = [
        Boat(k + 1, tuple(ring.interpolate(f, normalized=True).coords[0]))
        for k, f in enumerate(rng.uniform(0.0, 1.0, n))
    ]
    return area, water, boats, kind


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    areas(),
    st.floats(25.0, 60.0),
    st.floats(0.0, 0.3),
    st.one_of(st.none(), st.floats(0.0, math.pi)),
)
def test_random_areas_are_covered_by_feasible_paths_in_the_water(case, swath, overlap, heading):
    area, water, boats, _ = case
    lines = plan_lines(area, swath, overlap, heading_rad=heading, water=water)
    plan = allocate(lines, boats, water)
    owners = [v.line for b in plan.boats for v in b.visits]
    assert sorted(owners) == list(range(len(lines)))  # every line allocated exactly once
    footprints = []
    for b in plan.boats:
        if b.path is None:
            continue
        check_geofence(b.path, water)  # raises if the path leaves the water
        v = b.path.speed_mps
        # the planner's own limits: lateral acceleration and yaw acceleration along the path
        assert np.all(np.abs(b.path.curvature_1pm) * v**2 <= LIMITS.lateral_accel_mps2 * (1 + 1e-9))
        vmin = np.minimum(v[1:], v[:-1])
        assert np.all(
            np.abs(np.diff(b.path.curvature_1pm))
            <= LIMITS.yaw_accel_radps2 / vmin**2 * np.diff(b.path.s_m) * (1 + 1e-9) + 1e-12
        )
        assert np.all(np.diff(b.t_start_s) >= 0) and np.all(b.t_end_s > b.t_start_s)
        footprints.append(
            swath_footprint(
                np.column_stack([b.path.x_m, b.path.y_m]), lines.swath_m, b.path.curvature_1pm
            )
        )
    covered = coverage_fraction(area, shapely.union_all(footprints))
    assert covered >= 0.999, covered
    assert plan.makespan_s <= plan.equal_split_s + 1e-9
    assert plan.makespan_s >= plan.lower_bound_s * (1 - 1e-9), (plan.makespan_s, plan.lower_bound_s)


def test_balanced_beats_equal_split_when_boats_differ():
    area = box(0.0, 0.0, 1000.0, 400.0)
    water = area.buffer(60.0)
    # two fast boats and two slow ones: an equal share of lanes leaves the slow ones the longest day
    slow = VehicleLimits(speed_mps=1.0, min_speed_mps=0.5)
    boats = [
        Boat(1, (-30.0, -30.0)),
        Boat(2, (-30.0, 130.0), slow),
        Boat(3, (-30.0, 270.0)),
        Boat(4, (-30.0, 430.0), slow),
    ]
    lines = plan_lines(area, 40.0, 0.1, water=water)
    assert abs(math.sin(lines.heading_rad)) < 1e-9  # the narrow way across: lines run east-west
    balanced = allocate(lines, boats, water)
    equal = equal_split(lines, boats, water)
    assert balanced.method == "balanced"
    assert balanced.makespan_s < 0.97 * equal.makespan_s
    assert balanced.makespan_s <= 1.10 * balanced.lower_bound_s
    counts = sorted(len(b.visits) for b in balanced.boats)
    assert sum(counts) == len(lines)


@pytest.mark.parametrize("kind", ["island", "bay"])
def test_fixed_areas_with_an_island_or_a_bay_are_covered(kind):
    area = box(0.0, 0.0, 1000.0, 600.0)
    water = area.buffer(MARGIN + 20.0)
    if kind == "island":
        isle = Point(500.0, 300.0).buffer(50.0)
    else:
        isle = box(400.0, -100.0, 600.0, 250.0)
    water = water.difference(isle)
    area = area.difference(isle.buffer(MARGIN + 1.0))
    boats = [Boat(k + 1, (-MARGIN - 10.0, 150.0 * k)) for k in range(4)]
    lines = plan_lines(area, 30.0, 0.1, water=water)
    plan = allocate(lines, boats, water)
    assert sorted(v.line for b in plan.boats for v in b.visits) == list(range(len(lines)))
    for b in plan.boats:
        check_geofence(b.path, water)
    cover = shapely.union_all(
        [
            swath_footprint(
                np.column_stack([b.path.x_m, b.path.y_m]), lines.swath_m, b.path.curvature_1pm
            )
            for b in plan.boats
        ]
    )
    assert coverage_fraction(area, cover) >= 0.999
    assert plan.lower_bound_s <= plan.makespan_s <= plan.equal_split_s


@pytest.mark.parametrize("n_boats", [2, 4])
def test_area_with_two_islands_plans_every_line_once_inside_the_water(n_boats):
    # Lines end a run-out plus the clearance short of each island, pointing at it: the boat
    # turns off square (no room ahead) and comes in square to the piece beyond the island.
    rect = box(0.0, 0.0, 1200.0, 500.0)
    isles = Point(400.0, 250.0).buffer(60.0).union(Point(850.0, 200.0).buffer(40.0))
    water = rect.buffer(MARGIN + 20.0).difference(isles)
    area = rect.difference(isles.buffer(MARGIN + 1.0))
    assert len(list(area.interiors)) == 2 and len(list(water.interiors)) == 2
    ring = area.buffer(MARGIN + 12.0).exterior
    boats = [
        Boat(
            k + 1,
            tuple(ring.interpolate(0.05 + 0.9 * k / (n_boats - 1), normalized=True).coords[0]),
        )
        for k in range(n_boats)
    ]
    lines = plan_lines(area, 40.0, 0.1, water=water)
    # rows cut in two or three by the islands, infill lines at their sides; pieces with transit
    # water between them are one line (35 lines before issue 28: slivers, pieces)
    assert len(lines) == 27
    plan = allocate(lines, boats, water)
    assert sorted(v.line for b in plan.boats for v in b.visits) == list(range(len(lines)))
    for b in plan.boats:
        assert b.path is not None
        check_geofence(b.path, water)  # raises if the path leaves the water (onto an island)
        v = b.path.speed_mps
        assert np.all(np.abs(b.path.curvature_1pm) * v**2 <= LIMITS.lateral_accel_mps2 * (1 + 1e-9))
        assert np.all(np.diff(b.t_start_s) >= 0) and np.all(b.t_end_s > b.t_start_s)
    cover = shapely.union_all(
        [
            swath_footprint(
                np.column_stack([b.path.x_m, b.path.y_m]), lines.swath_m, b.path.curvature_1pm
            )
            for b in plan.boats
        ]
    )
    assert coverage_fraction(area, cover) >= 0.999
    assert plan.lower_bound_s <= plan.makespan_s <= plan.equal_split_s


def test_swath_spacing_and_direction():
    assert swath_from_depth_m(10.0, math.radians(120.0)) == pytest.approx(
        2 * 10 * math.tan(math.radians(60))
    )
    assert line_spacing_m(50.0, 0.2) == pytest.approx(40.0)
    with pytest.raises(PlannerInputError, match="overlap"):
        line_spacing_m(50.0, 0.95)
    with pytest.raises(PlannerInputError, match="swath_angle"):
        swath_from_depth_m(10.0, math.pi)
    tilted = shapely.affinity.rotate(box(0, 0, 900, 100), 30.0, origin=(0, 0))
    assert min_width_heading_rad(tilted) == pytest.approx(math.radians(30.0), abs=1e-9)


def test_bundled_limfjord_area_plans_inside_its_water():
    a = load_area("limfjord")
    assert a.water.covers(a.area) and len(list(a.area.interiors)) == 1  # the moorings cut out
    lines = plan_lines(a.area, 40.0, 0.1, water=a.water)
    plan = allocate(lines, [Boat(k + 1, (400.0 + 30 * k, -20.0)) for k in range(4)], a.water)
    for b in plan.boats:
        check_geofence(b.path, a.water)
    assert plan.makespan_s <= plan.equal_split_s


def test_run_lines_import_round_trip(tmp_path):
    origin = GeoOrigin(57.0525, 9.927)
    lines = plan_lines(box(0, 0, 300, 100), 30.0, 0.1)
    deg = lines_geodetic(lines, origin)
    csv_file = tmp_path / "lines.csv"
    csv_file.write_text(
        "line_id,start_lat,start_lon,end_lat,end_lon\n"
        + "".join(
            f"R{k},{a[0]:.9f},{a[1]:.9f},{b[0]:.9f},{b[1]:.9f}\n" for k, (a, b) in enumerate(deg)
        )
    )
    got = import_run_lines(csv_file, origin, 30.0, 0.1)
    assert got.ids == tuple(f"R{k}" for k in range(len(lines)))
    np.testing.assert_allclose(got.xy_m, lines.xy_m, atol=1e-3)
    gj = tmp_path / "lines.geojson"
    gj.write_text(
        __import__("json").dumps(
            {
                "type": "FeatureCollection",
                "features": [
                    {
                        "type": "Feature",
                        "properties": {"line_id": f"G{k}"},
                        "geometry": {
                            "type": "LineString",
                            "coordinates": [[a[1], a[0]], [b[1], b[0]]],
                        },
                    }
                    for k, (a, b) in enumerate(deg)
                ],
            }
        )
    )
    got2 = import_run_lines(gj, origin, 30.0, 0.1)
    np.testing.assert_allclose(got2.xy_m, lines.xy_m, atol=1e-3)
    bad = tmp_path / "bad.csv"
    bad.write_text(
        "line_id,start_lat,start_lon,end_lat,end_lon\nA,57,9.9,57.001,9.9\nA,57,9.9,57.002,9.9\n"
    )
    with pytest.raises(MissionFileError, match=r"row 3.*given twice"):
        import_run_lines(bad, origin, 30.0)


def test_line_cross_track_counts_only_the_track_sailing_along_the_line() -> None:
    from planner.survey_cover import cross_track_stats

    line = np.array([[0.0, 0.0], [100.0, 0.0]])
    x = np.arange(0.0, 100.0, 1.0)
    along = np.column_stack([x, np.full_like(x, 0.3)])
    back = np.column_stack([x[::-1], np.full_like(x, -0.4)])  # sailed the other way: counts too
    across = np.column_stack([np.full(30, 50.0), np.arange(-15.0, 15.0, 1.0)])  # a transit over it
    assert cross_track_stats(line, across, 18.0)["n"] == 0
    st = cross_track_stats(line, np.vstack([along, np.full((1, 2), 200.0), across]), 18.0)
    assert 98 <= st["n"] <= 100 and np.isclose(st["max_m"], 0.3), (
        st
    )  # the sample before a jump may drop
    assert np.isclose(cross_track_stats(line, back, 18.0)["max_m"], 0.4)
