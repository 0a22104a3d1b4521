"""The survey book (sans-IO): line states from tracks, holidays re-queued, reallocation that never
re-sails what is done, the durable record checked on the way back, the verb's validation."""

from __future__ import annotations

import json

import numpy as np
import pytest
from shapely.geometry import box

from gcs.core.commands import validate
from gcs.errors import CommandError, SurveyError
from gcs.survey import (
    SurveyBook,
    coverage_payload,
    from_record,
    lines_payload,
    plan_payload,
    to_record,
)
from planner.survey_area import plan_lines

AREA = box(0.0, 0.0, 300.0, 144.0)
WATER = AREA.buffer(60.0)


def _book() -> SurveyBook:
    return SurveyBook("s1", AREA, WATER, plan_lines(AREA, 40.0, 0.1, water=WATER))


def _sail(
    book: SurveyBook, vid: int, a, b, step: float = 0.5, jitter: float = 0.0, seed: int = 0
) -> None:
    rng = np.random.default_rng(seed)
    a, b = np.asarray(a, float), np.asarray(b, float)
    n = int(np.hypot(*(b - a)) / step) + 1
    for f in np.linspace(0.0, 1.0, n):
        p = a + f * (b - a) + rng.normal(0.0, jitter, 2)
        book.observe(vid, float(p[0]), float(p[1]))


def test_a_line_sailed_along_is_done_and_a_skipped_stretch_is_requeued():
    book = _book()
    assert len(book.lines) == 4 and book.counts()["pending"] == 4
    l0, l1 = book.lines.xy_m[0], book.lines.xy_m[1]
    u0 = (l0[1] - l0[0]) / np.hypot(*(l0[1] - l0[0]))
    _sail(book, 1, l0[0] - 15 * u0, l0[1] + 15 * u0, jitter=0.3)  # fused positions, 0.3 m noise
    u1 = (l1[1] - l1[0]) / np.hypot(*(l1[1] - l1[0]))
    _sail(book, 2, l1[0] - 15 * u1, l1[0] + 100 * u1)  # stops 100 m along the second line
    book.update()
    assert book.book[book.lines.ids[0]].state == "done"
    second = book.book[book.lines.ids[1]]
    assert second.state == "partial" and 0.25 < second.covered < 0.45
    ((lo, hi),) = second.holidays_m
    assert lo == pytest.approx(100.0, abs=3.0) and hi == pytest.approx(300.0, abs=0.5)
    left = book.remaining()
    ids = left.ids
    assert book.lines.ids[0] not in ids  # done: never sailed again
    assert f"{book.lines.ids[1]}/1" in ids and book.lines.ids[2] in ids and book.lines.ids[3] in ids
    sub = left.xy_m[ids.index(f"{book.lines.ids[1]}/1")]
    assert np.hypot(*(sub[1] - sub[0])) == pytest.approx(
        210.0, abs=3.0
    )  # the holiday and 10 m of run-in
    plan = book.allocate({1: (-30.0, 0.0), 2: (-30.0, 150.0)})
    held = [lid for a in plan for lid in a.line_ids]
    assert sorted(held) == sorted(ids)  # everything left, once
    assert 0.2 < book.coverage() < 0.6


def test_cross_track_statistics_of_an_offset_track():
    book = _book()
    l0 = book.lines.xy_m[0]
    book.allocate({1: (-30.0, 0.0)})
    owner = book.book[book.lines.ids[0]].vessel
    n = np.array([0.0, 1.0]) if l0[1, 0] > l0[0, 0] else np.array([0.0, -1.0])
    _sail(book, owner, l0[0] + 3.0 * n, l0[1] + 3.0 * n)  # 3 m to the left of the line
    book.update()
    xt = book.book[book.lines.ids[0]].cross_track
    assert (
        xt["n"] > 100
        and xt["mean_m"] == pytest.approx(3.0, abs=0.05)
        and xt["max_m"] == pytest.approx(3.0, 0.05)
    )


def test_record_round_trip_resumes_the_states_and_refuses_a_bad_record():
    book = _book()
    book.allocate({1: (-30.0, 0.0), 2: (-30.0, 150.0)})
    l0 = book.lines.xy_m[0]
    _sail(book, 1, l0[0] - (l0[1] - l0[0]) * 0.05, l0[1] + (l0[1] - l0[0]) * 0.05)
    book.update()
    doc = to_record(book)
    back = from_record(__import__("json").loads(__import__("json").dumps(doc)))
    assert back.counts() == book.counts() and back.coverage() == pytest.approx(
        book.coverage(), abs=1e-6
    )
    assert back.lines_of(2) == book.lines_of(2)
    for bad, field in (
        (dict(doc, swath_m=float("nan")), "swath_m"),
        (dict(doc, area="POLYGON (("), "area"),
        (dict(doc, lines=[["x", 0, 0, 0]]), "lines"),
        (dict(doc, tracks={"1": [0.0]}), "tracks"),
    ):
        with pytest.raises(SurveyError, match=field):
            from_record(bad)
    for payload, schema in (
        (plan_payload(book), "oceano.survey.plan/1"),
        (lines_payload(book), "oceano.survey.lines/1"),
        (coverage_payload(book), "oceano.survey.coverage/1"),
    ):
        assert payload["schema"] == schema and len(__import__("json").dumps(payload)) < 4_000


def test_a_line_its_owner_is_still_on_stays_running_across_a_restart_and_the_survey_is_incomplete():
    book = _book()
    book.allocate({1: (-30.0, 0.0), 2: (-30.0, 150.0)})
    for i, _lid in enumerate(
        book.lines.ids
    ):  # every line sailed whole but the first, sailed to 10 m short
        a, b = book.lines.xy_m[i]
        u = (b - a) / np.hypot(*(b - a))
        _sail(book, 1 if i == 0 else 2, a - 15 * u, (b - 10.0 * u) if i == 0 else (b + 15 * u))
    _sail(
        book, 2, book.lines.xy_m[-1][1] + 15 * u, book.lines.xy_m[-1][1] + 60 * u
    )  # boat 2 leaves
    book.update()
    first = book.book[book.lines.ids[0]]
    assert (
        first.state == "running" and not book.complete
    )  # 10 m unsailed: no holiday yet, boat 1 on it
    back = from_record(json.loads(json.dumps(to_record(book))))
    assert back.book[book.lines.ids[0]].state == "running" and not back.complete
    broken = dict(to_record(book), positions={"1": [0.0, float("nan")]})
    with pytest.raises(SurveyError, match="positions"):
        from_record(json.loads(json.dumps(broken).replace("NaN", "1e400")))


def test_the_survey_verb_is_validated_before_anything_runs():
    verb, args = validate({"verb": "survey", "area": "limfjord", "vessels": [1, 2], "swath_m": 30})
    assert verb.name == "survey" and args["vessels"] == [1, 2]
    for bad, field in (
        ({"verb": "survey", "vessels": [1]}, "area"),
        ({"verb": "survey", "area": "limfjord", "vessels": [1, 1]}, "vessels"),
        ({"verb": "survey", "action": "explode", "id": "s"}, "action"),
        ({"verb": "survey", "area": "x", "vessels": [1], "overlap": 0.95}, "overlap"),
        ({"verb": "survey", "action": "status", "id": "a/b"}, "id"),
    ):
        with pytest.raises(CommandError) as err:
            validate(bad)
        assert err.value.field == field


def test_the_state_db_keeps_a_survey_and_refuses_a_bad_survey_row(tmp_path):
    import sqlite3

    from gcs.records.store import Store

    book = _book()
    book.allocate({1: (-30.0, 0.0), 2: (-30.0, 150.0)})
    l0 = book.lines.xy_m[0]
    _sail(book, 1, l0[0] - (l0[1] - l0[0]) * 0.05, l0[1] + (l0[1] - l0[0]) * 0.05)
    book.update()
    db = tmp_path / "gcs.db"
    store = Store(db)
    store.save_surveys({"s1": to_record(book)})
    store.close()
    again = Store(db)
    back = from_record(again.surveys()["s1"])
    again.close()
    assert back.counts() == book.counts() and back.book[book.lines.ids[0]].state == "done"
    con = sqlite3.connect(db)
    con.execute('UPDATE survey SET doc = \'{"schema": "oceano.survey-state/1", "id": "other"}\'')
    con.commit()
    con.close()
    from gcs.errors import StoreError

    with pytest.raises(StoreError, match=r"table survey, row 1 .*survey 's1'"):
        Store(db)


def test_the_console_shows_coverage_and_line_states():
    from gcs.operator.console import FleetView

    book = _book()
    book.allocate({1: (-30.0, 0.0), 2: (-30.0, 150.0)})
    l0 = book.lines.xy_m[0]
    _sail(book, 1, l0[0] - (l0[1] - l0[0]) * 0.05, l0[1] + (l0[1] - l0[0]) * 0.05)
    book.update()
    view = FleetView("default")
    assert view.apply("oceano/default/survey/s1/lines", lines_payload(book), 0.0)
    assert view.apply("oceano/default/survey/s1/coverage", coverage_payload(book), 0.0)
    assert not view.apply(
        "oceano/default/survey/s1/coverage", {"schema": "oceano.survey.coverage/9"}, 0.0
    )
    text = view.render(0.0)
    assert f"survey s1: {100 * book.coverage():.1f} % covered; lines 1 done" in text
    assert "3 pending" in text or "pending" in text


def test_the_demo_spaces_its_lines_for_the_sonar_over_the_chart_s_shallow_quantile():
    import math

    from gcs.demo.config import DemoConfig
    from gcs.demo.survey import OVERLAP, gcs_config_lines, planning_swath_m

    swath, depth = planning_swath_m(DemoConfig(survey=True))
    # the bundled Limfjord seabed: 5 % of the area is shallower than ~7.1 m (the shoal's flanks)
    assert 6.5 < depth < 7.5
    assert swath == pytest.approx(2.0 * (depth - 0.3) * math.tan(math.radians(60.0)))
    _, table = gcs_config_lines(DemoConfig(survey=True))
    assert f"swath_m = {swath:.2f}" in table and f"overlap = {OVERLAP}" in table
    # neighbouring swaths overlap by more than the boats' cross-track RMS on a side
    assert 0.5 * swath * OVERLAP > 2.0
