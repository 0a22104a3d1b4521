"""Infill by data: lines over the holidays themselves, given to idle boats only, never for cells a
busy boat holds; holidays too small, unreachable or tried enough are counted, not sailed for; the
survey completes over its surveyable cells (gcs.survey.book, gcs.survey.desk)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from shapely.geometry import box

from dialect.soundings import CellSummary, DepthReport
from gcs.core import Alive, CoreConfig, Soundings
from gcs.survey import DeskConfig, SurveyBook, SurveyDesk, from_record, to_record
from gcs.survey.book import MAX_INFILL_TRIES
from planner.limits import VehicleLimits
from planner.survey_area import holiday_lines, plan_lines

AREA = box(0.0, 0.0, 300.0, 144.0)  # 60 x 29 cells of 5 m (less the top row's half)
WATER = AREA.buffer(60.0)


def _cells(i0, i1, j0, j1, skip=(), sigma=0.03):
    return tuple(
        CellSummary(i, j, 10.0, sigma, 20, 9.95, 10.05)
        for i in range(i0, i1)
        for j in range(j0, j1)
        if (i, j) not in skip
    )


def _book(area=AREA, water=WATER, target=0.99, swath_m=40.0) -> SurveyBook:
    lines = plan_lines(area, swath_m, 0.1, water=water)
    return SurveyBook("s1", area, water, lines, target_coverage=target)


def _feed(book: SurveyBook, cells) -> None:
    book.add_soundings(DepthReport(0, 5.0, 10.0, 0, tuple(cells)), 0.2)
    book.update()


def _rect(i0, i1, j0, j1):
    return {(i, j) for i in range(i0, i1) for j in range(j0, j1)}


# ---------------------------------------------------------------- the lines over a holiday
def test_a_gap_between_two_swaths_gets_one_line_down_its_middle():
    # a one-cell-wide gap, 12 cells long, along x at y = 62.5 (heading east)
    xy = np.column_stack([np.arange(20, 32) * 5.0 + 2.5, np.full(12, 62.5)])
    (line,) = holiday_lines(xy, 5.0, 0.0, 36.0, extend_m=10.0, min_length_m=15.0)
    assert line == pytest.approx(np.array([[90.0, 62.5], [170.0, 62.5]]))
    # a holiday 3 spacings wide gets 3 rows, a spacing apart, each over its own cells
    gx, gy = np.meshgrid(np.arange(10) * 5.0 + 2.5, np.arange(18) * 5.0 + 2.5)
    rows = holiday_lines(np.column_stack([gx.ravel(), gy.ravel()]), 5.0, 0.0, 30.0)
    assert len(rows) == 3 and np.diff(rows[:, 0, 1]) == pytest.approx([30.0, 30.0])
    # along another heading the line is along it, and a one-cell hole still gets 15 m
    (short,) = holiday_lines(np.array([[50.0, 50.0]]), 5.0, np.pi / 2, 20.0, 0.0, 15.0)
    assert short == pytest.approx(np.array([[50.0, 42.5], [50.0, 57.5]]))


# ---------------------------------------------------------------- book: held, idle, given up
def test_a_busy_boat_s_cells_are_held_and_an_idle_boat_gets_the_rest_only():
    book = _book()
    book.allocate({1: (-30.0, 10.0), 2: (-30.0, 130.0)})
    hole_1 = _rect(20, 26, 2, 4)  # under a line of boat 1 (the southern rows)
    hole_2 = _rect(20, 26, 24, 26)  # under a line of boat 2
    _feed(book, _cells(0, 60, 0, 29, skip=hole_1 | hole_2))
    assert book.by_data
    owner = {lid: ln.vessel for lid, ln in book.book.items()}
    plan = book.allocate_infill({1: (310.0, 10.0, 0.0)}, busy={2})
    assert [a.vessel for a in plan] == [1]
    (lid,) = plan[0].line_ids
    (a, b) = book.infill[lid].xy_m
    assert a[1] == pytest.approx(b[1]) and 10.0 <= a[1] <= 20.0  # over hole 1 (y 10..20)
    # boat 2's lines, route and the cells they hold are untouched
    assert {k: v for k, v in owner.items() if v == 2} == {
        k: ln.vessel for k, ln in book.book.items() if ln.vessel == 2
    }
    assert book.lines_of(1)[-1] == lid and book.boats == {1, 2}
    # boat 2 done too: its hole is infilled, boat 1's (given) is not given again
    again = book.allocate_infill({2: (310.0, 130.0, 0.0)}, busy={1})
    (lid2,) = again[0].line_ids
    assert 120.0 <= book.infill[lid2].xy_m[0][1] <= 130.0
    assert book.infill_stats["rounds"] == 2 and book.infill_stats["lines"] == 2


def test_small_unreachable_and_tried_holidays_are_counted_not_sailed_for():
    # the area reaches the shore on the east: the water ends there, so its last few metres are
    # beyond a 10 m swath's half from where a line may run (the run-out inside the shore)
    area, water = AREA, box(-60.0, -60.0, 300.0, 204.0)
    book = _book(area, water, target=0.999, swath_m=10.0)
    lone = {(10, 20)}  # one cell: too small
    shore = _rect(58, 60, 10, 14)  # by the eastern shore: no sounder reaches it
    hole = _rect(30, 34, 5, 8)
    _feed(book, _cells(0, 60, 0, 29, skip=lone | shore | hole))
    lay = book.grid.layers()
    unreachable = int((lay.in_area & ~book.surveyable(lay)).sum())
    assert unreachable > 0 and {(58, 10), (59, 13)}.isdisjoint(
        {(lay.i0 + c, lay.j0 + r) for r, c in zip(*np.nonzero(book.surveyable(lay)))}
    )
    left = book.plan_infill(set())
    # the hole only: 15 m across at a 9 m spacing, two rows over it (y 25..40)
    assert left is not None and len(left) == 2
    assert all(25.0 < y < 40.0 for y in left.xy_m[:, 0, 1]) and left.xy_m[:, :, 0].min() < 150.0
    s = book.infill_stats
    assert s["too_small"] == 1 and s["too_small_cells"] == 1
    # the completion share counts the surveyable cells: the area's share is lower
    assert book.surveyable_coverage() > book.coverage()
    # infilled MAX_INFILL_TRIES times and still without compliant data: abandoned
    for k in range(MAX_INFILL_TRIES):
        assert book.allocate_infill({1: (-30.0, 30.0)}, busy=set()), k
    assert book.plan_infill(set()) is None
    assert book.infill_stats["abandoned_cells"] == len(hole)
    assert not book.complete  # the last round's lines are still being sailed
    assert book.allocate_infill({1: (-30.0, 30.0)}, busy=set()) == []  # boat 1 done: nothing
    # nothing a boat can reach is left, but the holidays are above the bound: settled, not complete
    assert book.settled and not book.complete
    assert book.completion().startswith("not complete: ") and "above the" in book.completion()
    # a record keeps the infill and what was given up
    back = from_record(to_record(book))
    assert back.infill_stats == book.infill_stats and sorted(back.infill) == sorted(book.infill)
    assert back.plan_infill(set()) is None and back.settled and not back.complete


def test_a_holiday_in_an_exclusion_zone_s_margin_is_unreachable_counted_and_not_sailed_for():
    # a zone the boats must keep out of (a hole in the water and in the area): the ring of cells
    # around it is within reach of a swath, but every line through it crosses the zone's margin
    zone = box(140.0, 60.0, 160.0, 80.0)
    book = _book(AREA.difference(zone), WATER.difference(zone), target=0.999)
    ring = _rect(26, 34, 10, 18) - _rect(28, 32, 12, 16)
    _feed(book, _cells(0, 60, 0, 29, skip=ring))
    lay = book.grid.layers()
    in_area = {(i, j) for i, j in ring if lay.in_area[j - lay.j0, i - lay.i0]}
    assert len(in_area) == 48 and book.surveyable_coverage() < 0.999
    assert book.plan_infill(set()) is None
    s = book.infill_stats
    assert s["unreachable"] == 1 and s["unreachable_cells"] == 48 and s["lines"] == 0
    # nothing a boat can reach is left: reported, not retried; the lines beside the zone cross
    # the ring (their cells reach it), so its 48 holidays (2.8 %) stand above the 0.1 % bound:
    # settled, and said to be not complete
    assert book.settled and not book.complete
    assert book.completion().endswith(
        "above the 0.1 % bound; nothing a boat can reach is left to sail"
    )
    assert book.remaining() is None and book.allocate({1: (-30.0, 10.0)}) == []


# ---------------------------------------------------------------- the desk's rules
class _Core:
    """What the desk asks of the GCS core: vessels with a fused state and a path."""

    def __init__(self, positions: dict[int, tuple[float, float]]) -> None:
        self.config = SimpleNamespace(origin=CoreConfig().origin, limits=VehicleLimits())
        self.vessels = {
            v: SimpleNamespace(
                name=f"boat {v}",
                fused=SimpleNamespace(x_m=x, y_m=y, heading_rad=0.0, vx_mps=0.0, vy_mps=0.0),
                path=None,
            )
            for v, (x, y) in positions.items()
        }
        self.assigned: list[int] = []
        self.held: list[int] = []

    def assign_path(self, vid, waypoints_xy_m, geofence=None):
        self.assigned.append(vid)
        self.vessels[vid].path = SimpleNamespace(
            finished=False, points=waypoints_xy_m, current_index=0
        )
        return []

    def start(self, vid):
        return []

    def set_mode(self, vid, mode):
        self.held.append(vid)
        return []


def _desk(n_boats=3):
    core = _Core({v: (-30.0, 10.0 + 50.0 * (v - 1)) for v in range(1, n_boats + 1)})
    desk = SurveyDesk(core, DeskConfig(reallocate_after_s=10.0, infill_settle_s=10.0))
    book = _book()
    desk.surveys["s1"] = book
    desk._reallocate(book, list(core.vessels), 0.0)
    return core, desk, book


def test_an_idle_boat_gets_infill_after_settling_and_the_busy_ones_keep_their_routes():
    core, desk, book = _desk(3)
    assert book.reallocations == 1 and sorted(core.assigned) == [1, 2, 3]
    hole = _rect(40, 50, 2, 5)  # 30 cells, 1.7 % of the area: under boat 1's line 001
    _feed(book, _cells(0, 60, 0, 29, skip=hole))
    assert not book.complete and book.book["001"].vessel == 1
    core.assigned.clear()
    core.vessels[1].path.finished = True  # boat 1 at the end of its route
    desk.tick(100.0)  # seen finished: settling (its last cells are on their way)
    assert core.assigned == []
    # cells it queued on board while the radio was busy still come in: not settled yet
    late = DepthReport(0, 5.0, 10.0, 0, _cells(0, 1, 0, 1))
    desk.on_action(Soundings(1, late, 104.0, 0.2), 105.0)
    desk.tick(111.0)
    assert core.assigned == []
    desk.tick(116.0)
    assert core.assigned == [1]  # infill for boat 1 only
    assert book.reallocations == 1 and book.infill_stats["rounds"] == 1
    # boats 2 and 3 finish too: nothing left nobody holds, so they hold station, once
    for v in (2, 3):
        core.vessels[v].path.finished = True
    desk.tick(120.0)
    desk.tick(131.0)
    desk.tick(142.0)
    assert core.assigned == [1] and sorted(core.held) == [2, 3]
    assert book.boats == {1, 2, 3}  # still the survey's: asked again when boat 1 frees its cells


def test_a_loss_reallocates_but_not_while_as_many_are_lost_as_heard_and_back_waits():
    core, desk, book = _desk(3)
    _feed(book, _cells(0, 30, 0, 29))
    core.assigned.clear()
    desk.on_action(Alive(2, False), 100.0)
    desk.on_action(Alive(3, False), 100.0)
    desk.tick(120.0)  # two of three lost for 20 s: the radio, not the boats
    assert core.assigned == [] and desk.stats["radio_waits"] == 1
    desk.on_action(Alive(3, True), 121.0)
    desk.on_action(Alive(1, False), 124.0)  # a lossy link's flicker: two lost, one for long
    desk.tick(125.0)  # one of three lost for 25 s: its lines go to the others
    desk.on_action(Alive(1, True), 126.0)
    assert sorted(core.assigned) == [1, 3] and book.reallocations == 2
    assert 2 not in book.boats
    core.assigned.clear()
    desk.on_action(Alive(2, True), 130.0)
    desk.on_action(Alive(2, False), 135.0)  # a flicker
    desk.on_action(Alive(2, True), 140.0)
    desk.tick(150.0)  # heard for 10 s only
    assert core.assigned == []
    desk.tick(161.0)  # heard for 21 s: back, a share for it
    assert 2 in core.assigned and book.reallocations == 3


def test_neighbouring_holidays_in_one_band_make_one_line_and_bands_are_whole_rows():
    book = _book()
    a = _rect(10, 20, 12, 14)  # x 50..100, y 60..70
    b = _rect(22, 32, 13, 15)  # x 110..160, y 65..75: 10 m along, 5 m across from the first
    far = _rect(44, 50, 12, 14)  # x 220..250, the same band, 60 m on
    _feed(book, _cells(0, 60, 0, 29, skip=a | b | far))
    left = book.plan_infill(set())
    assert left is not None and len(left) == 2
    (x0, y0), (x1, y1) = left.xy_m[np.argmin(left.xy_m[:, 0, 0])]
    assert x0 == pytest.approx(40.0) and x1 == pytest.approx(170.0)  # over both, 10 m beyond
    assert 65.0 < y0 < 70.0 and y1 == pytest.approx(y0)  # between the two, by their lengths
    # one band, one row of the planner's boustrophedon: sailed along, no U-turn between them
    assert left.row[0] == left.row[1] and float(left.row[0]).is_integer()
    assert book.allocate_infill({1: (-30.0, 60.0, 0.0)}, busy=set())


def test_a_survey_on_boats_without_a_position_names_them_in_agreed_words():
    from gcs.errors import CommandError

    desk = SurveyDesk(_Core({1: (-30.0, 10.0)}), DeskConfig())
    with pytest.raises(CommandError, match=r"^survey: vessel 7 has no position yet$"):
        desk.command({"action": "start", "id": "s2", "vessels": [1, 7]}, 0.0)
    with pytest.raises(CommandError, match=r"^survey: vessels 7, 9 have no position yet$"):
        desk.command({"action": "start", "id": "s2", "vessels": [9, 1, 7]}, 0.0)
