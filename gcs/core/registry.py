"""The vessel registry: who is on the link, since when, and who went silent.

Keyed by vessel id (:mod:`gcs.vessel_id`: the MAVLink system id on network 0). A vessel is
*found* on its first frame, declared *lost* after a configurable silence (default 3 s) and
*found again* when it returns; after a longer silence (``retain_s``, default 10 min) it is
*gone*: the caller forgets it (its slot, its bus keys, its stored rows). A vessel a restarted GCS
takes back from its state DB (:meth:`Registry.restore`) starts *not yet heard*: neither found nor
lost, and not lost before a grace the caller gives; its first frame finds it. Two boats
configured with one system id on one network are an operator error: the registry reports it
when one id arrives from two addresses at once, or when its MAVLink sequence numbers keep running
backwards (two senders interleaving behind one relay).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

from dialect.wrap import UINT8_RANGE, serial_delta

from ..vessel_id import describe


@dataclass(frozen=True)
class VesselFound:
    vid: int
    again: bool  # it had been lost before


@dataclass(frozen=True)
class VesselLost:
    vid: int
    silent_s: float


@dataclass(frozen=True)
class VesselGone:
    """Silent for ``retain_s``: the registry has forgotten it."""

    vid: int
    silent_s: float


@dataclass(frozen=True)
class DuplicateSysid:
    vid: int
    detail: str


RegistryEvent = VesselFound | VesselLost | VesselGone | DuplicateSysid


@dataclass
class LinkPresence:
    """What the GCS knows of one vessel's presence on the link."""

    vid: int
    compid: int
    link: str
    addr: object
    kind: str
    first_seen_s: float
    last_seen_s: float
    lost: bool = False
    frames: int = 0
    seq_lost: int = 0  # frames missing by sequence number
    seq_backwards: int = 0
    last_seq: int | None = None
    duplicate: bool = False
    hold_until_s: float = -math.inf  # joining: not declared lost before this
    heard: bool = (
        True  # False: restored from a state DB and not heard since (no link or address yet)
    )
    _addr_seen: dict[tuple[str, object], float] = field(default_factory=dict, repr=False)
    _backwards_at: deque[float] = field(default_factory=lambda: deque(maxlen=8), repr=False)

    @property
    def loss(self) -> float:
        """Fraction of this vessel's frames missing by sequence number."""
        total = self.frames + self.seq_lost
        return self.seq_lost / total if total else 0.0


class Registry:
    """Vessel presence keyed by vessel id (sans-IO: the caller passes the time)."""

    def __init__(
        self,
        lost_after_s: float = 3.0,
        duplicate_window_s: float = 10.0,
        check_period_s: float = 0.05,
        retain_s: float = 600.0,
    ) -> None:
        if not lost_after_s > 0:
            raise ValueError(f"lost_after_s={lost_after_s!r}: must be > 0")
        if not retain_s > 0:
            raise ValueError(f"retain_s={retain_s!r}: must be > 0")
        self.lost_after_s = lost_after_s
        self.retain_s = retain_s
        # tick() scans every vessel; the GCS ticks at 100 Hz, and a silence of seconds needs
        # no finer check than this (with a thousand vessels a scan costs ~0.3 ms)
        self.check_period_s = check_period_s
        self._next_check_s = -float("inf")
        self.duplicate_window_s = duplicate_window_s
        self.vessels: dict[int, LinkPresence] = {}
        self.duplicates_reported = 0
        self.duplicate_frames = 0  # frames of an id heard from a second live address
        self.restored: dict[int, float] = {}  # restored, their grace (s) not started (no tick yet)

    def forget(self, vid: int) -> None:
        self.vessels.pop(vid, None)

    def hold(self, vid: int, until_s: float) -> None:
        """Do not declare ``vid`` lost before ``until_s``: it is joining, and waits in silence for
        its slot."""
        rec = self.vessels.get(vid)
        if rec is not None:
            rec.hold_until_s = until_s

    def restore(self, vid: int, kind: str, grace_s: float) -> None:
        """A vessel of a previous run, not yet heard by this one: it keeps its place (its slot), is
        not declared lost for ``grace_s`` from the next :meth:`tick` (a process takes a while from
        reading its state to running) and is *found* by its first frame."""
        if vid not in self.vessels:
            # (seen at 0 s, long ago, until the first tick: a time a status reply can carry)
            self.vessels[vid] = LinkPresence(
                vid, 0, "", None, kind, 0.0, 0.0, heard=False, hold_until_s=math.inf
            )
            self.restored[vid] = grace_s

    def seen(
        self,
        vid: int,
        compid: int,
        seq: int,
        link: str,
        addr: object,
        now_s: float,
        kind: str = "oceano",
    ) -> list[RegistryEvent]:
        """Record a frame from vessel ``vid``; return what that changes."""
        events: list[RegistryEvent] = []
        rec = self.vessels.get(vid)
        if rec is None:
            rec = LinkPresence(vid, compid, link, addr, kind, now_s, now_s)
            self.vessels[vid] = rec
            events.append(VesselFound(vid, again=False))
        elif not rec.heard:
            rec.heard, rec.lost, rec.first_seen_s = True, False, now_s
            events.append(VesselFound(vid, again=False))
        elif rec.lost:
            rec.lost = False
            events.append(VesselFound(vid, again=True))
        where = (link, addr)
        rec._addr_seen[where] = now_s
        live = [w for w, t in rec._addr_seen.items() if now_s - t <= self.lost_after_s]
        if (
            len(rec._addr_seen) > 2 * len(live) + 4
        ):  # bounded: addresses silent for long are dropped
            rec._addr_seen = {
                w: t for w, t in rec._addr_seen.items() if now_s - t <= self.lost_after_s
            }
        if len(live) > 1:
            self.duplicate_frames += 1
        if len(live) > 1 and not rec.duplicate:
            rec.duplicate = True
            events.append(
                DuplicateSysid(
                    vid, f"{describe(vid)}: one system id heard from {len(live)} addresses: {live}"
                )
            )
        if rec.last_seq is not None:
            gap = serial_delta(seq, rec.last_seq, UINT8_RANGE)  # 255 -> 0 is one step, no loss
            if gap <= 0:
                rec.seq_backwards += 1
                rec._backwards_at.append(now_s)
                recent = [t for t in rec._backwards_at if now_s - t <= self.duplicate_window_s]
                if len(recent) >= 4 and not rec.duplicate:
                    rec.duplicate = True
                    events.append(
                        DuplicateSysid(
                            vid,
                            f"{describe(vid)}: sequence numbers ran backwards "
                            f"{len(recent)} times in {self.duplicate_window_s:g} s "
                            "(two senders with one id?)",
                        )
                    )
            else:
                rec.seq_lost += gap - 1
        rec.last_seq = seq
        rec.frames += 1
        rec.last_seen_s = now_s
        rec.link, rec.addr, rec.compid = link, addr, compid
        if events:
            self.duplicates_reported += sum(isinstance(e, DuplicateSysid) for e in events)
        return events

    def tick(self, now_s: float) -> list[RegistryEvent]:
        """Declare lost every vessel silent for longer than ``lost_after_s`` (checked at most
        every ``check_period_s``)."""
        events: list[RegistryEvent] = []
        for vid, grace_s in self.restored.items():  # the first tick since they were restored
            if (rec := self.vessels.get(vid)) is not None and not rec.heard:
                rec.first_seen_s = rec.last_seen_s = now_s
                rec.hold_until_s = now_s + grace_s
        self.restored.clear()
        if now_s < self._next_check_s:
            return events
        self._next_check_s = now_s + self.check_period_s
        gone = []
        for rec in self.vessels.values():
            silent = now_s - rec.last_seen_s
            if not rec.lost and silent > self.lost_after_s and now_s >= rec.hold_until_s:
                rec.lost = True
                events.append(VesselLost(rec.vid, silent))
            if silent > max(self.retain_s, self.lost_after_s):
                gone.append(rec.vid)
                events.append(VesselGone(rec.vid, silent))
        for vid in gone:
            del self.vessels[vid]
        return events
