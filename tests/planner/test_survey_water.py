"""Surveys on any water (issue 28): random areas — convex, concave, L, U and T shapes, 0-3
islands, necks at least three swaths wide, half of them the water itself — plan for 1-8 boats
with every route (lines, turns, transits) inside the water and >= 99.9 % of what the lines can
map covered (:func:`planner.survey_area.mappable_area`: the area less a run-out and the
clearance from the shore). The suite runs the first 150 cases of 30-60 m swaths, the balanced
plan only (its share of the 46.6 s of CPU the 500 took); ``OCEANO_SURVEY_CASES=500 python -m pytest
tests/planner/test_survey_water.py`` runs the 500 the suite ran before (all pass, measured), and
``python -m tests.planner._survey_cases 1000`` is the big sweep (15-60 m swaths) behind
``benchmarks/README.md``'s figure."""

from __future__ import annotations

import os

import numpy as np
import pytest
import shapely
from shapely.geometry import Point, box

from planner.errors import PlannerGeometryError, SurveyRouteError
from planner.survey_alloc import LINE_FACTOR, Boat, allocate, water_starts
from planner.survey_area import END_SLACK_M, mappable_area, plan_lines
from planner.survey_cover import along_lines_m
from planner.survey_route import Transits
from tests.planner._survey_cases import MARGIN_M, judge, random_case

CHUNK = 50
#: The random areas the suite plans (a multiple of CHUNK): seeds 0 to CASES - 1.
CASES = int(os.environ.get("OCEANO_SURVEY_CASES", "150"))


@pytest.mark.parametrize("first", range(0, CASES, CHUNK))
def test_random_areas_plan_inside_the_water_and_cover_what_lines_can_map(first):
    for seed in range(first, first + CHUNK):
        o = judge(random_case(seed, small=True), equal_split=False)
        c = o.case
        where = (seed, c.kind, "water itself" if c.itself else "inside water", c.islands, c.boats)
        if o.error is not None:
            # an area that cannot be sailed says where and why, in the planner's typed error
            assert isinstance(o.error, PlannerGeometryError), (where, o.error)
            assert " m" in str(o.error), (where, o.error)
            pytest.fail(f"{where}: {o.error}")  # none of the first 500 is one (measured)
        assert o.plan is not None
        assert o.inside, where  # lines, turns and transits, every boat
        assert o.coverage >= 0.999, (where, o.coverage)
        owners = sorted(v.line for b in o.plan.boats for v in b.visits)
        assert owners == list(range(len(o.plan.lines))), where  # every line once
        for b in o.plan.boats:
            if b.path is None:
                continue
            # the route builder's promise: its lines (straight) and its transits, no more
            assert b.path.length_m <= b.sailed_bound_m + 1e-6, (where, b.vessel)
            assert b.lines_m > 0 and b.transit_m > 0


def test_the_water_itself_keeps_line_ends_a_run_out_and_the_clearance_off_the_shore():
    water = box(0.0, 0.0, 400.0, 300.0).difference(Point(200.0, 150.0).buffer(40.0))
    lines = plan_lines(water, 30.0, 0.1, water=water)
    ends = shapely.points(lines.xy_m.reshape(-1, 2))
    shore = water.boundary
    # (less the sag of the buffered island's chords, cm)
    assert shapely.distance(ends, shore).min() >= MARGIN_M + END_SLACK_M - 0.1
    # each line's run-out point lies inside the water the transits use (the clearance off it)
    u = (lines.xy_m[:, 1] - lines.xy_m[:, 0]) / lines.length_m[:, None]
    run_out = MARGIN_M - 2.0
    outer = np.concatenate([lines.xy_m[:, 0] - run_out * u, lines.xy_m[:, 1] + run_out * u])
    assert shapely.covers(water.buffer(-2.0), shapely.points(outer)).all()
    # the mappable part of it (the shore band a run-out wide stays unmapped) is what is judged
    assert mappable_area(water, water).area == pytest.approx(
        water.buffer(-(MARGIN_M + END_SLACK_M)).area
    )


def test_boats_without_positions_wait_on_the_water_on_their_first_line():
    water = box(0.0, 0.0, 500.0, 300.0)
    lines = plan_lines(water, 40.0, 0.1, water=water)
    starts = water_starts(water, water, lines, 3)
    inner = water.buffer(-MARGIN_M)
    for x, y in starts:
        assert inner.covers(Point(x, y))
        # 2 run-outs before a line's run-in, on its axis
        d = np.abs(lines.xy_m[:, 0, 1] - y)
        assert d.min() < 1e-6
    assert len({round(y) for _, y in starts}) == 3  # one share each, not all on one line
    with pytest.raises(SurveyRouteError, match="--start"):
        allocate(lines, [Boat(1, (-50.0, 100.0))], water)  # on land
    with pytest.raises(PlannerGeometryError, match="--start"):
        water_starts(box(0, 0, 20, 20), box(0, 0, 20, 20), lines, 1)  # too narrow to wait


def test_transits_go_round_lines_they_would_run_along():
    # one line along y = 0; a transit from its west end to past its east end
    area = box(0.0, -20.0, 300.0, 20.0)
    water = box(-200.0, -150.0, 500.0, 150.0)
    lines = plan_lines(area, 40.0, 0.0, heading_rad=0.0, water=water)
    assert len(lines) == 1
    plain = Transits(water, 12.0)
    priced = Transits(water, 12.0, lines=lines)
    p, q = np.array([-5.0, 1.0]), np.array([305.0, -1.0])
    assert plain.polyline(p, q).shape == (0, 2)  # straight, 310 m along the line
    way = priced.polyline(p, q)
    pts = np.vstack([p, way, q])
    along = along_lines_m(lines.xy_m, pts[:-1], pts[1:], 0.5 * lines.spacing_m).sum()
    assert along <= 0.01 * lines.length_m[0], along
    assert np.hypot(*np.diff(pts, axis=0).T).sum() < 2.0 * 310.0


def test_line_factor_is_the_issues_bound():
    assert LINE_FACTOR == 1.05
