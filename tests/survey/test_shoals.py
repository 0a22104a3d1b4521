"""Routes avoid known-shallow cells (gcs.survey.shoals through the book): a synthetic grid with a
shoal across a line; the re-planned routes keep the clearance at every 2 m, the piece beyond the
shoal is planned, work no boat can reach is noticed, and a boat held ahead is replanned round it."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from shapely.geometry import box

from dialect.soundings import CellSummary
from gcs.survey.book import SurveyBook
from gcs.survey.grid import LiveGrid
from gcs.survey.keel import KeelWatch
from gcs.survey.shoals import DEPTH_MARGIN_M, clearance_m, cut_segment, find_shoals
from planner.path import plan_path
from planner.survey_area import plan_lines, run_out_m

CELL_M = 5.0
AREA = box(0.0, 0.0, 400.0, 144.0)
WATER = AREA.buffer(30.0)
MIN_DEPTH_M = 2.0


def _grid(shallow) -> LiveGrid:
    """10 m of water over the area's cells (order 2: the tracks decide coverage, the grid only
    knows the depths), ``shallow(x, y)`` cells at 1.2 m."""
    grid = LiveGrid(CELL_M, "2", AREA)
    cells = []
    for i in range(-6, 86):
        for j in range(-6, 35):
            x, y = (i + 0.5) * CELL_M, (j + 0.5) * CELL_M
            d = 1.2 if shallow(x, y) else 10.0
            cells.append(CellSummary(i, j, d + 0.05, 0.02, 30, d, d + 0.1))
    grid.add(cells, 0.1, CELL_M)
    return grid


def _book(grid: LiveGrid | None, min_depth_m: float | None = MIN_DEPTH_M) -> SurveyBook:
    book = SurveyBook(
        "s1",
        AREA,
        WATER,
        plan_lines(AREA, 40.0, 0.1, water=WATER),
        order="2",
        min_depth_m=min_depth_m,
    )
    book.grid = grid
    return book


def _mid_line(book: SurveyBook) -> tuple[str, np.ndarray]:
    k = int(np.argsort(book.lines.xy_m[:, 0, 1])[len(book.lines) // 2])
    return book.lines.ids[k], book.lines.xy_m[k]


def _disc(cx: float, cy: float, r: float):
    return lambda x, y: np.hypot(x - cx, y - cy) <= r


def _sampled(wps: np.ndarray, book: SurveyBook) -> np.ndarray:
    """The route as a boat sails it (the planner's path), a point every 2 m or closer."""
    path = plan_path(np.asarray(wps, float), book.limits, spacing_m=2.0)
    xy = np.column_stack([path.x_m, path.y_m])
    assert float(np.hypot(*np.diff(xy, axis=0).T).max()) <= 2.0 + 1e-6
    return xy


def _least_clearance_m(xy: np.ndarray, book: SurveyBook) -> float:
    squares = book.shoals().squares()
    return float(shapely.distance(squares, shapely.points(xy)).min())


def test_a_shoal_across_a_line_cuts_it_and_every_route_keeps_the_clearance() -> None:
    probe = _book(None)
    lid, (a, _) = _mid_line(probe)
    y = float(a[1])
    grid = _grid(_disc(200.0, y, 12.0))  # a shoal of 1.2 m on the middle line, x 188-212 m
    book = _book(grid)
    sh = book.shoals()
    assert sh.limit_m == MIN_DEPTH_M + DEPTH_MARGIN_M and len(sh.i) == 16
    assert clearance_m(CELL_M) == pytest.approx(0.5 * np.sqrt(2) * CELL_M + 2.0 - 0.05)
    plan = book.allocate({1: (-20.0, 10.0), 2: (-20.0, 130.0)})
    ids = [i for p in plan for i in p.line_ids]
    # the middle line is cut in two, each piece planned (the piece beyond the shoal too)
    assert f"{lid}/1" in ids and f"{lid}/2" in ids and lid not in ids
    pieces = book.remaining()
    assert pieces is not None
    k1, k2 = pieces.ids.index(f"{lid}/1"), pieces.ids.index(f"{lid}/2")
    ends = sorted([pieces.xy_m[k1, :, 0].max(), pieces.xy_m[k2, :, 0].min()])
    run_out = run_out_m(book.limits)
    # the piece ends keep the run-out and the zone (land + 2.5 m) from the shoal's land
    gap_m = ends[1] - ends[0]
    assert 2 * (12.0 + run_out) < gap_m < 2 * (15.0 + 2 * 0.5 * np.sqrt(2) * CELL_M + run_out)
    least = min(_least_clearance_m(_sampled(p.waypoints_xy_m, book), book) for p in plan)
    assert least >= clearance_m(CELL_M), least
    assert book.guard.stats["lines_cut"] == 1 and book.guard.take_notices() == []
    # without a limit the same survey's route goes straight over the shoal
    blind = _book(grid, min_depth_m=None)
    plan0 = blind.allocate({1: (-20.0, 10.0), 2: (-20.0, 130.0)})
    assert min(_least_clearance_m(_sampled(p.waypoints_xy_m, book), book) for p in plan0) == 0.0


def test_a_bar_across_the_water_leaves_what_is_beyond_it_noticed_not_dropped() -> None:
    grid = _grid(lambda x, y: (x > 250.0) & (x < 262.0))  # shoal from shore to shore
    book = _book(grid)
    plan = book.allocate({1: (-20.0, 10.0), 2: (-20.0, 130.0)})
    ids = [i for p in plan for i in p.line_ids]
    notices = book.guard.take_notices()
    n = len(book.lines)
    assert len(ids) == n and all(i.endswith("/1") for i in ids)  # the west pieces only
    assert len(notices) == n and {x.what for x in notices} == {"unreachable"}
    for x in notices:  # named where: the east pieces, beyond the bar, and how long they are
        assert x.xy_m[0] > 262.0 and 80.0 < x.length_m < 140.0 and x.depth_m == 1.2
        assert f"line {x.line_id}" in x.text() and "no boat can reach" in x.text()
    assert book.guard.stats["unreachable"] == n
    assert book.guard.take_notices() == []  # each once
    for p in plan:
        assert _least_clearance_m(_sampled(p.waypoints_xy_m, book), book) >= clearance_m(CELL_M)


def test_a_boat_held_ahead_of_a_shoal_is_replanned_round_it() -> None:
    probe = _book(None)
    lid, (a, b) = _mid_line(probe)
    y = float(a[1])
    book = _book(None)  # the first plan: no shoal known yet
    plan = book.allocate({1: (-20.0, 10.0), 2: (-20.0, 130.0)})
    owner = next(p for p in plan if lid in p.line_ids)
    other = next(p for p in plan if p is not owner)
    theirs = {i: book.book[i].vessel for i in other.line_ids}
    # the shoal appears on the grid (another boat's swath, an older survey): the owner, on its
    # line 30 m before it, is held by the keel watch for what is on its path ahead
    book.grid = _grid(_disc(200.0, y, 12.0))
    wps = owner.waypoints_xy_m
    fwd = np.argmin(np.hypot(*(wps - a).T)) < np.argmin(np.hypot(*(wps - b).T))
    u = (b - a) / np.hypot(*(b - a)) * (1 if fwd else -1)
    here = np.array([200.0, y]) - (12.0 + 30.0) * u
    k = int(np.argmin(np.hypot(*(wps - (b if fwd else a)).T)))  # the line's far end, ahead
    watch = KeelWatch({owner.vessel: MIN_DEPTH_M})
    alert = watch.ahead(
        owner.vessel,
        (float(here[0]), float(here[1])),
        2.0,
        wps[k:],
        book.grid.shallowest_at,
        CELL_M,
    )
    assert alert is not None and alert.what == "ahead" and alert.depth_m == 1.2
    heading = float(np.arctan2(u[1], u[0]))
    (re,) = book.replan(owner.vessel, (float(here[0]), float(here[1]), heading))
    assert re.vessel == owner.vessel
    assert f"{lid}/1" in re.line_ids and f"{lid}/2" in re.line_ids  # on past the shoal, round it
    # it carries on along the piece it is on first (the one its way, before the shoal)
    assert re.line_ids[0] == (f"{lid}/1" if fwd else f"{lid}/2")
    xy = _sampled(re.waypoints_xy_m, book)
    assert _least_clearance_m(xy, book) >= clearance_m(CELL_M)
    assert float(np.hypot(*(xy[0] - here))) < 1.0  # from where it was held
    # the new route crosses no cell the keel watch would hold for (none under min_depth_m)
    i, j = np.floor(xy / CELL_M).astype(np.int64).T
    d = book.grid.shallowest_at(i, j)
    assert not (np.isfinite(d) & (d < MIN_DEPTH_M + DEPTH_MARGIN_M)).any()
    # the other boat's lines are not touched
    assert {i: book.book[i].vessel for i in other.line_ids} == theirs


def test_cut_segment_keeps_the_run_outs_clear_and_is_idempotent() -> None:
    zone = box(95.0, -5.0, 105.0, 5.0)
    pieces = cut_segment(np.array([0.0, 0.0]), np.array([300.0, 0.0]), zone, 10.0)
    assert [(round(p[0][0], 2), round(p[1][0], 2)) for p in pieces] == [(0.0, 85.0), (115.0, 300.0)]
    for p0, p1 in pieces:
        again = cut_segment(p0, p1, zone, 10.0)
        assert len(again) == 1 and np.allclose(np.stack(again[0]), np.stack([p0, p1]))
    # a line ending 4 m short of the zone is shortened so that its run-out stays clear
    ((p0, p1),) = cut_segment(np.array([0.0, 0.0]), np.array([91.0, 0.0]), zone, 10.0)
    assert p1[0] == pytest.approx(85.0, abs=0.01)
    # a flier is not believed: a flagged cell is no shoal
    grid = LiveGrid(CELL_M, "2", AREA)
    grid.add([CellSummary(5, 5, 10.0, 0.02, 30, 9.9, 10.1)], 0.1, CELL_M)
    assert find_shoals(grid, MIN_DEPTH_M).empty
