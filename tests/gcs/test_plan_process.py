"""The desk's plans in a process of their own (gcs.service.plans): the same plan as inline.

A real :class:`~gcs.survey.plan_job.PlanJob` (lines over a 200 m x 100 m box, three boats west
of it) goes to the child and comes back through ``poll`` as the plan the loop would have made
(the same boats, lines and durations); a job the planner refuses comes back as a SurveyError;
a child killed mid-flight leaves that job and the next to the loop (``plans_inline``); close
ends the child. The child is a real process: each test closes it.
"""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import box

from gcs.errors import SurveyError
from gcs.service.plans import PlanProcess
from gcs.survey.plan_job import PlanJob, start_fleet
from planner.limits import VehicleLimits
from planner.survey_area import plan_lines
from tests.procs import wait_until


def _job(survey_id: str = "s1", boats: int = 3) -> PlanJob:
    area, sea = box(50.0, -10.0, 250.0, 90.0), box(0.0, -40.0, 300.0, 120.0)
    lines = plan_lines(area, 30.0, water=sea)
    poses = {v: (20.0, 30.0 * v - 30.0, 0.0) for v in range(1, boats + 1)}
    fleet = start_fleet(poses, sea, VehicleLimits())
    return PlanJob(survey_id, "allocate", 0, lines, fleet, sea, poses)


class _Desk:
    def __init__(self) -> None:
        self.back: list[tuple[PlanJob, object, SurveyError | None]] = []
        self.runner = None

    def plan_done(self, job, plan, error, now_s):
        self.back.append((job, plan, error))
        return [f"booked {job.survey_id}"]


@pytest.fixture
def planner():
    desk = _Desk()
    plans = PlanProcess(desk, lambda: 0.0)
    assert desk.runner == plans.submit  # the desk hands its jobs over
    yield desk, plans
    plans.close()


def _routes(plan) -> list[tuple[int, tuple[tuple[int, bool], ...], float]]:
    return [
        (bp.vessel, tuple((v.line, v.forward) for v in bp.visits), round(float(bp.t_end_s[-1]), 6))
        for bp in plan.boats
        if bp.visits
    ]


def test_a_plan_made_in_the_child_is_the_plan_made_inline(planner) -> None:
    desk, plans = planner
    job = _job()
    plans.submit(job)
    assert plans.poll(0.0) in ([], ["booked s1"])  # never waits for the child
    actions = wait_until(lambda: plans.poll(1.0), "the plan back from the child", timeout_s=60)
    assert actions == ["booked s1"] and plans.stats["plans_back"] == 1
    ((got_job, plan, error),) = desk.back
    assert got_job is job and error is None  # the desk gets its own job back, not a copy
    inline = job.run()
    assert _routes(plan) == _routes(inline) and len(_routes(plan)) >= 2
    assert np.isclose(plan.lower_bound_s, inline.lower_bound_s)
    assert plans.stats["plans_inline"] == 0 and plans.stats["job_bytes"] > 1000


def test_jobs_asked_together_are_planned_one_after_another_in_order(planner) -> None:
    desk, plans = planner
    jobs = [_job("a"), _job("b", 2)]
    for j in jobs:
        plans.submit(j)
    assert plans.stats["plans_out"] == 1  # the second waits here: one job at the child
    wait_until(lambda: plans.poll(1.0) and len(desk.back) == 2, "both plans", timeout_s=60)
    assert [j.survey_id for j, _, _ in desk.back] == ["a", "b"]
    assert [len(_routes(p)) for _, p, _ in desk.back] == [len(_routes(j.run())) for j in jobs]


def test_a_refused_plan_comes_back_as_a_survey_error(planner) -> None:
    desk, plans = planner
    job = _job()
    bad = PlanJob("bad", "allocate", 0, job.lines, (), job.sea, {})  # no boats to plan for
    with pytest.raises(SurveyError) as inline:
        bad.run()
    plans.submit(bad)
    wait_until(lambda: plans.poll(1.0), "the refusal back from the child", timeout_s=60)
    ((_, plan, error),) = desk.back
    assert plan is None and isinstance(error, SurveyError) and str(error) == str(inline.value)


def test_a_child_gone_leaves_the_plans_to_the_loop(planner) -> None:
    desk, plans = planner
    plans.start()
    plans._proc.kill()  # the planner process dies (OOM killer, a signal)
    plans._proc.wait()
    first = _job("a")
    plans.submit(first)  # its write fails, or its read finds the end of the pipe
    wait_until(lambda: plans.poll(1.0), "the plan made inline", timeout_s=60)
    plans.submit(_job("b", 2))  # no child any more: inline at once, handed over at the next poll
    assert plans.poll(2.0) == ["booked b"]
    assert plans.stats["plans_inline"] == 2 and [j.survey_id for j, _, _ in desk.back] == ["a", "b"]
    assert all(e is None and p is not None for _, p, e in desk.back)


def test_close_ends_a_child_at_once_even_while_it_imports() -> None:
    plans = PlanProcess(None, lambda: 0.0, eager=True)  # started now: still importing
    proc = plans._proc
    assert proc is not None and proc.poll() is None
    plans.close()
    assert proc.poll() is not None and plans._proc is None  # reaped: no process left behind
    plans.close()  # idempotent
