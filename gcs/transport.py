"""Thin asyncio transports for MAVLink links: UDP (in/out) and serial ports.

A transport moves bytes and nothing else: it hands every datagram (or serial read) to a
callback with the peer address and sends bytes where it is told. Parsing, vessel state and
logging live in the sans-IO cores. The SITL boat uses these transports too, so the project has
one implementation of MAVLink link URLs.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from typing import Any

from .errors import GcsError
from .urls import LinkUrl, parse_url

Address = tuple[str, int] | str
OnData = Callable[[bytes, Address], None]


class TransportError(GcsError, OSError):
    """A link could not be opened or used; names the URL."""


class _Datagrams(asyncio.DatagramProtocol):
    def __init__(self, on_data: OnData, link: UdpLink) -> None:
        self._on_data = on_data
        self._link = link

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        self._link.last_peer = addr
        self._link.rx_bytes += len(data)
        self._on_data(data, addr)

    def error_received(self, exc: Exception) -> None:  # ICMP port unreachable and the like
        self._link.errors += 1


class UdpLink:
    """``udpin`` (bound, answers its peers) or ``udpout`` (sends to one peer) UDP link."""

    def __init__(self, url: LinkUrl, on_data: OnData) -> None:
        self.url = url
        self._on_data = on_data
        self._transport: asyncio.DatagramTransport | None = None
        self.last_peer: tuple[str, int] | None = None
        self.rx_bytes = 0
        self.tx_bytes = 0
        self.errors = 0

    async def open(self) -> UdpLink:
        loop = asyncio.get_running_loop()
        try:
            if self.url.scheme == "udpin":
                transport, _ = await loop.create_datagram_endpoint(
                    lambda: _Datagrams(self._on_data, self), local_addr=(self.url.host, self.url.port))
            else:
                transport, _ = await loop.create_datagram_endpoint(
                    lambda: _Datagrams(self._on_data, self), remote_addr=(self.url.host, self.url.port))
                self.last_peer = (self.url.host, self.url.port)
        except OSError as exc:
            raise TransportError(f"{self.url}: {exc.strerror or exc}") from exc
        self._transport = transport
        return self

    @property
    def local_address(self) -> tuple[str, int]:
        if self._transport is None:
            raise TransportError(f"{self.url}: not open")
        return self._transport.get_extra_info("sockname")[:2]

    def send(self, data: bytes, addr: Address | None = None) -> bool:
        """Send to ``addr`` (udpin), or to the fixed/last peer; False when there is nobody yet."""
        if self._transport is None or self._transport.is_closing():
            return False
        if self.url.scheme == "udpout":
            self._transport.sendto(data)
        else:
            target = addr if isinstance(addr, tuple) else self.last_peer
            if target is None:
                return False
            self._transport.sendto(data, target)
        self.tx_bytes += len(data)
        return True

    def close(self) -> None:
        if self._transport is not None:
            self._transport.close()
            self._transport = None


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
