"""MAVLink out: whom a ``udpin`` endpoint of the vehicle proxy (:mod:`gcs.proxy`) answers.

The proxy shows every fused vessel as its own MAVLink system; on a ``udpin`` endpoint its
clients are the peers a :class:`PeerTable` holds (sans-IO: judgements and time in, decisions out).

A ``udpin`` endpoint answers a datagram with every vessel's frames, twice a second, for as long
as it remembers the sender: an amplifier. So the table only takes a sender (one host and port)
that sent a valid MAVLink frame, at most :data:`MAX_PEERS` of them and :data:`MAX_PER_HOST` of
one host's ports, and forgets one after :data:`SILENCE_S` without a valid frame (a ground station
sends a HEARTBEAT every second). UDP source addresses can be forged, so this bounds the
reflection rather than ending it: at most ``MAX_PEERS`` targets, each for ``SILENCE_S`` after
its last frame.

When the endpoint signs (``signed=True``), a frame with a checksum is not enough: a peer is a
client once one of its frames passed the signature check (``offer(peer, True, ...)``). Unsigned
peers (read-only clients) go into a smaller share, ``max_unsigned`` overall and ``max_per_host``
per host, and never push out a signed one; a signed newcomer takes the place of the stalest
unsigned peer, so sixteen unsigned sockets cannot lock the operators out.
"""

from __future__ import annotations

from dataclasses import dataclass

from dialect.stream import Frame, FrameParser

MAX_PEERS = 16  # ground stations on one MAVLink-out endpoint at most
MAX_PER_HOST = (
    4  # ports of one host among them (signed peers aside): one host cannot fill the table
)
MAX_UNSIGNED = (
    8  # with signing: unsigned (read-only) peers at most, so signed ones always have room
)
SILENCE_S = 5.0  # a peer's five missed 1 Hz heartbeats: it is forgotten
# A peer heard within this is never evicted for a newcomer (one heartbeat period and a half).
ACTIVE_S = 1.5


Peer = tuple[str, int]


@dataclass(frozen=True)
class PeerAdmitted:
    peer: Peer


@dataclass(frozen=True)
class PeerRefused:
    """No valid MAVLink frame in the datagram, not signed, or the table (or the host's share) full
    of active peers."""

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
    refused: int = (
        0  # every refusal; the reasons below are parts of it (the rest: no valid frame, or full)
    )
    refused_unsigned: int = (
        0  # signing endpoint: no authenticated frame, and no room (or none) for readers
    )
    refused_host: int = 0  # the host already holds max_per_host active peers
    evicted: int = 0
    forgotten: int = 0


class PeerTable:
    """The peers a ``udpin`` MAVLink-out endpoint answers; judgements and time in, decisions out.

    Parameters
    ----------
    max_peers : int
        Peers held at most. A newcomer when the table is full takes the place of the quietest
        peer, unless every peer was heard within ``active_s``: then the newcomer is refused, so
        a sender with many ports cannot push out the ground stations that are in use.
    silence_s : float
        A peer without a valid frame for this long is forgotten (:meth:`expire`).
    active_s : float
        A peer heard within this (s) is never evicted for a newcomer of its own standing.
    max_per_host : int
        Ports of one host held at most (signed peers are not counted): a fifth port of a host
        takes the place of that host's quietest, on the same terms as above.
    signed : bool
        The endpoint signs: a peer is admitted as a client only by an authenticated frame, and
        at most ``max_unsigned`` unsigned (read-only) peers are held; 0: none.
    """

    def __init__(
        self,
        max_peers: int = MAX_PEERS,
        silence_s: float = SILENCE_S,
        active_s: float = ACTIVE_S,
        max_per_host: int = MAX_PER_HOST,
        signed: bool = False,
        max_unsigned: int = MAX_UNSIGNED,
    ) -> None:
        if max_peers < 1:
            raise ValueError(f"max_peers = {max_peers!r}: need at least 1")
        if max_per_host < 1:
            raise ValueError(f"max_per_host = {max_per_host!r}: need at least 1")
        if max_unsigned < 0:
            raise ValueError(f"max_unsigned = {max_unsigned!r}: need at least 0")
        self.max_peers = max_peers
        self.silence_s = silence_s
        self.active_s = active_s
        self.max_per_host = max_per_host
        self.signed = signed
        self.max_unsigned = min(max_unsigned, max_peers) if signed else max_peers
        self._last: dict[Peer, float] = {}  # peer -> time of its last valid frame (s)
        self._trusted: set[Peer] = (
            set()
        )  # signing endpoint: the peers admitted by an authenticated frame
        self._parser = FrameParser(datagram=True)  # datagram mode keeps nothing between datagrams
        self.stats = PeerStats()

    def __len__(self) -> int:
        return len(self._last)

    @property
    def peers(self) -> list[Peer]:
        return list(self._last)

    def is_signed(self, peer: Peer) -> bool:
        """Whether ``peer`` was admitted by an authenticated frame (signing endpoints only)."""
        return peer in self._trusted

    def receive(self, peer: Peer, data: bytes, now_s: float) -> list[PeerEvent]:
        """A datagram from ``peer`` at ``now_s``, judged by its checksums alone (an endpoint without
        signing)."""
        return self.offer(
            peer,
            False if any(isinstance(e, Frame) for e in self._parser.feed(data)) else None,
            now_s,
        )

    def offer(self, peer: Peer, authenticated: bool | None, now_s: float) -> list[PeerEvent]:
        """A datagram from ``peer`` at ``now_s`` that held an authenticated frame (True), only
        valid unsigned ones (False), or no valid frame (None)."""
        if authenticated is None:
            if peer in self._last:
                return []  # a known peer's odd datagram: it keeps its place until it falls silent
            return self._refuse(peer, "no valid MAVLink frame")
        trusted = bool(authenticated) and self.signed
        if peer in self._last:
            self._last[peer] = now_s
            if trusted:
                self._trusted.add(
                    peer
                )  # a reader that signs now is a client: out of the readers' share
            return []
        if trusted:
            return self._admit_trusted(peer, now_s)
        if self.signed and self.max_unsigned == 0:
            self.stats.refused_unsigned += 1
            return self._refuse(peer, "not signed")
        events: list[PeerEvent] = []  # each step below that evicts one leaves room for the next
        host = [p for p in self._unsigned() if p[0] == peer[0]]
        if len(host) >= self.max_per_host and not self._make_room(host, now_s, events):
            self.stats.refused_host += 1
            return self._refuse(peer, f"{self.max_per_host} active peers of host {peer[0]}")
        if (
            self.signed
            and len(self._unsigned()) >= self.max_unsigned
            and not self._make_room(self._unsigned(), now_s, events)
        ):
            self.stats.refused_unsigned += 1
            return self._refuse(peer, f"{self.max_unsigned} active unsigned peers")
        if len(self._last) >= self.max_peers:
            among = self._unsigned()  # a signed peer never makes room for an unsigned one
            if not among or not self._make_room(among, now_s, events):
                return self._refuse(peer, f"{self.max_peers} active peers")
        return self._add(peer, now_s, events)

    def _unsigned(self) -> list[Peer]:
        """The peers not admitted by an authenticated frame (every peer of a table without
        signing)."""
        return [p for p in self._last if p not in self._trusted]

    def _admit_trusted(self, peer: Peer, now_s: float) -> list[PeerEvent]:
        """A signed newcomer: the stalest unsigned peer makes room, else the quietest signed one if
        silent."""
        events: list[PeerEvent] = []
        if len(self._last) >= self.max_peers:
            unsigned = self._unsigned()
            if unsigned:
                self._evict(min(unsigned, key=self._last.__getitem__), now_s, events)
            elif not self._make_room(list(self._last), now_s, events):
                return self._refuse(peer, f"{self.max_peers} active signed peers")
        self._trusted.add(peer)
        return self._add(peer, now_s, events)

    def _make_room(self, among: list[Peer], now_s: float, events: list[PeerEvent]) -> bool:
        """Evict the quietest of ``among`` if it has been silent ``active_s``; whether it was."""
        quietest = min(among, key=self._last.__getitem__)
        if now_s - self._last[quietest] < self.active_s:
            return False
        self._evict(quietest, now_s, events)
        return True

    def _evict(self, peer: Peer, now_s: float, events: list[PeerEvent]) -> None:
        events.append(PeerEvicted(peer, now_s - self._last.pop(peer)))
        self._trusted.discard(peer)
        self.stats.evicted += 1

    def _add(self, peer: Peer, now_s: float, events: list[PeerEvent]) -> list[PeerEvent]:
        self._last[peer] = now_s
        self.stats.admitted += 1
        events.append(PeerAdmitted(peer))
        return events

    def _refuse(self, peer: Peer, reason: str) -> list[PeerEvent]:
        self.stats.refused += 1
        return [PeerRefused(peer, reason)]

    def expire(self, now_s: float) -> list[PeerForgotten]:
        """Forget the peers silent for ``silence_s``; call before sending."""
        gone = [
            PeerForgotten(p, now_s - t)
            for p, t in self._last.items()
            if now_s - t >= self.silence_s
        ]
        for ev in gone:
            del self._last[ev.peer]
            self._trusted.discard(ev.peer)
        self.stats.forgotten += len(gone)
        return gone
