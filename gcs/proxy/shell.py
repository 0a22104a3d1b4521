"""The proxy's I/O shell: one MAVLink endpoint (``udpin``, ``udpout`` or ``tcpin``) on asyncio.

:class:`ProxyEndpoint` opens the link, decides who is a client, and moves bytes between the
link and the sans-IO :class:`~gcs.proxy.core.ProxyCore`. Who is a client: on ``udpout`` the one
fixed peer; on ``udpin`` a sender admitted by a :class:`gcs.proxy.mavlink_out.PeerTable` (a valid
MAVLink frame first, at most ``MAX_PEERS`` and ``MAX_PER_HOST`` of one host, forgotten after
``SILENCE_S`` of silence: a UDP source can be forged, so this bounds the reflection; when the
endpoint signs, a frame that passed the signature check first, and unsigned readers only in
their own smaller share); on ``tcpin`` every connection the link holds, each with a stream
parser. A datagram from a stranger is parsed and verified once (:meth:`ProxyCore.hear`), the
table judges its sender by that, and the core acts on the same frames if it was admitted.
Times are the GCS clock's (seconds), but for a client's silence: ground stations beat at 1 Hz
of wall time, so that is judged on ``peer_clock``.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterable

from ..link.transports import Link, TcpLink, open_link
from .core import Datagram, ProxyCore
from .mavlink_out import MAX_UNSIGNED, PeerAdmitted, PeerEvicted, PeerRefused, PeerTable

log = logging.getLogger("oceano.gcs.proxy")

_OUT = "udpout"  # the client key of a udpout endpoint's one peer
TICK_S = 0.05  # wall-rate s between the core's ticks (20 Hz; rates are at most 10 Hz of GCS time)


class ProxyEndpoint:
    """One endpoint of ``core``; call :meth:`tick` from the service loop."""

    def __init__(
        self,
        url: str,
        core: ProxyCore,
        clock: Callable[[], float],
        peer_clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.url = url
        self.core = core
        self.clock = clock
        self.peer_clock = peer_clock  # clients beat in wall time, whatever the GCS's time scale
        self.link: Link | None = None
        s = core.signing
        readers = (
            MAX_UNSIGNED if s is None or s.read_only_unsigned else 0
        )  # signing without readers: no share
        self.peers = PeerTable(signed=s is not None, max_unsigned=readers)
        self._refusals_logged = 0
        self._last_tick = -1e9

    @property
    def scheme(self) -> str:
        assert self.link is not None
        return self.link.url.scheme

    async def open(self) -> ProxyEndpoint:
        self.link = await open_link(self.url, self._on_data)
        if self.scheme == "udpout":
            self.core.add_client(_OUT, self.clock())
        return self

    @property
    def local_address(self) -> tuple[str, int]:
        assert self.link is not None
        return self.link.local_address

    def _on_data(self, data: bytes, addr) -> None:
        now = self.clock()
        scheme = self.scheme
        if scheme == "udpout":
            key = _OUT
        elif scheme == "udpin":
            if not isinstance(addr, tuple):
                return
            key = addr[:2]
            heard = self.core.hear(key, data)
            for ev in self.peers.offer(key, heard.authenticated, self.peer_clock()):
                if isinstance(ev, PeerAdmitted):
                    log.info("MAVLink proxy: client %s:%d", *ev.peer)
                    self.core.add_client(ev.peer, now)
                elif isinstance(ev, PeerEvicted):
                    log.info(
                        "MAVLink proxy: %s:%d evicted (silent %.1f s) for a newcomer",
                        *ev.peer,
                        ev.silent_s,
                    )
                    self.core.drop(ev.peer)
                elif (
                    isinstance(ev, PeerRefused)
                    and (heard.frames or heard.rejected)
                    and self._refusals_logged < 10
                ):
                    self._refusals_logged += 1  # a few, not one line per scanner's datagram
                    why = (
                        f"{heard.rejected} frames failed the signature check"
                        if heard.rejected
                        else ev.reason
                    )
                    log.info("MAVLink proxy: %s:%d refused (%s)", *ev.peer, why)
            if key in self.core.clients:
                self._send(self.core.act(heard, now))
            return
        else:  # tcpin / tcp: a byte stream per connection
            key = tuple(addr) if isinstance(addr, (tuple, list)) else addr
            if key not in self.core.clients:
                self.core.add_client(key, now, datagram=False)
        self._send(self.core.receive(key, data, now))

    def _send(self, out: Iterable[Datagram]) -> None:
        link = self.link
        if link is None:
            return
        for d in out:
            link.send(d.data, None if d.client == _OUT else d.client)

    def tick(self, now_s: float) -> None:
        # Paced in wall-rate time: a sped-up GCS does not tick its clients faster than 20 Hz.
        wall_s = self.peer_clock()
        if wall_s - self._last_tick < TICK_S or self.link is None:
            return
        self._last_tick = wall_s
        if self.scheme == "udpin":
            for ev in self.peers.expire(self.peer_clock()):
                log.info("MAVLink proxy: %s:%d forgotten (silent %.1f s)", *ev.peer, ev.silent_s)
                self.core.drop(ev.peer)
        elif isinstance(self.link, TcpLink):
            connected = set(map(tuple, self.link.peers))
            for key in [k for k in self.core.clients if k not in connected]:
                self.core.drop(key)
        if self.core.clients:  # nobody to answer: no views to make (a fleet of a thousand costs)
            self._send(self.core.tick(now_s, wall_s))

    def status(self) -> dict:
        v = self.core.verifier
        return {
            "url": self.url,
            "clients": len(self.core.clients),
            **vars(self.core.stats),
            "peers": {"peers": len(self.peers), **vars(self.peers.stats)},
            "signing": None if v is None else {"streams": len(v.streams), **v.counts},
        }

    def close(self) -> None:
        if self.link is not None:
            self.link.close()
            self.link = None


__all__ = ["ProxyEndpoint"]
