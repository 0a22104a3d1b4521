"""The web console's HTTP side: the page, one WebSocket per browser, commands in, stats out.

:class:`WebServer` is an aiohttp application. ``GET /`` is the page (its script and style ship
in this package, ``static/``: nothing comes from a network), ``GET /ws`` a browser's
WebSocket and ``GET /stats`` the server's counters; with a chart (``oceano web --chart``),
``GET /chart/...`` its tiles and views (:class:`gcs.operator.web.chart.ChartRoutes`). A browser
first gets a ``hello`` (fleet, base map, chart, verbs) and the snapshot of the fleet
(:meth:`gcs.operator.web.feed.WebFeed.snapshot`), then frames, each a JSON array of messages, at
most ``max_rate_hz`` a second. Every message for a browser goes through its own
:class:`gcs.operator.web.outbox.Outbox` and its own sender task: a slow browser's socket only
holds up its sender (its kernel buffer is kept small, :data:`SEND_BUFFER_BYTES`, so that happens at
once), its outbox keeps the latest value per key, and the fleet's updates
(:meth:`WebServer.publish`) never wait on a socket. A browser that answers no ping for 30 s
(aiohttp's heartbeat) is closed; it reconnects and gets a snapshot.

What a browser sends is input: one JSON object per frame, at most :data:`MAX_INPUT_BYTES`;
``{"t": "command", "id": n, "verb": ..., "vessel": ...}`` for a verb of :data:`WEB_VERBS`,
at most :data:`MAX_IN_FLIGHT` unanswered per browser. Whether a command is allowed is not
decided here: it goes to the GCS's ``command`` queryable as this server's Zenoh account, and
Zenoh's access control lets it through or not; the page greys the buttons when the account
does not reach the queryable, and every command gets its reply (or the timeout) shown.
Who may come in is :mod:`gcs.operator.web.gate`'s (every request's Host and Origin, the login, the
headers; policy in :mod:`gcs.operator.web.guard`): a browser without a login gets the login form, no
socket and no stats, unless the server lets anonymous browsers watch (``anonymous_read``: a
read-only socket, no verbs). Sockets are bounded so that a full house never refuses a logged-in
browser: anonymous ones are capped apart (:data:`MAX_ANONYMOUS`, :data:`MAX_ANONYMOUS_PER_ADDRESS`)
and the oldest of them is closed to let a logged-in one in past :data:`MAX_CLIENTS`; one login holds
at most :data:`MAX_PER_SESSION`; a socket that answers no ping is closed (:data:`HEARTBEAT_S`).
"""

from __future__ import annotations

import asyncio
import socket
import time
from collections import Counter
from collections.abc import Awaitable, Callable, Iterable
from importlib import resources
from typing import Any

import orjson
from aiohttp import WSMsgType, web

from gcs.bus.payloads import error_envelope
from planner import GeoOrigin

from .basemap import BaseMap
from .chart import Chart, ChartRoutes
from .feed import Message, WebFeed, utc_text
from .gate import MAX_BODY_BYTES, Gate
from .guard import Door, Session, allowed_hosts
from .outbox import Outbox

#: What a browser may ask the GCS (``assign`` with ``waypoints`` drawn on the map).
WEB_VERBS = ("hold", "resume", "start", "assign", "status")
#: The arguments a browser may pass on, by name (the GCS validates their values).
WEB_ARGS = ("vessel", "waypoints", "start", "closed")
MAX_INPUT_BYTES = 64 * 1024
MAX_IN_FLIGHT = 4
#: Most browsers at once (each costs an outbox of up to one message per vessel and kind).
MAX_CLIENTS = 100
#: Most browsers without a login at once (``anonymous_read``), and from one client address.
MAX_ANONYMOUS = 50
MAX_ANONYMOUS_PER_ADDRESS = 8
#: Most sockets of one login (a browser's tabs).
MAX_PER_SESSION = 8
#: A ping every HEARTBEAT_S; a socket with no pong HEARTBEAT_S / 2 later is closed (s).
HEARTBEAT_S = 20.0
#: The kernel's send buffer of a browser's socket (bytes). Left to autotuning it grows to
#: megabytes (tcp_wmem), which a slow browser would drain for minutes before it saw a newer
#: state; kept small, the socket pushes back within a frame or two and the outbox coalesces,
#: so a slow browser sees the latest values, only fewer of them.
SEND_BUFFER_BYTES = 64 * 1024
_STATIC = ("index.html", "app.js", "chart.js", "app.css")
_TYPES = {"html": "text/html", "js": "text/javascript", "css": "text/css"}

Commander = Callable[[dict], Awaitable[dict]]


class _Client:
    """One browser: its socket, outbox, wake-up and counters."""

    __slots__ = (
        "address",
        "can_command",
        "frames",
        "in_flight",
        "login",
        "messages",
        "outbox",
        "sending_since",
        "serial",
        "session",
        "sid",
        "task",
        "wake",
        "ws",
    )

    def __init__(
        self,
        ws: web.WebSocketResponse,
        outbox: Outbox,
        address: str,
        session: Session | None,
        sid: str | None,
        login: str | None,
        can_command: bool,
        serial: int,
    ) -> None:
        self.ws = ws
        self.outbox = outbox
        #: The client's IP address; the login it came with (None: anonymous) and that login's cookie
        #: (None: the token sent with the request); its key for the per-login bound; whether it may
        #: command.
        self.address = address
        self.session = session
        self.sid = sid
        self.login = login
        self.can_command = can_command
        self.serial = serial  # the order sockets were admitted in
        self.wake = asyncio.Event()
        self.in_flight = 0
        self.frames = 0
        self.messages = 0
        self.task: asyncio.Task | None = None
        #: Loop time the frame on its way was handed to the socket; None between frames.
        self.sending_since: float | None = None

    def put(self, key, message: dict) -> None:
        self.outbox.put(key, message)
        self.wake.set()


class WebServer:
    """The aiohttp application of the web console.

    Parameters
    ----------
    feed : WebFeed
        The fleet's model; the caller feeds it and hands its messages to :meth:`publish`.
    commander : coroutine function or None
        Sends one command to the GCS and returns its reply envelope; None: a replay, no commands.
    basemap : BaseMap or None
        Drawn under the vessels.
    max_rate_hz : float
        Most frames a second to one browser (its updates in between are coalesced).
    mode : str
        ``live`` or ``replay`` (shown on the page).
    door : Door or None
        Who may come in (None: a random token only, no anonymous browsers).
    allow_hosts : iterable of str
        ``NAME[:PORT]`` a request's Host may carry besides the listen address (``--allow-host``).
    chart : Chart or None
        Raster tiles drawn under everything (needs ``basemap``: its origin places them).
    """

    def __init__(
        self,
        feed: WebFeed,
        commander: Commander | None,
        basemap: BaseMap | None = None,
        max_rate_hz: float = 20.0,
        mode: str = "live",
        door: Door | None = None,
        allow_hosts: Iterable[str] = (),
        chart: Chart | None = None,
    ) -> None:
        if not max_rate_hz > 0:
            raise ValueError(f"max_rate_hz={max_rate_hz!r}: must be > 0")
        if chart is not None and basemap is None:
            raise ValueError("a chart needs a base map: its origin places the tiles")
        self.feed = feed
        self.commander = commander
        self.basemap = basemap
        self.period_s = 1.0 / max_rate_hz
        self.mode = mode
        self.clients: set[_Client] = set()
        self._joining: set[_Client] = set()
        # Fire-and-forget closes and commands: held here until done, so none is collected midway.
        self._tasks: set[asyncio.Future] = set()
        self._serial = 0
        self.counts: Counter[str] = Counter()
        self.door = door if door is not None else Door(frozenset())
        self.allow_hosts = tuple(allow_hosts)
        self.gate = Gate(
            self.door, self.counts, lambda: self._asset("login.html"), self._logged_out
        )
        self.app = web.Application(client_max_size=MAX_BODY_BYTES)
        self.gate.install(self.app)
        self.app.add_routes(
            [
                web.get("/", self._page),
                web.get("/static/{name}", self._static),
                web.get("/ws", self._socket),
                web.get("/stats", self._stats),
                web.get("/favicon.ico", self._no_icon),
            ]
        )
        self.chart = None
        if chart is not None and basemap is not None:
            origin = GeoOrigin(basemap.origin_lat_deg, basemap.origin_lon_deg)
            self.chart = ChartRoutes(chart, origin, self._may_watch, self.counts)
            self.chart.install(self.app)
        self._runner: web.AppRunner | None = None
        self._static_cache: dict[str, bytes] = {}

    def _may_watch(self, request: web.Request) -> bool:
        """Whether the request's browser may see the fleet (a login, or anonymous watching)."""
        return self.gate.principal(request) is not None or self.door.anonymous_read

    def _spawn(self, awaitable: Awaitable[Any]) -> None:
        """Run ``awaitable`` as a task of its own, referenced by the server until it is done."""
        task = asyncio.ensure_future(awaitable)
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    # ------------------------------------------------------------------ lifecycle
    async def start(self, host: str, port: int) -> tuple[str, int]:
        """Listen on ``host:port`` (0: a free port); returns the address bound."""
        self._runner = web.AppRunner(self.app, handle_signals=False, access_log=None)
        await self._runner.setup()
        site = web.TCPSite(self._runner, host, port)
        await site.start()
        address = self._runner.addresses[0]  # the port actually bound, when 0 was asked
        self.door.hosts = allowed_hosts(host, address[1], self.allow_hosts)
        self.gate.bound(address[1])
        return address[0], address[1]

    async def stop(self) -> None:
        for client in list(self.clients):
            await client.ws.close()
        if self._runner is not None:
            await self._runner.cleanup()

    # ------------------------------------------------------------------ fleet side
    def publish(self, messages: Iterable[Message]) -> None:
        """Queue messages for every browser (call on the server's loop; never waits)."""
        messages = list(messages)
        if not messages:
            return
        self.counts["published"] += len(messages)
        for client in self.clients:
            for key, msg in messages:
                client.outbox.put(key, msg)
            client.wake.set()

    # ------------------------------------------------------------------ HTTP
    def _asset(self, name: str) -> bytes:
        data = self._static_cache.get(name)
        if data is None:
            data = self._static_cache[name] = (
                resources.files(__package__).joinpath("static", name).read_bytes()
            )
        return data

    async def _page(self, request: web.Request) -> web.StreamResponse:
        if "token" in request.query:
            return self.gate.token_login(request)
        if self.gate.principal(request) is None and not self.door.anonymous_read:
            return self.gate.page()
        return web.Response(
            body=self._asset("index.html"), content_type="text/html", charset="utf-8"
        )

    async def _static(self, request: web.Request) -> web.Response:
        name = request.match_info["name"]
        if name not in _STATIC:
            raise web.HTTPNotFound()
        return web.Response(
            body=self._asset(name), content_type=_TYPES[name.rsplit(".", 1)[1]], charset="utf-8"
        )

    async def _no_icon(self, request: web.Request) -> web.Response:
        return web.Response(status=204)

    async def _stats(self, request: web.Request) -> web.Response:
        if self.gate.principal(request) is None:
            self.gate.refuse_no_login()
        return web.json_response(self.stats())

    def stats(self) -> dict:
        """Counters: browsers, frames, coalesced and dropped messages, refused input, commands, the
        bus payloads ignored (by reason) and the grid tiles held."""
        clients = list(self.clients)
        now = asyncio.get_running_loop().time()
        return {
            **dict(self.counts),
            "clients": len(clients),
            "pending": sum(len(c.outbox) for c in clients),
            "max_pending": max((len(c.outbox) for c in clients), default=0),
            #: Browsers whose socket has not taken a frame for over a second.
            "stalled": sum(
                c.sending_since is not None and now - c.sending_since > 1.0 for c in clients
            ),
            "coalesced": self.counts["coalesced"] + sum(c.outbox.coalesced for c in clients),
            "vessels": len(self.feed.view.vessels),
            "can_command": self.feed.can_command,
            #: Payloads from the bus dropped, by reason (wrong schema or shape, stale, bounds).
            "ignored": dict(self.feed.view.ignored),
            "grid_tiles": self.feed.grids.n_tiles,
        }

    def _logged_out(self, sid: str) -> None:
        """A login's cookie was logged out: its sockets are closed (its page then asks for a
        login)."""
        for client in [c for c in self.clients if c.sid == sid]:
            self.counts["closed_logged_out"] += 1
            self._spawn(client.ws.close(message=b"logged out"))

    def _admit(self, address: str, session: Session | None, login: str | None) -> None:
        """Room for one more socket, or an HTTP error (counted); a logged-in one may close the
        oldest anonymous."""
        everyone = self.clients | self._joining  # a socket in its handshake holds its room already
        if session is None:
            anonymous = [c for c in everyone if c.login is None]
            if sum(c.address == address for c in anonymous) >= MAX_ANONYMOUS_PER_ADDRESS:
                self.counts["refused_address"] += 1
                raise web.HTTPTooManyRequests(
                    text=f"{MAX_ANONYMOUS_PER_ADDRESS} anonymous browsers of this "
                    "address are connected already"
                )
            if len(anonymous) >= MAX_ANONYMOUS or len(everyone) >= MAX_CLIENTS:
                self.counts["refused_clients"] += 1
                raise web.HTTPServiceUnavailable(
                    text="no room for another anonymous browser: log in"
                )
            return
        if sum(c.login == login for c in everyone) >= MAX_PER_SESSION:
            self.counts["refused_session"] += 1
            raise web.HTTPTooManyRequests(
                text=f"{MAX_PER_SESSION} sockets of this login are open already"
            )
        if len(everyone) >= MAX_CLIENTS:
            anonymous = [c for c in self.clients if c.login is None]
            if not anonymous:
                self.counts["refused_clients"] += 1
                raise web.HTTPServiceUnavailable(
                    text=f"{MAX_CLIENTS} logged-in browsers are connected already"
                )
            oldest = min(anonymous, key=lambda c: c.serial)
            self.clients.discard(oldest)
            self._spawn(oldest.ws.close(message=b"room made for a logged-in browser"))
            self.counts["evicted_anonymous"] += 1

    async def _socket(self, request: web.Request) -> web.StreamResponse:
        session = self.gate.principal(request)
        if session is None and not self.door.anonymous_read:
            self.gate.refuse_no_login()
        address = request.remote or "?"
        # A cookie's login is its session; the token sent with the request: its holder at this
        # address.
        sid = request.cookies.get(self.gate.cookie)
        sid = sid if session is not None and self.door.session(sid) is session else None
        login = sid or (None if session is None else f"{session.user}@{address}")
        self._admit(address, session, login)
        can_command = self.commander is not None and session is not None and session.can_command
        ws = web.WebSocketResponse(max_msg_size=MAX_INPUT_BYTES, heartbeat=HEARTBEAT_S)
        self._serial += 1
        client = _Client(ws, Outbox(), address, session, sid, login, can_command, self._serial)
        self._joining.add(client)
        try:
            await ws.prepare(request)
        finally:
            self._joining.discard(client)
        sock = request.transport.get_extra_info("socket") if request.transport is not None else None
        if sock is not None:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SEND_BUFFER_BYTES)
        hello = {
            "t": "hello",
            "fleet": self.feed.fleet,
            "mode": self.mode,
            "server_utc": utc_text(time.time()),
            "map": None if self.basemap is None else self.basemap.to_json(),
            "chart": None if self.chart is None else self.chart.info(),
            "verbs": list(WEB_VERBS) if can_command else [],
            "user": None if session is None else session.user,
            "role": "operator" if can_command else "reader",
            "max_rate_hz": 1.0 / self.period_s,
        }
        # Joined before the snapshot is taken (no await in between): what is published while
        # the snapshot is on its way waits in the outbox, and is newer.
        self.clients.add(client)
        self.counts["connections"] += 1
        first = orjson.dumps([hello, *self.feed.snapshot()]).decode()
        try:
            await ws.send_str(first)
            client.task = asyncio.ensure_future(self._sender(client))
            async for msg in ws:
                if msg.type == WSMsgType.TEXT:
                    self._on_input(client, msg.data)
                elif msg.type == WSMsgType.BINARY:
                    self._refuse(client, "binary", None, "binary frames are not read")
        except ConnectionError:
            self.counts["send_errors"] += 1
        finally:
            if isinstance(ws.exception(), asyncio.TimeoutError):
                self.counts["closed_no_pong"] += 1
            self.clients.discard(client)
            if client.task is not None:
                client.task.cancel()
            self.counts["disconnections"] += 1
        return ws

    async def _sender(self, client: _Client) -> None:
        loop = asyncio.get_running_loop()
        last = -self.period_s
        try:
            while not client.ws.closed:
                await client.wake.wait()
                wait = last + self.period_s - loop.time()
                if wait > 0:
                    await asyncio.sleep(wait)  # the throttle: updates meanwhile coalesce
                client.wake.clear()
                batch = client.outbox.take()
                if (
                    client.outbox.take_resync()
                ):  # its keyed messages were dropped: the whole fleet again
                    batch += self.feed.snapshot()
                    self.counts["resyncs"] += 1
                if not batch:
                    continue
                last = client.sending_since = loop.time()
                await client.ws.send_str(orjson.dumps(batch).decode())
                client.sending_since = None
                client.frames += 1
                client.messages += len(batch)
                self.counts["frames"] += 1
                self.counts["messages"] += len(batch)
        except (ConnectionError, RuntimeError):
            self.counts["send_errors"] += 1
        finally:
            self.counts["coalesced"] += client.outbox.coalesced
            client.outbox.coalesced = 0

    # ------------------------------------------------------------------ browser input
    def _refuse(self, client: _Client, reason: str, cid, text: str) -> None:
        self.counts[f"refused_{reason}"] += 1
        if cid is not None:
            client.put(
                None,
                {
                    "t": "reply",
                    "id": cid,
                    "envelope": {
                        "ok": False,
                        "error": {"type": "WebInputRefused", "message": text},
                    },
                },
            )

    def _on_input(self, client: _Client, text: str) -> None:
        try:
            msg = orjson.loads(text)
        except orjson.JSONDecodeError:
            return self._refuse(client, "not_json", None, "")
        if not isinstance(msg, dict) or msg.get("t") != "command":
            return self._refuse(client, "unknown", None, "")
        cid = msg.get("id")
        if not isinstance(cid, int) or isinstance(cid, bool) or not 0 <= cid < 2**53:
            return self._refuse(client, "bad_id", None, "")
        if self.commander is None:
            return self._refuse(client, "replay", cid, "a replay takes no commands")
        if not client.can_command:
            return self._refuse(
                client, "read_only", cid, "this browser's login may watch, not command"
            )
        if not self.door.holds(client.session, client.sid):
            self._refuse(client, "login_ended", cid, "this browser's login has ended: log in again")
            self._spawn(client.ws.close(message=b"login ended"))
            return
        verb = msg.get("verb")
        if verb not in WEB_VERBS:
            return self._refuse(
                client, "verb", cid, f"verb={str(verb)[:40]!r}: must be one of {WEB_VERBS}"
            )
        if client.in_flight >= MAX_IN_FLIGHT:
            return self._refuse(
                client,
                "in_flight",
                cid,
                f"{MAX_IN_FLIGHT} commands of this browser are still unanswered",
            )
        payload = {"verb": verb, **{k: msg[k] for k in WEB_ARGS if k in msg}}
        client.in_flight += 1
        self.counts["commands"] += 1
        self._spawn(self._command(client, cid, payload))

    async def _command(self, client: _Client, cid: int, payload: dict) -> None:
        try:
            envelope = await self.commander(payload)
        except (
            Exception
        ) as exc:  # the commander's own failure is this command's reply, never silence
            self.counts[f"command_error:{type(exc).__name__}"] += 1
            envelope = error_envelope(exc)
        finally:
            client.in_flight -= 1
        vessel = payload.get("vessel")
        vessel = vessel if isinstance(vessel, int) and not isinstance(vessel, bool) else None
        client.put(
            None,
            {
                "t": "reply",
                "id": cid,
                "verb": payload["verb"],
                "vessel": vessel,
                "envelope": envelope,
                "utc": utc_text(time.time()),
            },
        )
        if not envelope.get("ok"):
            self.counts["commands_failed"] += 1
            error = envelope.get("error") or {}
            target = f" to vessel {vessel}" if vessel is not None else ""
            self.publish(
                [
                    self.feed.alert(
                        "warn",
                        f"command {payload['verb']}{target} refused: "
                        f"{error.get('type', '?')}: {str(error.get('message', ''))[:300]}",
                        time.time(),
                        vessel,
                    )
                ]
            )
