"""The service's liveliness tokens: a fleet found at once is declared a few a loop step."""

from __future__ import annotations

from gcs.core import Alive, Publish
from gcs.service.publisher import TOKENS_PER_STEP, FleetPublisher
from gcs.service.states import StatesWriter
from gcs.service.stats import ServiceStats


class _Bus:
    def __init__(self) -> None:
        self.calls: list[tuple[str, int]] = []

    def declare_alive(self, vid: int) -> None:
        self.calls.append(("declare", vid))

    def undeclare_alive(self, vid: int) -> None:
        self.calls.append(("undeclare", vid))

    def forget(self, vid: int) -> None:
        self.calls.append(("forget", vid))

    def prepare(self, vid: int, kind: str) -> None:
        self.calls.append((f"prepare {kind}", vid))

    def settle(self, limit: int) -> int:
        return 0  # nothing reserved here (tests/gcs/test_bus_reserve.py)

    def put(self, vid: int, kind: str, payload: dict) -> None:
        self.calls.append((f"put {kind}", vid))


def _publisher(bus: _Bus, listening: list[bool]) -> FleetPublisher:
    return FleetPublisher(
        bus, StatesWriter(None), ServiceStats(), lambda: 0.0, lambda: listening[0]
    )


def test_a_thousand_found_at_once_are_declared_four_a_step_oldest_first() -> None:
    bus = _Bus()
    pub = _publisher(bus, [False])
    for vid in range(1, 1001):
        pub.alive(Alive(vid, True))
    assert bus.calls == []  # nothing declared inside the frames that found them
    steps = 0
    while pub.declare_due():
        steps += 1
    assert TOKENS_PER_STEP == 4 and steps == 250  # 2.5 s of 10 ms steps
    assert bus.calls[:2] == [("declare", 1), ("prepare link", 1)]  # its link report's publisher
    assert bus.calls[::2] == [("declare", vid) for vid in range(1, 1001)]
    assert pub.declare_due() == 0


def test_a_vessel_lost_before_its_turn_never_gets_a_token_one_lost_after_loses_it() -> None:
    bus = _Bus()
    pub = _publisher(bus, [False])
    for vid in (1, 2, 3, 4, 5, 6):
        pub.alive(Alive(vid, True))
    assert pub.declare_due() == 4
    pub.alive(Alive(5, False))  # still pending: nothing to withdraw
    pub.alive(Alive(2, False))  # declared: withdrawn
    pub.forget(6)
    assert pub.declare_due() == 0
    assert [c for c in bus.calls if c[0] != "prepare link"] == [
        ("declare", 1),
        ("declare", 2),
        ("declare", 3),
        ("declare", 4),
        ("undeclare", 2),
        ("undeclare", 6),
        ("forget", 6),
    ]


def test_a_standby_declares_nothing_even_of_vessels_found_before_it_stood_by() -> None:
    bus, listening = _Bus(), [False]
    pub = _publisher(bus, listening)
    pub.alive(Alive(7, True))
    listening[0] = True
    pub.alive(Alive(8, True))
    assert pub.declare_due() == 0 and bus.calls == [] and pub.pending == {}


def test_the_link_report_of_a_vessel_waiting_for_its_token_is_not_put_the_next_is() -> None:
    bus = _Bus()
    pub = _publisher(bus, [False])
    for vid in (1, 2, 3, 4, 5):
        pub.alive(Alive(vid, True))
    pub.declare_due()
    for vid in (1, 5):
        pub.publish(Publish("link", vid, {"vessel": vid}))
    assert pub.stats.links_deferred == 1 and bus.calls[-1] == ("put link", 1)
    pub.declare_due()
    pub.publish(Publish("link", 5, {"vessel": 5}))
    assert pub.stats.links_deferred == 1 and bus.calls[-1] == ("put link", 5)
    assert pub.stats.published["link"] == 3
