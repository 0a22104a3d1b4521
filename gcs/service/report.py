"""The service's reports of itself: its counters in a status reply, and the summary it leaves at
exit.

:class:`ServiceReport` reads the counters of the service's collaborators (what was published,
the faults survived, the operators' file reads, the tlog and state DB, MAVLink out, the bus) into
the ``service`` part of an ``oceano command status`` reply, and with the core's picture into the
JSON the CLI writes with ``--summary-out``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..core import GcsCore
from ..core.downlink import plan_summary
from ..operator.files import OperatorFiles
from .links import RadioLinks
from .persistence import Persistence
from .proxies import MavlinkOut
from .stats import ServiceStats


@dataclass(frozen=True)
class ServiceReport:
    """The reports of one service; ``bus`` and ``mesh`` may be None."""

    core: GcsCore
    stats: ServiceStats
    files: OperatorFiles
    radio: RadioLinks
    persistence: Persistence
    mavlink_out: MavlinkOut
    bus: Any
    mesh: Any
    clock: Callable[[], float]

    def service_status(self) -> dict:
        """The service's own counters (published, faults, tlog, store, MAVLink out, bus)."""
        s = self.stats
        out: dict = {
            "datagrams": s.datagrams,
            "published": dict(s.published),
            "commands": s.commands,
            "command_errors": s.command_errors,
            "publish_errors": s.publish_errors,
            "links_deferred": s.links_deferred,
            "faults": dict(s.faults),
            "files": dict(self.files.stats),
        }
        out.update(self.output_status())
        if self.mavlink_out.endpoints:
            out["mavlink_out"] = self.mavlink_out.status()
        if self.bus is not None:
            out["bus"] = vars(self.bus.stats())
        return out

    def output_status(self) -> dict:
        """The health of what the service writes: ``{"tlog": ..., "store": ...}`` (None if not
        configured)."""
        return {"tlog": self.radio.tlog_status(), "store": self.persistence.status()}

    def summary(self) -> dict:
        """The exit summary: counters, the core's, every vessel's status, the link plans, MAVLink
        out."""
        now = self.clock()
        return {
            "stats": self.stats.__dict__ | {},
            "core": dict(self.core.stats),
            **self.output_status(),
            "mesh": self.mesh.role.describe() if self.mesh is not None else None,
            "vessels": [self.core.vessel_status(v, now) for v in self.core.vessels.values()],
            "link_plans": {str(n): plan_summary(p) for n, p in self.core.plans.items()},
            "radios": self.core.radios.status(now),  # RADIO_STATUS (gcs.core.radio)
            "mavlink_out": self.mavlink_out.status(),
        }


__all__ = ["ServiceReport"]
