"""The web console's model: bus events in, browser messages, alerts and a snapshot out (sans-IO)."""

from __future__ import annotations

import json

from shapely.geometry import Polygon

from gcs.bus.client import PresenceSynced, Received, VesselPresence
from gcs.operator.web.feed import WebFeed

FENCE = Polygon([(-100, -100), (100, -100), (100, 100), (-100, 100)])


def _state(vid: int, t: float, x: float, y: float = 0.0) -> Received:
    payload = {
        "schema": "oceano.state/1",
        "vessel": vid,
        "t_s": t,
        "x_m": x,
        "y_m": y,
        "mode": "AUTO",
    }
    return Received(
        "sub", f"oceano/f/vessel/{vid}/state", json.dumps(payload).encode(), int(t * 1e9)
    )


def test_a_state_becomes_a_keyed_message_with_the_bus_payload() -> None:
    feed = WebFeed("f", fence=FENCE)
    out, ask = feed.handle(_state(3, 1.0, 5.0), now_s=100.0)
    assert ask == []
    assert out == [
        (
            ("state", 3),
            {
                "t": "state",
                "v": 3,
                "d": {
                    "schema": "oceano.state/1",
                    "vessel": 3,
                    "t_s": 1.0,
                    "x_m": 5.0,
                    "y_m": 0.0,
                    "mode": "AUTO",
                },
            },
        )
    ]


def test_foreign_stale_and_unknown_payloads_send_nothing() -> None:
    feed = WebFeed("f")
    feed.handle(_state(1, 2.0, 0.0), 0.0)
    older = feed.handle(_state(1, 1.0, 9.0), 0.0)[0]
    foreign = feed.handle(Received("sub", "oceano/other/vessel/1/state", b"{}", None), 0.0)[0]
    bad = feed.handle(Received("sub", "oceano/f/vessel/1/state", b"not json", None), 0.0)[0]
    wrong = feed.handle(
        Received("sub", "oceano/f/vessel/1/state", b'{"schema": "oceano.state/9"}', None), 0.0
    )[0]
    assert older == foreign == bad == wrong == []
    assert feed.view.vessels[1].state["x_m"] == 0.0
    assert feed.view.ignored["stale"] == 1 and feed.view.ignored["bad_json"] == 1


def test_leaving_the_geofence_alerts_once_and_coming_back_says_so() -> None:
    feed = WebFeed("f", fence=FENCE)
    assert [m for k, m in feed.handle(_state(1, 1.0, 50.0), 0.0)[0] if k is None] == []
    out = [m for k, m in feed.handle(_state(1, 2.0, 150.0), 0.0)[0] if k is None]
    assert len(out) == 1 and out[0]["level"] == "warn" and "outside the geofence" in out[0]["text"]
    assert [m for k, m in feed.handle(_state(1, 3.0, 160.0), 0.0)[0] if k is None] == []
    back = [m for k, m in feed.handle(_state(1, 4.0, 10.0), 0.0)[0] if k is None]
    assert back[0]["level"] == "info" and back[0]["v"] == 1


def test_a_withdrawn_token_is_a_lost_vessel_alert_and_in_the_snapshot() -> None:
    feed = WebFeed("f")
    feed.handle(_state(2, 1.0, 0.0), 0.0)
    feed.handle(VesselPresence("oceano/f/vessel/2/alive", True), 0.0)
    feed.handle(PresenceSynced(), 0.0)
    out, _ = feed.handle(VesselPresence("oceano/f/vessel/2/alive", False), 1_800_000_000.0)
    assert [m["t"] for _, m in out] == ["alive"]  # the table says lost at once; the alert waits
    assert feed.tick(1_800_000_001.0) == []
    (alert,) = [m for _, m in feed.tick(1_800_000_002.0)]
    assert (
        alert["text"]
        == "vessel 2 lost since 2027-01-15T08:00:00Z: its liveliness token was withdrawn"
    )
    assert alert["utc"] == "2027-01-15T08:00:02Z"
    snap = feed.snapshot()
    assert [m["t"] for m in snap] == ["access", "owners", "alert", "alive", "track", "state"]
    assert snap[3]["alive"] is False


def test_the_snapshot_carries_each_vessels_recent_track() -> None:
    from gcs.operator.web.feed import TRACK_POINTS

    feed = WebFeed("f")
    for k in range(TRACK_POINTS + 10):
        feed.handle(_state(1, float(k), float(k)), 0.0)
    feed.handle(_state(1, 1e6, float(TRACK_POINTS + 9)), 0.0)  # the same place: not a new point
    (track,) = [m for m in feed.snapshot() if m["t"] == "track"]
    assert len(track["xy"]) == TRACK_POINTS
    assert track["xy"][0] == [10.0, 0.0] and track["xy"][-1] == [float(TRACK_POINTS + 9), 0.0]


def _link(vid: int, lost: bool, stamp: int) -> Received:
    return Received(
        "sub",
        f"oceano/f/vessel/{vid}/link",
        json.dumps({"schema": "oceano.link/1", "vessel": vid, "lost": lost}).encode(),
        stamp,
    )


def test_a_lost_link_alerts_once_whatever_says_it_first() -> None:
    feed = WebFeed("f", lost_alert_after_s=0.0)
    assert sum(m["t"] == "alert" for _, m in feed.handle(_link(4, True, 1), 0.0)[0]) == 1
    assert (
        sum(
            m["t"] == "alert"
            for _, m in feed.handle(VesselPresence("oceano/f/vessel/4/alive", False), 0.0)[0]
        )
        == 0
    )


def test_a_vessel_lost_and_found_within_the_hold_raises_no_alert() -> None:
    feed = WebFeed("f", lost_alert_after_s=2.0)
    feed.handle(_link(5, True, 1), 10.0)
    out, _ = feed.handle(_link(5, False, 2), 11.0)
    assert [m for _, m in out if m["t"] == "alert"] == [] and feed.tick(20.0) == []


def test_losing_the_command_queryable_after_having_it_is_an_alert() -> None:
    feed = WebFeed("f")
    assert [m["t"] for _, m in feed.set_access(False, 0.0)] == ["access"]  # never had it: a reader
    assert [m["t"] for _, m in feed.set_access(True, 1.0)] == ["access"]
    gone = feed.set_access(False, 2.0)
    assert gone[0][1] == {"t": "access", "command": False} and "is gone" in gone[1][1]["text"]
    assert "is back" in feed.set_access(True, 3.0)[1][1]["text"]
    assert feed.snapshot()[0] == {"t": "access", "command": True}


def _survey_book():
    from shapely.geometry import box

    from gcs.survey import SurveyBook
    from planner.survey_area import plan_lines

    area = box(0.0, 0.0, 300.0, 120.0)
    book = SurveyBook(
        "s1", area, area.buffer(50.0), plan_lines(area, 40.0, 0.1, water=area.buffer(50.0))
    )
    book.allocate({1: (-30.0, 0.0), 2: (-30.0, 150.0)})
    a, b = book.lines.xy_m[0]
    for f in [i / 200 for i in range(-10, 211)]:  # the first line sailed whole, past both ends
        book.observe(1, float(a[0] + f * (b[0] - a[0])), float(a[1] + f * (b[1] - a[1])))
    book.update()
    return book


def survey_events(book, fleet: str = "f") -> list[Received]:
    from gcs.survey import coverage_payload, lines_payload, plan_payload

    return [
        Received(
            "sub",
            f"oceano/{fleet}/survey/{book.survey_id}/{kind}",
            json.dumps(make(book)).encode(),
            None,
        )
        for kind, make in (
            ("plan", plan_payload),
            ("lines", lines_payload),
            ("coverage", coverage_payload),
        )
    ]


def test_a_survey_s_plan_lines_and_coverage_reach_the_browser_and_the_snapshot_and_are_bounded():
    feed = WebFeed("f")
    book = _survey_book()
    got = [m for ev in survey_events(book) for m in feed.handle(ev, 0.0)[0]]
    assert [key for key, _ in got] == [
        ("survey", "s1", "plan"),
        ("survey", "s1", "lines"),
        ("survey", "s1", "coverage"),
    ]
    lines = got[1][1]["d"]["lines"]
    assert [code for _, code, _, _ in lines].count("d") == 1 and len(lines) == len(book.lines)
    assert 0 < got[2][1]["d"]["coverage_pct"] < 100
    snap = [m for m in feed.snapshot() if m["t"] == "survey"]
    assert [(m["id"], m["k"]) for m in snap] == [
        ("s1", "plan"),
        ("s1", "lines"),
        ("s1", "coverage"),
    ]
    bad = Received("sub", "oceano/f/survey/s1/lines", b'{"schema": "oceano.survey.lines/9"}', None)
    assert feed.handle(bad, 0.0)[0] == [] and feed.view.surveys["s1"]["lines"]["lines"] == lines
    from gcs.operator.console import MAX_SURVEYS

    for k in range(MAX_SURVEYS + 3):  # a flood of survey ids costs at most MAX_SURVEYS entries
        book.survey_id = f"x{k}"
        for ev in survey_events(book)[:1]:
            feed.handle(ev, 0.0)
    assert len(feed.view.surveys) == MAX_SURVEYS and feed.view.ignored["too_many_surveys"] == 4


def test_the_owning_gcs_of_each_network_and_a_takeover_reach_the_browser() -> None:
    from gcs.bus.client import GcsPresence

    feed = WebFeed("f")
    feed.handle(_state(1001, 1.0, 5.0), 0.0)
    out = feed.handle(GcsPresence("oceano/f/gcs/alpha/owns/1/1", True), 1.0)[0]
    assert (("owners",), {"t": "owners", "stride": 1000, "owners": {"1": "alpha"}}) in out
    out = feed.handle(GcsPresence("oceano/f/gcs/bravo/owns/1/2", True), 2.0)[
        0
    ]  # the newer term wins
    assert [m["text"] for _, m in out if m["t"] == "alert"] == [
        "GCS: network 1: GCS 'bravo' took over from 'alpha' (term 2)"
    ]
    assert [m["owners"] for _, m in out if m["t"] == "owners"] == [{"1": "bravo"}]
    out = feed.handle(GcsPresence("oceano/f/gcs/alpha/owns/1/1", False), 3.0)[
        0
    ]  # the old claim goes: no news
    assert [m for _, m in out if m["t"] == "alert"] == []
    out = feed.handle(GcsPresence("oceano/f/gcs/bravo/owns/1/2", False), 4.0)[0]
    assert [(m["level"], m["text"]) for _, m in out if m["t"] == "alert"] == [
        ("warn", "GCS: network 1: no GCS owns it now ('bravo' gone)")
    ]
    feed.handle(GcsPresence("oceano/f/gcs/bravo/owns/1/2", True), 5.0)
    assert {"t": "owners", "stride": 1000, "owners": {"1": "bravo"}} in feed.snapshot()
