"""The radio relay without sockets: the core that ``oceano link`` runs between its two sides.

:class:`RelayCore` is sans-IO: datagrams (or a serial device's reads) in, with the time they
arrived, on which side, from which address, and datagrams (writes) out, to which address, when.
Each datagram is one radio burst, handed to the radio model (any profile of
:mod:`simulator.radio`: the transparent channel, SiK, XBee). A delivery meant for one station
(a SiK radio's RADIO_STATUS to its own host, an XBee unicast) goes to that station's address
alone. A boat is identified by its source address, which is also its radio station, so
boats collide with each other and with the GCS but never with themselves; frames for the
boats side go to every boat address heard so far, frames for the GCS side to every GCS address
heard (a standby GCS beside the primary registers its radio with an empty datagram) (a radio is
a broadcast medium; MAVLink's target ids sort out the rest). The sockets, the URLs and the wall
clock are the shell's
(:mod:`gcs.sitl.relay`).

**Stamps from the source** (opt-in, :class:`StampPolicy`). The relay times a plain datagram by its
own clock at arrival, which puts a sender's scheduling delay on the emulated air: a simulator
whose loop ran late sends two boats' frames at once, and they collide there although each boat
kept its slot. A sender that says when it meant to send prefixes the datagram with a stamp
(:func:`stamp_datagram`: :data:`STAMP_MAGIC`, which no MAVLink frame (0xFD, 0xFE) nor XBee API
frame (0x7E) starts with, then that time as big-endian int64 nanoseconds of CLOCK_MONOTONIC).
The stamp is trusted within a bound: the burst goes on the air at the stamp, never later than its
arrival and never earlier than ``arrival − bound_s``. To place a late burst before bursts that
arrived earlier, the core holds every burst ``bound_s`` (a jitter buffer: each is handed to the
radio at ``t_eff`` once the relay's clock reaches ``t_eff + bound_s``, in ``t_eff`` order, and the
radio is settled only up to ``now − bound_s``), so deliveries come ``bound_s`` late; to a peer
that stamps, they are stamped with the time the radio delivered them (:attr:`Delivery.t_s`), so
that it can time them on its own clock. Plain datagrams (a stock boat, a real GCS) are timed at
arrival as before. Untrusted input: a datagram that starts with the magic but is too short to
hold a stamp, or whose stamp is negative, is refused (counted, not put on the air: it is no
MAVLink burst either). Without a policy nothing is parsed: every byte goes on the air as today.
"""

from __future__ import annotations

import heapq
import math
import struct
from dataclasses import dataclass

from simulator.errors import RelayError
from simulator.radio import BOATS, RadioModel

#: The first bytes of a stamped datagram (0x00 'O' 'c' 'T'): no MAVLink or XBee frame starts so.
STAMP_MAGIC = b"\x00OcT"
_STAMP = struct.Struct(">4sq")
#: Bytes a stamp adds in front of the burst.
STAMP_BYTES = _STAMP.size
_SLACK_S = 1e-6


def stamp_datagram(data: bytes, t_mono_s: float) -> bytes:
    """``data`` prefixed with the stamp of ``t_mono_s`` (CLOCK_MONOTONIC, s, >= 0)."""
    return _STAMP.pack(STAMP_MAGIC, round(t_mono_s * 1e9)) + data


def read_stamp(data: bytes) -> tuple[float | None, bytes]:
    """``(t_mono_s, burst)`` of a stamped datagram, ``(None, data)`` of a plain one.

    Raises
    ------
    RelayError
        The datagram starts with :data:`STAMP_MAGIC` but holds no whole stamp, or a negative one.
    """
    if not data.startswith(STAMP_MAGIC):
        return None, data
    if len(data) < STAMP_BYTES:
        raise RelayError(
            f"stamped datagram of {len(data)} B: a stamp is {STAMP_BYTES} B (magic, int64 ns)"
        )
    _, ns = _STAMP.unpack_from(data)
    if ns < 0:
        raise RelayError(f"stamp {ns} ns: CLOCK_MONOTONIC is never negative")
    return ns * 1e-9, data[STAMP_BYTES:]


@dataclass(frozen=True)
class StampPolicy:
    """How far the relay trusts the senders' stamps.

    Attributes
    ----------
    epoch_s : float
        The senders' clock (CLOCK_MONOTONIC, s) at the relay's time 0.
    bound_s : float
        A stamp is believed at most this far before its arrival (relay seconds, i.e. wall
        seconds in ``oceano link``), and every burst is held this long.
    """

    epoch_s: float
    bound_s: float = 0.02

    def __post_init__(self) -> None:
        if not (self.bound_s >= 0 and math.isfinite(self.bound_s)):
            raise RelayError(f"StampPolicy.bound_s = {self.bound_s!r}: must be finite and >= 0 (s)")


@dataclass
class StampStats:
    """What the relay did with stamps (times in relay seconds)."""

    stamped: int = 0  # bursts timed by their stamp
    plain: int = 0  # bursts timed at arrival
    clamped_early: int = 0  # stamp more than bound_s before arrival: placed at arrival - bound_s
    clamped_late: int = 0  # stamp after arrival: placed at arrival
    clamped_order: int = 0  # placed after a burst already on the air or a settled time
    refused: int = 0  # malformed stamps: not put on the air
    lead_sum_s: float = 0.0  # how late the stamped bursts arrived, summed (arrival - stamp)
    lead_max_s: float = 0.0
    delivered_stamped: int = 0  # deliveries stamped for peers that stamp


#: A UDP peer ``(host, port)``, or a serial device's path.
Address = tuple[str, int] | str


class RelayCore:
    """Radio relay logic without sockets.

    Parameters
    ----------
    channel : RadioModel
        The radio (:func:`simulator.radio.make_radio`).
    gcs_peer : (host, port), optional
        Fixed GCS address (``udpout``); otherwise learnt from what the GCS sends.
    boats_peer : (host, port), optional
        Fixed boat address (``udpout`` on the boats side).
    stamps : StampPolicy, optional
        Read the senders' stamps (see the module docstring); None: every datagram is timed at
        arrival and nothing is held.
    """

    def __init__(
        self,
        channel: RadioModel,
        gcs_peer: Address | None = None,
        boats_peer: Address | None = None,
        stamps: StampPolicy | None = None,
    ) -> None:
        self.channel = channel
        self.gcs_peers: list[Address] = [gcs_peer] if gcs_peer else []
        self.boat_peers: list[Address] = [boats_peer] if boats_peer else []
        self.pty_dropped = 0  # bytes a pty side could not take (the shell counts them)
        self.pty_replugs = 0  # pty sides unplugged and plugged in again
        self.stamps = stamps
        self.stamp_stats = StampStats()
        #: ``(side, address)`` of the peers that stamp: their deliveries are stamped too.
        self.stamped_peers: set[tuple[str, Address]] = set()
        # The jitter buffer: (t_eff, arrival order, side, address, burst), and the time up to
        # which the radio has been given bursts or settled (what it accepts next).
        self._held: list[tuple[float, int, str, Address, bytes]] = []
        self._arrivals = 0
        self._floor_s = -math.inf

    @property
    def hold_s(self) -> float:
        """How long a burst waits before it is handed to the radio (relay s)."""
        return 0.0 if self.stamps is None else self.stamps.bound_s

    def datagram_received(self, t_s: float, side: str, addr: Address, data: bytes) -> None:
        """A datagram arrived from ``addr`` on ``side`` at ``t_s``."""
        peers = self.boat_peers if side == BOATS else self.gcs_peers
        if addr not in peers:
            peers.append(addr)
        if self.stamps is None:
            if data:
                self.channel.transmit(t_s, side, data, station=(side, addr))
            return
        st = self.stamp_stats
        try:
            at, data = read_stamp(data)
        except RelayError:
            st.refused += 1
            return
        t_eff = t_s
        if at is None:
            st.plain += bool(data)
        else:
            self.stamped_peers.add((side, addr))
            t_eff = self._bounded(t_s, at - self.stamps.epoch_s, bool(data))
        if not data:
            # An empty datagram only says "I listen here" (a standby GCS's radio): nothing on the
            # air.
            return
        heapq.heappush(self._held, (t_eff, self._arrivals, side, addr, data))
        self._arrivals += 1

    def _bounded(self, arrival_s: float, stamp_s: float, count: bool) -> float:
        """The stamp held to ``[arrival − bound_s, arrival]``, counted."""
        assert self.stamps is not None
        st = self.stamp_stats
        lo = arrival_s - self.stamps.bound_s
        t = min(max(stamp_s, lo), arrival_s)
        if count:
            st.stamped += 1
            st.clamped_early += stamp_s < lo
            st.clamped_late += stamp_s > arrival_s
            lead = arrival_s - t
            st.lead_sum_s += lead
            st.lead_max_s = max(st.lead_max_s, lead)
        return t

    def _release(self, until_s: float) -> None:
        """Hand the radio the held bursts due by ``until_s``, in time order."""
        while self._held and self._held[0][0] <= until_s:
            t_eff, _, side, addr, data = heapq.heappop(self._held)
            t = max(t_eff, self._floor_s)
            self.stamp_stats.clamped_order += t > t_eff + _SLACK_S
            self.channel.transmit(t, side, data, station=(side, addr))
            self._floor_s = t

    def poll(self, t_s: float) -> list[tuple[str, Address, bytes]]:
        """Datagrams to send now: ``(side, address, data)``."""
        until = t_s
        if self.stamps is not None:
            # A µs of slack: the shell wakes at next_event_s(), which added the hold to a time
            # that subtracting it again may round to just before.
            until = t_s - self.hold_s + _SLACK_S
            self._release(until)
            self._floor_s = max(self._floor_s, until)
        out: list[tuple[str, Address, bytes]] = []
        for d in self.channel.deliveries(until):
            peers = self.boat_peers if d.side == BOATS else self.gcs_peers
            if d.to is not None:
                # A station is (side, address): the one host this delivery is for.
                to = d.to[1] if isinstance(d.to, tuple) and len(d.to) == 2 else d.to
                peers = [a for a in peers if a == to]
            for addr in peers:
                data = d.data
                if self.stamps is not None and (d.side, addr) in self.stamped_peers:
                    data = stamp_datagram(data, self.stamps.epoch_s + d.t_s)
                    self.stamp_stats.delivered_stamped += 1
                out.append((d.side, addr, data))
        return out

    def next_event_s(self) -> float | None:
        """When :meth:`poll` should next be called (None: when something arrives)."""
        times = [self._held[0][0]] if self._held else []
        nxt = self.channel.next_event_s()
        if nxt is not None:
            times.append(nxt)
        return min(times) + self.hold_s if times else None


def stats_report(core: RelayCore, elapsed_s: float, speed: float = 1.0) -> dict:
    """Statistics of a relay run as a JSON-ready dictionary.

    ``speed``: the relay emulated the radio ``speed`` times faster than the wall clock (its baud
    times ``speed``); ``elapsed_s`` is wall seconds. Times, rates and capacity are reported in
    simulated seconds (wall times ``speed``), so they read as the real radio's.
    """
    d = core.channel.stats.as_dict(
        elapsed_s if elapsed_s > 0 and math.isfinite(elapsed_s) else None
    )
    for key in ("airtime_s", "busy_s", "elapsed_s"):
        if key in d:
            d[key] = d[key] * speed
    if "throughput_bytes_per_s" in d:
        d["throughput_bytes_per_s"] = d["throughput_bytes_per_s"] / speed
    d["capacity_bytes_per_s"] = core.channel.capacity_bytes_per_s / speed
    d["pty_dropped"] = core.pty_dropped
    d["pty_replugs"] = core.pty_replugs
    d["speed"] = speed
    d["clock"] = "simulated"
    if core.stamps is not None:
        st = core.stamp_stats
        d["stamps"] = {
            "bound_ms_wall": core.stamps.bound_s * 1e3,
            "stamped": st.stamped,
            "plain": st.plain,
            "clamped_early": st.clamped_early,
            "clamped_late": st.clamped_late,
            "clamped_order": st.clamped_order,
            "refused": st.refused,
            "delivered_stamped": st.delivered_stamped,
            # how late the stamped bursts came, in simulated ms (as the link's other times)
            "lead_mean_ms": st.lead_sum_s / st.stamped * speed * 1e3 if st.stamped else 0.0,
            "lead_max_ms": st.lead_max_s * speed * 1e3,
        }
    d["boat_peers"] = [_peer(a) for a in core.boat_peers]
    d["gcs_peers"] = [_peer(a) for a in core.gcs_peers]
    return d


def _peer(addr: Address) -> str:
    return addr if isinstance(addr, str) else f"{addr[0]}:{addr[1]}"


__all__ = [
    "STAMP_BYTES",
    "STAMP_MAGIC",
    "Address",
    "RelayCore",
    "StampPolicy",
    "StampStats",
    "read_stamp",
    "stamp_datagram",
    "stats_report",
]
