"""The web console's Zenoh side: one client session of the fleet, its events onto the server's loop.

:class:`ZenohFleet` opens one session (the ``--connect``/``--user`` of :class:`gcs.bus.BusConfig`),
starts a :class:`gcs.bus.FleetWatch` (subscriptions, the late-joiner queries, liveliness) and a
querier on the fleet's ``command`` key whose matching status says whether this account reaches
the GCS's command queryable: Zenoh's access control sends an account the declaration of that
queryable only if it may query it, so the status is the ACL's own answer. A thread moves the
watch's events, in batches, onto the asyncio loop, where :class:`gcs.operator.web.feed.WebFeed`
turns them into messages for :meth:`gcs.operator.web.server.WebServer.publish`. Commands go out with
:func:`gcs.bus.send_command` on a worker thread (a zenoh ``get`` blocks).
"""

from __future__ import annotations

import asyncio
import threading
import time
from dataclasses import dataclass

import zenoh

from gcs.bus import BusConfig, BusError, BusOpenError, FleetWatch, send_command, zenoh_reason
from gcs.bus.keys import command_key
from gcs.bus.payloads import error_envelope

from .feed import WebFeed
from .server import WebServer

#: Most events moved onto the loop in one call.
BATCH = 2_000


@dataclass(frozen=True)
class CommandAccess:
    """The command querier matched the GCS's queryable (this account may command) or stopped
    matching."""

    matching: bool


class ZenohFleet:
    """One Zenoh client session feeding a :class:`WebServer` and carrying its commands.

    Parameters
    ----------
    config : BusConfig
        A client configuration (:meth:`BusConfig.client`).
    feed, server : WebFeed, WebServer
        The model and the server it feeds (on ``loop``).
    loop : asyncio.AbstractEventLoop
        The server's loop: the watch's events are applied there.
    query_timeout_s : float
        How long the latest-value and liveliness queries wait for replies (s).
    command_timeout_s : float
        How long a command waits for the GCS's reply (s).
    """

    def __init__(
        self,
        config: BusConfig,
        feed: WebFeed,
        server: WebServer,
        loop: asyncio.AbstractEventLoop,
        query_timeout_s: float = 5.0,
        command_timeout_s: float = 5.0,
    ) -> None:
        self.config = config
        self.feed = feed
        self.server = server
        self.loop = loop
        self.query_timeout_s = float(query_timeout_s)
        self.command_timeout_s = float(command_timeout_s)
        self.session: zenoh.Session | None = None
        self.watch: FleetWatch | None = None
        self._querier = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def open(self) -> ZenohFleet:
        """Open the session, start the watch and the pump thread; raises
        :class:`gcs.bus.BusOpenError`."""
        try:
            self.session = zenoh.open(self.config.to_zenoh())
        except Exception as exc:
            raise BusOpenError(
                f"cannot connect to {list(self.config.connect)}: {zenoh_reason(exc)}"
            ) from exc
        self.watch = FleetWatch(self.session, self.config.fleet, timeout_s=self.query_timeout_s)
        put = self.watch.events.put
        self._querier = self.session.declare_querier(command_key(self.config.fleet))
        put(CommandAccess(self._querier.matching_status.matching))
        self._querier.declare_matching_listener(lambda st: put(CommandAccess(st.matching)))
        self.feed.set_matching(self.watch.start().matching)
        self._thread = threading.Thread(target=self._pump, name="oceano-web-pump", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop the pump thread and close the session (if open). Idempotent."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        if self.session is not None:
            try:
                self.session.close()
            except Exception:  # a session dying with its router: nothing left to free
                pass
            self.session = None

    def _pump(self) -> None:
        watch = self.watch
        while not self._stop.is_set():
            event = watch.next_event(0.5)
            if event is None:
                try:
                    self.loop.call_soon_threadsafe(self._tick, time.time())
                except RuntimeError:
                    return
                continue
            batch = [event]
            while len(batch) < BATCH and (event := watch.next_event(None)) is not None:
                batch.append(event)
            try:
                self.loop.call_soon_threadsafe(self._apply, batch, time.time())
            except RuntimeError:  # the loop closed: the server is stopping
                return

    def _tick(self, now_s: float) -> None:
        self.server.publish(self.feed.tick(now_s))

    def _apply(self, batch: list, now_s: float) -> None:
        out = []
        ask: set[str] = set()
        for event in batch:
            if isinstance(event, CommandAccess):
                out += self.feed.set_access(event.matching, now_s)
                continue
            try:
                messages, kinds = self.feed.handle(event, now_s)
            except Exception as exc:  # one bad payload never stops the console
                self.server.counts[f"feed_error:{type(exc).__name__}"] += 1
                continue
            out += messages
            ask.update(kinds)
        if ask and self.watch is not None:
            self.watch.ask(sorted(ask))
        self.server.publish(out)

    async def command(self, payload: dict) -> dict:
        """Send one command as this account; the reply envelope (a timeout becomes an error
        envelope)."""
        return await asyncio.get_running_loop().run_in_executor(None, self._command, payload)

    def _command(self, payload: dict) -> dict:
        session = self.session
        if session is None:
            return error_envelope(BusError("the web server's Zenoh session is closed"))
        try:
            return send_command(
                session, self.config.fleet, payload, timeout_s=self.command_timeout_s
            )
        except BusError as exc:
            envelope = error_envelope(exc)
            if not self.feed.can_command:
                envelope["error"]["message"] += (
                    " (this server's Zenoh account does not reach the command "
                    "queryable: not an operator?)"
                )
            return envelope
