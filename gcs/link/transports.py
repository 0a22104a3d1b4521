"""Thin asyncio transports for MAVLink links: UDP (in/out), TCP (client/server) and serial ports.

A transport moves bytes and nothing else: it hands every datagram (or stream read) to a
callback with the peer address and sends bytes where it is told. Parsing, vessel state and
logging live in the sans-IO cores. Every process shell that opens a link (the GCS service, the
SITL fleet and the radio relay in :mod:`gcs.sitl`) opens it here; the URLs they name are parsed
by :func:`gcs.link.urls.parse_url` alone.

Links come back, as MAVProxy's do. A ``tcp:`` client that finds no server (at start, or after a
drop) retries with a backoff of 0.5 s doubling to 10 s, and says so in the log each time
(``oceano.link``, WARNING); a serial device that vanishes (a pty closed, a USB radio unplugged)
is closed and its path polled with a backoff of 0.5 s doubling to 2 s until it opens again; a UDP
peer that goes away (ICMP port unreachable, a send that fails) is counted, never fatal. Every
link keeps ``reconnects``, ``last_error`` and ``connected``, and :meth:`health` returns them with
its byte counters for the service to show. An ``xbee:`` link (:class:`XBeeLink`) is a serial link
that speaks XBee API frames to the radio and hands MAVLink bytes up.
"""

from __future__ import annotations

import asyncio
import logging
import socket
import time
from collections.abc import Callable
from typing import Any

from dialect.stream import HEADER_V1, HEADER_V2, INCOMPAT_SIGNED, MAGIC_V1, MAGIC_V2, SIGNATURE_LEN
from gcs.errors import TransportError
from gcs.link.urls import LinkUrl, parse_url

Address = tuple[str, int] | str
OnData = Callable[[bytes, Address], None]
log = logging.getLogger("oceano.link")


class Backoff:
    """Delays between attempts: ``first_s``, doubled each time up to ``max_s``; :meth:`reset`
    after a success."""

    def __init__(self, first_s: float, max_s: float) -> None:
        self.first_s = first_s
        self.max_s = max_s
        self._next = first_s

    def next(self) -> float:
        delay = self._next
        self._next = min(self._next * 2, self.max_s)
        return delay

    def reset(self) -> None:
        self._next = self.first_s


def _health(link) -> dict[str, Any]:
    return {
        "url": str(link.url),
        "connected": link.connected,
        "reconnects": link.reconnects,
        "last_error": link.last_error,
        "errors": link.errors,
        "rx_bytes": link.rx_bytes,
        "tx_bytes": link.tx_bytes,
    }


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
        self.unreachable = 0  # peers that went away (ICMP port unreachable, a refused send)
        self.reconnects = 0  # a UDP link never reconnects: there is nothing to lose
        self.last_error: str | None = None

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
            except OSError as exc:  # ICMP port unreachable on a connected socket, and the like
                self._error(exc)
            else:
                self.last_peer = addr
                self.rx_bytes += len(data)
                self._on_data(data, addr)
                sock = self._sock
            if time.perf_counter() >= deadline:
                self.yields += 1  # the loop calls again at once if more is queued
                return

    def _error(self, exc: OSError) -> None:
        self.errors += 1
        if isinstance(exc, ConnectionRefusedError):
            self.unreachable += 1
        self.last_error = str(exc.strerror or exc)

    @property
    def connected(self) -> bool:
        return self._sock is not None

    def health(self) -> dict[str, Any]:
        """Counters for the service's status (``unreachable``: peers that went away)."""
        return {**_health(self), "unreachable": self.unreachable}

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
        except OSError as exc:  # a full send buffer, or the peer's port unreachable
            self._error(exc)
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
    """A serial port (pyserial URL or device path) read through the event loop.

    The first open must succeed (a wrong path is an error at start). A device that vanishes
    later (a read or write fails: a pty's master closed, a USB radio unplugged) is closed and
    its path tried again after :attr:`REOPEN_S`, doubling up to :attr:`REOPEN_MAX_S`, until it
    opens; then the bytes flow again (``reconnects`` counts the returns).
    """

    REOPEN_S = 0.5
    REOPEN_MAX_S = 2.0

    def __init__(self, url: LinkUrl, on_data: OnData) -> None:
        self.url = url
        self._on_data = on_data
        self._port: Any = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._reopen: asyncio.Task | None = None
        self._closed = False
        self.rx_bytes = 0
        self.tx_bytes = 0
        self.errors = 0
        self.reconnects = 0
        self.reopen_failures = 0  # the path tried while the device was away, in vain
        self.last_error: str | None = None

    async def open(self) -> SerialLink:
        self._loop = asyncio.get_running_loop()
        import serial  # pyserial

        try:
            self._open_port()
        except (serial.SerialException, ValueError, OSError) as exc:
            raise TransportError(f"{self.url}: {exc}") from exc
        return self

    def _open_port(self) -> None:
        import serial  # pyserial

        self._port = serial.serial_for_url(
            self.url.device, baudrate=self.url.baud, timeout=0, write_timeout=0
        )
        if hasattr(self._port, "fileno") and self._loop is not None:
            self._loop.add_reader(self._port.fileno(), self._readable)

    @property
    def connected(self) -> bool:
        return self._port is not None

    def health(self) -> dict[str, Any]:
        return {**_health(self), "reopen_failures": self.reopen_failures}

    def _readable(self) -> None:
        try:
            data = self._port.read(4096)
        except OSError as exc:  # pyserial's SerialException is an OSError
            self._lost(exc)
            return
        if data:
            self.rx_bytes += len(data)
            self._on_data(bytes(data), self.url.device)

    def _lost(self, exc: BaseException) -> None:
        """The device went away: close it and poll its path until it comes back."""
        self.errors += 1
        self.last_error = str(exc)
        self._release()
        if self._closed or self._reopen is not None:
            return
        log.warning("link %s: %s; reopening it when it returns", self.url, exc)
        self._reopen = asyncio.ensure_future(self._reopen_loop())

    async def _reopen_loop(self) -> None:
        backoff = Backoff(self.REOPEN_S, self.REOPEN_MAX_S)
        try:
            while True:
                await asyncio.sleep(backoff.next())
                if self._closed:
                    return
                try:
                    self._open_port()
                except (OSError, ValueError) as exc:
                    self.last_error = str(exc)
                    self.reopen_failures += 1
                    continue
                self.reconnects += 1
                log.warning("link %s: reopened", self.url)
                return
        finally:
            self._reopen = None

    def send(self, data: bytes, addr: Address | None = None) -> bool:
        if self._port is None:
            return False
        try:
            self._port.write(data)
        except OSError as exc:
            self._lost(exc)
            return False
        self.tx_bytes += len(data)
        return True

    def _release(self) -> None:
        if self._port is not None:
            port, self._port = self._port, None
            try:
                if self._loop is not None and not self._loop.is_closed():
                    self._loop.remove_reader(port.fileno())
            except (RuntimeError, ValueError, OSError):
                pass
            try:
                port.close()
            except OSError:
                pass

    def close(self) -> None:
        self._closed = True
        if self._reopen is not None:
            self._reopen.cancel()
        self._release()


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
    not grow the GCS's memory. A client link that finds no server, at start or after losing it,
    tries again after :attr:`RECONNECT_S`, doubling up to :attr:`RECONNECT_MAX_S` (MAVProxy's
    habit: a radio bridge that is not up yet is waited for), logging each retry; sends while it
    has no server return False. A server (``tcpin``) that cannot bind is an error at once.
    """

    READ_SIZE = 65536
    WRITE_LIMIT = 1 << 18  # bytes queued per connection before sends to it are dropped
    RECONNECT_S = 0.5
    RECONNECT_MAX_S = 10.0

    def __init__(self, url: LinkUrl, on_data: OnData) -> None:
        self.url = url
        self._on_data = on_data
        self._server: asyncio.Server | None = None
        self._streams: dict[tuple[str, int], _Stream] = {}
        self._reconnect: asyncio.Task | None = None
        self._closed = False
        self.last_peer: tuple[str, int] | None = None
        self.rx_bytes = 0
        self.tx_bytes = 0
        self.errors = 0
        self.connections = 0  # accepted (server) or made (client), over the link's life
        self.reconnects = 0  # a client's connections after its first
        self.attempts = 0  # a client's failed connection attempts
        self.last_error: str | None = None

    async def open(self) -> TcpLink:
        if self.url.scheme == "tcpin":
            try:
                self._server = await asyncio.start_server(
                    self._accept, self.url.host, self.url.port
                )
            except OSError as exc:
                raise TransportError(f"{self.url}: {exc.strerror or exc}") from exc
            return self
        try:
            await self._connect()
        except OSError as exc:
            self._failed(exc)
            self._reconnect = asyncio.ensure_future(self._reconnect_loop())
        return self

    def _failed(self, exc: OSError) -> None:
        self.errors += 1
        self.attempts += 1
        self.last_error = str(exc.strerror or exc)

    @property
    def connected(self) -> bool:
        return bool(self._streams) or self._server is not None

    def health(self) -> dict[str, Any]:
        return {**_health(self), "connections": self.connections, "attempts": self.attempts}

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
        if self.url.scheme == "tcp" and self.connections > 1:
            self.reconnects += 1
            log.warning("link %s: connected again", self.url)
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
        except (ConnectionError, OSError) as exc:
            self.errors += 1
            self.last_error = str(exc.strerror or exc)
        finally:
            self._drop(stream)
        if stream.pending:  # the peer closed inside a frame: the parser reports it truncated
            self._on_data(bytes(stream.pending), stream.peer)
        if self.url.scheme == "tcp" and not self._closed:
            self.last_error = self.last_error or "connection closed by the server"
            self._reconnect = asyncio.ensure_future(self._reconnect_loop())

    def _drop(self, stream: _Stream) -> None:
        if self._streams.get(stream.peer) is stream:
            del self._streams[stream.peer]
        stream.writer.close()

    async def _reconnect_loop(self) -> None:
        backoff = Backoff(self.RECONNECT_S, self.RECONNECT_MAX_S)
        while True:
            delay = backoff.next()
            log.warning(
                "link %s: no server (%s); retrying in %.1f s", self.url, self.last_error, delay
            )
            await asyncio.sleep(delay)
            if self._closed:
                return
            try:
                await self._connect()
                return
            except OSError as exc:
                self._failed(exc)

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
            stream = self._streams.get((str(addr[0]), int(addr[1])))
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


async def open_link(url: str | LinkUrl, on_data: OnData) -> Link:
    """Open the link a URL names; raises :class:`TransportError` or ``LinkUrlError``."""
    parsed = parse_url(url) if isinstance(url, str) else url
    link: Link
    if parsed.scheme == "serial":
        link = SerialLink(parsed, on_data)
    elif parsed.scheme in ("xbee", "xbee2"):
        link = XBeeLink(parsed, on_data)
    elif parsed.scheme in ("tcp", "tcpin"):
        link = TcpLink(parsed, on_data)
    else:
        link = UdpLink(parsed, on_data)
    return await link.open()


def is_datagram(link: Link) -> bool:
    """True when every read is one whole datagram (UDP); False for streams (TCP, serial)."""
    return isinstance(link, UdpLink)


class XBeeLink:
    """``xbee:DEVICE:BAUD`` (API mode 1) or ``xbee2:DEVICE:BAUD`` (API mode 2, escaped): the GCS's
    XBee in API mode on a serial port, MAVLink bytes to and from the core.

    Underneath is a :class:`SerialLink` (so the device is reopened when it returns). What the
    radio hands over is API frames (:mod:`simulator.radio.xbee`'s codec): each ``0x90`` Receive
    Packet's payload goes up with the sender's 64-bit address as a hex string (``addr``), cut
    after its last whole MAVLink frame per sender (:func:`frame_boundary`), as a TCP server does
    per client, so that two boats' packets never interleave inside one frame of the one parser;
    each ``0x8B`` Transmit Status is counted (``delivered``, ``failed``, ``retries``). What the
    core sends goes out as ``0x10`` Transmit Requests of at most 256 bytes of payload, whole
    frames packed, a frame larger than that in pieces: to ``addr`` when it is a 64-bit address
    this link reported (a reply to that boat, unicast), else broadcast.
    """

    def __init__(self, url: LinkUrl, on_data: OnData) -> None:
        from simulator.radio.xbee import ApiDecoder

        self.url = url
        self._on_data = on_data
        self._serial = SerialLink(LinkUrl("serial", device=url.device, baud=url.baud), self._rx)
        self.escaped = url.scheme == "xbee2"
        self._decoder = ApiDecoder(self.escaped)
        self._pending: dict[str, bytearray] = {}
        self._frame_id = 0
        self.max_payload = 256
        self.rx_packets = 0
        self.tx_requests = 0
        self.delivered = 0
        self.failed = 0
        self.retries = 0
        self.api_bad = 0

    async def open(self) -> XBeeLink:
        await self._serial.open()
        return self

    # The byte counters, errors and returns are the serial link's.
    @property
    def rx_bytes(self) -> int:
        return self._serial.rx_bytes

    @property
    def tx_bytes(self) -> int:
        return self._serial.tx_bytes

    @property
    def errors(self) -> int:
        return self._serial.errors

    @property
    def reconnects(self) -> int:
        return self._serial.reconnects

    @property
    def last_error(self) -> str | None:
        return self._serial.last_error

    @property
    def connected(self) -> bool:
        return self._serial.connected

    def health(self) -> dict[str, Any]:
        return {
            **_health(self),
            "rx_packets": self.rx_packets,
            "tx_requests": self.tx_requests,
            "delivered": self.delivered,
            "failed": self.failed,
            "retries": self.retries,
        }

    def _rx(self, data: bytes, addr: Address) -> None:
        from simulator.radio.xbee import BadApiFrame, ReceivePacket, TransmitStatus

        for frame in self._decoder.feed(data):
            if isinstance(frame, ReceivePacket):
                self.rx_packets += 1
                src = f"{frame.src64:016X}"
                pending = self._pending.setdefault(src, bytearray())
                pending += frame.data
                cut = frame_boundary(pending)
                if cut:
                    chunk = bytes(pending[:cut])
                    del pending[:cut]
                    self._on_data(chunk, src)
            elif isinstance(frame, TransmitStatus):
                self.retries += frame.retries
                if frame.delivery == 0:
                    self.delivered += 1
                else:
                    self.failed += 1
            elif isinstance(frame, BadApiFrame):
                self.api_bad += 1

    def send(self, data: bytes, addr: Address | None = None) -> bool:
        from simulator.radio.xbee import BROADCAST, TransmitRequest, encode

        dest = BROADCAST
        if isinstance(addr, str) and addr in self._pending:
            dest = int(addr, 16)
        out = bytearray()
        for piece in _pieces(data, self.max_payload):
            self._frame_id = self._frame_id % 255 + 1  # 1..255: 0 would ask for no status
            out += encode(TransmitRequest(self._frame_id, dest, piece), self.escaped)
            self.tx_requests += 1
        return self._serial.send(bytes(out))

    def close(self) -> None:
        self._serial.close()


def _pieces(data: bytes, size: int) -> list[bytes]:
    """``data`` cut into pieces of at most ``size`` bytes, each ending between two MAVLink frames
    where a whole frame fits (a frame larger than ``size`` is cut where it must be)."""
    out: list[bytes] = []
    i = 0
    while i < len(data):
        window = data[i : i + size]
        cut = frame_boundary(window) if i + size < len(data) else len(window)
        cut = cut or len(window)
        out.append(bytes(window[:cut]))
        i += cut
    return out


Link = UdpLink | SerialLink | TcpLink | XBeeLink

__all__ = [
    "Address",
    "Backoff",
    "Link",
    "SerialLink",
    "TcpLink",
    "TransportError",
    "UdpLink",
    "XBeeLink",
    "frame_boundary",
    "is_datagram",
    "open_link",
]
