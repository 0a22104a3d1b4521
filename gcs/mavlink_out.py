"""MAVLink out: whom a ``udpin`` endpoint of the vehicle proxy (:mod:`gcs.proxy`) answers.

The proxy shows every fused vessel as its own MAVLink system; on a ``udpin`` endpoint its
clients are the peers a :class:`PeerTable` holds (sans-IO: datagrams and time in, decisions out).

A ``udpin`` endpoint answers a datagram with every vessel's frames, twice a second, for as long
as it remembers the sender: an amplifier. So the table only takes a sender (one host and port)
that sent a valid MAVLink frame, at most :data:`MAX_PEERS` of them, and forgets one after
:data:`SILENCE_S` without a valid frame (a ground station sends a HEARTBEAT every second).
UDP source addresses can be forged, so this bounds the reflection rather than ending it: at
most ``MAX_PEERS`` targets, each for ``SILENCE_S`` after its last frame.
"""

from __future__ import annotations

from dataclasses import dataclass

from dialect.stream import Frame, FrameParser

MAX_PEERS = 16  # ground stations on one MAVLink-out endpoint at most
SILENCE_S = 5.0  # a peer's five missed 1 Hz heartbeats: it is forgotten
ACTIVE_S = 1.5  # a peer heard within this is never evicted for a newcomer (one heartbeat period and a half)


Peer = tuple[str, int]


@dataclass(frozen=True)
class PeerAdmitted:
    peer: Peer


@dataclass(frozen=True)
class PeerRefused:
    """No valid MAVLink frame in the datagram, or the table full of active peers."""

    peer: Peer
    reason: str


@dataclass(frozen=True)
class PeerEvicted:
    """The quietest peer, dropped to make room for a newcomer."""

    peer: Peer
    silent_s: float


@dataclass(frozen=True)
class PeerForgotten:
    peer: Peer
    silent_s: float


PeerEvent = PeerAdmitted | PeerRefused | PeerEvicted | PeerForgotten


@dataclass
class PeerStats:
    admitted: int = 0
    refused: int = 0
    evicted: int = 0
    forgotten: int = 0


class PeerTable:
    """The peers a ``udpin`` MAVLink-out endpoint answers; datagrams and time in, decisions out.

    Parameters
    ----------
    max_peers : int
        Peers held at most. A newcomer when the table is full takes the place of the quietest
        peer, unless every peer was heard within ``active_s``: then the newcomer is refused, so
        a sender with many ports cannot push out the ground stations that are in use.
    silence_s : float
        A peer without a valid frame for this long is forgotten (:meth:`expire`).
    """

    def __init__(self, max_peers: int = MAX_PEERS, silence_s: float = SILENCE_S, active_s: float = ACTIVE_S) -> None:
        if max_peers < 1:
            raise ValueError(f"max_peers = {max_peers!r}: need at least 1")
        self.max_peers = max_peers
        self.silence_s = silence_s
        self.active_s = active_s
        self._last: dict[Peer, float] = {}  # peer -> time of its last valid frame (s)
        self._parser = FrameParser(datagram=True)  # datagram mode keeps nothing between datagrams
        self.stats = PeerStats()

    def __len__(self) -> int:
        return len(self._last)

    @property
    def peers(self) -> list[Peer]:
        return list(self._last)

    def receive(self, peer: Peer, data: bytes, now_s: float) -> list[PeerEvent]:
        """A datagram from ``peer`` at ``now_s``."""
        if not any(isinstance(e, Frame) for e in self._parser.feed(data)):
            if peer in self._last:
                return []  # a known peer's odd datagram: it keeps its place until it falls silent
            self.stats.refused += 1
            return [PeerRefused(peer, "no valid MAVLink frame")]
        if peer in self._last:
            self._last[peer] = now_s
            return []
        events: list[PeerEvent] = []
        if len(self._last) >= self.max_peers:
            quietest = min(self._last, key=self._last.__getitem__)
            silent_s = now_s - self._last[quietest]
            if silent_s < self.active_s:
                self.stats.refused += 1
                return [PeerRefused(peer, f"{self.max_peers} active peers")]
            del self._last[quietest]
            self.stats.evicted += 1
            events.append(PeerEvicted(quietest, silent_s))
        self._last[peer] = now_s
        self.stats.admitted += 1
        events.append(PeerAdmitted(peer))
        return events

    def expire(self, now_s: float) -> list[PeerForgotten]:
        """Forget the peers silent for ``silence_s``; call before sending."""
        gone = [PeerForgotten(p, now_s - t) for p, t in self._last.items() if now_s - t >= self.silence_s]
        for ev in gone:
            del self._last[ev.peer]
        self.stats.forgotten += len(gone)
        return gone
