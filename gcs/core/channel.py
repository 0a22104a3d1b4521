"""One network's radio channel as the core runs it: its plan, its cycle, whose turn it is.

Each MAVLink network is one radio channel with its own time-division plan
(:mod:`gcs.core.linkplan`), its own frame sequence (the GCS's :class:`~dialect.stream.Encoder` for
it) and its own cycle. :class:`Channel` keeps what the core tracks of one: the vessels in the
registry on it (``members``), the plan and its id, the traffic it was planned for, the phase
of its cycle, where the next uplink round robin starts, and when it last asked and got a
replan. It is sans-IO and takes the time from its caller, like :class:`gcs.core.registry.Registry`;
the core (:class:`gcs.core.GcsCore`) holds one per network and does the planning and sending.

A restarted GCS takes its plan back from the state DB (:meth:`Channel.restore`), but not the
phase of its cycle: its clock and its first tick are its own. The boats keep to the old phase
(each times its slot from the last beacon it heard) until they hear a beacon again, so a beacon
sent at a phase of its own lands in their slots: collided, unheard, and the boats never re-phase
(4 boats at 5 % loss: 210 collisions and 26 s to the last boat found, as the plan timed out).
Instead the channel listens first (:data:`PHASE_LISTEN_CYCLES` at most) and adopts the phase
the boats keep, from the first frames heard in their slots (:meth:`heard_in_slot`): its first
beacon comes where they expect one, and every boat that hears it keeps its slot.

On a plan with a depth slot (:mod:`gcs.core.linkplan`) the channel also keeps whose turn it is:
:meth:`Channel.depth_turn` goes round the plan's slots in order and names the next vessel that
may send in it this cycle (one that holds the plan in force), or 0, the GCS's own turn.

The GCS may also take a turn that is a vessel's, **lending the depth slot to its uplink** when the
uplink has more waiting than its own slot holds (:mod:`gcs.core.transmit`): the uplink is bursty
(a survey's routes at its start, infill, replans, a fleet's setup) and the depth cells can wait
(each boat queues its closed cells, :class:`simulator.vehicle.telemetry.DepthFrames`). A lent
cycle moves no vessel's turn on: the round robin resumes where it stood, so every vessel's depth
waits one cycle more and none loses its turn to another. :meth:`Channel.lend_depth` bounds it with
a credit: every cycle of a depth slot earns ``share`` of a turn, a lent cycle spends a whole one,
and the credit is kept to a round of the turns (``share`` × the plan's vessels, at least one).
Over any run of ``W`` cycles the GCS then takes at most ``share`` × ``W`` of them and a round's
worth more (a survey's start, after a quiet round, goes out in consecutive cycles), and each
vessel's depth drains at ``1 - share`` of its slot's share at the worst (a sustained uplink),
never at none.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TypeVar

import numpy as np

from dialect.stream import Encoder
from dialect.wrap import next_id

from ..vessel_id import vessel_id
from .linkplan import HEARTBEAT_BYTES, SIGNATURE_BYTES, ChannelPlan
from .registry import LinkPresence

#: A network is replanned at most this often: a plan goes out in the network's next cycle, so
#: planning more often than a few times a cycle changes nothing on the air.
REPLAN_MIN_INTERVAL_S = 0.25
#: A released slot's vessel is named in the join windows this long (s). The listing is for a boat
#: that still hears the GCS but is not heard (out of the GCS's range, or sending into another
#: slot): hearing its id it drops the slot, which the new plan may have given to another boat. A
#: boat that hears no beacon for 30 s drops its slot by itself
#: (:attr:`simulator.vehicle.config.VehicleConfig.plan_timeout_s`), as long as the release took.
RELEASED_LISTED_S = 120.0
MAX_RELEASED_LISTED = 16
#: A window that names released slots is 33 B longer (its 32 B ``joined`` list goes untrimmed,
#: then one a slot): 53 B for one slot, of the 84 B uplink a 4-boat plan with the 10x demo's guard
#: (0.04 s) keeps, which left no room for a 48 B path window: no path window went to any boat for
#: the 120 s of the listing. So a cycle names them only when the uplink keeps room for the
#: smallest path window after them, else only every this many cycles (:mod:`gcs.core.transmit`):
#: the path windows go in the others. At a 1 s cycle that still names a released slot
#: 24 times in its 120 s: a boat that hears the GCS at 50 % loss misses all of them with
#: probability 0.5^24 = 6e-8 (at 5 % loss, 6e-32).
RELEASED_EVERY_CYCLES = 5
#: A restored channel listens this many of its cycles at most for the phase its boats keep, then
#: starts on its own (the boats may have dropped their slots, or be out of range).
PHASE_LISTEN_CYCLES = 2.0
#: Estimates of the cycle's start from frames heard in their slots agree to within this share of
#: the cycle: each is late by its sender's lateness, the link's latency and our event loop's (on a
#: loaded machine at 2x, arrivals spread over a third of the cycle).
PHASE_SPREAD = 0.35
MAX_PHASE_ESTIMATES = 256


def boats_phase(starts_s: Sequence[float], cycle_s: float, spread: float = PHASE_SPREAD) -> float:
    """The cycle start most of ``starts_s`` agree on: the earliest of the largest group of them
    within ``spread`` of a cycle after it (each estimate is late, never early, by its delays; one
    far off is a boat that gave its slot up and sends freely). Compared modulo ``cycle_s``;
    returns one of ``starts_s``."""
    phases = np.mod(np.asarray(starts_s, float), cycle_s)
    ahead = np.mod(phases[None, :] - phases[:, None], cycle_s)  # [i, j]: how far j lies after i
    counts = (ahead <= spread * cycle_s).sum(axis=1)
    best = np.flatnonzero(counts == counts.max())
    # of groups as large, the one whose estimates lie closest together
    tight = [ahead[i][ahead[i] <= spread * cycle_s].max() for i in best]
    return float(starts_s[int(best[int(np.argmin(tight))])])


T = TypeVar("T")


class Channel:
    """The state of one network's channel (see the module docstring)."""

    def __init__(self, network: int, encoder: Encoder) -> None:
        self.network = network
        self.encoder = encoder  # each channel sees its own sequence
        self.members: set[int] = set()  # vessel ids in the registry
        self.plan: ChannelPlan | None = None
        self.plan_id = 0  # of the latest plan made (its slots may still be on the way)
        #: (sysid, kind) of the traffic the plan was made for
        self.plan_key: tuple[tuple[int, str], ...] | None = None
        self.next_cycle_s: float | None = None
        self.rr = 0  # round-robin start of the uplink
        self.replan_due: float | None = None  # time of the latest reason to replan
        self.last_replan_s = -math.inf
        self.cycles = 0  # cycles run: the join window is offered every few
        self.released_at: dict[
            int, float
        ] = {}  # system id -> when its slot was released (listed in windows)
        self.cycle_start_s: float | None = None  # of the cycle :meth:`cycle_due` last started
        self.listen_until_s: float | None = (
            None  # restored: the boats' phase is listened for until then
        )
        self.phase_s: float | None = None  # restored: a cycle start of the boats' phase, as heard
        self._phases: list[float] = []  # restored: the cycle starts the frames heard in slots imply
        self._phase_heard_s = 0.0  # when the first of them was heard
        self.phase_adopted: bool | None = (
            None  # restored: whether the boats' phase was taken (None: not restored)
        )
        self.depth_next = 0  # the slot index the depth slot's round robin tries first
        self.lend_credit = 0.0  # depth turns the GCS may still take (see lend_depth)
        self.lend_rr = 0  # where a lent cycle's uplink round robin starts (gcs.core.transmit)

    # ---------------------------------------------------------------- replanning
    def ask_replan(self, now_s: float) -> None:
        self.replan_due = now_s

    def replan_time(self, now_s: float | None) -> float | None:
        """When a requested replan may run now (``now_s`` None: at the time it was asked), else
        None."""
        if self.replan_due is None:
            return None
        t = self.replan_due if now_s is None else max(now_s, self.replan_due)
        return t if t - self.last_replan_s >= REPLAN_MIN_INTERVAL_S else None

    def replan_taken(self, now_s: float) -> None:
        """The requested replan runs at ``now_s``."""
        self.replan_due = None
        self.last_replan_s = now_s

    def next_plan_id(self, key: tuple[tuple[int, str], ...]) -> int:
        """A plan is being made for traffic ``key``: its id."""
        self.plan_key = key
        self.plan_id = next_id(self.plan_id)
        return self.plan_id

    def release(self, gone: Sequence[int], planned: Sequence[int], now_s: float) -> None:
        """A new plan: ``gone`` left it (their slots released), ``planned`` hold a slot in it."""
        for sysid in gone:
            self.released_at[sysid] = now_s
        for sysid in planned:
            self.released_at.pop(sysid, None)

    def released_ids(self, now_s: float) -> tuple[int, ...]:
        """The vessels whose slot was released within :data:`RELEASED_LISTED_S`, latest first
        (at most :data:`MAX_RELEASED_LISTED`): what a join window names."""
        for sysid in [s for s, t in self.released_at.items() if now_s - t > RELEASED_LISTED_S]:
            del self.released_at[sysid]
        latest = sorted(self.released_at, key=lambda s: -self.released_at[s])
        return tuple(latest[:MAX_RELEASED_LISTED])

    def install(self, plan: ChannelPlan, now_s: float) -> None:
        self.plan = plan
        if self.next_cycle_s is None:
            self.next_cycle_s = now_s

    def restore(self, plan: ChannelPlan) -> None:
        """Run ``plan`` again (a previous run's, kept in the state DB), at the phase the boats keep:
        nothing is sent before it is heard (:meth:`heard_in_slot`) or :data:`PHASE_LISTEN_CYCLES`
        have gone by since the first :meth:`cycle_due` (a process takes a while from reading its
        state to running: 1 s of wall time, 5 cycles of a GCS 5x faster)."""
        self.plan, self.plan_id = plan, plan.plan_id
        self.plan_key = tuple((s.sysid, "oceano") for s in plan.slots)
        self.next_cycle_s = None
        self.listen_until_s = math.inf  # from the first cycle_due
        self.phase_s, self.phase_adopted = None, False

    def heard_in_slot(self, sysid: int, plan_id: int | None, nbytes: int, now_s: float) -> None:
        """While listening: a telemetry frame of ``sysid``, which holds plan ``plan_id``, ended at
        ``now_s``, ``nbytes`` into its datagram. If that plan is ours, the boat began its slot
        ``slot.start_s`` after the end of the beacon it heard, so that beacon began the frames'
        and the beacon's airtime before that."""
        plan = self.plan
        if self.listen_until_s is None or plan is None or plan_id != plan.plan_id:
            return
        slot = plan.slot_of(sysid)
        if slot is None or len(self._phases) >= MAX_PHASE_ESTIMATES:
            return
        beacon = HEARTBEAT_BYTES + (SIGNATURE_BYTES if self.encoder.signing_key is not None else 0)
        self._phases.append(now_s - (nbytes + beacon) / plan.bytes_per_s - slot.start_s)
        if len(self._phases) == 1:
            self._phase_heard_s = now_s

    def _listened(self, plan: ChannelPlan, until_s: float, now_s: float) -> bool:
        """While listening (to ``plan``'s boats, until ``until_s``), whether the first cycle starts
        now (it is then scheduled): a cycle after the first frame heard in a slot (every boat has
        been heard once), at the phase they keep."""
        c = plan.cycle_s
        if until_s == math.inf:
            until_s = self.listen_until_s = now_s + PHASE_LISTEN_CYCLES * c
        if self._phases:
            if now_s < self._phase_heard_s + c:
                return False
            self.phase_s = boats_phase(self._phases, c)
            self.next_cycle_s = self.phase_s + c * math.ceil((now_s - self.phase_s) / c)
            self.phase_adopted = True
        elif now_s < until_s:
            return False
        else:
            self.next_cycle_s = now_s  # nobody heard in a slot: start at a phase of our own
        self.listen_until_s = None
        return True

    def released(self, records: Mapping[int, LinkPresence], now_s: float, keep_s: float) -> bool:
        """Whether a vessel of the plan has been silent for ``keep_s`` (or forgotten).

        Vessels that join are replanned for when they are found; leaving is the only change
        this looks for, without building the traffic of the whole fleet (1 ms a second).
        """
        for sysid, _ in self.plan_key or ():
            r = records.get(vessel_id(self.network, sysid))
            if r is None or now_s - r.last_seen_s > keep_s:
                return True
        return False

    # -------------------------------------------------------------------- cycle
    def cycle_due(self, now_s: float) -> bool:
        """Whether a cycle starts now; if so the next is scheduled, keeping the cycle's phase
        and skipping whole cycles if the caller was late."""
        if (
            self.listen_until_s is not None
            and self.plan is not None
            and not self._listened(self.plan, self.listen_until_s, now_s)
        ):
            return False
        due = self.next_cycle_s
        if self.plan is None or due is None or now_s < due:
            return False
        missed = math.floor((now_s - due) / self.plan.cycle_s)
        self.cycle_start_s = due + missed * self.plan.cycle_s
        self.next_cycle_s = self.cycle_start_s + self.plan.cycle_s
        return True

    def restart_cycle(self) -> None:
        """The cycle that :meth:`cycle_due` just started runs on a plan installed since: the next
        one starts a cycle of that plan after this one's start."""
        if self.plan is not None and self.cycle_start_s is not None:
            self.next_cycle_s = self.cycle_start_s + self.plan.cycle_s

    def depth_turn(self, plan: ChannelPlan, eligible: set[int]) -> int:
        """The system id whose turn in ``plan``'s depth slot this cycle is: the next in slot order
        of ``eligible`` (the vessels that hold ``plan``), or 0 when none is (the GCS's turn)."""
        n = len(plan.slots)
        for k in range(n):
            i = (self.depth_next + k) % n
            if plan.slots[i].sysid in eligible:
                self.depth_next = (i + 1) % n
                return plan.slots[i].sysid
        return 0

    def lend_depth(self, plan: ChannelPlan, share: float, wanted: bool) -> bool:
        """A cycle of ``plan``'s depth slot in which a vessel's turn is due: whether the GCS takes
        it for its uplink (``wanted``: the uplink has more waiting than its own slot holds). The
        cycle earns ``share`` (0..1) of a turn, kept to ``max(1, share × vessels)``; a turn taken
        spends one (see the module docstring)."""
        if share <= 0:
            return False
        cap = max(1.0, share * len(plan.slots))
        self.lend_credit = min(cap, self.lend_credit + share)
        if wanted and self.lend_credit >= 1.0 - 1e-9:
            self.lend_credit -= 1.0
            return True
        return False

    def round_robin(self, vessels: Sequence[T]) -> list[T]:
        """``vessels`` in this cycle's uplink order: each cycle starts one further along."""
        start = self.rr % len(vessels)
        self.rr += 1
        return [*vessels[start:], *vessels[:start]]

    def destinations(self, records: Mapping[int, LinkPresence]) -> list[tuple[str, object]]:
        """The (link, address) of every oceano vessel heard on the channel: where a beacon goes."""
        seen: dict[tuple[str, str], tuple[str, object]] = {}
        for vid in self.members:
            r = records[vid]
            if r.kind == "oceano" and not r.lost and r.heard:  # (one not yet heard has no address)
                seen.setdefault((r.link, repr(r.addr)), (r.link, r.addr))
        return list(seen.values())


__all__ = [
    "MAX_RELEASED_LISTED",
    "PHASE_LISTEN_CYCLES",
    "PHASE_SPREAD",
    "RELEASED_EVERY_CYCLES",
    "RELEASED_LISTED_S",
    "REPLAN_MIN_INTERVAL_S",
    "Channel",
    "boats_phase",
]
