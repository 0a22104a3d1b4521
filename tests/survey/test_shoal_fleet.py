"""A SITL boat on the simulated clock whose survey line crosses a shoal the grid learns of while
it sails: the keel watch holds it once for the water ahead, the desk replans its work round the
shoal (DeskConfig.keel_replan), and it sails round it, the piece beyond too, never held again."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from dialect.soundings import CellSummary
from gcs.core import CoreConfig, GcsCore
from gcs.sitl.harness import Harness
from gcs.survey import DeskConfig, LiveGrid, SurveyDesk
from gcs.survey.shoals import clearance_m
from simulator.fleet import SimFleet
from simulator.radio import RadioChannel, RadioParams
from tests._areas import ORIGIN, box_area_file

CELL_M = 5.0


@pytest.mark.e2e
def test_a_boat_held_ahead_of_a_shoal_is_replanned_round_it_and_sails_on(tmp_path) -> None:
    core = GcsCore(CoreConfig(origin=ORIGIN))
    x0 = np.zeros((1, 5))
    x0[0, 0], x0[0, 1] = 20.0, 0.0
    sim = SimFleet(1, ORIGIN, seed=5, x0=x0)
    h = Harness(core, sim, RadioChannel(RadioParams(loss_p=0.02), seed=5), keep_states=False)
    desk = SurveyDesk(core, DeskConfig(policy="auto", update_period_s=2.0, min_depth_m=2.0))
    core.verb_handlers["survey"] = desk.command
    h.on_action = lambda a, t: desk.on_action(a, t)
    h.run(15.0)
    area = box_area_file(tmp_path, 50.0, -10.0, 250.0, 98.0)
    core.command(
        {"verb": "survey", "id": "k1", "area": str(area), "vessels": [1], "swath_m": 40.0},
        h.t_s,
    )
    book = desk.surveys["k1"]
    first = book.lines_of(1)[0]
    a, b = book.book[first].xy_m
    # under way along its first line, 20 m into it
    while h.t_s < 200.0:
        h.run(1.0)
        desk.tick(h.t_s)
        if 1 not in book.position:
            continue
        p = np.asarray(book.position[1])
        near = min(np.hypot(*(p - a)), np.hypot(*(p - b)))
        if book.book[first].state == "running" and near > 20.0:
            break
    start, end = (a, b) if np.hypot(*(p - a)) < np.hypot(*(p - b)) else (b, a)
    u = (end - start) / np.hypot(*(end - start))
    centre = p + 70.0 * u  # the shoal: 1.2 m over 10 m cells round a point 70 m ahead on it
    grid = LiveGrid(CELL_M, "2", book.area)  # order 2: the tracks still decide coverage
    cells = []
    for i in range(int(centre[0] // CELL_M) - 8, int(centre[0] // CELL_M) + 9):
        for j in range(int(centre[1] // CELL_M) - 8, int(centre[1] // CELL_M) + 9):
            c = (np.array([i, j]) + 0.5) * CELL_M
            d = 1.2 if np.hypot(*(c - centre)) <= 8.0 else 10.0
            cells.append(CellSummary(i, j, d + 0.05, 0.02, 30, d, d + 0.1))
    grid.add(cells, 0.1, CELL_M)
    book.grid = grid  # what another boat's swath, or an older survey, would have put there
    squares = book.shoals().squares()
    assert 6 <= len(book.shoals().i) <= 13  # the cells whose centre is within 8 m
    t_end = h.t_s + 600.0
    while h.t_s < t_end and not book.complete:
        h.run(2.0)
        desk.tick(h.t_s)
    track = np.asarray(book.tracks[1])
    least = float(shapely.distance(squares, shapely.points(track)).min())
    print("shoal fleet:", h.t_s, desk.stats, desk.keel.counts, least, book.counts())
    assert desk.keel.counts == {"nadir": 0, "ahead": 1}  # held once, then never again
    assert desk.stats["keel_replans"] == 1
    assert book.complete, book.counts()
    # it sailed round: the fused track keeps most of the planned clearance from the shoal
    assert least >= clearance_m(CELL_M) - 2.0, least
    # and the piece beyond the shoal was sailed: the track passes the line's far end
    assert float(np.hypot(*(track - end).T).min()) < 5.0
