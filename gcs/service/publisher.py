"""What the service says of the fleet: the core's payloads and presence to the bus, and to the
states file.

:class:`FleetPublisher` carries out the core's :class:`~gcs.core.Publish` and
:class:`~gcs.core.Alive` actions: a state payload is stamped with the Unix time it was published,
states and paths go to the ``--states-out`` file (:class:`~gcs.service.states.StatesWriter`),
and everything to Zenoh (:class:`gcs.bus.FleetBus`) unless this GCS only listens (a standby of the
mesh says nothing of vessels on the bus: the primary does). A bus failure never stops fusion: it
is counted (:meth:`~gcs.service.stats.ServiceStats.fault`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..core import Alive, Publish
from .states import StatesWriter
from .stats import ServiceStats


@dataclass(frozen=True)
class FleetPublisher:
    """Publish to ``bus`` (a :class:`gcs.bus.FleetBus` or None) while not ``listening()``."""

    bus: Any
    states: StatesWriter
    stats: ServiceStats
    wall: Callable[[], float]  # Unix s
    listening: Callable[[], bool]

    def publish(self, a: Publish) -> None:
        self.stats.published[a.what] = self.stats.published.get(a.what, 0) + 1
        if a.what == "state":
            a.payload["wall_s"] = round(self.wall(), 6)  # when it was published (Unix s, to 1 µs)
        if a.what in ("state", "path"):
            self.states.write(a.payload)
        if self.bus is None or self.listening():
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
        """A vessel's liveliness token declared (found) or withdrawn (lost)."""
        if self.bus is not None and not self.listening():
            (self.bus.declare_alive if a.alive else self.bus.undeclare_alive)(a.vid)

    def forget(self, vid: int) -> None:
        """A vessel gone for the retention time: its token and latest values off the bus."""
        if self.bus is not None:
            try:
                self.bus.undeclare_alive(vid)
                self.bus.forget(vid)
            except Exception as exc:
                self.stats.fault("bus.forget", exc)


__all__ = ["FleetPublisher"]
