"""The core's channel plans: which vessels hold a slot on each network, and replanning them.

:class:`Replanner` is a collaborator the :class:`~gcs.core.core.GcsCore` holds (``core.replanner``),
given only what it reads and changes of the core's state (:class:`PlanTables`): the traffic each
network carries (oceano vessels in slots, standard vessels' streams as contention airtime), the
plan :func:`gcs.core.linkplan.plan_channel` makes of it at the configured rate, and the rule that
replans a network at most every :data:`~gcs.core.channel.REPLAN_MIN_INTERVAL_S` when vessels
come and go. A new plan is queued to every vessel whose slot moved; the lost timeout follows the
longest cycle (:func:`lost_timeout_s`).

The plan is the radio's (:func:`gcs.core.radioplan.plan_radio`, ``CoreConfig.radio``): our own
TDMA on a transparent pipe or an XBee, the radio's own time division on SiK, where the vessels a
radio has no room for (a second boat on a point-to-point pair) are refused: no slot, a warning
naming the network the first time, and counted in :attr:`Replanner.refused` by reason.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from dialect.units import BITS_PER_BYTE_8N1

from ..vessel_id import split, vessel_id
from . import downlink
from .channel import Channel
from .linkplan import SIGNATURE_BYTES, ChannelPlan, LinkPlanError, VesselTraffic
from .model import Action, CoreConfig, Notice, Vessel
from .radioplan import Refusal, plan_radio
from .registry import Registry

#: A vessel is lost after this many of its network's cycles of silence at the least: a plan that
#: lengthens the cycle lengthens the lost timeout with it, so a slow cycle never reads as loss.
LOST_CYCLES = 2.5


def lost_timeout_s(lost_after_s: float, asked_cycle_s: float, cycle_s: float) -> float:
    """Silence (s) after which a vessel is lost, on a plan of ``cycle_s`` where ``asked_cycle_s``
    was asked and ``lost_after_s`` configured for it.

    At the asked cycle the configured silence holds (never less than :data:`LOST_CYCLES`
    cycles). A plan that stretches the cycle (12 boats at 5 Hz take a 2 s cycle where 1 s was
    asked) keeps the frames that silence allows: the configured silence stretched by as much,
    and half a cycle more, so that the last of them is missed whole rather than raced by the
    slot's jitter. A vessel speaks once a cycle: 2.5 cycles declared it lost when two frames in
    a row were missed (one cycle in a hundred where one frame in ten is missed: 20-21 false
    alarms in the sped-up 12-boat demo's missions, 1-4 now). The default's 3 s, stretched to
    the demo's 2 s cycle, is 7 s: three frames missed in a row.
    """
    out = max(lost_after_s, LOST_CYCLES * cycle_s)
    if cycle_s > asked_cycle_s:
        out = max(out, lost_after_s * cycle_s / asked_cycle_s + 0.5 * cycle_s)
    return out


@dataclass(frozen=True)
class PlanTables:
    """What the planner may see and touch of the core: its tables, its current configuration
    (an operator's ``set_rates`` replaces it), and the three things a new plan makes it do."""

    config: Callable[[], CoreConfig]
    vessels: dict[int, Vessel]
    registry: Registry
    channels: dict[int, Channel]
    #: The channel of a network, made on first use (:meth:`GcsCore.channel`).
    channel: Callable[[int], Channel]
    #: Queue a vessel's new plan on the uplink.
    queue_plan: Callable[[Vessel], None]
    #: A network's plan changed: its durable record is to be written again.
    plan_changed: Callable[[int], None]


class Replanner:
    """The channel plans of the GCS core's networks (held by :class:`~gcs.core.core.GcsCore`)."""

    def __init__(self, tables: PlanTables, steps: tuple[int, ...]) -> None:
        self._t = tables
        self._steps = steps  # of every plan: the telemetry the core decodes
        self._standard_bytes_per_s: float | None = None
        #: Vessels refused by the radio (no slot), by reason: each time a plan refused them.
        self.refused: dict[str, int] = {}
        self._warned: set[tuple[int, int]] = set()  # (network, sysid) told of once

    @property
    def plans(self) -> dict[int, ChannelPlan]:
        return {n: ch.plan for n, ch in self._t.channels.items() if ch.plan is not None}

    def due(self, now_s: float | None = None) -> list[Action]:
        """Replan the networks that asked for it, each at most every :data:`REPLAN_MIN_INTERVAL_S`.

        A plan goes out in its network's next cycle, so planning more often than a few times a
        cycle changes nothing on the air; a fleet found at once (a thousand vessels within a
        second) then costs a few replans, not one per vessel. ``now_s`` None (a flush): the time
        of the request.
        """
        actions: list[Action] = []
        for network, ch in list(self._t.channels.items()):
            t = ch.replan_time(now_s)
            if t is not None:
                actions += self.pending(t, network)
        return actions

    def pending(self, now_s: float, network: int) -> list[Action]:
        """Replan ``network`` now, taking its request."""
        self._t.channel(network).replan_taken(now_s)
        return self.replan(now_s, network)

    @property
    def standard_rates_hz(self) -> tuple[tuple[str, float], ...]:
        from dialect.budget import REDUCED_STREAM_HZ

        return self._t.config().standard_rates_hz or REDUCED_STREAM_HZ

    @property
    def standard_bytes_per_s(self) -> float:
        """Stream traffic one standard vessel puts on the channel (B/s)."""
        configured = self._t.config().standard_bytes_per_s
        if configured is not None:
            return configured
        if self._standard_bytes_per_s is None:  # worked out once: the baud and the rates stay
            from dialect.budget import LinkParams, standard_boat

            self._standard_bytes_per_s = standard_boat(
                LinkParams(baud=self._t.config().baud), self.standard_rates_hz
            ).bytes_per_boat_s
        return self._standard_bytes_per_s

    def traffic(self, now_s: float, network: int | None = None) -> dict[int, list[VesselTraffic]]:
        """Per network (or of one), the vessels that hold a slot: those heard within
        ``release_slot_after_s``."""
        keep = self._t.config().release_slot_after_s
        out: dict[int, list[VesselTraffic]] = {}
        registry = self._t.registry
        records = registry.vessels
        vids = records if network is None else self._t.channel(network).members
        # (a vessel restored before the first tick keeps its slot: its silence has not begun)
        for vid in sorted(
            v for v in vids if now_s - records[v].last_seen_s <= keep or v in registry.restored
        ):
            net, sysid = split(vid)
            v = self._t.vessels.get(vid)
            if v is not None and not v.oceano:
                out.setdefault(net, []).append(
                    VesselTraffic(sysid, "standard", self.standard_bytes_per_s)
                )
            else:
                out.setdefault(net, []).append(VesselTraffic(sysid))
        return out

    def traffic_key(self, now_s: float, network: int) -> tuple[tuple[int, str], ...]:
        """What ``network``'s plan is made of now (compared with :attr:`Channel.plan_key`)."""
        return tuple((t.sysid, t.kind) for t in self.traffic(now_s, network).get(network, []))

    def _network_signs(self, network: int, active: list[VesselTraffic]) -> bool:
        """One slot length for every vessel of the network: signed if any of them signs."""
        return any(
            v is not None and v.signs
            for v in (
                self._t.vessels.get(vessel_id(network, t.sysid))
                for t in active
                if t.kind == "oceano"
            )
        )

    def plan_for(self, active: list[VesselTraffic], network: int, plan_id: int) -> ChannelPlan:
        """The plan of ``network`` for these vessels at the configured rate (raises
        LinkPlanError)."""
        return self.plan_and_refusals(active, network, plan_id)[0]

    def plan_and_refusals(
        self, active: list[VesselTraffic], network: int, plan_id: int
    ) -> tuple[ChannelPlan, tuple[Refusal, ...]]:
        """:meth:`plan_for` and the vessels the radio refuses (on SiK, see
        :mod:`gcs.core.radioplan`)."""
        c = self._t.config()
        ch = self._t.channel(network)
        return plan_radio(
            c.radio,
            active,
            baud=c.baud,
            rate_hz=c.rate_hz,
            cycle_s=c.cycle_s,
            uplink_reserve=c.uplink_reserve,
            signed=self._network_signs(network, active),
            plan_id=plan_id,
            guard_s=c.guard_s,
            steps=self._steps,
            encoding=c.encoding,
            order=[s.sysid for s in ch.plan.slots] if ch.plan else (),
            join_minislot_s=self.join_minislot_s(network),
            depth_bytes_per_s=c.depth_bytes_per_s,
            cell_m=c.cell_m,
            max_frame_bytes=c.max_frame_bytes,
        )

    def follow_cycle(self) -> None:
        """The lost timeout follows the longest cycle (a vessel speaks once a cycle)."""
        plans = self.plans
        if plans:
            c = self._t.config()
            self._t.registry.lost_after_s = lost_timeout_s(
                c.lost_after_s, c.cycle_s, max(p.cycle_s for p in plans.values())
            )

    def join_minislot_s(self, network: int) -> float:
        """A join window's minislot on ``network`` (s): the configured one, and the airtime of a
        signature where the GCS signs (its boats' requests are signed then, 13 B longer)."""
        c = self._t.config()
        signed = c.join_minislot_s > 0 and self._t.channel(network).encoder.signing_key is not None
        return c.join_minislot_s + (
            round(SIGNATURE_BYTES * BITS_PER_BYTE_8N1 / c.baud + 0.0005, 3) if signed else 0.0
        )

    def replan(self, now_s: float, network: int) -> list[Action]:
        """A new plan of ``network`` for the vessels that hold a slot now, queued to those whose
        slot moved."""
        active = self.traffic(now_s, network).get(network, [])
        ch = self._t.channel(network)
        plan_id = ch.next_plan_id(tuple((t.sysid, t.kind) for t in active))
        where = f" on network {network}" if network else ""
        try:
            plan, refusals = self.plan_and_refusals(active, network, plan_id)
        except LinkPlanError as exc:
            return [Notice("error", f"{exc}{where}")]
        notices = self._refuse(network, refusals)
        # Vessels that leave the plan (silent for ``release_slot_after_s``) are told so in the
        # join windows for a while: one that hears us but is not heard keeps its slot otherwise,
        # and sends into the vessel that holds it now.
        before = {s.sysid for s in ch.plan.slots} if ch.plan is not None else set()
        ch.release(
            [s for s in before if plan.slot_of(s) is None], [s.sysid for s in plan.slots], now_s
        )
        ch.install(plan, now_s)
        self._t.plan_changed(network)
        self.follow_cycle()
        for slot in plan.slots:
            v = self._t.vessels[vessel_id(network, slot.sysid)]
            if downlink.same_slot(v.plan_acked, plan.message_for(v.sysid)):
                v.plan_id_acked = plan.plan_id  # its slot did not move: nothing to send it
            else:
                self._t.queue_plan(v)
        std = len(active) - len(plan.slots) - len(refusals)
        return notices + [
            Notice(
                "info",
                f"link plan {plan.plan_id}{where}: {len(plan.slots)} vessel"
                + "s" * (len(plan.slots) != 1)
                + (f" and {std} standard ({plan.contention_s:.2f} s contention)" if std else "")
                + f", {plan.rate_hz:g} Hz, "
                f"{plan.cycle_s:g} s cycle, {plan.utilisation:.0%} of the channel"
                + (f" ({'; '.join(plan.notes)})" if plan.notes else ""),
            )
        ]

    def _refuse(self, network: int, refusals: tuple[Refusal, ...]) -> list[Action]:
        """Count the refusals of a plan of ``network``; a warning the first time a vessel is."""
        out: list[Action] = []
        for r in refusals:
            self.refused[r.reason] = self.refused.get(r.reason, 0) + 1
            if (network, r.sysid) not in self._warned:
                self._warned.add((network, r.sysid))
                out.append(Notice("warning", r.message(network), vessel_id(network, r.sysid)))
        return out
