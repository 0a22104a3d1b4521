"""Each vessel's own under-keel limit (``[[survey.keel]]``, DeskConfig.vessel_min_depth_m): a boat
of deeper draft is held in water the others may sail, and the survey's routes keep clear of the
shoals for the deepest keel among its boats (any line may go to any of them)."""

from __future__ import annotations

import numpy as np
import pytest

from dialect.soundings import DepthReport
from gcs.config import ConfigError, config_from_dict
from gcs.core import CoreConfig, GcsCore
from gcs.core.model import Notice, Soundings
from gcs.errors import SurveyError
from gcs.sitl.harness import Harness
from gcs.survey import DeskConfig, SurveyDesk
from simulator.fleet import SimFleet
from simulator.radio import RadioChannel, RadioParams
from tests._areas import ORIGIN, box_area_file

DEEP = 3  # the boat of deeper draft


def test_the_config_gives_a_vessel_its_own_limit_and_names_what_is_wrong() -> None:
    doc = {"survey": {"min_depth_m": 2.0, "keel": [{"vessel": DEEP, "min_depth_m": 3.5}]}}
    cfg = config_from_dict(doc, "gcs.toml")
    assert [(k.vessel, k.min_depth_m) for k in cfg.survey.keel] == [(DEEP, 3.5)]
    for keel, where in (
        (
            [{"vessel": 3, "min_depth_m": 3.5}, {"vessel": 3, "min_depth_m": 4}],
            "survey.keel[1].vessel = 3: that vessel has a limit already",
        ),
        ([{"vessel": 3, "min_depth_m": 0.0}], "survey.keel[0].min_depth_m = 0.0"),
        ([{"vessel": 3, "min_depth_m": 3.0, "draft": 1}], "survey.keel[0]: unknown key 'draft'"),
        ([{"vessel": 0, "min_depth_m": 3.0}], "survey.keel[0].vessel"),
        ([{"min_depth_m": 3.0}], "survey.keel[0].vessel"),
    ):
        with pytest.raises(ConfigError) as info:
            config_from_dict({"survey": {"keel": keel}}, "gcs.toml")
        assert where in str(info.value), str(info.value)


def test_the_desk_config_answers_each_vessel_and_the_routes_the_deepest() -> None:
    c = DeskConfig(min_depth_m=2.0, vessel_min_depth_m=((DEEP, 3.5),))
    assert c.min_depth_for(1) == 2.0 and c.min_depth_for(DEEP) == 3.5
    assert c.plan_min_depth_m([1, 2]) == 2.0 and c.plan_min_depth_m([1, DEEP]) == 3.5
    only = DeskConfig(vessel_min_depth_m=((DEEP, 3.5),))  # no fleet limit: the others unwatched
    assert only.min_depth_for(1) is None and only.plan_min_depth_m([1, 2]) is None
    assert only.plan_min_depth_m([2, DEEP]) == 3.5
    assert c.plan_min_depth_m([]) == 3.5  # no boats yet (restored before its plan): the deepest
    with pytest.raises(SurveyError, match="vessel 3 given twice"):
        DeskConfig(vessel_min_depth_m=((3, 3.0), (3, 4.0)))
    with pytest.raises(SurveyError, match="vessel 3 min_depth_m = nan"):
        DeskConfig(vessel_min_depth_m=((3, float("nan")),))


def test_a_nadir_deep_enough_for_one_boat_holds_the_deeper_one_only(tmp_path) -> None:
    core = GcsCore(CoreConfig(origin=ORIGIN))
    x0 = np.zeros((3, 5))
    x0[:, 0], x0[:, 1] = 20.0, [0.0, 45.0, 90.0]
    sim = SimFleet(3, ORIGIN, seed=3, x0=x0)
    h = Harness(core, sim, RadioChannel(RadioParams(loss_p=0.02), seed=3), keep_states=False)
    desk = SurveyDesk(
        core,
        DeskConfig(policy="manual", min_depth_m=2.0, vessel_min_depth_m=((DEEP, 3.0),)),
    )
    core.verb_handlers["survey"] = desk.command
    h.on_action = lambda a, t: desk.on_action(a, t)
    h.run(15.0)  # found and fused
    area = box_area_file(tmp_path, 50.0, -10.0, 250.0, 98.0)
    core.command(
        {"verb": "survey", "id": "k", "area": str(area), "vessels": [1, 2, DEEP], "swath_m": 40.0},
        h.t_s,
    )
    book = desk.surveys["k"]
    assert book.min_depth_m == 3.0  # the routes keep clear for the deepest keel
    desk.tick(h.t_s)
    # 2.5 m of water under every boat: enough for 2.0 m, not for the deep one's 3.0 m
    for vid in (1, 2, DEEP):
        report = DepthReport(int(h.t_s * 1000), 5.0, 2.5, 100, ())
        desk.on_action(Soundings(vid, report, h.t_s, 0.5), h.t_s)
    assert desk.keel.min_depth_m == {1: 2.0, 2: 2.0, DEEP: 3.0}
    assert desk.keel.counts == {"nadir": 1, "ahead": 0}
    (alert,) = desk.keel.alerts
    assert alert.vid == DEEP and alert.min_depth_m == 3.0 and alert.depth_m == 2.5
    notices = [a for a in desk.tick(h.t_s) if isinstance(a, Notice)]
    assert [n.vid for n in notices] == [DEEP]
    assert "shallower than its min_depth_m 3.00 m" in notices[0].text
