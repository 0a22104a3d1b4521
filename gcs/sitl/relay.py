"""``oceano link``'s shell: real UDP sockets or pty serial devices on both sides, the radio model
in between.

:class:`simulator.radio_relay.RelayCore` decides what the radio delivers and when; :func:`serve`
binds or connects the two endpoints, hands the core every datagram with the wall-clock time it
arrived, sends what the core releases and stops on an event. Endpoints are link URLs as pymavlink
writes them (parsed by :func:`gcs.link.urls.parse_url`): ``udpin:HOST:PORT`` listens (peers are
learnt from what arrives), ``udpout:HOST:PORT`` sends to a fixed peer from an ephemeral port.
``serial-pty`` makes a pseudo-terminal pair (:func:`gcs.link.pty.open_pty`): the relay holds the
master, and the GCS or the boats open the slave (``/dev/pts/N``) with pyserial as they would a USB
radio; ``serial-pty:PATH`` also puts a symlink at ``PATH`` to it (a stable name, as udev's
``/dev/serial/by-id``), which also lets it be unplugged and plugged in again (``replug``). A pty
side's reads are bursts as datagrams are; what the relay writes
while nobody holds the slave open waits in the pty (a few kB) and beyond that is dropped and
counted (``pty_dropped``), as a radio's serial output is. With ``stamp_bound_s`` the relay reads
the senders' stamps (:class:`simulator.radio_relay.StampPolicy`; ``oceano link --stamps``): the
stamps and the relay's clock are both CLOCK_MONOTONIC (:func:`time.monotonic`), the policy's epoch
the relay's time 0.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable

from gcs.link.pty import PtyPair, open_pty
from gcs.link.urls import LinkUrl, LinkUrlError, parse_url
from simulator.errors import RelayError
from simulator.radio import BOATS, GCS, RadioChannel, RadioModel, RadioParams
from simulator.radio_relay import Address, RelayCore, StampPolicy

PTY = "serial-pty"


class Endpoint(LinkUrl):
    """One side of the relay: a ``udpin`` or ``udpout`` link URL, or ``serial-pty[:PATH]``."""

    @classmethod
    def parse(cls, url: str) -> Endpoint:
        """Parse a relay side; raises :class:`~simulator.errors.RelayError`."""
        text = url.strip()
        if text == PTY or text.startswith(PTY + ":"):
            return cls(PTY, device=text[len(PTY) + 1 :])
        try:
            link = parse_url(url)
        except LinkUrlError as exc:
            raise RelayError(
                f"{exc} (a relay side is udpin:HOST:PORT, udpout:HOST:PORT or serial-pty[:PATH])"
            ) from None
        if link.scheme not in ("udpin", "udpout"):
            raise RelayError(
                f"endpoint {url!r}: expected udpin:HOST:PORT, udpout:HOST:PORT or serial-pty[:PATH]"
            )
        return cls(link.scheme, link.host, link.port)


class _PtySide:
    """A pty side: reads of the master are the side's bursts, writes go to its master."""

    def __init__(
        self,
        loop: asyncio.AbstractEventLoop,
        pty: PtyPair,
        side: str,
        on_datagram: Callable[[str, Address, bytes], None],
    ) -> None:
        self.loop = loop
        self.pty = pty
        self.side = side
        self.on_datagram = on_datagram
        self.dropped = 0
        self.replugs = 0
        loop.add_reader(pty.master, self._readable)

    @property
    def address(self) -> str:
        return self.pty.name

    def _readable(self) -> None:
        data = self.pty.read()
        if data:
            self.on_datagram(self.side, self.pty.name, data)

    def sendto(self, data: bytes, addr: Address) -> None:
        self.dropped += len(data) - self.pty.write(data)

    def replug(self) -> bool:
        """Unplug the device and plug a new one in at the same path (a side linked at a PATH
        only: a bare /dev/pts/N would not come back under its name). False when not linked."""
        path = self.pty.link_path
        if path is None:
            return False
        self.close()
        self.pty = open_pty(path)
        self.loop.add_reader(self.pty.master, self._readable)
        self.replugs += 1
        return True

    def close(self) -> None:
        self.loop.remove_reader(self.pty.master)
        self.pty.close()


class _Side(asyncio.DatagramProtocol):
    def __init__(self, side: str, on_datagram: Callable[[str, Address, bytes], None]) -> None:
        self.side = side
        self.on_datagram = on_datagram
        self.transport: asyncio.DatagramTransport | None = None

    def connection_made(self, transport) -> None:
        self.transport = transport

    def datagram_received(self, data: bytes, addr) -> None:
        self.on_datagram(self.side, (addr[0], addr[1]), data)

    def error_received(self, exc: Exception) -> None:
        # ICMP port-unreachable from a peer that is not up yet: a radio would not notice.
        pass


async def _open(loop: asyncio.AbstractEventLoop, ep: Endpoint, side: str, cb):
    if ep.scheme == PTY:
        try:
            return _PtySide(loop, open_pty(ep.device or None), side, cb)
        except OSError as exc:
            raise RelayError(f"{side} side {PTY}: {exc}") from exc
    try:
        if ep.scheme == "udpin":
            transport, _ = await loop.create_datagram_endpoint(
                lambda: _Side(side, cb), local_addr=(ep.host, ep.port)
            )
            return transport
        transport, _ = await loop.create_datagram_endpoint(
            lambda: _Side(side, cb), local_addr=("0.0.0.0", 0)
        )
        return transport
    except OSError as exc:
        raise RelayError(f"{side} side {ep.scheme}:{ep.host}:{ep.port}: {exc}") from exc


async def serve(
    boats_side: str,
    gcs_side: str,
    params: RadioParams | None = None,
    *,
    seed: int = 0,
    stop: asyncio.Event | None = None,
    on_ready: Callable[[dict[str, Address]], None] | None = None,
    wall: Callable[[], float] = time.monotonic,
    radio: RadioModel | None = None,
    replug: asyncio.Event | None = None,
    stamp_bound_s: float | None = None,
) -> RelayCore:
    """Run the relay until ``stop`` is set; return the core (its channel holds the stats).

    Parameters
    ----------
    boats_side, gcs_side : str
        Endpoint URLs.
    params : RadioParams
        The transparent channel's (when ``radio`` is not given).
    seed : int
    stop : asyncio.Event, optional
        Set it to stop; without it the relay runs until cancelled.
    on_ready : callable, optional
        Called with the local addresses ``{"boats": (host, port), "gcs": (host, port)}``
        once both sides are open (useful with port 0); a pty side's is its device path.
    wall : callable
        Monotonic clock (s) that drives the radio model.
    radio : RadioModel, optional
        The radio profile (:func:`simulator.radio.make_radio`); default the transparent
        channel of ``params`` and ``seed``.
    replug : asyncio.Event, optional
        Each time it is set, every pty side linked at a PATH is unplugged and plugged in again
        (a new pty, the same PATH; ``oceano link`` sets it on SIGUSR1), and the event cleared:
        what a USB radio pulled out and put back does to the process that has it open.
    stamp_bound_s : float, optional
        Read the senders' stamps, believed up to this many wall seconds before arrival (every
        burst is then held as long); None: every datagram timed at arrival. ``wall`` must then
        be CLOCK_MONOTONIC, the senders' clock.
    """
    ep_b, ep_g = Endpoint.parse(boats_side), Endpoint.parse(gcs_side)
    t0 = wall()
    core = RelayCore(
        RadioChannel(params, seed) if radio is None else radio,
        gcs_peer=(ep_g.host, ep_g.port) if ep_g.scheme == "udpout" else None,
        boats_peer=(ep_b.host, ep_b.port) if ep_b.scheme == "udpout" else None,
        stamps=None if stamp_bound_s is None else StampPolicy(t0, stamp_bound_s),
    )
    loop = asyncio.get_running_loop()
    wake = asyncio.Event()

    def on_datagram(side: str, addr: Address, data: bytes) -> None:
        core.datagram_received(wall() - t0, side, addr, data)
        wake.set()

    tb = await _open(loop, ep_b, BOATS, on_datagram)
    try:
        tg = await _open(loop, ep_g, GCS, on_datagram)
    except BaseException:
        tb.close()
        raise
    transports = {BOATS: tb, GCS: tg}
    for side, t in transports.items():
        if isinstance(t, _PtySide):  # the one host of a serial side: known before it speaks
            (core.boat_peers if side == BOATS else core.gcs_peers).append(t.address)
    stop = asyncio.Event() if stop is None else stop
    try:
        if on_ready is not None:
            on_ready({side: _address(t) for side, t in transports.items()})
        stop_task = asyncio.ensure_future(stop.wait())
        while not stop.is_set():
            for side, addr, data in core.poll(wall() - t0):
                transports[side].sendto(data, addr)
            nxt = core.next_event_s()
            timeout = None if nxt is None else max(0.0, nxt - (wall() - t0))
            wake.clear()
            wake_task = asyncio.ensure_future(wake.wait())
            waits = {wake_task, stop_task}
            if replug is not None:
                waits.add(asyncio.ensure_future(replug.wait()))
            await asyncio.wait(waits, timeout=timeout, return_when=asyncio.FIRST_COMPLETED)
            for task in waits - {stop_task}:
                task.cancel()
            if replug is not None and replug.is_set():
                replug.clear()
                for t in transports.values():
                    if isinstance(t, _PtySide):
                        t.replug()
        stop_task.cancel()
    finally:
        tb.close()
        tg.close()
        ptys = [t for t in transports.values() if isinstance(t, _PtySide)]
        core.pty_dropped = sum(t.dropped for t in ptys)
        core.pty_replugs = sum(t.replugs for t in ptys)
    return core


def _address(transport) -> Address:
    if isinstance(transport, _PtySide):
        return transport.address
    return tuple(transport.get_extra_info("sockname")[:2])


__all__ = ["PTY", "Endpoint", "serve"]
