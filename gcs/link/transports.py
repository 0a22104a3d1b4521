"""Thin asyncio transports for MAVLink links: UDP (in/out), TCP (client/server) and serial ports.

A transport moves bytes and nothing else: it hands every datagram (or stream read) to a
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

from dialect.stream import HEADER_V1, HEADER_V2, INCOMPAT_SIGNED, MAGIC_V1, MAGIC_V2, SIGNATURE_LEN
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
            infos = await self._loop.getaddrinfo(
                self.url.host, self.url.port, type=socket.SOCK_DGRAM
            )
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
            self._port = serial.serial_for_url(
                self.url.device, baudrate=self.url.baud, timeout=0, write_timeout=0
            )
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


def frame_boundary(buf: bytes | bytearray) -> int:
    """Length of the prefix of ``buf`` that ends between two MAVLink frames.

    Only the start marker and the length bytes are read (no checksum, no message table):
    enough to know where a frame would end. Bytes before a start marker count as whole (the
    parser discards them as garbage). What is left after the prefix is shorter than one
    frame, so a caller that holds it back holds less than :data:`dialect.stream.MAX_FRAME`.
    """
    i, n = 0, len(buf)
    while i < n:
        b = buf[i]
        if b != MAGIC_V2 and b != MAGIC_V1:
            j2, j1 = buf.find(MAGIC_V2, i), buf.find(MAGIC_V1, i)
            i = min(j for j in (j2, j1, n) if j >= 0)
            continue
        if b == MAGIC_V2:
            if n - i < 3:
                break
            total = (
                HEADER_V2 + buf[i + 1] + 2 + (SIGNATURE_LEN if buf[i + 2] & INCOMPAT_SIGNED else 0)
            )
        else:
            if n - i < 2:
                break
            total = HEADER_V1 + buf[i + 1] + 2
        if n - i < total:
            break
        i += total
    return i


class _Stream:
    """One TCP connection: its writer, its reader task and the bytes of a frame not yet whole."""

    def __init__(self, peer: tuple[str, int], writer: asyncio.StreamWriter) -> None:
        self.peer = peer
        self.writer = writer
        self.pending = bytearray()
        self.task: asyncio.Task | None = None


class TcpLink:
    """``tcp`` (client: connects to a server) or ``tcpin`` (server: one or more clients) link.

    A byte stream, not datagrams: the core's parser for it runs in stream mode (a frame may
    come in pieces; :func:`is_datagram` is False), as for a serial port. A server has several
    clients but the core has one parser per link, so each client's bytes are handed on only
    up to the end of their last whole frame (:func:`frame_boundary`); the rest waits for that
    client's next read. Two clients' frames thus never interleave inside one frame.

    ``send(data, addr)`` writes to the client ``addr`` (a server), to every client when
    ``addr`` is None, or to the server (a client). A client whose kernel buffer and our
    :attr:`WRITE_LIMIT` are full is skipped (counted in :attr:`errors`): a stalled peer must
    not grow the GCS's memory. A client link that loses its server reconnects every
    :attr:`RECONNECT_S`; the first connection must succeed, or :meth:`open` raises.
    """

    READ_SIZE = 65536
    WRITE_LIMIT = 1 << 18  # bytes queued per connection before sends to it are dropped
    RECONNECT_S = 1.0

    def __init__(self, url: LinkUrl, on_data: OnData) -> None:
        self.url = url
        self._on_data = on_data
        self._server: asyncio.AbstractServer | None = None
        self._streams: dict[tuple[str, int], _Stream] = {}
        self._reconnect: asyncio.Task | None = None
        self._closed = False
        self.last_peer: tuple[str, int] | None = None
        self.rx_bytes = 0
        self.tx_bytes = 0
        self.errors = 0
        self.connections = 0  # accepted (server) or made (client), over the link's life

    async def open(self) -> TcpLink:
        try:
            if self.url.scheme == "tcpin":
                self._server = await asyncio.start_server(
                    self._accept, self.url.host, self.url.port
                )
            else:
                await self._connect()
        except OSError as exc:
            raise TransportError(f"{self.url}: {exc.strerror or exc}") from exc
        return self

    async def _connect(self) -> None:
        reader, writer = await asyncio.open_connection(self.url.host, self.url.port)
        self._start(reader, writer)

    async def _accept(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        if self._closed:
            writer.close()
            return
        self._start(reader, writer)

    def _start(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        peer = writer.get_extra_info("peername")
        stream = _Stream(tuple(peer[:2]) if isinstance(peer, tuple) else (str(peer), 0), writer)
        self._streams[stream.peer] = stream
        self.connections += 1
        if self.last_peer is None or self.url.scheme == "tcp":
            self.last_peer = stream.peer
        stream.task = asyncio.ensure_future(self._read(reader, stream))

    async def _read(self, reader: asyncio.StreamReader, stream: _Stream) -> None:
        try:
            while True:
                data = await reader.read(self.READ_SIZE)
                if not data:
                    break
                self.rx_bytes += len(data)
                stream.pending += data
                cut = frame_boundary(stream.pending)
                if cut:
                    chunk = bytes(stream.pending[:cut])
                    del stream.pending[:cut]
                    self.last_peer = stream.peer
                    self._on_data(chunk, stream.peer)
        except (ConnectionError, OSError):
            self.errors += 1
        finally:
            self._drop(stream)
        if stream.pending:  # the peer closed inside a frame: the parser reports it truncated
            self._on_data(bytes(stream.pending), stream.peer)
        if self.url.scheme == "tcp" and not self._closed:
            self._reconnect = asyncio.ensure_future(self._reconnect_loop())

    def _drop(self, stream: _Stream) -> None:
        if self._streams.get(stream.peer) is stream:
            del self._streams[stream.peer]
        stream.writer.close()

    async def _reconnect_loop(self) -> None:
        while not self._closed:
            await asyncio.sleep(self.RECONNECT_S)
            if self._closed:
                return
            try:
                await self._connect()
                return
            except OSError:
                self.errors += 1

    @property
    def peers(self) -> list[tuple[str, int]]:
        """The connections open now (clients of a server; the server of a client)."""
        return list(self._streams)

    @property
    def local_address(self) -> tuple[str, int]:
        if self._server is not None and self._server.sockets:
            return self._server.sockets[0].getsockname()[:2]
        for stream in self._streams.values():
            return stream.writer.get_extra_info("sockname")[:2]
        raise TransportError(f"{self.url}: not open")

    def send(self, data: bytes, addr: Address | None = None) -> bool:
        """Write to ``addr`` (a server's client), to every connection when ``addr`` is None or
        this is a client; False when nobody received it."""
        if self.url.scheme == "tcpin" and isinstance(addr, tuple):
            stream = self._streams.get(tuple(addr[:2]))
            targets = [stream] if stream is not None else []
        else:
            targets = list(self._streams.values())
        sent = False
        for stream in targets:
            transport = stream.writer.transport
            if transport.is_closing() or transport.get_write_buffer_size() > self.WRITE_LIMIT:
                self.errors += 1
                continue
            stream.writer.write(data)
            self.tx_bytes += len(data)
            sent = True
        return sent

    def close(self) -> None:
        self._closed = True
        if self._reconnect is not None:
            self._reconnect.cancel()
        if self._server is not None:
            self._server.close()
            self._server = None
        for stream in list(self._streams.values()):
            if stream.task is not None:
                stream.task.cancel()
            stream.writer.close()
        self._streams.clear()


Link = UdpLink | SerialLink | TcpLink


async def open_link(url: str | LinkUrl, on_data: OnData) -> Link:
    """Open the link a URL names; raises :class:`TransportError` or ``LinkUrlError``."""
    parsed = parse_url(url) if isinstance(url, str) else url
    link: Link
    if parsed.scheme == "serial":
        link = SerialLink(parsed, on_data)
    elif parsed.scheme in ("tcp", "tcpin"):
        link = TcpLink(parsed, on_data)
    else:
        link = UdpLink(parsed, on_data)
    return await link.open()


def is_datagram(link: Link) -> bool:
    """True when every read is one whole datagram (UDP); False for streams (TCP, serial)."""
    return isinstance(link, UdpLink)


__all__ = [
    "Address",
    "Link",
    "SerialLink",
    "TcpLink",
    "TransportError",
    "UdpLink",
    "frame_boundary",
    "is_datagram",
    "open_link",
]
