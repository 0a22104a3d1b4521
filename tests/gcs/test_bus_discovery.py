"""A fleet found at once on the bus: its zenoh entities are declared off the caller's thread.

zenoh's cost of a declaration grows with the entities declared (gcs.bus.declarer), so the
fusion loop must never declare one: these tests count where and how many declarations happen,
and how many puts had to go through the session because their publisher was not ready, never
how long anything took.
"""

from __future__ import annotations

import threading

import zenoh

from gcs.bus import BusConfig, FleetBus
from gcs.bus.declarer import Declarer, PublisherSlot
from gcs.vessel_id import MAX_SYSID, vessel_id
from tests.procs import free_tcp_port

WAIT_S = 10.0


def test_a_thousand_vessels_found_at_once_declare_nothing_on_the_callers_thread(monkeypatch):
    threads: list[str] = []
    declared = FleetBus._declared

    def on_declared(self):
        threads.append(threading.current_thread().name)
        declared(self)

    monkeypatch.setattr(FleetBus, "_declared", on_declared)
    networks = 4
    fleet = [vessel_id(n, k) for n in range(networks) for k in range(1, 251)]
    state = {"t_s": 1.0, "x_m": 0.0, "y_m": 0.0}
    with FleetBus(BusConfig(fleet="test", listen=(f"tcp/127.0.0.1:{free_tcp_port()}",))) as bus:
        firsts = [vessel_id(n, 1) for n in range(networks)]
        for vid in firsts:  # each network's first vessel: its publishers are asked for now
            bus.declare_alive(vid)
            bus.put(vid, "state", {**state, "vessel": vid})
        assert bus.settle(WAIT_S)
        for vid in fleet:
            if vid not in firsts:
                bus.declare_alive(vid)
                bus.put(vid, "state", {**state, "vessel": vid})
            bus.put(vid, "link", {"vessel": vid, "loss": 0.0})
        assert bus.settle(WAIT_S)
        stats = bus.stats()
    # every network's state and link publishers (254 system ids each) and a token per vessel
    assert stats.declared == networks * 2 * MAX_SYSID + len(fleet)
    assert len(threads) == stats.declared
    assert set(threads) == {"oceano-bus-declarer"}
    # at most the first state of each network's first vessel went out before its publisher (the
    # declarer may have been quicker); every other vessel's puts found theirs
    assert stats.puts_undeclared <= networks
    assert stats.puts_state == stats.puts_link == len(fleet)
    assert stats.alive_tokens == len(fleet)


def test_a_late_console_sees_the_tokens_and_latest_states_of_the_fleet():
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    with FleetBus(BusConfig(fleet="test", listen=(endpoint,))) as bus:
        for k in range(1, 41):
            bus.declare_alive(k)
            bus.put(k, "state", {"t_s": 1.0, "x_m": float(k), "vessel": k})
        bus.undeclare_alive(7)
        assert bus.settle(WAIT_S)
        with zenoh.open(BusConfig.client((endpoint,)).to_zenoh()) as console:
            tokens = list(console.liveliness().get("oceano/test/vessel/*/alive", timeout=WAIT_S))
            states = list(console.get("oceano/test/vessel/*/state", timeout=WAIT_S))
    alive = sorted(int(str(r.ok.key_expr).split("/")[3]) for r in tokens if r.ok is not None)
    assert alive == [k for k in range(1, 41) if k != 7]
    assert len([r for r in states if r.ok is not None]) == 40


class _Entity:
    def __init__(self, log: list, key: str) -> None:
        self.log, self.key = log, key

    def undeclare(self) -> None:
        self.log.append(("undeclare", self.key))


class _Session:
    """What the declarer uses of a zenoh session; its first declaration waits for ``go``."""

    def __init__(self) -> None:
        self.log: list[tuple[str, str]] = []
        self.go = threading.Event()

    def liveliness(self):
        return self

    def declare_token(self, key: str) -> _Entity:
        self.go.wait(WAIT_S)
        self.log.append(("token", key))
        return _Entity(self.log, key)

    def declare_publisher(self, key: str, **_) -> _Entity:
        self.go.wait(WAIT_S)
        self.log.append(("publisher", key))
        return _Entity(self.log, key)


def test_what_is_withdrawn_before_its_turn_is_never_declared():
    session = _Session()
    count: list[int] = []
    declarer = Declarer(session, lambda: count.append(1))  # type: ignore[arg-type]
    try:
        declarer.want_token(1, "v/1/alive")  # the thread waits in this declaration
        slot = PublisherSlot("v/2/state")
        declarer.want_publisher(slot)
        declarer.want_token(2, "v/2/alive")
        declarer.want_token(2, None)  # lost before its token's turn
        assert declarer.want_token(2, None) is False  # nothing to change
        declarer.drop_publisher(slot)  # forgotten before its publisher's turn
        declarer.want_token(3, "v/3/alive")
        declarer.want_token(3, None)
        declarer.want_token(3, "v/3/alive")  # lost and found again: one token
        assert declarer.alive() == (1, 3)
        session.go.set()
        assert declarer.idle(WAIT_S)
    finally:
        tokens = declarer.close()
    assert session.log == [("token", "v/1/alive"), ("token", "v/3/alive")]
    assert len(count) == 2 and len(tokens) == 2 and slot.publisher is None
