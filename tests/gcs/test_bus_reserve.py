"""FleetBus.reserve: the keys of a network's vessels declared ahead, nothing seen on the bus.

A reserved key is a declared expression of the GCS's own session (:meth:`gcs.bus.FleetBus.reserve`):
the first state, link and token of a vessel found later go out on it as on a publisher's key
(same samples, same latest-value replies), a console sees nothing of the vessels never found, a
vessel forgotten and found again is put on the same key, and the limit bounds what a start-up
declares. Against a real zenoh router on 127.0.0.1 (tests/gcs/test_bus.py's helpers).
"""

from __future__ import annotations

import zenoh

from gcs.bus import FleetBus
from gcs.bus.session import RESERVE_MAX_KEYS
from gcs.core import Alive
from gcs.service.publisher import SETTLES_PER_STEP, FleetPublisher
from gcs.service.states import StatesWriter
from gcs.service.stats import ServiceStats
from tests.gcs.test_bus import Collector, barrier, client, decoded


def test_reserved_keys_carry_the_first_puts_and_tokens_and_show_nothing_else(bus, endpoint):
    vids = [1000 + s for s in range(1, 255)]  # network 1
    assert bus.reserve(vids) == 254 * 4  # state, path, link, alive
    assert bus.reserve(vids) == 0  # idempotent
    s = bus.stats()
    assert s.keys_reserved == 1016 and s.publishers == 0 and s.alive_tokens == 0
    with client(endpoint) as c:
        states, alive = Collector(), Collector()
        c.declare_subscriber("oceano/test/vessel/*/state", states)
        c.liveliness().declare_subscriber("oceano/test/vessel/*/alive", alive, history=True)
        barrier(c, "test")
        assert list(c.get("oceano/test/vessel/*/state", timeout=10.0)) == []  # none found yet
        bus.declare_alive(1017)
        assert bus.put(1017, "state", {"vessel": 1017, "t_s": 1.5}) is True
        assert bus.put(2003, "state", {"vessel": 2003, "t_s": 2.5}) is True  # not reserved
        assert states.wait(lambda items: len(items) >= 2) and alive.wait(lambda i: len(i) >= 1)
        replies = list(c.get("oceano/test/vessel/*/state", timeout=10.0))
        bus.forget(1017)  # gone; found again later: the same reserved key carries it
        assert alive.wait(lambda i: len(i) >= 2)
        assert bus.put(1017, "state", {"vessel": 1017, "t_s": 3.5}) is True
        assert states.wait(lambda items: len(items) >= 3)
    got = [(str(x.key_expr), decoded(x)["t_s"]) for x in states.items]
    assert got == [
        ("oceano/test/vessel/1017/state", 1.5),
        ("oceano/test/vessel/2003/state", 2.5),
        ("oceano/test/vessel/1017/state", 3.5),
    ]
    assert [(str(x.key_expr), x.kind) for x in alive.items] == [
        ("oceano/test/vessel/1017/alive", zenoh.SampleKind.PUT),
        ("oceano/test/vessel/1017/alive", zenoh.SampleKind.DELETE),
    ]
    assert sorted(str(r.ok.key_expr) for r in replies) == [
        "oceano/test/vessel/1017/state",
        "oceano/test/vessel/2003/state",
    ]
    assert bus.stats().publishers == 2 and bus.stats().keys_reserved == 1016


def test_found_keys_are_settled_onto_publishers_a_few_at_a_time_and_still_carry_puts(bus, endpoint):
    bus.reserve([1, 2, 3])
    for v in (1, 2, 3):
        bus.put(v, "state", {"vessel": v, "t_s": 1.0})
    bus.forget(3)  # gone before its turn: nothing to settle
    assert bus.settle(1) == 1 and bus.settle(5) == 1 and bus.settle(5) == 0
    with client(endpoint) as c:
        states = Collector()
        c.declare_subscriber("oceano/test/vessel/*/state", states)
        barrier(c, "test")
        for v in (1, 2):
            assert bus.put(v, "state", {"vessel": v, "t_s": 2.0}) is True
        assert states.wait(lambda items: len(items) >= 2)
        latest = sorted(
            str(r.ok.key_expr) for r in c.get("oceano/test/vessel/*/state", timeout=10.0)
        )
    assert sorted(decoded(x)["vessel"] for x in states.items) == [1, 2]
    assert latest == ["oceano/test/vessel/1/state", "oceano/test/vessel/2/state"]
    assert bus.stats().publishers == 2


def test_reserve_stops_at_its_limit(bus):
    assert bus.reserve([1, 2, 3], limit=6) == 6  # vessel 1's four keys, two of vessel 2's
    assert bus.stats().keys_reserved == 6
    assert bus.reserve([3], limit=6) == 0
    assert RESERVE_MAX_KEYS >= 4 * 254 * 4  # the benchmark's four networks fit


class _Bus:
    def __init__(self) -> None:
        self.reserved: list[int] = []
        self.alive: list[int] = []
        self.settled: list[int] = []

    def reserve(self, vessels) -> int:
        self.reserved += list(vessels)
        return 4 * len(self.reserved)

    def declare_alive(self, vid: int) -> None:
        self.alive.append(vid)

    def prepare(self, vid: int, kind: str) -> None:
        pass

    def settle(self, limit: int) -> int:
        self.settled.append(limit)
        return 0


def test_the_publisher_reserves_every_system_id_of_its_networks_lowest_first():
    fake = _Bus()
    pub = FleetPublisher(fake, StatesWriter(None), ServiceStats(), lambda: 0.0, lambda: False)
    assert pub.reserve([2, 0, 2]) == 4 * 508
    assert fake.reserved == [*range(1, 255), *range(2001, 2255)]
    pub.alive(Alive(2017, True))
    assert pub.declare_due() == 1 and fake.alive == [2017]  # found: declared as before
    assert fake.settled == []  # a step with a token due settles nothing
    assert pub.declare_due() == 0 and fake.settled == [SETTLES_PER_STEP]
    no_bus = FleetPublisher(None, StatesWriter(None), ServiceStats(), lambda: 0.0, lambda: False)
    assert no_bus.reserve([0]) == 0


def test_a_bus_that_cannot_reserve_is_a_fault_counted_not_a_stop():
    stats = ServiceStats()
    pub = FleetPublisher(FleetBus(), StatesWriter(None), stats, lambda: 0.0, lambda: False)
    assert pub.reserve([0]) == 0  # never opened: BusClosedError
    assert stats.faults == {"bus.reserve:BusClosedError": 1}
