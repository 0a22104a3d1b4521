"""A fleet survey through the GCS core, SITL boats and the radio model on one simulated clock:
three boats share it, one falls silent part-way, the others finish its lines, nothing done is
sailed again, and the area ends covered."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.core import CoreConfig, GcsCore
from gcs.sitl.harness import Harness
from gcs.survey import DeskConfig, SurveyDesk
from planner.survey_cover import cross_track_stats
from simulator.fleet import SimFleet
from simulator.radio import RadioChannel, RadioParams
from tests._areas import ORIGIN, box_area_file


@pytest.fixture
def fleet(tmp_path):
    core = GcsCore(CoreConfig(origin=ORIGIN))
    x0 = np.zeros((3, 5))
    x0[:, 0], x0[:, 1] = 20.0, [0.0, 45.0, 90.0]  # west of the area, spread across it
    sim = SimFleet(3, ORIGIN, seed=3, x0=x0)
    h = Harness(core, sim, RadioChannel(RadioParams(loss_p=0.02), seed=3), keep_states=False)
    desk = SurveyDesk(core, DeskConfig(policy="auto", update_period_s=2.0))
    core.verb_handlers["survey"] = desk.command
    h.on_action = lambda a, t: desk.on_action(a, t)
    return core, h, desk, box_area_file(tmp_path, 50.0, -10.0, 250.0, 98.0)


def _run(h, desk, seconds, step=2.0):
    t_end = h.t_s + seconds
    while h.t_s < t_end:
        h.run(step)
        desk.tick(h.t_s)


@pytest.mark.e2e
def test_a_muted_boat_s_lines_go_to_the_others_and_the_survey_completes(fleet):
    core, h, desk, area = fleet
    h.run(15.0)  # the boats are found and fused
    reply, _ = core.command(
        {
            "verb": "survey",
            "id": "s1",
            "area": str(area),
            "vessels": [1, 2, 3],
            "swath_m": 40.0,
            "overlap": 0.1,
        },
        h.t_s,
    )
    book = desk.surveys["s1"]
    first = {v: list(ids) for v, ids in reply["lines"].items()}
    assert sorted(lid for ids in first.values() for lid in ids) == sorted(
        book.lines.ids
    )  # all, once
    assert len(first[3]) >= 1
    _run(h, desk, 50.0)
    done_before = {lid for lid, ln in book.book.items() if ln.state == "done"}
    h.muted_boats.add(3)  # boat 3 falls silent part-way through its share
    _run(h, desk, 20.0)
    assert 3 in desk.lost and book.reallocations >= 2
    assert 3 not in book.boats
    for lid in first[3]:
        ln = book.book[lid]
        assert ln.state == "done" or ln.vessel in (1, 2), (lid, ln.state, ln.vessel)
    _run(h, desk, 300.0)
    assert book.complete, book.counts()
    assert book.coverage() >= 0.99
    assert done_before <= {lid for lid, ln in book.book.items() if ln.state == "done"}
    # nothing sailed twice: all the boats' track inside each line's cell (1 m steps) adds up to
    # about the line's length once
    for lid, ln in book.book.items():
        along = sum(
            cross_track_stats(ln.xy_m, np.asarray(t), 0.5 * book.lines.spacing_m)["n"]
            for t in book.tracks.values()
        )
        length = float(np.hypot(*(ln.xy_m[1] - ln.xy_m[0])))
        assert along <= 1.1 * length, (lid, along, length)


@pytest.mark.e2e
def test_a_survey_by_data_finishes_calmly_with_infill_for_idle_boats_only(tmp_path):
    """SITL multibeams over the Limfjord seabed, 5 % loss, lines spaced for the sonar at the
    chart's shallow depth: one allocation, infill for boats that finished, and the surveyable
    cells compliant to the target; one boat muted part-way."""
    from gcs.core.linkplan import SURVEY_DEPTH_BYTES_PER_S
    from simulator.seabed import limfjord_seabed
    from simulator.sonar import SonarSpec

    core = GcsCore(CoreConfig(origin=ORIGIN, depth_bytes_per_s=SURVEY_DEPTH_BYTES_PER_S))
    x0 = np.zeros((3, 5))
    x0[:, 0], x0[:, 1] = 20.0, [0.0, 40.0, 80.0]
    sim = SimFleet(3, ORIGIN, seed=4, x0=x0, seabed=limfjord_seabed(ORIGIN), sonar=SonarSpec())
    h = Harness(core, sim, RadioChannel(RadioParams(loss_p=0.05), seed=4), keep_states=False)
    desk = SurveyDesk(core, DeskConfig(policy="auto", update_period_s=2.0))
    core.verb_handlers["survey"] = desk.command
    h.on_action = lambda a, t: desk.on_action(a, t)
    h.run(15.0)
    area = box_area_file(tmp_path, 50.0, -10.0, 210.0, 90.0)
    core.command(
        {
            "verb": "survey",
            "id": "d1",
            "area": str(area),
            "vessels": [1, 2, 3],
            "depth_m": 7.0,  # the chart's 5 % shallow quantile here is 7.5 m
            "overlap": 0.2,
        },
        h.t_s,
    )
    book = desk.surveys["d1"]
    assert 20.0 < book.lines.swath_m < 25.0
    t_end = h.t_s + 900.0
    muted_at = None
    while h.t_s < t_end and not book.complete:
        h.run(2.0)
        desk.tick(h.t_s)
        if muted_at is None and book.coverage() >= 0.4:
            muted_at = h.t_s
            h.muted_boats.add(3)  # boat 3 falls silent part-way through its share
    print("by data:", h.t_s, muted_at, desk.stats, s := book.infill_stats, book.coverage())
    assert muted_at is not None and book.complete and book.by_data, book.counts()
    assert book.surveyable_coverage() >= 0.99
    # the first plan and the loss: no other reallocation, whatever the link's flicker
    assert book.reallocations == 2 and 3 not in book.boats
    # infill: a few rounds, every line over a holiday nobody held, nothing given up
    assert 1 <= s["rounds"] <= 4 and s["lines"] == len(book.infill) <= 12, s
    assert s["abandoned_cells"] == 0 and s["unreachable_cells"] == 0
    assert h.t_s - muted_at < 600.0
