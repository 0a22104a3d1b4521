"""The boat's transmit side: what waits to be sent, and when it may go on the air.

:class:`LinkSchedule` is the GCS's link plan (already on simulated time) and the phase its
beacon (the GCS HEARTBEAT) sets: the boat's time-division slot in each cycle; without a plan,
the minislot it asks for one in (:mod:`simulator.vehicle.join`).
:class:`Transmitter` holds two queues (acknowledgements, which are never dropped, and periodic
telemetry, bounded and refreshed in place by key) and the join request, and drains them on the
boat's turn (the request alone in its minislot while the boat asks for a slot): frame
``k`` starts when frame ``k − 1`` has left (its airtime at the radio's baud rate, at least
``min_gap_s``), and under a link plan only if it ends inside the slot it starts in. Without a
plan each burst waits a random time first (unscheduled ALOHA access). After them comes the
``filler`` (the depth summaries, :class:`simulator.vehicle.telemetry.DepthFrames`). Under a plan
with a depth slot (:mod:`gcs.core.linkplan`) it goes there, one frame packed to the slot's room,
and only in the cycle whose beacon named this boat (:meth:`LinkSchedule.depth_window`): a boat
that missed that beacon keeps quiet, as it cannot know whose turn it is. Under a plan without
one, only in its own slot after that slot's telemetry frame, in the room left (it never displaces
telemetry).
It packs and, with a key, signs the frames; it never touches a socket or a clock.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

import dialect as mav
from dialect.messages import LinkPlan
from dialect.signing import unix_to_ticks
from simulator.vehicle.config import VehicleConfig
from simulator.vehicle.join import Joining

BURST_GAP_S = 0.02  # a frame queued within this of the last one's end continues its burst


@runtime_checkable
class FitsSlot(Protocol):
    """A frame built when its slot comes, to at most ``max_bytes`` on the air."""

    def fit(self, max_bytes: int) -> None: ...

    def measure(self) -> int: ...

    def pack(self, mav_obj) -> bytes: ...


class Filler(FitsSlot, Protocol):
    """What goes after everything else, when it says it is ready (the depth summaries)."""

    def ready(self, now_s: float) -> bool: ...


class LinkSchedule:
    """The link plan in force (None: ask in join windows, or send freely) and the last beacon."""

    def __init__(
        self,
        joining: Joining | None = None,
        time_scale: float = 1.0,
        plan_timeout_s: float = math.inf,
    ) -> None:
        self.plan: LinkPlan | None = None  # times in simulated seconds
        self.beacon_s: float | None = None
        self.beacons = 0
        self.joining = joining
        self.time_scale = time_scale
        self.plan_timeout_s = plan_timeout_s
        self.plans_dropped: dict[
            str, int
        ] = {}  # why: "released" (named by the GCS), "silence", "cycle"
        self.depth_turn = 0  # whose turn in the depth slot the last beacon gave (0: nobody's)

    def drop_plan(self, why: str) -> None:
        """Give the slot up: the boat asks for one again (or, hearing no GCS, talks freely)."""
        self.plan = None
        self.plans_dropped[why] = self.plans_dropped.get(why, 0) + 1
        if self.joining is not None:
            self.joining.slotted()

    def expire(self, now_s: float) -> None:
        """Drop the plan after ``plan_timeout_s`` (times the time scale) without a beacon: the
        GCS releases the slot of a vessel it does not hear for as long, and may have given it
        to another; a boat that comes back in range then asks for a slot again."""
        if (
            self.plan is not None
            and self.beacon_s is not None
            and now_s - self.beacon_s > self.plan_timeout_s * self.time_scale
        ):
            self.drop_plan("silence")

    def asking(self, now_s: float) -> bool:
        """Without a plan, whether the boat asks for a slot in join windows (else it sends
        freely)."""
        return (
            self.plan is None
            and self.joining is not None
            and self.joining.active(now_s, self.time_scale)
        )

    def quiet(self, now_s: float) -> bool:
        """Without a plan: whether the periodic telemetry is held back (listening after switch-on,
        asking, or a window is due)."""
        j, k = self.joining, self.time_scale
        return (
            self.plan is None
            and j is not None
            and (j.listening(now_s, k) or j.active(now_s, k) or j.quiet(now_s, k))
        )

    def listening(self, now_s: float) -> bool:
        """Just switched on and no beacon heard: only the HEARTBEAT goes, freely."""
        return (
            self.plan is None
            and self.joining is not None
            and self.joining.listening(now_s, self.time_scale)
        )

    def holding(self, now_s: float) -> bool:
        """Without a plan, whether periodic telemetry already queued is held back too (a beacon
        was heard and its window may follow): only answers go, so that a plain GCS that sends
        HEARTBEATs but no window is answered (its commands, its mission protocol)."""
        return self.quiet(now_s) and not self.listening(now_s)

    def ask_window(self, now_s: float) -> tuple[float, float] | None:
        """The minislot the boat asks in, if it is still to come or under way."""
        att = self.joining.attempt if self.joining is not None else None
        return att if att is not None and att[1] > now_s + 1e-9 else None

    def beacon(self, now_s: float, custom_mode: int = 0) -> None:
        """The GCS's beacon at ``now_s``; ``custom_mode`` the cycle it says is in force (ms, 0:
        unsaid) and whose turn in the depth slot this cycle is
        (:meth:`dialect.messages.LinkPlan.beacon_fields`).

        A plan of another cycle is dropped: when the GCS changes the cycle every slot moves, and
        a boat still sending in its old one (its new plan not yet heard) sends into the others'
        slots and the GCS's own, where its new plan would come (the 12-boat demo, when the plan
        went from a 1 s to a 2 s cycle: three boats unheard for 30 s, then released)."""
        cycle_ms, self.depth_turn = LinkPlan.beacon_fields(custom_mode)
        if (
            self.plan is not None
            and cycle_ms
            and abs(cycle_ms - self.plan.cycle_s / self.time_scale * 1000) > 1.0
        ):
            self.drop_plan("cycle")
        self.beacon_s = now_s
        self.beacons += 1
        if self.joining is not None and self.plan is None:
            self.joining.beacon(now_s)

    def cycle_start(self, now_s: float) -> float | None:
        """Start of the cycle that contains ``now_s`` (None without a plan or a beacon).

        Without new beacons the last cycle's phase and period carry on.
        """
        plan = self.plan
        if plan is None or self.beacon_s is None:
            return None
        k = math.floor((now_s - self.beacon_s) / plan.cycle_s + 1e-12)
        return self.beacon_s + k * plan.cycle_s

    def slot_window(self, now_s: float) -> tuple[float, float] | None:
        """The transmit slot ``[start, end)`` that contains ``now_s``, or None.

        None also without a link plan (the boat then sends freely) or before the first
        beacon (it then holds everything back); check :attr:`plan` to tell them apart.
        """
        cycle = self.cycle_start(now_s)
        if cycle is None:
            return None
        start = cycle + self.plan.slot_start_s
        end = start + self.plan.slot_len_s
        if start - 1e-9 <= now_s < end:
            return start, end
        return None

    def depth_window(self, sysid: int) -> tuple[float, float] | None:
        """The depth slot ``[start, end)`` of the cycle the last beacon began, if the plan has one
        and that beacon gave its turn to ``sysid``; else None. Only that cycle's: a boat that
        missed a beacon does not know whose turn the cycle is, and keeps quiet."""
        plan = self.plan
        if plan is None or self.beacon_s is None or not plan.depth_slot_len_s:
            return None
        if self.depth_turn != sysid:
            return None
        start = self.beacon_s + plan.depth_slot_start_s
        return start, start + plan.depth_slot_len_s

    def next_slot_start(self, now_s: float) -> float | None:
        """When the next slot opens (None without a plan or a beacon)."""
        plan = self.plan
        if plan is None or self.beacon_s is None:
            return None
        k = math.floor((now_s - self.beacon_s) / plan.cycle_s)
        start = self.beacon_s + k * plan.cycle_s + plan.slot_start_s
        return start if start > now_s else start + plan.cycle_s


@dataclass
class _Out:
    msg: object
    ack: bool
    key: object = None
    length: int = 0  # packed length, computed when first needed (0: not yet)


class Transmitter:
    """Queues and the boat's turn on the channel.

    Parameters
    ----------
    sysid, compid : int
        Who the frames are from.
    config : VehicleConfig
        Baud rate, bits per byte, ``min_gap_s``, ``free_jitter_s`` and ``queue_frames``.
    schedule : LinkSchedule
        The slots (shared with the uplink handlers, which set the plan).
    seed : list of int
        Seeds the random access delay, so that boats differ and runs repeat.
    signing_key : bytes, optional
        Sign every frame with this key.
    signing_clock : callable, optional
        UTC (Unix s) for the signature timestamps; without it pymavlink's own count goes on.
    """

    def __init__(
        self,
        sysid: int,
        compid: int,
        config: VehicleConfig,
        schedule: LinkSchedule,
        *,
        seed: list[int],
        signing_key: bytes | None = None,
        signing_clock: Callable[[], float] | None = None,
    ) -> None:
        self.config = config
        self.schedule = schedule
        self.sysid = sysid
        self._mav = mav.MAVLink(None, sysid, compid)
        self._scratch = mav.MAVLink(
            None, sysid, compid
        )  # lengths without spending a sequence number
        self._signing_clock = signing_clock if signing_key is not None else None
        if signing_key is not None:
            for m in (
                self._mav,
                self._scratch,
            ):  # the scratch packer too: lengths include the signature
                m.signing.secret_key = signing_key
                m.signing.sign_outgoing = True
        self._acks: deque[_Out] = deque()
        self._telem: deque[_Out] = deque()
        self._request: _Out | None = None  # the join request, for the minislot the boat asks in
        self._busy_until = -math.inf
        # Without a link plan the boats share the channel unscheduled (pure ALOHA): each frame
        # waits a random time first, so boats stepped in lockstep do not collide every time.
        self._aloha = np.random.default_rng(seed)
        self._free_at: float | None = None
        #: Sent after everything else, when ready: the depth summaries (see the module docstring).
        self.filler: Filler | None = None
        self._telemetry_slot: float | None = None  # the slot whose telemetry frame went
        self._depth_sent: float | None = None  # the depth slot (its start) a frame went in
        self.stats = {"frames_out": 0, "bytes_out": 0, "telemetry_dropped": 0, "requests_missed": 0}

    def set_signing_key(self, key: bytes) -> None:
        """Sign from the next frame on with ``key`` (a key rotation of a transmitter that signs)."""
        for m in (self._mav, self._scratch):
            m.signing.secret_key = bytes(key)

    def queue(self, msg, *, ack: bool = False, key: object = None) -> None:
        """Queue ``msg``: as an acknowledgement (first out, never dropped) or as telemetry.

        Telemetry with a ``key`` replaces a queued message of the same key.
        """
        out = _Out(msg, ack, key)
        if ack:
            self._acks.append(out)
            return
        if key is not None:
            for old in self._telem:
                if old.key == key:
                    # A newer value of a periodic message takes the older one's place in the
                    # queue, so that under load it is not pushed back behind every batch.
                    old.msg, old.length = msg, 0
                    return
        if len(self._telem) >= self.config.queue_frames:
            self._telem.popleft()
            self.stats["telemetry_dropped"] += 1
        self._telem.append(out)

    def queue_request(self, msg) -> None:
        """The request to send in the minislot the boat asks in (replaces one not yet sent)."""
        self._request = _Out(msg, True)

    def discard(self, key: object) -> None:
        """Drop the queued telemetry of ``key`` (not yet sent)."""
        self._telem = deque(o for o in self._telem if o.key != key)

    def holds(self, msg) -> bool:
        """Whether ``msg`` still waits in a queue (it may have been dropped)."""
        return any(o.msg is msg for o in self._telem) or any(o.msg is msg for o in self._acks)

    def airtime_s(self, nbytes: int) -> float:
        """Seconds the transmitter needs for ``nbytes``."""
        return nbytes * self.config.bits_per_byte / self.config.baud

    @property
    def queued(self) -> tuple[int, int]:
        """(acknowledgements, telemetry frames) waiting."""
        return len(self._acks), len(self._telem)

    def drain(self, now_s: float, horizon_s: float = 0.0) -> list[bytes]:
        """The frames that start before ``now_s + horizon_s`` (see :meth:`VehicleCore.poll`)."""
        schedule = self.schedule
        if schedule.asking(now_s):
            # Joining: nothing goes but the request, in the minislot the boat asks in; the GCS's
            # beacon, window and uplink, and the other boats' requests, are not run over.
            return self._drain_request(now_s, horizon_s)
        holding = schedule.holding(now_s)
        frames: list[bytes] = []
        frames += self._drain_queues(now_s, horizon_s, holding)
        plan = schedule.plan
        if plan is not None and plan.depth_slot_len_s:
            if self.filler is not None:
                frames += self._drain_depth_slot(now_s, horizon_s)
        elif self.filler is not None and not holding and not self._acks and not self._telem:
            frames += self._drain_filler(now_s, horizon_s)
        return frames

    def _drain_depth_slot(self, now_s: float, horizon_s: float) -> list[bytes]:
        """The filler, once, in the depth slot of a cycle whose beacon gave this boat its turn."""
        filler = self.filler
        assert filler is not None
        window = self.schedule.depth_window(self.sysid)
        if window is None or self._depth_sent == round(window[0], 6):
            return []
        start = max(now_s, self._busy_until, window[0])
        if start > now_s + horizon_s + 1e-9 or start >= window[1] or not filler.ready(now_s):
            return []
        room = self._capped(
            int((window[1] - start) * self.config.baud / self.config.bits_per_byte + 1e-6)
        )
        if self._mav.signing.sign_outgoing:
            room -= 13  # the filler measures its frame unsigned
        filler.fit(room)
        n = filler.measure()
        if not n or n > room:
            return []
        self._depth_sent = round(window[0], 6)
        frame = self._pack(filler)
        self._busy_until = start + max(self.airtime_s(len(frame)), self.config.min_gap_s)
        return [frame]

    def _drain_filler(self, now_s: float, horizon_s: float) -> list[bytes]:
        """The filler, once, in the room the slot has left after its telemetry frame."""
        filler = self.filler
        assert filler is not None
        if not filler.ready(now_s):
            return []
        start = max(now_s, self._busy_until)
        if start > now_s + horizon_s + 1e-9:
            return []
        room = 248 + 25  # a whole frame without a plan
        if self.schedule.plan is not None:
            window = self.schedule.slot_window(start)
            if window is None or self._telemetry_slot != round(window[0], 6):
                return []  # not in a slot, or this slot's telemetry has not gone yet
            room = int((window[1] - start) * self.config.baud / self.config.bits_per_byte)
        room = self._capped(room)
        if self._mav.signing.sign_outgoing:
            room -= 13  # the filler measures its frame unsigned
        filler.fit(room)
        n = filler.measure()
        if not n or n > room:
            return []
        frame = self._pack(filler)
        self._busy_until = start + max(self.airtime_s(len(frame)), self.config.min_gap_s)
        return [frame]

    def _drain_queues(self, now_s: float, horizon_s: float, holding: bool) -> list[bytes]:
        schedule = self.schedule
        frames: list[bytes] = []
        while self._acks or (self._telem and not holding):
            start = max(now_s, self._busy_until)
            if start > now_s + horizon_s + 1e-9:
                break  # the transmitter is still busy with the previous frame
            plan = schedule.plan
            if plan is not None:
                window = schedule.slot_window(start)
                if window is None:
                    nxt = schedule.next_slot_start(start)
                    if nxt is None or nxt > now_s + horizon_s + 1e-9:
                        break
                    start = nxt
                    window = (nxt, nxt + plan.slot_len_s)
                slot_end = window[1]
            else:
                slot_end = math.inf
                if self._free_at is None and start > self._busy_until + BURST_GAP_S:
                    # The transmitter was idle: a new burst starts after a random wait; frames
                    # already queued behind it follow back to back, as a radio sends its buffer.
                    self._free_at = start + float(
                        self._aloha.uniform(0.0, self.config.free_jitter_s)
                    )
                elif self._free_at is None:
                    self._free_at = start
                if self._free_at > now_s + horizon_s + 1e-9:
                    break
                start = max(start, self._free_at)
            q = self._acks if self._acks else self._telem
            out = q[0]
            if isinstance(out.msg, FitsSlot):
                # Built for what is left of the slot: late in it, or longer than planned, it sheds
                # its oldest samples rather than wait a cycle or run into the next boat's slot;
                # and never longer than the radio's packet.
                room = math.inf
                if slot_end < math.inf:
                    room = int((slot_end - start) * self.config.baud / self.config.bits_per_byte)
                if room < math.inf or self.config.max_frame_bytes is not None:
                    out.msg.fit(self._capped(room, unsigned=True))
                out.length = out.msg.measure()
            if not out.length:
                out.length = len(out.msg.pack(self._scratch))
            air = self.airtime_s(out.length)
            slotted = plan is not None
            oversize = slotted and air > slot_end - window[0] + 1e-9
            if oversize and not out.ack:
                q.popleft()  # could never fit a slot: drop it rather than block the queue
                self.stats["telemetry_dropped"] += 1
                continue
            if start + air > slot_end + 1e-9 and not (oversize and start <= window[0] + 1e-9):
                # Not enough of this slot left: the frame waits for the next one. (An
                # acknowledgement longer than a whole slot goes at a slot's start anyway.)
                self._busy_until = slot_end
                continue
            q.popleft()
            frames.append(self._pack(out.msg))
            if not out.ack and plan is not None:
                self._telemetry_slot = round(window[0], 6)
            self._busy_until = start + max(self.airtime_s(len(frames[-1])), self.config.min_gap_s)
            self._free_at = None
        return frames

    def _drain_request(self, now_s: float, horizon_s: float) -> list[bytes]:
        """Joining: the request alone, in the minislot the boat asks in; a request that no longer
        fits its minislot is dropped (a later window brings another)."""
        out, window = self._request, self.schedule.ask_window(now_s)
        if out is None or window is None:
            return []
        start = max(now_s, self._busy_until, window[0])
        if start > now_s + horizon_s + 1e-9:
            return []
        self._request = None
        frame = self._pack(out.msg)
        if start + self.airtime_s(len(frame)) > window[1] + 1e-9:
            self.stats["requests_missed"] += (
                1  # packed (a sequence number spent) but never on the air
            )
            return []
        self._busy_until = start + max(self.airtime_s(len(frame)), self.config.min_gap_s)
        return [frame]

    def _capped(self, room: float, unsigned: bool = False) -> int:
        """``room`` (B) held to ``max_frame_bytes``; ``unsigned``: as a frame measured without its
        signature (13 B) must be to fit once signed."""
        cap = self.config.max_frame_bytes
        if cap is not None:
            sig = 13 if unsigned and self._mav.signing.sign_outgoing else 0
            room = min(room, cap - sig)
        return int(room) if room < math.inf else 248 + 25

    def _pack(self, msg) -> bytes:
        if self._signing_clock is not None:
            sig = self._mav.signing
            sig.timestamp = max(sig.timestamp, unix_to_ticks(self._signing_clock()))
        frame = bytes(msg.pack(self._mav))
        self._mav.seq = (self._mav.seq + 1) % 256
        self.stats["frames_out"] += 1
        self.stats["bytes_out"] += len(frame)
        return frame

    def next_wakeup_s(self, now_s: float) -> float:
        """Earliest time after which :meth:`drain` may return something new (a hint)."""
        t = now_s + 0.05
        if self.schedule.asking(now_s):
            window = self.schedule.ask_window(now_s)
            return (
                max(now_s, self._busy_until, window[0])
                if window is not None and self._request
                else t
            )
        if self._acks or self._telem:
            t = min(t, max(self._busy_until, now_s))
            if self.schedule.plan is None and self._free_at is not None:
                t = max(t, self._free_at)
            if self.schedule.plan is not None and self.schedule.slot_window(now_s) is None:
                nxt = self.schedule.next_slot_start(now_s)
                if nxt is not None:
                    t = max(t, nxt)
        depth = self.schedule.depth_window(self.sysid) if self.filler is not None else None
        if depth is not None and depth[1] > now_s and self._depth_sent != round(depth[0], 6):
            t = min(t, max(now_s, depth[0]))  # this cycle's turn in the depth slot
        return t


__all__ = ["BURST_GAP_S", "Filler", "FitsSlot", "LinkSchedule", "Transmitter"]
