"""The day-long demo's operator (gcs.demo.reassign): which finished boats are sent their mission
again, and when."""

from gcs.demo.reassign import Reassigner


def _state(finished: bool) -> dict:
    return {"mission": {"path_id": 3, "progress": 1.0 if finished else 0.4, "finished": finished}}


def test_a_finished_boat_is_due_once_then_again_only_after_the_retry():
    r = Reassigner("tcp/127.0.0.1:7447", "demo", {1: (0.0, 0.0), 2: (0.0, 8.0)}, retry_s=120.0)
    assert r.due({1: _state(True), 2: _state(False)}, 100.0) == [1]
    assert r.due({1: _state(True), 2: _state(False)}, 219.9) == []  # its new path not yet planned
    assert r.due({1: _state(True), 2: _state(True)}, 220.0) == [
        1,
        2,
    ]  # 120 s later: the command was lost


def test_a_boat_that_sails_again_is_due_at_once_when_it_finishes_next():
    r = Reassigner("tcp/127.0.0.1:7447", "demo", {1: (0.0, 0.0)}, retry_s=120.0)
    assert r.due({1: _state(True)}, 100.0) == [1]
    assert r.due({1: _state(False)}, 110.0) == []  # the new mission runs
    assert r.due({1: _state(True)}, 150.0) == [1]  # done again, 50 s after the last assign


def test_boats_without_an_offset_or_a_mission_are_left_alone():
    r = Reassigner("tcp/127.0.0.1:7447", "demo", {1: (0.0, 0.0)})
    assert r.due({1: {"mission": None}, 7: _state(True)}, 0.0) == []
