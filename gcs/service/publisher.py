"""What the service says of the fleet: the core's payloads and presence to the bus, and to the
states file.

:class:`FleetPublisher` carries out the core's :class:`~gcs.core.Publish` and
:class:`~gcs.core.Alive` actions: a state payload is stamped with the Unix time it was published,
states and paths go to the ``--states-out`` file (:class:`~gcs.service.states.StatesWriter`),
and everything to Zenoh (:class:`gcs.bus.FleetBus`) unless this GCS only listens (a standby of the
mesh says nothing of vessels on the bus: the primary does). A bus failure never stops fusion: it
is counted (:meth:`~gcs.service.stats.ServiceStats.fault`).

A found vessel's liveliness token is declared by :meth:`FleetPublisher.declare_due`, at most
:data:`TOKENS_PER_STEP` a loop step (10 ms), not inline: zenoh takes 35-130 µs to declare one
(more as its entities accumulate), and the 1 000 tokens of a fleet found in one second were
declared inside that second's frames, ahead of each vessel's first state. Paced, a vessel found
alone is present on the bus at the next step, and a thousand found at once within 2.5 s, the
second in which they were found carrying 40 % of the declarations. A vessel lost before its turn
never gets a token. Its link report's publisher is declared with its token (the core reports a
found vessel's link at once, then every second): a link report of a vessel still waiting for its
turn is not put (``links_deferred``), the next one a second later is.

Before the service is ready, :meth:`FleetPublisher.reserve` has the bus reserve the keys of every
vessel its networks can hold (:meth:`gcs.bus.FleetBus.reserve`): a found vessel's keys then need
no publisher declared (8-9 µs a key instead of 177-492 µs inside a loaded loop, the 1 408 of a
fleet of 1 000 found in one second), and its token goes on a declared key. A step with no token
due gives :data:`SETTLES_PER_STEP` of those keys their publishers (:meth:`gcs.bus.FleetBus.settle`:
a put through one is cheaper), so a fleet found at once is settled in the seconds after.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

from ..core import Alive, Publish
from ..vessel_id import MAX_SYSID, vessel_id
from .states import StatesWriter
from .stats import ServiceStats

#: Liveliness tokens declared at most per loop step (:meth:`FleetPublisher.declare_due`).
TOKENS_PER_STEP = 4
#: Keys given their publisher at most per loop step with no token due (:meth:`declare_due`).
SETTLES_PER_STEP = 4


@dataclass(frozen=True)
class FleetPublisher:
    """Publish to ``bus`` (a :class:`gcs.bus.FleetBus` or None) while not ``listening()``."""

    bus: Any
    states: StatesWriter
    stats: ServiceStats
    wall: Callable[[], float]  # Unix s
    listening: Callable[[], bool]
    #: Found vessels whose token is still to declare, oldest first (a dict: an ordered set).
    pending: dict[int, None] = field(default_factory=dict)

    def publish(self, a: Publish) -> None:
        self.stats.published[a.what] = self.stats.published.get(a.what, 0) + 1
        if a.what == "state":
            a.payload["wall_s"] = round(self.wall(), 6)  # when it was published (Unix s, to 1 µs)
        if a.what in ("state", "path"):
            self.states.write(a.payload)
        if self.bus is None or self.listening():
            return
        if a.what == "link" and a.vid in self.pending:
            self.stats.links_deferred += 1  # its publisher is declared with its token
            return
        try:
            if a.what == "radio":  # a radio's report: ``vid`` is its network (gcs.core.radio)
                self.bus.put_radio(a.vid, a.payload)
                return
            self.bus.put(a.vid, a.what, a.payload)
        except Exception as exc:  # a bus failure never stops fusion
            self.stats.publish_errors += 1
            self.stats.fault(f"publish.{a.what}", exc)

    def alive(self, a: Alive) -> None:
        """A vessel's liveliness token due (found: :meth:`declare_due` declares it) or withdrawn
        (lost)."""
        if self.bus is None or self.listening():
            return
        if a.alive:
            self.pending[a.vid] = None
        elif a.vid in self.pending:
            del self.pending[a.vid]  # lost before its turn: never declared
        else:
            self.bus.undeclare_alive(a.vid)

    def reserve(self, networks: Iterable[int]) -> int:
        """Reserve the bus's keys of every vessel of ``networks`` (system ids 1-254 each, the
        lowest network first, up to the bus's limit); how many keys were declared."""
        if self.bus is None:
            return 0
        nets = sorted(set(networks))
        try:
            return int(
                self.bus.reserve(vessel_id(n, s) for n in nets for s in range(1, MAX_SYSID + 1))
            )
        except Exception as exc:  # a bus failure never stops the GCS: keys come when found
            self.stats.fault("bus.reserve", exc)
            return 0

    def declare_due(self, limit: int = TOKENS_PER_STEP) -> int:
        """Declare the tokens of up to ``limit`` found vessels, oldest first; how many. With none
        due, give up to :data:`SETTLES_PER_STEP` found keys their publishers (module docstring)."""
        if not self.pending:
            if self.bus is not None:
                try:
                    self.bus.settle(SETTLES_PER_STEP)
                except Exception as exc:  # a bus failure never stops fusion
                    self.stats.fault("bus.settle", exc)
            return 0
        if self.bus is None or self.listening():
            self.pending.clear()  # a standby says nothing of vessels (the primary does)
            return 0
        due = list(self.pending)[:limit]
        for vid in due:
            del self.pending[vid]
            try:
                self.bus.declare_alive(vid)
                self.bus.prepare(vid, "link")
            except Exception as exc:  # a bus failure never stops fusion
                self.stats.fault("bus.alive", exc)
        return len(due)

    def forget(self, vid: int) -> None:
        """A vessel gone for the retention time: its token and latest values off the bus."""
        self.pending.pop(vid, None)
        if self.bus is not None:
            try:
                self.bus.undeclare_alive(vid)
                self.bus.forget(vid)
            except Exception as exc:
                self.stats.fault("bus.forget", exc)


__all__ = ["FleetPublisher"]
