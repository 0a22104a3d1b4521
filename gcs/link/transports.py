"""Thin asyncio transports for MAVLink links: UDP (in/out) and serial ports.

A transport moves bytes and nothing else: it hands every datagram (or serial read) to a
callback with the peer address and sends bytes where it is told. Parsing, vessel state and
logging live in the sans-IO cores. Every process shell that opens a link (the GCS service, the
SITL fleet and the radio relay in :mod:`gcs.sitl`) opens it here; the URLs they name are parsed
by :func:`gcs.link.urls.parse_url` alone.
"""

from __future__ import annotations

import asyncio
import socket
import time
from collections.abc import Callable
from typing import Any

from gcs.errors import TransportError
from gcs.link.urls import LinkUrl, parse_url

Address = tuple[str, int] | str
OnData = Callable[[bytes, Address], None]


class UdpLink:
    """``udpin`` (bound, answers its peers) or ``udpout`` (sends to one peer) UDP link.

    A non-blocking socket read through the loop's reader callback: each time the socket is
    readable every queued datagram is handed on, not one per loop iteration as asyncio's
    datagram transport does, so a burst of datagrams reaches the core together and is fused in
    one pass. A wake-up ends when the socket is empty or after :attr:`BUDGET_S` of reading and
    handling, whichever is first: bounded by time, not by count, so a flood of costly
    datagrams cannot hold the loop (its timers, the fusion, the beacons) for longer than that.
    The kernel's queue is first in, first out, so a flooding sender cannot be sorted out before
    it is read; what keeps the genuine datagrams flowing is that every datagram, however it
    was made, costs the parser a bounded time (see :class:`dialect.stream.FrameParser`).
    """

    BUDGET_S = 0.005  # of reading per wake-up, then the loop runs its timers and comes back
    RCVBUF = 1 << 22  # bytes: a second of a thousand boats' telemetry waits in the kernel

    def __init__(self, url: LinkUrl, on_data: OnData) -> None:
        self.url = url
        self._on_data = on_data
        self._sock: socket.socket | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self.last_peer: tuple[str, int] | None = None
        self.rx_bytes = 0
        self.tx_bytes = 0
        self.errors = 0
        self.yields = 0  # wake-ups that ended on the time budget with datagrams maybe still queued

    async def open(self) -> UdpLink:
        self._loop = asyncio.get_running_loop()
        try:
            infos = await self._loop.getaddrinfo(self.url.host, self.url.port, type=socket.SOCK_DGRAM)
            family, _, _, _, address = infos[0]
            sock = socket.socket(family, socket.SOCK_DGRAM)
            try:
                sock.setblocking(False)
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, self.RCVBUF)
                if self.url.scheme == "udpin":
                    sock.bind(address)
                else:
                    sock.connect(address)
                    self.last_peer = (self.url.host, self.url.port)
            except OSError:
                sock.close()
                raise
        except OSError as exc:
            raise TransportError(f"{self.url}: {exc.strerror or exc}") from exc
        self._sock = sock
        self._loop.add_reader(sock.fileno(), self._readable)
        return self

    def _readable(self) -> None:
        sock = self._sock
        deadline = time.perf_counter() + self.BUDGET_S
        while sock is not None:  # None: closed by a callback
            try:
                data, addr = sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # ICMP port unreachable on a connected socket, and the like
                self.errors += 1
            else:
                self.last_peer = addr
                self.rx_bytes += len(data)
                self._on_data(data, addr)
                sock = self._sock
            if time.perf_counter() >= deadline:
                self.yields += 1  # the loop calls again at once if more is queued
                return

    @property
    def local_address(self) -> tuple[str, int]:
        if self._sock is None:
            raise TransportError(f"{self.url}: not open")
        return self._sock.getsockname()[:2]

    def send(self, data: bytes, addr: Address | None = None) -> bool:
        """Send to ``addr`` (udpin), or to the fixed/last peer; False when there is nobody yet
        (or the datagram could not be sent: counted in :attr:`errors`)."""
        if self._sock is None:
            return False
        try:
            if self.url.scheme == "udpout":
                self._sock.send(data)
            else:
                target = addr if isinstance(addr, tuple) else self.last_peer
                if target is None:
                    return False
                self._sock.sendto(data, target)
        except OSError:  # a full send buffer, or the peer's port unreachable
            self.errors += 1
            return False
        self.tx_bytes += len(data)
        return True

    def close(self) -> None:
        if self._sock is not None:
            sock, self._sock = self._sock, None
            if self._loop is not None and not self._loop.is_closed():
                self._loop.remove_reader(sock.fileno())
            sock.close()


class SerialLink:
    """A serial port (pyserial URL or device path) read through the event loop."""

    def __init__(self, url: LinkUrl, on_data: OnData) -> None:
        self.url = url
        self._on_data = on_data
        self._port: Any = None
        self.rx_bytes = 0
        self.tx_bytes = 0
        self.errors = 0

    async def open(self) -> SerialLink:
        import serial  # pyserial

        try:
            self._port = serial.serial_for_url(self.url.device, baudrate=self.url.baud, timeout=0,
                                               write_timeout=0)
        except (serial.SerialException, ValueError) as exc:
            raise TransportError(f"{self.url}: {exc}") from exc
        if hasattr(self._port, "fileno"):
            asyncio.get_running_loop().add_reader(self._port.fileno(), self._readable)
        return self

    def _readable(self) -> None:
        try:
            data = self._port.read(4096)
        except OSError:
            self.errors += 1
            return
        if data:
            self.rx_bytes += len(data)
            self._on_data(bytes(data), self.url.device)

    def send(self, data: bytes, addr: Address | None = None) -> bool:
        if self._port is None:
            return False
        try:
            self._port.write(data)
        except OSError:
            self.errors += 1
            return False
        self.tx_bytes += len(data)
        return True

    def close(self) -> None:
        if self._port is not None:
            try:
                asyncio.get_running_loop().remove_reader(self._port.fileno())
            except (RuntimeError, ValueError, OSError):
                pass
            self._port.close()
            self._port = None


Link = UdpLink | SerialLink


async def open_link(url: str | LinkUrl, on_data: OnData) -> Link:
    """Open the link a URL names; raises :class:`TransportError` or ``LinkUrlError``."""
    parsed = parse_url(url) if isinstance(url, str) else url
    link: Link = SerialLink(parsed, on_data) if parsed.scheme == "serial" else UdpLink(parsed, on_data)
    return await link.open()


def is_datagram(link: Link) -> bool:
    return isinstance(link, UdpLink)


__all__ = ["Address", "Link", "SerialLink", "TransportError", "UdpLink", "is_datagram", "open_link"]
