"""The GCS's turn on the air: each network's cycle opens with the beacon, then the uplink slot.

Every cycle of a network's plan (:mod:`gcs.core.linkplan`) the GCS sends its HEARTBEAT beacon (the
boats time their slots from it), the join window when one is due (:mod:`gcs.core.join`), the
link plans due to two or more vessels as one frame (a fleet that joins), and then, within the
bytes its slot holds, one frame per vessel per pass, round robin: first the setup each vessel
has not acknowledged (origin, link plan), then queued commands, then sub-waypoint windows. A
vessel that does not yet keep to its slot gets only its setup, so the contended channel carries
as little as possible. The slot is checked before a frame is encoded, so an unsent frame never
takes a sequence number.

With ``max_frame_bytes`` (the radio's packet: ``[radio] max_frame_bytes``, SiK 250 B, 118 with
ECC, an XBee's 256) no uplink frame is longer: a window carries fewer points, a link plan for many
vessels fewer of them, each vessel's own frame is checked against it before it is encoded.

A network whose radio reports its buffer (RADIO_STATUS, :mod:`gcs.core.radio`) has its uplink
gated by it: the ``flow`` collaborator says how many of the slot's bytes may go this cycle (the
beacon always goes), and is told what each cycle wrote.

On a plan with a depth slot the beacon also names the vessel whose turn in it this cycle is
(:meth:`gcs.core.channel.Channel.depth_turn`: round robin over the vessels that hold the plan in
force and are not lost); a cycle whose turn is nobody's is the GCS's, and its uplink runs on into
the depth slot (its bytes are added to the uplink budget). The GCS also **lends itself** a turn that
is a vessel's when the cycle before ended with uplink waiting that its own slot did not take (a
setup frame due, a path window due or due again), as far as :meth:`gcs.core.channel.Channel.
lend_depth`'s credit allows (``depth_lend_share`` of the turns, a round of them at once): such a
cycle's beacon names nobody, and the vessels' round robin resumes in the next. At 12 boats in a 1 s
cycle with depth, the 5 % reserve's own 22 B hold no path window (48 B at least); with a lent turn
the uplink holds 122 B, an 18-point window.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import dialect as mav
from dialect import messages as dm
from planner import GeoOrigin

from ..uplink import PathState, PathUplink, UplinkFailed, UplinkTiming
from .channel import RELEASED_EVERY_CYCLES, Channel
from .join import MAX_JOINED, JoinOffer, join_window
from .keys import FleetKeys
from .linkplan import HEARTBEAT_BYTES, SIGNATURE_BYTES, ChannelPlan
from .model import Acked, Action, Notice, Send, Vessel
from .registry import Registry

MIN_FRAME_BYTES = 12  # a MAVLink 2 frame with a one-byte payload: below this the GCS slot is full
#: An OCEANO_PATH_WINDOW's bytes on the air: 12 of MAVLink 2, 16 of header, 5 a point.
WINDOW_OVERHEAD_BYTES, WINDOW_POINT_BYTES, MIN_WINDOW_POINTS = 28, 5, 4
#: The smallest path window the GCS sends (B, unsigned): its header and MIN_WINDOW_POINTS points.
SMALLEST_WINDOW_BYTES = WINDOW_OVERHEAD_BYTES + WINDOW_POINT_BYTES * MIN_WINDOW_POINTS
#: An OCEANO_JOIN_WINDOW's bytes on the air besides one per system id listed (at most).
JOIN_FRAME_BYTES = 20
#: Airtime (s) of a command or setup frame, for its acknowledgement timeout.
SHORT_FRAME_S = 0.05
FAST_PLAN_TRIES = 3  # a link plan goes again each cycle until acknowledged, this many times
MAX_PLAN_RUN = 32  # slots one OCEANO_LINK_PLAN for several vessels can place (its slot_order)
FOR_MANY_BYTES = (
    2 + MAX_PLAN_RUN
)  # OCEANO_LINK_PLAN's slot_step_ms and slot_order: only a plan for several fills them
#: OCEANO_LINK_PLAN's depth_slot_len_ms, its last field: a plan without a depth slot leaves it empty
#: (MAVLink 2 trims it), and its frame is priced as it was before the field (the same plans then fit
#: the same cycles, to the byte).
DEPTH_SLOT_FIELD_BYTES = 2
#: The share of the depth slot's turns the GCS may take for its uplink (``depth_lend_share``, see
#: :meth:`gcs.core.channel.Channel.lend_depth`): at most every other cycle over a long burst, so a
#: boat's depth drains at half its slot's share at the worst (4 B/s of 12 boats' 8), and its queued
#: cells catch up when the burst ends. Off by default (0): it makes no room on average (a tight
#: reserve's bursts are what it is for: ``[radio] depth_lend_share = 0.5`` with a 5 % reserve), and
#: a lent cycle's longer windows leave longer gaps between windows (10 s against 5 s after a slot
#: release, tests/gcs/test_uplink_after_release.py).
DEFAULT_DEPTH_LEND_SHARE = 0.0
#: A path window's bytes for its airtime when its acknowledgement timeout is reckoned (B).
WINDOW_AIRTIME_BYTES = 128


class UplinkGate(Protocol):
    """What the transmitter asks of a flow control (:class:`gcs.core.radio.RadioHealth`)."""

    def allowance(self, network: int, budget: int, now_s: float) -> int: ...

    def wrote(self, network: int, nbytes: int) -> None: ...


@dataclass(frozen=True)
class JoinSettings:
    """The join window's minislot (s) and how often it is offered while nobody joins (cycles)."""

    minislot_s: float = 0.03
    every_cycles: int = 3


class GcsTransmitter:
    """Builds each cycle's frames for one GCS; its collaborators are given, never reached for."""

    def __init__(
        self,
        registry: Registry,
        keys: FleetKeys,
        timing: UplinkTiming,
        stats: dict[str, int],
        flow: UplinkGate | None = None,
    ) -> None:
        self.registry = registry
        self.flow = flow
        self.keys = keys
        self.timing = timing
        self.stats = stats  # the core's counters: beacons, uplink bytes and frames, failures
        #: The radio's packet (B): no frame built here is longer (None: the slot is the bound).
        self.max_frame_bytes: int | None = None
        #: The transmit gate: networks this GCS must not transmit on (a standby's, or fenced by a
        #: newer claim, see :mod:`gcs.mesh.role`): their cycles send nothing and change nothing.
        self.fenced: set[int] = set()
        #: The share of a depth slot's turns the GCS may take for its uplink (0: never).
        self.depth_lend_share = DEFAULT_DEPTH_LEND_SHARE
        #: Networks whose last cycle left uplink waiting (the next may take the depth turn).
        self._short: dict[int, bool] = {}
        self._window_sent_at: dict[int, float] = {}  # vessel id -> its last path window (s)

    # ---------------------------------------------------------------- setup
    @staticmethod
    def queue_origin(v: Vessel, origin: GeoOrigin) -> None:
        """Send our mission origin until the vessel acknowledges it."""
        if any(i.msgid == mav.MAVLINK_MSG_ID_OCEANO_ORIGIN for i in v.setup):
            return
        v.setup.append(
            Acked(
                dm.Origin(
                    origin.lat_deg, origin.lon_deg, origin.alt_m, v.sysid, dm.VESSEL_COMPONENT_ID
                ),
                mav.MAVLINK_MSG_ID_OCEANO_ORIGIN,
                0,
            )
        )

    @staticmethod
    def queue_plan(v: Vessel, plan: ChannelPlan | None) -> None:
        """Send the vessel its slot of ``plan`` (replacing an older plan) until it acknowledges
        it."""
        if plan is None or plan.slot_of(v.sysid) is None:
            return
        v.setup = [i for i in v.setup if i.msgid != mav.MAVLINK_MSG_ID_OCEANO_LINK_PLAN]
        v.setup.append(
            Acked(plan.message_for(v.sysid), mav.MAVLINK_MSG_ID_OCEANO_LINK_PLAN, plan.plan_id)
        )

    # ---------------------------------------------------------------- cycle
    def cycle(
        self, now_s: float, ch: Channel, vessels: list[Vessel], join: JoinSettings = JoinSettings()
    ) -> list[Action]:
        """The beacon, the join window and the uplink of one cycle of ``ch``; ``vessels``: its
        oceano vessels heard."""
        actions = self._cycle(now_s, ch, vessels, join)
        if self.flow is not None:
            self.flow.wrote(ch.network, sum(len(a.data) for a in actions if isinstance(a, Send)))
        return actions

    def _cycle(
        self, now_s: float, ch: Channel, vessels: list[Vessel], join: JoinSettings
    ) -> list[Action]:
        if ch.network in self.fenced:
            self.stats["cycles_fenced"] = self.stats.get("cycles_fenced", 0) + 1
            return []
        plan = ch.plan
        # The core runs a cycle only when one is due, and one is due only with a plan.
        assert plan is not None, "a cycle of a channel without a plan"
        records = self.registry.vessels
        actions: list[Action] = []
        # The beacon's custom_mode (a GCS has no mode) carries the cycle in force (ms): a boat
        # whose plan has another cycle holds a slot that no longer exists and stops using it
        # (when the cycle changes, every slot moves). With a depth slot, also whose turn in it
        # this cycle is.
        budget = plan.uplink_bytes_per_cycle
        turn: int | None = None
        lent = False
        if plan.depth_slot_len_s > 0:
            holders = {
                v.sysid
                for v in vessels
                if v.plan_id_acked == plan.plan_id and v.vid in records and not records[v.vid].lost
            }
            short = self._short.get(ch.network, False)
            lent = bool(holders) and ch.lend_depth(plan, self.depth_lend_share, short)
            turn = 0 if lent else ch.depth_turn(plan, holders)
            if turn:
                self.stats["depth_turns"] = self.stats.get("depth_turns", 0) + 1
            else:  # nobody's (or lent): the uplink runs on into the depth slot (and its guard)
                budget += int((plan.depth_slot_len_s + plan.guard_s) * plan.bytes_per_s + 1e-6)
                self.stats["depth_turns_uplink"] = self.stats.get("depth_turns_uplink", 0) + 1
                if lent:
                    self.stats["depth_turns_lent"] = self.stats.get("depth_turns_lent", 0) + 1
        if self.flow is not None:  # what the radio's buffer can take (the beacon goes anyway)
            budget = self.flow.allowance(ch.network, budget, now_s)
        heartbeat = mav.MAVLink_heartbeat_message(
            mav.MAV_TYPE_GCS,
            mav.MAV_AUTOPILOT_INVALID,
            0,
            dm.LinkPlan.beacon_mode(plan.cycle_s, turn),
            mav.MAV_STATE_ACTIVE,
            3,
        )
        self.stats["beacons"] += 1
        if self.keys.beacon_per_vessel:
            # Each boat holds only its own key: one beacon per vessel, signed for it; the extra
            # beacons come out of the GCS's uplink slot.
            for i, v in enumerate(vessels):
                beacon = ch.encoder.encode(heartbeat, key=self.keys.key_for(v.vid))
                budget -= len(beacon) if i else 0
                actions.append(Send(records[v.vid].link, records[v.vid].addr, beacon))
        else:
            beacon = ch.encoder.encode(heartbeat)
            budget -= len(beacon) - HEARTBEAT_BYTES  # the plan prices an unsigned beacon
            sig = SIGNATURE_BYTES if ch.encoder.signing_key is not None else 0
            dests = ch.destinations(records)
            for link, addr in dests:
                actions.append(Send(link, addr, beacon))
            # Vessels heard without a slot, or with one not yet confirmed: where to ask, who is in.
            joining = [
                v.sysid
                for v in vessels
                if plan.slot_of(v.sysid) is not None and v.plan_id_acked != plan.plan_id
            ]
            unplanned = any(plan.slot_of(v.sysid) is None for v in vessels)

            def offered(released: tuple[int, ...]) -> tuple[JoinOffer | None, int]:
                o = join_window(
                    plan,
                    ch.cycles,
                    joining,
                    unplanned,
                    join.minislot_s,
                    join.every_cycles,
                    released,
                )
                return o, (int(o.uplink_taken_s * plan.bytes_per_s) if o is not None else 0)

            offer, taken = offered(ch.released_ids(now_s))
            if offer is not None and offer.window.released and ch.cycles % RELEASED_EVERY_CYCLES:
                # Released slots are named only where the smallest path window still fits after
                # them, or every RELEASED_EVERY_CYCLES cycles (gcs.core.channel): a release must
                # not take the uplink from the path windows (53 B of an 84 B slot, for 120 s).
                left = budget - self._window_bytes(offer.window) - sig - taken
                if left < SMALLEST_WINDOW_BYTES + sig:
                    offer, taken = offered(())
                    self.stats["released_deferred"] = self.stats.get("released_deferred", 0) + 1
            if offer is not None and self._window_bytes(offer.window) + sig + taken <= budget:
                frame = ch.encoder.encode(offer.window)
                budget -= len(frame) + taken
                self.stats["join_windows"] = self.stats.get("join_windows", 0) + 1
                for link, addr in dests:
                    actions.append(Send(link, addr, frame))
            budget = self._plan_for_many(now_s, ch, plan, vessels, budget, dests, actions)
        ch.cycles += 1
        if not vessels:
            return actions
        # Round robin, one frame per vessel per pass, until the slot is full or nobody has anything.
        order = ch.round_robin(vessels)
        if lent:  # a lent cycle starts after the vessel the last one served: every other cycle
            # lent would otherwise give the first place only to the vessels at even offsets
            k = ch.lend_rr % len(vessels)
            order = [*vessels[k:], *vessels[:k]]
        served: Vessel | None = None
        progress = True
        while progress and budget >= MIN_FRAME_BYTES:
            progress = False
            for v in order:
                data, events = self._next(v, ch, plan, now_s, self._room(budget))
                for e in events:
                    self.stats["uplink_failures"] += 1
                    actions.append(Notice("warning", f"{v.name}: {e.what}", v.vid))
                if data is None:
                    continue
                budget -= len(data)
                send = self._send_to(v, data)
                if send is not None:
                    actions.append(send)
                served, progress = v, True
                if budget < MIN_FRAME_BYTES:
                    break
        if lent and served is not None:
            ch.lend_rr = vessels.index(served) + 1
        if plan.depth_slot_len_s > 0:
            self._short[ch.network] = any(self._waiting(v, plan, now_s) for v in order)
        return actions

    def _waiting(self, v: Vessel, plan: ChannelPlan, now_s: float) -> bool:
        """Whether ``v`` has uplink that the cycle just run did not take: a setup frame due, or
        (holding the plan) a path window due or due again (read from the uplink's public state,
        the retry from when this transmitter last sent it one)."""
        if any(now_s - i.sent_at >= self._wait(i, plan.cycle_s) for i in v.setup):
            return True
        rec = self.registry.vessels.get(v.vid)
        p = v.path
        if v.plan_id_acked != plan.plan_id or rec is None or rec.lost:
            return False
        if v.commands is not None and v.commands.queue:
            c = v.commands.queue[0]
            wait = v.commands.timing.timeout(plan.cycle_s, SHORT_FRAME_S)
            if not c.sent or now_s - c.sent_at >= wait:
                return True
        if not isinstance(p, PathUplink) or p.state is not PathState.SENDING:
            return False
        if p.may_hold_end > p.held_end:  # a window in flight: due again at its timeout
            sent = self._window_sent_at.get(v.vid, -float("inf"))
            airtime = WINDOW_AIRTIME_BYTES / plan.bytes_per_s
            return now_s - sent >= p.timing.timeout(plan.cycle_s, airtime)
        return p.held_end < p.total and p.held_end - p.current_index < p.lookahead_points

    @staticmethod
    def _window_bytes(w: dm.JoinWindow) -> int:
        """An OCEANO_JOIN_WINDOW's frame, unsigned (MAVLink 2 trims the trailing zeros of its
        lists)."""
        return JOIN_FRAME_BYTES + (MAX_JOINED + len(w.released) if w.released else len(w.joined))

    def _plan_for_many(
        self,
        now_s: float,
        ch: Channel,
        plan: ChannelPlan,
        vessels: list[Vessel],
        budget: int,
        dests: list[tuple[str, object]],
        actions: list[Action],
    ) -> int:
        """The link plans due to go, as one frame when two or more are (a fleet that joins): a frame
        each took the 12 boats' plans two a cycle, 5 s for 10 of them. Each vessel still
        acknowledges its own, and what is not acknowledged goes again. Returns the budget left
        (``plan``: ``ch``'s)."""
        index = {s.sysid: k for k, s in enumerate(plan.slots)}
        due: dict[int, Acked] = {}
        for v in vessels:
            if v.sysid not in index or self.keys.key_for(v.vid) != ch.encoder.signing_key:
                continue  # a vessel that holds a key of its own gets its plan signed with it
            item = next(
                (i for i in v.setup if i.msgid == mav.MAVLINK_MSG_ID_OCEANO_LINK_PLAN), None
            )
            if (
                item is not None
                and item.ref == plan.plan_id
                and now_s - item.sent_at >= self._wait(item, plan.cycle_s)
            ):
                due[v.sysid] = item
        if len(due) < 2:
            return budget
        first = min(index[s] for s in due)
        picked = sorted((s for s in due if index[s] - first < MAX_PLAN_RUN), key=index.__getitem__)

        def size() -> int:
            span = index[picked[-1]] - first + 1
            return (
                ch.encoder.max_frame_len(mav.MAVLINK_MSG_ID_OCEANO_LINK_PLAN)
                - FOR_MANY_BYTES
                + 2
                + span
                - (0 if plan.depth_slot_len_s else DEPTH_SLOT_FIELD_BYTES)
            )

        cap = self.max_frame_bytes
        while cap is not None and len(picked) > 2 and size() > cap:  # the radio's packet: fewer
            picked.pop()
        if len(picked) < 2 or size() > self._room(budget):
            return budget
        frame = ch.encoder.encode(plan.message_for_many(picked))
        for s in picked:
            due[s].sent_at = now_s
            due[s].retries += 1
        self.stats["plans_for_many"] = self.stats.get("plans_for_many", 0) + 1
        self.stats["uplink_bytes"] += len(frame)
        self.stats["uplink_frames"] += 1
        actions.extend(Send(link, addr, frame) for link, addr in dests)
        return budget - len(frame)

    def _room(self, budget: int) -> int:
        """The bytes one frame may take: what is left of the slot, at most the radio's packet."""
        return budget if self.max_frame_bytes is None else min(budget, self.max_frame_bytes)

    def _wait(self, item: Acked, cycle_s: float) -> float:
        """How long a setup frame waits for its acknowledgement before it goes again (s).

        A vessel acknowledges a link plan in its slot of the cycle that brought it, so an
        unacknowledged plan goes again the next cycle (the first :data:`FAST_PLAN_TRIES` times;
        then at the uplink's timeout, to a vessel that may not hear us): at 5 % loss, a plan
        lost once cost a joining vessel three cycles.
        """
        if item.msgid == mav.MAVLINK_MSG_ID_OCEANO_LINK_PLAN and item.retries < FAST_PLAN_TRIES:
            return 0.9 * cycle_s
        return self.timing.timeout(cycle_s, SHORT_FRAME_S)

    def _send_to(self, v: Vessel, data: bytes) -> Send | None:
        """To the address of the vessel's last accepted frame."""
        rec = self.registry.vessels.get(v.vid)
        if rec is None:
            return None
        self.stats["uplink_bytes"] += len(data)
        self.stats["uplink_frames"] += 1
        return Send(rec.link, rec.addr, data)

    def _next(
        self, v: Vessel, ch: Channel, plan: ChannelPlan, now_s: float, budget: int
    ) -> tuple[bytes | None, list[UplinkFailed]]:
        """The next frame for ``v`` that fits ``budget`` bytes, and the uplink failures found
        (``plan``: ``ch``'s)."""
        cycle, encoder, key = plan.cycle_s, ch.encoder, self.keys.key_for(v.vid)
        for item in v.setup:
            if now_s - item.sent_at >= self._wait(item, cycle):
                extra = (
                    SIGNATURE_BYTES if key is not None and encoder.signing_key is None else 0
                )  # its own key
                if item.msgid == mav.MAVLINK_MSG_ID_OCEANO_LINK_PLAN:
                    # a vessel's own plan leaves them empty (and MAVLink 2 trims them)
                    extra -= FOR_MANY_BYTES
                    if not (
                        isinstance(item.message, dm.LinkPlan) and item.message.depth_slot_len_s
                    ):
                        extra -= DEPTH_SLOT_FIELD_BYTES
                if encoder.max_frame_len(item.msgid) + extra > budget:
                    return None, []  # checked before encoding: an unsent frame must not take a seq
                data = encoder.encode(item.message, key=key)
                item.sent_at = now_s
                item.retries += 1
                return data, []
        rec = self.registry.vessels.get(v.vid)
        if v.plan_id_acked != plan.plan_id or rec is None or rec.lost:
            # Until the vessel keeps to its slot the channel is contended: only the setup goes
            # (to a lost vessel too: its new slot, nothing else).
            return None, []
        if v.commands is not None:
            sig = SIGNATURE_BYTES if key is not None else 0
            if v.commands.queue and (
                encoder.max_frame_len(mav.MAVLINK_MSG_ID_COMMAND_LONG) + sig > budget
            ):
                # checked before it is taken: a 45 B command in the 22 B of a 5 % reserve ran
                # into the depth slot and collided with the boat sending in it
                return None, []
            msg, events = v.commands.next_frame(now_s, cycle, SHORT_FRAME_S)
            if msg is not None:
                return encoder.encode(msg, key=key), events
            if events:
                return None, events
        origin_pending = any(i.msgid == mav.MAVLINK_MSG_ID_OCEANO_ORIGIN for i in v.setup)
        # Local points mean nothing without our origin; an oceano vessel's path is a PathUplink.
        if isinstance(v.path, PathUplink) and not origin_pending:
            # A window longer than what is left of the GCS slot would run into the first vessel's.
            fit = (
                budget - WINDOW_OVERHEAD_BYTES - (SIGNATURE_BYTES if key is not None else 0)
            ) // WINDOW_POINT_BYTES
            if fit < MIN_WINDOW_POINTS:
                return None, []
            if (
                v.fused is not None and not v.path.windows_acked
            ):  # the boat may be past its start by now
                v.path.start_near(float(v.fused.x_m), float(v.fused.y_m))
            window, events = v.path.next_frame(
                now_s, cycle, WINDOW_AIRTIME_BYTES / plan.bytes_per_s, fit
            )
            if window is not None:
                self._window_sent_at[v.vid] = now_s
                return encoder.encode(window, key=key), events
            return None, events
        return None, []


__all__ = [
    "DEFAULT_DEPTH_LEND_SHARE",
    "MIN_FRAME_BYTES",
    "SMALLEST_WINDOW_BYTES",
    "GcsTransmitter",
    "UplinkGate",
]
