"""A browser's outbox: latest value per key, events in order and bounded, a resync past the key
bound."""

from __future__ import annotations

import pytest

from gcs.operator.web.outbox import Outbox


def test_a_key_put_again_keeps_only_the_latest_value_in_its_first_place() -> None:
    box = Outbox()
    box.put(("state", 1), "s1a")
    box.put(("state", 2), "s2a")
    box.put(("state", 1), "s1b")
    assert box.take() == ["s1b", "s2a"]
    assert box.coalesced == 1
    assert box.take() == [] and len(box) == 0


def test_events_come_first_in_order_and_the_oldest_go_past_the_bound() -> None:
    box = Outbox(max_events=3)
    box.put(("state", 1), "s")
    for i in range(5):
        box.put(None, f"e{i}")
    assert box.take() == ["e2", "e3", "e4", "s"]
    assert box.events_dropped == 2


def test_a_slow_reader_holds_at_most_one_message_per_key() -> None:
    box = Outbox()
    for n in range(10_000):  # 100 vessels x 100 updates, never taken
        box.put(("state", n % 100), n)
    assert len(box) == 100
    assert box.coalesced == 9_900
    assert sorted(box.take())[-1] == 9_999


def test_too_many_keys_drop_everything_and_ask_for_a_snapshot() -> None:
    box = Outbox(max_keys=4)
    for vid in range(5):
        box.put(("state", vid), vid)
    assert box.overflows == 1 and box.take_resync() and not box.take_resync()
    assert box.take() == []


def test_bounds_must_be_positive() -> None:
    with pytest.raises(ValueError, match="max_keys"):
        Outbox(max_keys=0)
