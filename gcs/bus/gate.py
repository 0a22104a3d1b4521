"""A gate in front of the GCS's Zenoh listener: so many new sessions a second per source address.

Zenoh checks a login inside the router, and what it offers against a flood of them is router-wide
(``transport/unicast/accept_timeout``, ``accept_pending``, ``max_sessions``): nothing per source, so
one host guessing passwords on the ship's LAN would get 500 to 1500 tries a second (one client
process on loopback, ``benchmarks/login_flood.py``) and could crowd every other login out of
``accept_pending``. The GCS therefore listens itself: :class:`LoginGate` accepts on the configured
address, asks :class:`LoginThrottle` (a token bucket per source, sans-IO) whether that source may
open one more session now, and either relays the connection byte for byte to Zenoh's own listener on
loopback or closes it at once, counting the refusal. Every new zenoh session is one connection (one
login), so a connection a second is a login a second. The relay carries the bytes untouched: over
``tls/`` the TLS session runs end to end between the console and Zenoh.

Loopback sources pass by default (``exempt``), and :meth:`gcs.bus.BusConfig.gated` puts no gate on
a loopback endpoint at all: a process on the GCS's own host can reach Zenoh's loopback listener
without the gate anyway, and the local tools (``oceano web`` beside the GCS) must not be slowed by
their own reconnections.
"""

from __future__ import annotations

import asyncio
import contextlib
import ipaddress
import socket
import threading
from collections import OrderedDict
from dataclasses import dataclass

from .errors import BusConfigError, BusOpenError

#: Sources that pass the gate unless told otherwise: this host.
LOOPBACK = ("127.0.0.0/8", "::1/128")


def _ip(address: str) -> ipaddress.IPv4Address | ipaddress.IPv6Address:
    """The address a source is: IPv4 for an IPv4-mapped IPv6 one, no zone (``%eth0``); ValueError if
    none."""
    ip = ipaddress.ip_address("127.0.0.1" if address == "localhost" else address.split("%", 1)[0])
    if isinstance(ip, ipaddress.IPv6Address) and ip.ipv4_mapped is not None:
        return ip.ipv4_mapped
    return ip


Network = ipaddress.IPv4Network | ipaddress.IPv6Network


def parse_networks(texts: tuple[str, ...], what: str = "login_exempt") -> tuple[Network, ...]:
    """``("127.0.0.0/8", "::1")`` as networks; a :class:`BusConfigError` naming ``what`` if one is
    not."""
    try:
        return tuple(ipaddress.ip_network(t, strict=False) for t in texts)
    except (TypeError, ValueError) as exc:
        raise BusConfigError(f"{what}={list(texts)!r}: {exc}") from None


def in_networks(address: str, networks: tuple[Network, ...]) -> bool:
    """Whether the IP ``address`` (``localhost`` counts as 127.0.0.1) is in one of ``networks``;
    ValueError if it is no IP address."""
    ip = _ip(address)
    return any(ip in net for net in networks if net.version == ip.version)


class LoginThrottle:
    """Token buckets by source address: ``burst`` sessions at once, then ``rate_per_s`` a second.

    Sans-IO: the caller passes the time (s, any monotonic clock). An IPv6 source counts by its /64
    (one host owns a whole /64), an IPv4 source by its address. At most ``max_sources`` buckets are
    kept; the one unused longest goes first, so memory stays bounded whatever the sources.
    """

    def __init__(
        self,
        rate_per_s: float,
        burst: int,
        exempt: tuple[str, ...] = LOOPBACK,
        max_sources: int = 4096,
    ) -> None:
        if not (rate_per_s > 0 and burst >= 1 and max_sources >= 1):
            raise BusConfigError(
                f"login throttle rate_per_s={rate_per_s!r}, burst={burst!r}: "
                "need rate_per_s > 0 and burst >= 1"
            )
        self._exempt = parse_networks(exempt)
        self.rate_per_s = float(rate_per_s)
        self.burst = int(burst)
        self._max = max_sources
        self._buckets: OrderedDict[str, tuple[float, float]] = (
            OrderedDict()
        )  # source -> (tokens, at_s)

    @staticmethod
    def source_key(address: str) -> str:
        """What a source counts as: the IPv4 address, the IPv6 /64 (``2001:db8:1:2::/64``)."""
        ip = _ip(address)
        if isinstance(ip, ipaddress.IPv6Address):
            return str(ipaddress.ip_network(f"{ip}/64", strict=False))
        return str(ip)

    def exempt(self, address: str) -> bool:
        """Whether ``address`` passes unthrottled (it is in one of the ``exempt`` networks)."""
        return in_networks(address, self._exempt)

    def allow(self, address: str, now_s: float) -> bool:
        """Whether ``address`` may open one more session at ``now_s`` (which spends a token)."""
        if self.exempt(address):
            return True
        key = self.source_key(address)
        tokens, at_s = self._buckets.pop(key, (float(self.burst), now_s))
        tokens = min(float(self.burst), tokens + max(0.0, now_s - at_s) * self.rate_per_s)
        allowed = tokens >= 1.0
        self._buckets[key] = (tokens - 1.0 if allowed else tokens, now_s)
        while len(self._buckets) > self._max:
            self._buckets.popitem(last=False)
        return allowed

    @property
    def sources(self) -> int:
        """How many sources have a bucket now (bounded by ``max_sources``)."""
        return len(self._buckets)


@dataclass(frozen=True)
class GateStats:
    """What a :class:`LoginGate` did: sessions let through, and those refused (by why)."""

    sessions_admitted: int = 0
    #: The source opened sessions faster than the throttle allows.
    sessions_refused_rate: int = 0
    #: ``max_connections`` were open already.
    sessions_refused_busy: int = 0
    #: Zenoh's own listener did not take the relayed connection.
    sessions_failed: int = 0


def free_loopback_port() -> int:
    """A TCP port free on 127.0.0.1 now, for Zenoh's own listener behind the gate."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class LoginGate:
    """Listen on ``listen`` (host, port), let each source through :class:`LoginThrottle`, relay to
    ``target``.

    :meth:`open` binds at once (a taken port is a :class:`BusOpenError` then, not later) and runs
    the relay on an asyncio loop of its own thread, never on the GCS's loop. :meth:`close` stops
    it and closes every relayed connection. At most ``max_connections`` are relayed at a time.
    """

    def __init__(
        self,
        listen: tuple[str, int],
        target: tuple[str, int],
        throttle: LoginThrottle,
        max_connections: int = 256,
    ) -> None:
        self._listen = listen
        self._target = target
        self._throttle = throttle
        self._max = max_connections
        self._counts = dict.fromkeys(GateStats.__dataclass_fields__, 0)
        self._lock = threading.Lock()
        self._open = 0
        self._sock: socket.socket | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._stopped: asyncio.Event | None = None
        self._failed: str | None = None

    @property
    def port(self) -> int:
        """The port the gate listens on (the one chosen, for port 0)."""
        if self._sock is None:
            raise BusOpenError("LoginGate.port: the gate is not open")
        return self._sock.getsockname()[1]

    def open(self) -> LoginGate:
        host, port = self._listen
        try:
            self._sock = socket.create_server(
                (host, port),
                family=socket.AF_INET6 if ":" in host else socket.AF_INET,
                reuse_port=False,
                backlog=128,
            )
        except OSError as exc:
            raise BusOpenError(f"login gate on {host}:{port}: {exc.strerror or exc}") from exc
        self._sock.setblocking(False)
        ready = threading.Event()
        self._thread = threading.Thread(
            target=self._run, args=(ready,), name=f"zenoh-gate-{self.port}", daemon=True
        )
        self._thread.start()
        if not ready.wait(10.0) or self._failed is not None:
            why = self._failed or "did not start within 10 s"
            self.close()
            raise BusOpenError(f"login gate on {host}:{port}: {why}")
        return self

    def close(self) -> None:
        """Stop listening and close every relayed connection. Idempotent."""
        loop, stopped = self._loop, self._stopped
        if loop is not None and stopped is not None and not loop.is_closed():
            with contextlib.suppress(RuntimeError):  # the loop ended already
                loop.call_soon_threadsafe(stopped.set)
        if self._thread is not None:
            self._thread.join(timeout=10.0)
            self._thread = None
        if self._sock is not None:
            self._sock.close()

    def stats(self) -> GateStats:
        with self._lock:
            return GateStats(**self._counts)

    def _count(self, name: str) -> None:
        with self._lock:
            self._counts[name] += 1

    def _run(self, ready: threading.Event) -> None:
        loop = asyncio.new_event_loop()
        self._loop = loop
        try:
            loop.run_until_complete(self._serve(ready))
        except Exception as exc:  # reported by open(), which waits on ``ready``
            self._failed = f"{type(exc).__name__}: {exc}"
        finally:
            ready.set()
            loop.close()

    async def _serve(self, ready: threading.Event) -> None:
        self._stopped = asyncio.Event()
        tasks: set[asyncio.Task] = set()

        def on_connect(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
            task = asyncio.ensure_future(self._admit(reader, writer))
            tasks.add(task)
            task.add_done_callback(tasks.discard)

        server = await asyncio.start_server(on_connect, sock=self._sock)
        ready.set()
        try:
            await self._stopped.wait()
        finally:
            server.close()
            for task in list(tasks):
                task.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)

    async def _admit(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        if self._open >= self._max:  # before the throttle: a refusal for being busy spends no token
            self._count("sessions_refused_busy")
            writer.transport.abort()
            return
        peer = writer.get_extra_info("peername")
        try:
            allowed = bool(peer) and self._throttle.allow(
                peer[0], asyncio.get_running_loop().time()
            )
        except ValueError:  # not an IP address: nothing a TCP listener should see
            allowed = False
        if not allowed:
            self._count("sessions_refused_rate")
            writer.transport.abort()  # a reset: the client's login fails at once
            return
        try:
            far_reader, far_writer = await asyncio.open_connection(*self._target)
        except OSError:
            self._count("sessions_failed")
            writer.transport.abort()
            return
        for w in (writer, far_writer):
            # asyncio sets TCP_NODELAY only on sockets made with IPPROTO_TCP, not on those accepted
            # from a server socket of protocol 0: without it Nagle holds zenoh's small frames back
            # for the peer's delayed ack (~40 ms a round trip, measured)
            sock = w.get_extra_info("socket")
            if sock is not None:
                with contextlib.suppress(OSError):
                    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._count("sessions_admitted")
        self._open += 1
        try:
            await asyncio.gather(_pump(reader, far_writer), _pump(far_reader, writer))
        finally:
            self._open -= 1
            for w in (writer, far_writer):
                w.transport.abort()


async def _pump(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
    """Copy ``reader`` to ``writer`` until either side ends; then end the other half too."""
    try:
        while data := await reader.read(65536):
            writer.write(data)
            await writer.drain()
    except (ConnectionError, OSError):
        pass
    finally:
        writer.transport.abort()
