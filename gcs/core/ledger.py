"""The fleet's picture as others read it: operators' status, the store's records and their restore.

:class:`Ledger` is a collaborator the :class:`~gcs.core.core.GcsCore` holds (``core.ledger``). It
reads the core's tables out in the three forms the outside asks for: the ``status`` verb's reply
(vessels, each network's plan, every counter, the links' parser statistics, the keys, the
radios), the durable records of vessels and networks (:mod:`gcs.core.durability`,
:mod:`gcs.core.records`) and the latest payloads a restarted shell or a late console publishes
again; and it takes a previous run's records back (``restore``): the vessels with their missions
where they had got to, the fleet's path-id floor, each network's plan at the phase its boats keep.

The seam: nothing here changes what the fleet does on the air; it is the core's one reader and
writer of what the process outlives and shows, so the frame and cycle paths
(:mod:`gcs.core.inbound`, :mod:`gcs.core.outbound`) carry no reporting. Which vessels and networks
are dirty stays the core's (the service takes them), and :func:`durability.channel_records` reads
the core's tables directly.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from dialect.stream import FrameParser

from . import durability
from .channel import Channel
from .keys import FleetKeys
from .linkplan import ChannelPlan
from .model import Action, CoreConfig, Publish, Vessel
from .payloads import Payloads
from .radio import RadioHealth
from .records import ChannelRecord, VesselRecord
from .registry import Registry


@dataclass(frozen=True)
class LedgerTables:
    """What the ledger reads of the core (and, restoring, fills in): its tables and counters,
    its current configuration (an operator's ``set_rates`` replaces it), and the two rules a
    restore must keep (the fleet's path-id floor, the lost timeout of the plans taken back)."""

    config: Callable[[], CoreConfig]
    vessels: dict[int, Vessel]
    registry: Registry
    #: The channel of a network, made on first use (:meth:`GcsCore.channel`).
    channel: Callable[[int], Channel]
    #: Each network's plan now (:attr:`GcsCore.plans`).
    plans: Callable[[], dict[int, ChannelPlan]]
    #: The links' parsers by link name (:attr:`gcs.core.inbound.Inbound.parsers`).
    parsers: dict[str, FrameParser]
    keys: FleetKeys
    radios: RadioHealth
    payloads: Payloads
    stats: dict[str, int]
    refused: dict[str, int]
    #: Path ids below this may be held by a boat (:meth:`gcs.core.assignment.Assigner.id_floor`).
    path_id_floor: Callable[[int], None]
    #: The lost timeout follows the longest cycle (:meth:`gcs.core.replan.Replanner.follow_cycle`).
    follow_cycle: Callable[[], None]


class Ledger:
    """Status, durable records, restore (held by :class:`~gcs.core.core.GcsCore`)."""

    def __init__(self, tables: LedgerTables) -> None:
        self._t = tables

    def state_payload(self, v: Vessel) -> dict[str, Any]:
        """The ``oceano.state/1`` payload of a vessel's latest fused state."""
        assert v.fused is not None
        return self._t.payloads.states([v], [v.fused])[0]

    def status(self, now_s: float, vessels: Iterable[Vessel]) -> dict[str, Any]:
        """The fleet's status with ``vessels``' entries: vessels, plans, every counter."""
        t = self._t
        plans = {
            str(n): {
                "plan_id": p.plan_id,
                "cycle_s": p.cycle_s,
                "rate_hz": p.rate_hz,
                "utilisation": round(p.utilisation, 3),
                "vessels": len(p.slots),
            }
            for n, p in sorted(t.plans().items())
        }
        parsers = {name: p.stats.as_dict() for name, p in t.parsers.items()}
        t.stats["duplicate_frames"] = t.registry.duplicate_frames
        return {
            "vessels": [self.vessel_status(v, now_s) for v in vessels],
            "plan": plans.get("0"),
            "plans": plans,
            "stats": dict(t.stats),
            "refused": dict(t.refused),
            "links": parsers,
            "keys": t.keys.summary(t.vessels),
            "lost_after_s": t.registry.lost_after_s,
            "radios": t.radios.status(now_s),
        }

    def vessel_status(self, v: Vessel, now_s: float) -> dict[str, Any]:
        """One vessel's entry in :meth:`status`."""
        return self._t.payloads.status(v, self._t.registry.vessels.get(v.vid), now_s)

    def snapshot(self, vids: Iterable[int]) -> list[VesselRecord]:
        """Durable records of these vessels (see :mod:`gcs.records.store`)."""
        vessels = self._t.vessels
        return durability.snapshot(
            [vessels[vid] for vid in vids if vid in vessels], self.state_payload
        )

    def restore(
        self, records: Iterable[VesselRecord], channels: Iterable[ChannelRecord] = ()
    ) -> list[Action]:
        """Take back what a previous run stored (see :meth:`gcs.core.core.GcsCore.restore`)."""
        t = self._t
        config = t.config()
        actions: list[Action] = []
        for r in records:
            v = t.vessels.setdefault(r.vid, Vessel(r.vid, kind=r.kind))
            t.path_id_floor(r.next_path_id)
            actions += durability.restore(v, r, config)
        for c in channels:
            actions += durability.restore_channel(
                t.channel(c.network), c, t.vessels, t.registry, config.origin
            )
        t.follow_cycle()
        return actions

    def latest(self) -> Iterable[Publish]:
        """The latest state and path of every vessel (for a restart or a late console)."""
        for v in self._t.vessels.values():
            if v.fused is not None:
                yield Publish("state", v.vid, self.state_payload(v))
            if v.path_payload is not None:
                yield Publish("path", v.vid, v.path_payload)
