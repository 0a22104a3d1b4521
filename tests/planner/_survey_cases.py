"""Random survey areas for the property test (seeded numpy: case ``k`` is the same on every run).

Shapes: convex hulls, star-shaped concave polygons, L, U and T shapes of boxes; 0-3 round or
polygonal islands; every neck (an arm of the shape, the water between an island and the shore
or another island) at least three swaths wide; the whole rotated by a random angle. Half the
cases survey the water itself (area = water, islands cut from both: line ends, run-ins and
turns must stay inside it), the others an area inside wider water. :func:`judge` plans a case
and measures what the property test asserts.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import shapely
from shapely import affinity
from shapely.geometry import MultiPoint, Point, Polygon, box
from shapely.ops import unary_union

from planner import VehicleLimits
from planner.errors import PlannerError
from planner.survey_alloc import Boat, SurveyPlan, allocate, water_starts
from planner.survey_area import mappable_area, plan_lines, run_out_m
from planner.survey_cover import coverage_fraction, swath_footprint

LIMITS = VehicleLimits()
MARGIN_M = run_out_m(LIMITS) + 2.0  # run-out + the default clearance
KINDS = ("convex", "concave", "L", "U", "T")


@dataclass(frozen=True)
class Case:
    seed: int
    kind: str
    itself: bool  # the area is the water itself
    area: Polygon
    water: Polygon
    swath_m: float
    overlap: float
    boats: int
    islands: int


def _shape(kind: str, rng: np.random.Generator, neck_m: float) -> Polygon:
    # arms and lobes at least a neck wide; 250-650 m across (more for wide necks)
    size = rng.uniform(max(250.0, 4.0 * neck_m), max(650.0, 5.0 * neck_m))
    if kind == "convex":
        pts = rng.uniform(0.0, size, (int(rng.integers(4, 10)), 2)) * [1.0, rng.uniform(0.5, 1.0)]
        poly = MultiPoint([tuple(p) for p in pts]).convex_hull
        if poly.geom_type != "Polygon" or poly.area < 0.2 * size * size:
            poly = box(0.0, 0.0, size, 0.6 * size)
        return poly
    if kind == "concave":  # a star: radii between 0.55 and 1 of the size, a few lobes
        n = int(rng.integers(5, 9))
        ang = np.sort(rng.uniform(0.0, 2 * math.pi, n))
        r = 0.5 * size * rng.uniform(0.55, 1.0, n)
        poly = Polygon(np.column_stack([r * np.cos(ang), r * np.sin(ang)]))
        if not poly.is_valid:
            poly = poly.buffer(0)
        # necks: opening by half a neck removes spikes narrower than it
        return _largest(poly.buffer(-0.5 * neck_m).buffer(0.5 * neck_m, quad_segs=4))
    w = max(neck_m, rng.uniform(0.25, 0.45) * size)  # arm width
    if kind == "L":
        parts = [box(0, 0, size, w), box(0, 0, w, rng.uniform(0.6, 1.0) * size)]
    elif kind == "U":
        h = rng.uniform(0.5, 1.0) * size
        parts = [box(0, 0, size, w), box(0, 0, w, h), box(size - w, 0, size, h)]
        if size - 2 * w < neck_m:  # the gap between the arms is land: keep it a neck wide
            parts = [
                box(0, 0, 2 * w + neck_m, w),
                box(0, 0, w, h),
                box(w + neck_m, 0, 2 * w + neck_m, h),
            ]
    else:
        parts = [
            box(0, 0, size, w),
            box(0.5 * (size - w), 0, 0.5 * (size + w), -rng.uniform(0.5, 1.0) * size),
        ]
    return _largest(unary_union(parts))


def _largest(g) -> Polygon:
    return max(getattr(g, "geoms", [g]), key=lambda p: p.area)


def random_case(seed: int, small: bool = False) -> Case:
    """Case ``seed`` (its kind and whether it is the water itself cycle with the seed); ``small``:
    swaths of 30-60 m (a dozen or two rows: the suite's cheap cases), else 15-60 m."""
    rng = np.random.default_rng(seed)
    kind = KINDS[seed % len(KINDS)]
    itself = bool((seed // len(KINDS)) % 2)
    swath = float(rng.uniform(30.0, 60.0) if small else rng.uniform(15.0, 60.0))
    overlap = float(rng.uniform(0.0, 0.3))
    neck = 3.0 * swath
    shape = _shape(kind, rng, neck)
    if shape.is_empty or shape.area < neck * neck:  # an opening that ate the star: a box
        shape = box(0.0, 0.0, 5.0 * neck, 3.0 * neck)
    shape = affinity.rotate(shape, float(rng.uniform(0, 360)), origin=(0, 0))
    water = shape if itself else shape.buffer(MARGIN_M + rng.uniform(10.0, 60.0), quad_segs=8)
    area = shape
    islands = 0
    isles: list[Polygon] = []
    minx, miny, maxx, maxy = shape.bounds
    for _ in range(int(rng.integers(0, 4))):
        for _try in range(20):
            r = rng.uniform(0.3, 1.2) * swath + 5.0
            c = Point(rng.uniform(minx, maxx), rng.uniform(miny, maxy))
            if rng.uniform() < 0.5:
                isle = c.buffer(r, quad_segs=8)
            else:
                ang = np.sort(rng.uniform(0, 2 * math.pi, 6))
                rr = r * rng.uniform(0.6, 1.0, 6)
                isle = Polygon(np.column_stack([c.x + rr * np.cos(ang), c.y + rr * np.sin(ang)]))
                if not isle.is_valid:
                    continue
            # necks >= 3 swaths: from the shore and from the other islands
            inner = water.buffer(-neck)
            if not inner.contains(isle) or any(isle.distance(o) < neck for o in isles):
                continue
            isles.append(isle)
            break
    if isles:
        land = unary_union(isles)
        water = water.difference(land)
        area = area.difference(land) if itself else area.difference(land.buffer(MARGIN_M + 1.0))
        area = _largest(area)
        islands = len(isles)
    return Case(seed, kind, itself, area, water, swath, overlap, int(rng.integers(1, 9)), islands)


@dataclass(frozen=True)
class Outcome:
    case: Case
    plan: SurveyPlan | None
    error: PlannerError | None
    seconds: float
    inside: bool  # every route (lines, turns, transits) inside the water
    coverage: float  # of the mappable area (planner.survey_area.mappable_area)
    area_coverage: float  # of the whole area


def judge(case: Case, equal_split: bool = True) -> Outcome:
    """Plan ``case`` (boats at :func:`planner.survey_alloc.water_starts`) and measure it;
    ``equal_split`` False: the balanced plan only (the equal split's routes come from the same
    route builder: the suite's cheap cases skip them, the big sweep plans both)."""
    t0 = time.process_time()
    try:
        lines = plan_lines(case.area, case.swath_m, case.overlap, water=case.water)
        starts = water_starts(case.area, case.water, lines, case.boats)
        boats = [Boat(k + 1, p) for k, p in enumerate(starts)]
        plan = allocate(lines, boats, case.water, compare_equal_split=equal_split)
    except PlannerError as exc:
        return Outcome(case, None, exc, time.process_time() - t0, True, 0.0, 0.0)
    seconds = time.process_time() - t0
    fence = case.water.buffer(1e-6)
    shapely.prepare(fence)
    inside = True
    fps = []
    for b in plan.boats:
        if b.path is None:
            continue
        xy = np.column_stack([b.path.x_m, b.path.y_m])
        inside &= bool(fence.covers(shapely.LineString(xy)))
        fps.append(swath_footprint(xy, lines.swath_m, b.path.curvature_1pm))
    fp = shapely.union_all(fps)
    target = mappable_area(case.area, case.water)
    return Outcome(
        case,
        plan,
        None,
        seconds,
        inside,
        coverage_fraction(target, fp) if target.area > 0 else 1.0,
        coverage_fraction(case.area, fp),
    )


def sweep(seeds: range, small: bool) -> dict[str, object]:
    """Plan every case of ``seeds`` and gather the figures (the README's, the property test's)."""
    outcomes = [judge(random_case(s, small), equal_split=not small) for s in seeds]
    ok = [o for o in outcomes if o.error is None]
    times = np.array([o.seconds for o in outcomes])
    boats = [b for o in ok if o.plan is not None for b in o.plan.boats]
    lines_m = sum(b.lines_m for b in boats)
    repeat_m = sum(b.repeat_m for b in boats)
    return {
        "cases": len(outcomes),
        "errors": [
            (o.case.seed, type(o.error).__name__, str(o.error)) for o in outcomes if o.error
        ],
        "outside": [o.case.seed for o in ok if not o.inside],
        "short": [(o.case.seed, round(o.coverage, 5)) for o in ok if o.coverage < 0.999],
        "least_coverage": min((o.coverage for o in ok), default=1.0),
        "area_coverage_median": float(np.median([o.area_coverage for o in ok])),
        "repeat_share": repeat_m / max(lines_m, 1e-9),
        "seconds_median": float(np.median(times)),
        "seconds_p95": float(np.percentile(times, 95)),
        "seconds_total": float(times.sum()),
    }


if (
    __name__ == "__main__"
):  # the big sweep: python -m tests.planner._survey_cases [FIRST] END [--small]
    import sys

    nums = [int(a) for a in sys.argv[1:] if a.isdigit()] or [500]
    seeds = range(nums[0]) if len(nums) == 1 else range(nums[0], nums[1])  # [FIRST] END
    fig = sweep(seeds, "--small" in sys.argv)  # --small: as the suite, the balanced plan only
    for key, value in fig.items():
        print(f"{key}: {value}")
