"""The desk's plans off the loop (gcs.survey.plan_job), sans-IO on one simulated clock.

The desk on a GCS core, SITL boats and the radio model (:class:`gcs.sitl.harness.Harness`),
with a runner that keeps the jobs instead of running them: the test is the worker, so each
step is deterministic. A start hands its plan over and returns nothing; the survey says
``planning`` and refuses a second plan; the plan booked is the one the job made, and every line
is given once; a plan that comes back stale is asked again, one that comes back after a stop is
dropped; the books get the desk's ``min_depth_m`` at start and restore, not at the first tick.
"""

from __future__ import annotations

import numpy as np
import pytest

from gcs.core import CommandError, CoreConfig, GcsCore
from gcs.sitl.harness import Harness
from gcs.survey import DeskConfig, SurveyDesk
from gcs.survey.desk import STALE_TRIES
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
    desk = SurveyDesk(core, DeskConfig(policy="manual", update_period_s=2.0, min_depth_m=1.5))
    core.verb_handlers["survey"] = desk.command
    h.on_action = lambda a, t: desk.on_action(a, t)
    jobs: list = []
    desk.runner = jobs.append  # the test is the worker
    h.run(15.0)  # the boats are found and fused
    return core, h, desk, jobs, box_area_file(tmp_path, 50.0, -10.0, 250.0, 98.0)


def test_a_plan_off_the_loop_is_booked_when_it_comes_back_and_not_when_stale(fleet):
    core, h, desk, jobs, area = fleet
    start = {"verb": "survey", "id": "s1", "area": str(area), "vessels": [1, 2, 3], "swath_m": 40.0}
    reply, actions = core.command(start, h.t_s)
    book = desk.surveys["s1"]
    assert actions == [] and len(jobs) == 1 and reply["planning"] is True
    assert book.min_depth_m == 1.5  # at construction: the first plan keeps clear of shoals
    assert sorted(jobs[0].boats) == [1, 2, 3] and len(jobs[0].lines.ids) == len(book.lines.ids)
    for again in ({"action": "reallocate"}, {"action": "infill"}):
        with pytest.raises(CommandError, match="planning"):
            core.command({"verb": "survey", "id": "s1", **again}, h.t_s)
    plan = jobs[0].run()
    acts = desk.plan_done(jobs[0], plan, None, h.t_s)
    status = desk.status(book)
    assert status["planning"] is False and book.reallocations == 1
    given = sorted(lid for ids in status["lines"].values() for lid in ids)
    assert given == sorted(book.lines.ids)  # every line, once
    assert len(acts) >= 3 and all(core.vessels[v].path is not None for v in (1, 2, 3))
    for bp in plan.boats:  # the routes given are the job's
        if bp.path is not None:
            np.testing.assert_allclose(
                core.vessels[bp.vessel].path.points[-1][:2], bp.path.waypoints_xy_m[-1], atol=0.5
            )
    # stale: the book changed while the plan was made -> asked again, booked the second time
    _, acts = core.command({"verb": "survey", "id": "s1", "action": "reallocate"}, h.t_s)
    assert acts == [] and len(jobs) == 2
    book.generation += 1  # (as lines done meanwhile would)
    assert desk.plan_done(jobs[1], jobs[1].run(), None, h.t_s) == []
    assert len(jobs) == 3 and desk.stats["stale_plans"] == 1 and book.reallocations == 1
    assert jobs[2].generation == book.generation and desk.status(book)["planning"] is True
    assert desk.plan_done(jobs[2], jobs[2].run(), None, h.t_s) != []
    assert book.reallocations == 2
    # stale STALE_TRIES times: then planned on the loop
    core.command({"verb": "survey", "id": "s1", "action": "reallocate"}, h.t_s)
    for _ in range(STALE_TRIES):
        book.generation += 1
        desk.plan_done(jobs[-1], None, None, h.t_s)
    assert len(jobs) == 3 + STALE_TRIES and desk.stats["stale_plans"] == 1 + STALE_TRIES
    assert book.reallocations == 3 and desk.status(book)["planning"] is False
    # a stop drops the plan on its way
    core.command({"verb": "survey", "id": "s1", "action": "reallocate"}, h.t_s)
    pending = jobs[-1]
    core.command({"verb": "survey", "id": "s1", "action": "stop"}, h.t_s)
    assert desk.plan_done(pending, pending.run(), None, h.t_s) == []
    assert book.reallocations == 3 and book.boats == set()


def test_a_restored_book_plans_round_the_shoals_at_once(fleet):
    core, h, desk, _jobs, area = fleet
    core.command(
        {"verb": "survey", "id": "s1", "area": str(area), "vessels": [1, 2], "swath_m": 40.0},
        h.t_s,
    )
    book = desk.surveys["s1"]
    book.min_depth_m = None
    other = SurveyDesk(core, DeskConfig(min_depth_m=2.5))
    other.restore([book])
    assert book.min_depth_m == 2.5
