"""Fleet survey allocation: makespan against the lower bound and against the equal split.

For a set of areas (convex, concave, with islands, the bundled Limfjord area) and 2 to 8 boats,
prints the planned makespan over the lower bound ``max(total work / N, longest single line's
share)`` and over JaiaBot's equal split of lanes (``numLanes / numBots``), both planned with the
same Euler-spiral routes. Then the planning time of 200 lines for 8 boats, next to the equal
split's (same lines, same route planning). Run::

    taskset -c 0 python benchmarks/survey.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

# This folder holds a planner.py of its own: import the package from the repository root.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from shapely.geometry import MultiPoint, Point, box

from planner.errors import PlannerError
from planner.limits import VehicleLimits
from planner.survey_alloc import Boat, allocate, equal_split
from planner.survey_area import plan_lines, run_out_m
from planner.survey_io import load_area

MARGIN = run_out_m(VehicleLimits()) + 2.0


def areas():
    rect = box(0.0, 0.0, 1200.0, 500.0)
    yield "convex rectangle", rect, rect.buffer(MARGIN + 20.0)
    hull = MultiPoint([(0, 0), (900, 80), (1100, 500), (400, 700), (-100, 350)]).convex_hull
    yield "convex pentagon", hull, hull.buffer(MARGIN + 20.0)
    bay = box(500.0, -100.0, 700.0, 300.0)
    yield (
        "concave (bay)",
        rect.difference(bay.buffer(MARGIN + 1.0)),
        rect.buffer(MARGIN + 20.0).difference(bay),
    )
    isles = Point(400.0, 250.0).buffer(60.0).union(Point(850.0, 200.0).buffer(40.0))
    yield (
        "two islands",
        rect.difference(isles.buffer(MARGIN + 1.0)),
        rect.buffer(MARGIN + 20.0).difference(isles),
    )
    lim = load_area("limfjord")
    yield "limfjord (moorings)", lim.area, lim.water


def boats_for(area, water, n: int, heterogeneous: bool = False) -> list[Boat]:
    """``n`` boats spread along a ring just outside the area, in the water (off a bay's land)."""
    ring = area.buffer(MARGIN + 12.0).exterior.intersection(water.buffer(-0.5 * MARGIN))
    ring = max(getattr(ring, "geoms", [ring]), key=lambda g: g.length)
    slow = VehicleLimits(speed_mps=1.4)
    return [
        Boat(
            k + 1,
            tuple(ring.interpolate(0.05 + 0.9 * k / max(n - 1, 1), normalized=True).coords[0]),
            slow if heterogeneous and k % 2 else VehicleLimits(),
        )
        for k in range(n)
    ]


def main() -> None:
    print(
        f"{'area':<22}{'boats':>6}{'lines':>6}{'makespan s':>12}{'/ bound':>9}{'/ equal':>9}"
        "  method"
    )
    worst_bound = 0.0
    worst_equal = 0.0
    failed = 0
    for name, area, water in areas():
        lines = plan_lines(area, 40.0, 0.1, water=water)
        for n, het in ((2, False), (4, False), (4, True), (8, False)):
            label = f"{n}{'*' if het else ''}"
            try:
                plan = allocate(lines, boats_for(area, water, n, het), water)
            except PlannerError as exc:  # a known limit of the route builder, shown, not hidden
                failed += 1
                print(f"{name:<22}{label:>6}{len(lines):>6}  FAILED: {str(exc)[:70]}")
                continue
            rb = plan.makespan_s / plan.lower_bound_s
            re = plan.makespan_s / plan.equal_split_s
            worst_bound, worst_equal = max(worst_bound, rb), max(worst_equal, re)
            print(
                f"{name:<22}{label:>6}{len(lines):>6}{plan.makespan_s:>12.0f}{rb:>9.3f}{re:>9.3f}"
                f"  {plan.method}"
            )
    print(
        f"worst: makespan / bound {worst_bound:.3f}, makespan / equal split {worst_equal:.3f} "
        f"over the cases planned; {failed} case(s) failed to plan (* = every other boat at 1.4 m/s)"
    )

    big = box(0.0, 0.0, 2000.0, 1800.0)
    water = big.buffer(MARGIN + 20.0)
    lines = plan_lines(big, 10.0, 0.1, water=water)
    fleet = boats_for(big, water, 8)
    reps = 3
    t0 = time.perf_counter()
    for _ in range(reps):
        plan = allocate(lines, fleet, water, compare_equal_split=False)
    t_bal = (time.perf_counter() - t0) / reps
    t0 = time.perf_counter()
    for _ in range(reps):
        equal_split(lines, fleet, water)
    t_eq = (time.perf_counter() - t0) / reps
    print(
        f"planning {len(lines)} lines for 8 boats (routes planned, 2 m sub-waypoints): balanced "
        f"{t_bal:.2f} s, equal split {t_eq:.2f} s, ratio {t_bal / t_eq:.2f}; makespan "
        f"{plan.makespan_s:.0f} s, / bound {plan.makespan_s / plan.lower_bound_s:.3f}"
    )


if __name__ == "__main__":
    main()
