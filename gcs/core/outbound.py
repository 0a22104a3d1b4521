"""The core's outbound side on the clock: each network's cycle, released slots, link reports.

:class:`Outbound` is a collaborator the :class:`~gcs.core.core.GcsCore` holds (``core.outbound``)
and runs from the core's ``tick``, after the registry's timers. Each tick it takes the replans
that came due, checks about once a second (:data:`SLOT_CHECK_PERIOD_S`) for vessels silent long
enough to give their slot back, runs the cycle of every network whose cycle is due (a plan that
was waiting goes current first and restarts the cycle; the transmitter,
:mod:`gcs.core.transmit`, sends the beacon and the uplink to the vessels that may hear it), and
publishes each vessel's link report a period after its last (a heap of due times).

The seam: everything here is driven by time, nothing by a frame; the inbound side
(:mod:`gcs.core.inbound`) changes the tables this side reads, and neither calls the other.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from dataclasses import dataclass

from . import durability
from .channel import Channel
from .fusion import Fusion
from .model import Action, CoreConfig, Publish, Vessel
from .payloads import Payloads
from .registry import Registry
from .replan import Replanner
from .transmit import GcsTransmitter, JoinSettings

SLOT_CHECK_PERIOD_S = 1.0


@dataclass(frozen=True)
class OutboundTables:
    """What the outbound side may see of the core: its tables, its current configuration (an
    operator's ``set_rates`` replaces it), the planner and the transmitter it drives."""

    config: Callable[[], CoreConfig]
    vessels: dict[int, Vessel]
    registry: Registry
    channels: dict[int, Channel]
    #: The channel of a network, made on first use (:meth:`GcsCore.channel`).
    channel: Callable[[int], Channel]
    replanner: Replanner
    transmitter: GcsTransmitter
    payloads: Payloads
    fusion: Fusion


class Outbound:
    """The cycles and timed reports of the GCS core (held by :class:`~gcs.core.core.GcsCore`)."""

    def __init__(self, tables: OutboundTables) -> None:
        self._t = tables
        self._next_slot_check_s = -math.inf
        self._link_due: list[tuple[float, int]] = []  # heap of (next link report s, vessel id)

    def report_link(self, vid: int, at_s: float) -> None:
        """Publish vessel ``vid``'s link report at the first tick from ``at_s`` (s) on, then a
        period after each."""
        heapq.heappush(self._link_due, (at_s, vid))

    def tick(self, now_s: float) -> list[Action]:
        """Due replans, released slots, each network's cycle (beacon and uplink), link reports."""
        t = self._t
        actions = t.replanner.due(now_s)
        planned = [ch for ch in t.channels.values() if ch.plan is not None]
        if planned and now_s >= self._next_slot_check_s:
            # Slots are released after tens of seconds of silence: a check a second is plenty.
            self._next_slot_check_s = now_s + SLOT_CHECK_PERIOD_S
            keep = t.config().release_slot_after_s
            for ch in [ch for ch in planned if ch.released(t.registry.vessels, now_s, keep)]:
                actions.extend(
                    t.replanner.pending(now_s, ch.network)
                )  # a vessel silent for long gives its slot back
        for ch in planned:
            if ch.cycle_due(now_s):
                if ch.cycles == 0 and ch.phase_adopted is not None:
                    actions.append(durability.resumed(ch))  # the first cycle of a restored plan
                if ch.replan_due is not None:  # the cycle sends the plan: make it current
                    actions.extend(t.replanner.pending(now_s, ch.network))
                    # This cycle runs on the new plan: the next beacon is its cycle away. (It was
                    # the old cycle's: at the 12-boat demo's 1 s -> 2 s switch the beacon came 1 s
                    # in, on top of the boats that had the new plan, so those that missed it kept
                    # a phase 1 s off, sent over the next beacons, and two were never heard.)
                    ch.restart_cycle()
                actions.extend(self._cycle(now_s, ch.network))
        # Link reports, each vessel a period after its last (a heap of due times: with a
        # thousand vessels a scan of all of them at every tick cost 5 % of a core).
        period = t.config().link_stats_period_s
        while self._link_due and self._link_due[0][0] <= now_s:
            _, vid = heapq.heappop(self._link_due)
            if vid not in t.vessels or vid not in t.registry.vessels:
                continue  # forgotten
            v = t.vessels[vid]
            payload = t.payloads.link(
                v,
                t.registry.vessels[vid],
                t.channel(v.network).plan,
                t.fusion.counts(vid),
                now_s,
            )
            actions.append(Publish("link", vid, payload))
            heapq.heappush(self._link_due, (now_s + period, vid))
        return actions

    def _cycle(self, now_s: float, network: int) -> list[Action]:
        t = self._t
        ch = t.channels[network]
        records = t.registry.vessels
        plan = ch.plan
        # A lost vessel still gets the plan its slot moved to: it may be lost only because it
        # sends in the slot it had (into another vessel's, both unheard), and it can keep to
        # the new one only once it holds it (the 12-boat demo's cascade of lost vessels).
        vessels = [
            v
            for v in (t.vessels.get(vid) for vid in sorted(ch.members))
            if v is not None
            and v.oceano
            and records[v.vid].heard
            and (
                not records[v.vid].lost
                or (
                    plan is not None
                    and plan.slot_of(v.sysid) is not None
                    and v.plan_id_acked != plan.plan_id
                )
            )
        ]
        c = t.config()
        return t.transmitter.cycle(
            now_s,
            ch,
            vessels,
            JoinSettings(t.replanner.join_minislot_s(ch.network), c.join_every_cycles),
        )
