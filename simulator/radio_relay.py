"""The ``oceano link`` relay: real UDP on both sides, the radio model in between.

:class:`RelayCore` is sans-IO: datagrams in (with the time they arrived, on which side,
from which address) and datagrams out (to which address, when). Each datagram is one radio
burst. A boat is identified by its UDP source address, which is also its radio station, so
boats collide with each other and with the GCS but never with themselves; frames for the
boats side go to every boat address heard so far (a radio is a broadcast medium; MAVLink's
target ids sort out the rest). :func:`serve` is the thin asyncio transport that binds or
connects the two endpoints, drives the core with the wall clock and stops on an event.
Endpoints are written as pymavlink does: ``udpin:HOST:PORT`` listens (peers are learnt
from what arrives), ``udpout:HOST:PORT`` sends to a fixed peer from an ephemeral port.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

from simulator.errors import RelayError
from simulator.radio import BOATS, GCS, RadioChannel, RadioParams

Address = tuple[str, int]


@dataclass(frozen=True)
class Endpoint:
    """A parsed ``udpin:HOST:PORT`` or ``udpout:HOST:PORT``."""

    mode: str
    host: str
    port: int

    @classmethod
    def parse(cls, url: str) -> Endpoint:
        """Parse a pymavlink-style UDP URL (``udpin://HOST:PORT`` is accepted too)."""
        scheme, sep, rest = url.partition(":")
        rest = rest.removeprefix("//")
        host, sep2, port = rest.rpartition(":")
        if scheme not in ("udpin", "udpout") or not sep or not sep2 or not host:
            raise RelayError(f"endpoint {url!r}: expected udpin:HOST:PORT or udpout:HOST:PORT")
        try:
            port_n = int(port)
        except ValueError:
            raise RelayError(f"endpoint {url!r}: port {port!r} is not a number") from None
        if not 0 <= port_n <= 65535:
            raise RelayError(f"endpoint {url!r}: port {port_n} outside 0..65535")
        return cls(scheme, host, port_n)


class RelayCore:
    """Radio relay logic without sockets.

    Parameters
    ----------
    channel : RadioChannel
    gcs_peer : (host, port), optional
        Fixed GCS address (``udpout``); otherwise learnt from what the GCS sends.
    boats_peer : (host, port), optional
        Fixed boat address (``udpout`` on the boats side).
    """

    def __init__(self, channel: RadioChannel, gcs_peer: Address | None = None,
                 boats_peer: Address | None = None) -> None:
        self.channel = channel
        self.gcs_peers: list[Address] = [gcs_peer] if gcs_peer else []
        self.boat_peers: list[Address] = [boats_peer] if boats_peer else []

    def datagram_received(self, t_s: float, side: str, addr: Address, data: bytes) -> None:
        """A datagram arrived from ``addr`` on ``side`` at ``t_s``."""
        peers = self.boat_peers if side == BOATS else self.gcs_peers
        if addr not in peers:
            peers.append(addr)
        self.channel.transmit(t_s, side, data, station=(side, addr))

    def poll(self, t_s: float) -> list[tuple[str, Address, bytes]]:
        """Datagrams to send now: ``(side, address, data)``."""
        out = []
        for d in self.channel.deliveries(t_s):
            peers = self.boat_peers if d.side == BOATS else self.gcs_peers
            out.extend((d.side, addr, d.data) for addr in peers)
        return out

    def next_event_s(self) -> float | None:
        """When :meth:`poll` should next be called (None: when something arrives)."""
        return self.channel.next_event_s()


class _Side(asyncio.DatagramProtocol):
    def __init__(self, side: str, on_datagram: Callable[[str, Address, bytes], None]) -> None:
        self.side = side
        self.on_datagram = on_datagram
        self.transport: asyncio.DatagramTransport | None = None

    def connection_made(self, transport) -> None:  # type: ignore[override]
        self.transport = transport

    def datagram_received(self, data: bytes, addr) -> None:  # type: ignore[override]
        self.on_datagram(self.side, (addr[0], addr[1]), data)

    def error_received(self, exc: Exception) -> None:  # type: ignore[override]
        # ICMP port-unreachable from a peer that is not up yet: a radio would not notice.
        pass


async def _open(loop: asyncio.AbstractEventLoop, ep: Endpoint, side: str, cb) -> tuple[asyncio.DatagramTransport, _Side]:
    try:
        if ep.mode == "udpin":
            return await loop.create_datagram_endpoint(lambda: _Side(side, cb), local_addr=(ep.host, ep.port))
        return await loop.create_datagram_endpoint(lambda: _Side(side, cb), local_addr=("0.0.0.0", 0))
    except OSError as exc:
        raise RelayError(f"{side} side {ep.mode}:{ep.host}:{ep.port}: {exc}") from exc


async def serve(
    boats_side: str,
    gcs_side: str,
    params: RadioParams | None = None,
    *,
    seed: int = 0,
    stop: asyncio.Event | None = None,
    on_ready: Callable[[dict[str, Address]], None] | None = None,
    wall: Callable[[], float] = time.monotonic,
) -> RelayCore:
    """Run the relay until ``stop`` is set; return the core (its channel holds the stats).

    Parameters
    ----------
    boats_side, gcs_side : str
        Endpoint URLs.
    params : RadioParams
    seed : int
    stop : asyncio.Event, optional
        Set it to stop; without it the relay runs until cancelled.
    on_ready : callable, optional
        Called with the local addresses ``{"boats": (host, port), "gcs": (host, port)}``
        once both sockets are open (useful with port 0).
    wall : callable
        Monotonic clock (s) that drives the radio model.
    """
    ep_b, ep_g = Endpoint.parse(boats_side), Endpoint.parse(gcs_side)
    core = RelayCore(
        RadioChannel(params, seed),
        gcs_peer=(ep_g.host, ep_g.port) if ep_g.mode == "udpout" else None,
        boats_peer=(ep_b.host, ep_b.port) if ep_b.mode == "udpout" else None,
    )
    loop = asyncio.get_running_loop()
    t0 = wall()
    wake = asyncio.Event()

    def on_datagram(side: str, addr: Address, data: bytes) -> None:
        core.datagram_received(wall() - t0, side, addr, data)
        wake.set()

    tb, pb = await _open(loop, ep_b, BOATS, on_datagram)
    try:
        tg, pg = await _open(loop, ep_g, GCS, on_datagram)
    except BaseException:
        tb.close()
        raise
    transports = {BOATS: tb, GCS: tg}
    stop = asyncio.Event() if stop is None else stop
    try:
        if on_ready is not None:
            on_ready({BOATS: tb.get_extra_info("sockname")[:2], GCS: tg.get_extra_info("sockname")[:2]})
        stop_task = asyncio.ensure_future(stop.wait())
        while not stop.is_set():
            for side, addr, data in core.poll(wall() - t0):
                transports[side].sendto(data, addr)
            nxt = core.next_event_s()
            timeout = None if nxt is None else max(0.0, nxt - (wall() - t0))
            wake.clear()
            wake_task = asyncio.ensure_future(wake.wait())
            await asyncio.wait({wake_task, stop_task}, timeout=timeout,
                               return_when=asyncio.FIRST_COMPLETED)
            wake_task.cancel()
        stop_task.cancel()
    finally:
        tb.close()
        tg.close()
    return core


def stats_report(core: RelayCore, elapsed_s: float) -> dict:
    """Statistics of a relay run as a JSON-ready dictionary."""
    d = core.channel.stats.as_dict(elapsed_s if elapsed_s > 0 and math.isfinite(elapsed_s) else None)
    d["capacity_bytes_per_s"] = core.channel.params.bytes_per_s
    d["boat_peers"] = [f"{h}:{p}" for h, p in core.boat_peers]
    d["gcs_peers"] = [f"{h}:{p}" for h, p in core.gcs_peers]
    return d
