"""The fleet's membership: what the registry's events make the core do.

:class:`Membership` is a collaborator the :class:`~gcs.core.core.GcsCore` holds
(``core.membership``). The registry (:mod:`gcs.core.registry`) says who is on the link; this
module says what follows. A vessel *found* joins its network's channel, gets its first link
report scheduled, a command queue and the origin (an oceano vessel), a join grace while it waits
for its slot, and a replan when it holds none; a vessel *lost* keeps its slot (a vessel behind a
lossy link comes back, and replanning on every silence would make every vessel re-sync); a vessel
*gone* is forgotten everywhere it was kept; a duplicate system id is an operator error, counted.

The seam: the registry's events arrive from two places, a frame (:mod:`gcs.core.inbound`) and
the timers (the core's ``tick``), and both must apply the same rules; each side is handed
:meth:`Membership.event` rather than the tables it would otherwise have to change.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from ..uplink import CommandUplink
from ..vessel_id import describe, network_of
from .channel import Channel
from .fusion import Fusion
from .model import Action, Alive, CoreConfig, Forget, Notice, Vessel
from .registry import Registry, RegistryEvent, VesselFound, VesselGone, VesselLost
from .replan import Replanner
from .transmit import GcsTransmitter

#: A vessel heard for the first time is not declared lost for this many cycles while it waits for
#: its slot.
JOIN_GRACE_CYCLES = 10


@dataclass(frozen=True)
class MembershipTables:
    """What the membership rules may see and touch of the core: its tables, its current
    configuration (an operator's ``set_rates`` replaces it), and what a vessel's coming and
    going makes the core do."""

    config: Callable[[], CoreConfig]
    vessels: dict[int, Vessel]
    registry: Registry
    channels: dict[int, Channel]
    #: The channel of a network, made on first use (:meth:`GcsCore.channel`).
    channel: Callable[[int], Channel]
    replanner: Replanner
    transmitter: GcsTransmitter
    fusion: Fusion
    stats: dict[str, int]
    #: Queue a vessel's plan on the uplink.
    queue_plan: Callable[[Vessel], None]
    #: Schedule a vessel's next link report at a time (s)
    #: (:meth:`gcs.core.outbound.Outbound.report_link`).
    report_link: Callable[[int, float], None]
    #: A vessel's durable state changed.
    vessel_changed: Callable[[int], None]
    #: A vessel was forgotten: drop what the core keeps of it outside these tables (its waiting
    #: samples, its durable state's dirty mark).
    forgotten: Callable[[int], None]


class Membership:
    """Vessels found, lost, gone (held by :class:`~gcs.core.core.GcsCore`)."""

    def __init__(self, tables: MembershipTables) -> None:
        self._t = tables

    def event(self, ev: RegistryEvent, now_s: float) -> list[Action]:
        """What registry event ``ev`` makes the core do, as actions."""
        t = self._t
        if isinstance(ev, VesselFound):
            return self._found(ev, now_s)
        if isinstance(ev, VesselLost):
            # The slot stays reserved for a while: a vessel behind a lossy link comes back, and
            # re-planning the whole channel on every silence would make every vessel re-sync.
            return [
                Alive(ev.vid, False),
                Notice(
                    "warning", f"{describe(ev.vid)} lost: silent for {ev.silent_s:.1f} s", ev.vid
                ),
            ]
        if isinstance(ev, VesselGone):
            return self.forget(ev.vid, ev.silent_s, now_s)
        # The last kind of registry event: a DuplicateSysid.
        t.stats["duplicates"] += 1
        return [Notice("error", ev.detail, ev.vid)]

    def _found(self, ev: VesselFound, now_s: float) -> list[Action]:
        t = self._t
        v = t.vessels.setdefault(ev.vid, Vessel(ev.vid))
        if not ev.again:  # new in the registry
            t.channel(v.network).members.add(ev.vid)
            # its first link report at the next tick, then a period after its own: the
            # reports of a fleet stay spread over the second instead of leaving in a burst
            t.report_link(ev.vid, now_s)
        t.vessel_changed(ev.vid)
        found = "found again" if ev.again else "found"
        ch = t.channel(v.network)
        config = t.config()
        if not v.oceano:
            out: list[Action] = [
                Alive(ev.vid, True),
                Notice("info", f"{v.kind} {v.name} {found}", ev.vid),
            ]
            if ch.plan_key != t.replanner.traffic_key(now_s, v.network):
                ch.ask_replan(now_s)
            return out
        if v.commands is None:
            v.commands = CommandUplink(v.sysid, timing=config.timing)
        if not v.origin_held:  # (a restored vessel that acknowledged ours holds it)
            t.transmitter.queue_origin(v, config.origin)
        out = [Alive(ev.vid, True), Notice("info", f"{v.name} {found}", ev.vid)]
        # Joining: silent until its slot comes, not declared lost meanwhile; restored in its
        # slot (it holds it, and beats if it dropped it), it speaks every cycle: a silence is
        # one.
        held = ch.plan is not None and v.plan_id_acked == ch.plan.plan_id
        t.registry.hold(
            ev.vid,
            -math.inf
            if held
            else now_s + JOIN_GRACE_CYCLES * max(config.cycle_s, ch.plan.cycle_s if ch.plan else 0),
        )
        if ch.plan is None or ch.plan.slot_of(v.sysid) is None:
            # at the next flush or tick: a fleet appearing at once is planned once, not
            # once per vessel (a thousand replans of 250-vessel networks took a second)
            ch.ask_replan(now_s)
        elif not held:
            t.queue_plan(v)  # it kept its slot; it may have rebooted and forgotten it
        return out

    def forget(self, vid: int, silent_s: float, now_s: float) -> list[Action]:
        """A vessel silent for the retention time leaves the plan, the bus and the state DB.

        The path-id counter is the fleet's, so a vessel that comes back later gets a path id it
        has never held.
        """
        t = self._t
        v = t.vessels.pop(vid, None)
        t.registry.forget(vid)
        t.fusion.forget(vid)
        t.forgotten(vid)
        ch = t.channels.get(network_of(vid))
        if ch is not None:
            ch.members.discard(vid)
            if v is not None and ch.plan is not None:
                ch.ask_replan(now_s)
        t.stats["vessels_forgotten"] += 1
        return [
            Forget(vid),
            Notice(
                "warning",
                f"{describe(vid)} forgotten: silent for {silent_s:.0f} s "
                f"(retention {t.config().retention_s:g} s)",
                vid,
            ),
        ]
