"""One network's radio channel as the core runs it: its plan, its cycle, whose turn it is.

Each MAVLink network is one radio channel with its own time-division plan
(:mod:`gcs.linkplan`), its own frame sequence (the GCS's :class:`~dialect.stream.Encoder` for
it) and its own cycle. :class:`Channel` keeps what the core tracks of one: the vessels in the
registry on it (``members``), the plan and its id, the traffic it was planned for, the phase
of its cycle, where the next uplink round robin starts, and when it last asked and got a
replan. It is sans-IO and takes the time from its caller, like :class:`gcs.registry.Registry`;
the core (:class:`gcs.core.GcsCore`) holds one per network and does the planning and sending.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TypeVar

from dialect.stream import Encoder

from ..linkplan import ChannelPlan
from ..registry import VesselRecord
from ..vessel_id import STRIDE

#: A network is replanned at most this often: a plan goes out in the network's next cycle, so
#: planning more often than a few times a cycle changes nothing on the air.
REPLAN_MIN_INTERVAL_S = 0.25
#: A released slot's vessel is named in the join windows this long (s): a window costs 31 B
#: more while any is; a boat that hears no beacon for as long as the release takes drops its
#: slot by itself (:attr:`simulator.vehicle.config.VehicleConfig.plan_timeout_s`).
RELEASED_LISTED_S = 120.0
MAX_RELEASED_LISTED = 16

T = TypeVar("T")


class Channel:
    """The state of one network's channel (see the module docstring)."""

    def __init__(self, network: int, encoder: Encoder) -> None:
        self.network = network
        self.encoder = encoder  # each channel sees its own sequence
        self.members: set[int] = set()  # vessel ids in the registry
        self.plan: ChannelPlan | None = None
        self.plan_id = 0  # of the latest plan made (its slots may still be on the way)
        self.plan_key: tuple | None = None  # (sysid, kind) of the traffic the plan was made for
        self.next_cycle_s: float | None = None
        self.rr = 0  # round-robin start of the uplink
        self.replan_due: float | None = None  # time of the latest reason to replan
        self.last_replan_s = -math.inf
        self.cycles = 0  # cycles run: the join window is offered every few
        self.released_at: dict[int, float] = {}  # system id -> when its slot was released (listed in windows)
        self.cycle_start_s: float | None = None  # of the cycle :meth:`cycle_due` last started

    # ---------------------------------------------------------------- replanning
    def ask_replan(self, now_s: float) -> None:
        self.replan_due = now_s

    def replan_time(self, now_s: float | None) -> float | None:
        """When a requested replan may run now (``now_s`` None: at the time it was asked), else None."""
        if self.replan_due is None:
            return None
        t = self.replan_due if now_s is None else max(now_s, self.replan_due)
        return t if t - self.last_replan_s >= REPLAN_MIN_INTERVAL_S else None

    def replan_taken(self, now_s: float) -> None:
        """The requested replan runs at ``now_s``."""
        self.replan_due = None
        self.last_replan_s = now_s

    def next_plan_id(self, key: tuple) -> int:
        """A plan is being made for traffic ``key``: its id."""
        self.plan_key = key
        self.plan_id = self.plan_id % 65535 + 1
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

    def released(self, records: Mapping[int, VesselRecord], now_s: float, keep_s: float) -> bool:
        """Whether a vessel of the plan has been silent for ``keep_s`` (or forgotten).

        Vessels that join are replanned for when they are found; leaving is the only change
        this looks for, without building the traffic of the whole fleet (1 ms a second).
        """
        base = self.network * STRIDE
        for sysid, _ in self.plan_key or ():
            r = records.get(base + sysid)
            if r is None or now_s - r.last_seen_s > keep_s:
                return True
        return False

    # -------------------------------------------------------------------- cycle
    def cycle_due(self, now_s: float) -> bool:
        """Whether a cycle starts now; if so the next is scheduled, keeping the cycle's phase
        and skipping whole cycles if the caller was late."""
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

    def round_robin(self, vessels: Sequence[T]) -> list[T]:
        """``vessels`` in this cycle's uplink order: each cycle starts one further along."""
        start = self.rr % len(vessels)
        self.rr += 1
        return [*vessels[start:], *vessels[:start]]

    def destinations(self, records: Mapping[int, VesselRecord]) -> list[tuple[str, object]]:
        """The (link, address) of every oceano vessel heard on the channel: where a beacon goes."""
        seen: dict[tuple[str, str], tuple[str, object]] = {}
        for vid in self.members:
            r = records[vid]
            if r.kind == "oceano" and not r.lost:
                seen.setdefault((r.link, repr(r.addr)), (r.link, r.addr))
        return list(seen.values())


__all__ = ["Channel", "MAX_RELEASED_LISTED", "RELEASED_LISTED_S", "REPLAN_MIN_INTERVAL_S"]
