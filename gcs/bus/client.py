"""The client side of the bus: operator commands, and the GCS's bridge from zenoh threads to
asyncio.

:func:`send_command` sends one operator command and returns the reply envelope: to the GCS that
owns the command's vessel (``oceano/<fleet>/gcs/<name>/command``), to every GCS for a fleet-wide
verb (their replies merged, :func:`gcs.bus.claims.merge_replies`), or on ``oceano/<fleet>/command``
when no GCS claims networks on the bus. :func:`asyncio_handler` is the GCS's side of the same
exchange: zenoh runs the command queryable's callback on its own threads, and the wrapper
runs the GCS's handler on the GCS's asyncio loop and waits for its result.
:class:`FleetWatch` is a console's zenoh side: its subscriptions, queries and their
matching status, delivered as plain events (:mod:`gcs.operator.console` keeps the model).
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import inspect
import queue
import threading
import time
from collections.abc import Awaitable, Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import zenoh

from gcs.vessel_id import network_of

from .claims import alive_names, merge_replies, owners
from .config import BusConfig
from .errors import BusConfigError, BusError, CommandPayloadError, CommandTimeout
from .keys import (
    ALIVE,
    EVERY_FLEET_ALIVE,
    KINDS,
    check_fleet,
    command_key,
    every_vessel,
    fleet_prefix,
    gcs_key,
    network_key,
    vessels_key,
)
from .payloads import decode_reply, encode_json
from .session import CommandHandler, FleetBus


def asyncio_handler(
    loop: asyncio.AbstractEventLoop,
    handler: Callable[[dict], Awaitable[Mapping[str, Any]] | Mapping[str, Any]],
    timeout_s: float = 5.0,
) -> CommandHandler:
    """Wrap ``handler`` so that zenoh's thread runs it on ``loop`` and waits for it.

    ``handler`` may be a coroutine function or a plain function; either way it runs on
    the loop's thread, so it may touch the GCS's state without locks. The returned callable
    blocks the calling zenoh thread for at most ``timeout_s`` seconds, then raises
    :class:`CommandTimeout` (which becomes an error reply) and cancels the work.
    """

    async def run_on_loop(payload: dict) -> Mapping[str, Any]:
        result = handler(payload)
        if inspect.isawaitable(result):
            result = await result
        return result

    def call(payload: dict) -> Mapping[str, Any]:
        try:
            running = asyncio.get_running_loop()
        except RuntimeError:
            running = None
        if running is loop:
            raise BusError("asyncio_handler: called on its own loop's thread (would deadlock)")
        future = asyncio.run_coroutine_threadsafe(run_on_loop(payload), loop)
        try:
            return future.result(timeout_s)
        except concurrent.futures.TimeoutError:
            future.cancel()
            raise CommandTimeout(
                f"command {payload.get('verb')!r}: handler did not finish within {timeout_s} s"
            ) from None

    return call


def send_command(
    target: FleetBus | zenoh.Session | BusConfig,
    fleet: str | None,
    payload: Mapping[str, Any],
    timeout_s: float = 5.0,
) -> dict:
    """Send one operator command and return the GCS's reply envelope.

    Parameters
    ----------
    target : FleetBus, zenoh.Session or BusConfig
        An open bus or session to send through, or a configuration to open (and close) a
        session for this one command (see :meth:`BusConfig.client`).
    fleet : str or None
        Fleet name; None takes the one of ``target`` (a bus or config).
    payload : dict
        The command, e.g. ``{"verb": "hold", "vessel": 2}``.
    timeout_s : float
        How long to wait for the reply (s).

    Returns
    -------
    dict
        ``{"ok": True, "result": {...}}`` or ``{"ok": False, "error": {"type", "message"}}``.

    Raises
    ------
    CommandTimeout
        No reply within ``timeout_s`` (or no GCS serving commands for that fleet).
    CommandReplyError
        The reply is not a JSON envelope.
    BusOpenError
        ``target`` is a config and its session cannot be opened.
    """
    if fleet is None:
        if isinstance(target, (FleetBus, BusConfig)):
            fleet = target.fleet
        else:
            raise BusConfigError("send_command: fleet=None needs a FleetBus or BusConfig target")
    if not (timeout_s > 0):
        raise BusConfigError(f"timeout_s={timeout_s!r}: must be > 0")
    if not isinstance(payload, Mapping) or not isinstance(payload.get("verb"), str):
        raise CommandPayloadError(f"command payload {payload!r}: needs a string 'verb'")
    data = encode_json(dict(payload))
    if isinstance(target, BusConfig):
        with FleetBus(target) as bus:
            return _route(bus.session, fleet, data, payload, timeout_s)
    session = target.session if isinstance(target, FleetBus) else target
    return _route(session, fleet, data, payload, timeout_s)


def _route(
    session: zenoh.Session, fleet: str, data: bytes, payload: Mapping, timeout_s: float
) -> dict:
    """Send to the owner of the command's vessel, or to every GCS for a fleet-wide verb.

    Owners are the GCS processes' claims on the bus (:mod:`gcs.bus.claims`); without claims (one
    GCS that names no networks, an older GCS) the fleet's ``command`` key is asked as before.
    """
    owned = owners(session, fleet, min(timeout_s, 2.0))
    vid = _vessel_of(payload)
    if vid is not None:
        owner = owned.get(network_of(vid))
        key = command_key(fleet) if owner is None else gcs_key(fleet, owner.name, "command")
        return _ask(session, key, data, payload, timeout_s)
    names = {c.name for c in owned.values()} | alive_names(session, fleet, min(timeout_s, 2.0))
    if len(names) <= 1:
        key = command_key(fleet) if not names else gcs_key(fleet, names.pop(), "command")
        return _ask(session, key, data, payload, timeout_s)
    replies = _ask_all(session, fleet, sorted(names), data, timeout_s)
    if not replies:
        raise CommandTimeout(
            f"command {payload.get('verb')!r}: no reply from any of the GCS processes "
            f"{sorted(names)} after {timeout_s} s"
        )
    return merge_replies(str(payload.get("verb")), replies, owned)


def _vessel_of(payload: Mapping) -> int | None:
    """The vessel a command is for (``sysid`` alone: network 0), None for a fleet-wide one."""
    for field_name in ("vessel", "sysid"):
        value = payload.get(field_name)
        if isinstance(value, int) and not isinstance(value, bool) and value >= 0:
            return value
    return None


def _ask_all(
    session: zenoh.Session, fleet: str, names: list[str], data: bytes, timeout_s: float
) -> dict[str, dict]:
    """The envelopes of every GCS's reply to one query on ``oceano/<fleet>/gcs/*/command``."""
    out: dict[str, dict] = {}
    key = gcs_key(fleet, "*", "command")
    replies = session.get(
        key,
        payload=data,
        encoding=zenoh.Encoding.APPLICATION_JSON,
        timeout=timeout_s,
        target=zenoh.QueryTarget.ALL,
        consolidation=zenoh.ConsolidationMode.NONE,
    )
    for reply in replies:
        if reply.ok is None:
            continue
        parts = str(reply.ok.key_expr).split("/")
        name = parts[3] if len(parts) > 3 else "?"
        out[name] = decode_reply(reply.ok.payload.to_bytes(), key)
    return out


def _ask(session: zenoh.Session, key: str, data: bytes, payload: Mapping, timeout_s: float) -> dict:
    start = time.monotonic()
    replies = session.get(
        key, payload=data, encoding=zenoh.Encoding.APPLICATION_JSON, timeout=timeout_s
    )
    for reply in replies:
        if reply.ok is not None:
            return decode_reply(reply.ok.payload.to_bytes(), key)
        err = reply.err
        return {
            "ok": False,
            "error": {"type": "ReplyError", "message": err.payload.to_string() if err else ""},
        }
    waited = time.monotonic() - start
    raise CommandTimeout(
        f"command {payload.get('verb')!r} on {key}: no reply after {waited:.1f} s "
        f"(timeout {timeout_s} s; is a GCS serving this fleet?)"
    )


# --------------------------------------------------------------------------- console side


@dataclass(frozen=True)
class Received:
    """A payload on a vessel key: from the subscriber (``via="sub"``) or a query (``"get"``).

    ``stamp`` is the zenoh timestamp as ns (None without one): it orders payloads of a key.
    """

    via: str
    key: str
    data: bytes
    stamp: int | None


@dataclass(frozen=True)
class VesselPresence:
    """A vessel's liveliness token ``key`` appeared (``alive``) or went."""

    key: str
    alive: bool


@dataclass(frozen=True)
class GcsPresence:
    """A GCS process's token ``key`` (``gcs/<name>/alive`` or a claim
    ``gcs/<name>/owns/<net>/<term>``) appeared (``alive``) or went."""

    key: str
    alive: bool


@dataclass(frozen=True)
class PresenceSynced:
    """The query for the existing tokens is complete: every token is known."""


@dataclass(frozen=True)
class FleetsSeen:
    """A sweep of every fleet's tokens (:data:`~gcs.bus.keys.EVERY_FLEET_ALIVE`) is complete."""

    keys: tuple[str, ...]


@dataclass(frozen=True)
class SourceMatching:
    """The queryables of one kind became reachable (a GCS joined, a router came back) or not."""

    kind: str
    matching: bool


@dataclass(frozen=True)
class QueryDone:
    """A query finished (its events precede this one)."""


WatchEvent = (
    Received
    | VesselPresence
    | GcsPresence
    | PresenceSynced
    | FleetsSeen
    | SourceMatching
    | QueryDone
)


def _stamp(sample: zenoh.Sample) -> int | None:
    ts = sample.timestamp
    return ts.get_time_as_ntp64().as_nanos() if ts is not None else None


class FleetWatch:
    """A console's zenoh side of one fleet: subscriptions and queries, as :data:`WatchEvent` values.

    :meth:`start` subscribes to ``oceano/<fleet>/vessel/**``, to the vessels' liveliness
    tokens and to the GCS processes' (with history, so it learns tokens that already exist),
    declares one querier per kind and queries the latest values and the existing tokens. Zenoh's
    callbacks only put plain events on :attr:`events`, in the order zenoh delivers them; the caller
    takes them on its own thread (:meth:`next_event`) and asks again (:meth:`ask`) when a source
    appears. Queriers rather than ``session.get``: their matching listeners say when a GCS's
    queryables become reachable, which (unlike the transport opening) is when a query can
    be answered after a reconnection.

    Parameters
    ----------
    session : zenoh.Session
        An open session; the caller closes it.
    fleet : str
        The fleet to watch.
    timeout_s : float
        How long each query waits for replies (s).
    """

    def __init__(self, session: zenoh.Session, fleet: str, timeout_s: float) -> None:
        self.session = session
        self.fleet = check_fleet(fleet)
        self.timeout_s = float(timeout_s)
        self.events: queue.Queue[WatchEvent] = queue.Queue()
        self._pending = 0
        self._lock = threading.Lock()
        self._queriers: dict[str, zenoh.Querier] = {}
        #: Whether each kind's querier matched a queryable when it was declared.
        self.matching: dict[str, bool] = {}

    def start(self) -> FleetWatch:
        """Declare the subscribers and queriers, then ask for the latest values and tokens."""
        put = self.events.put
        self.session.declare_subscriber(
            vessels_key(self.fleet),
            lambda s: (
                put(Received("sub", str(s.key_expr), s.payload.to_bytes(), _stamp(s)))
                if s.kind == zenoh.SampleKind.PUT
                else None
            ),
        )
        self.session.declare_subscriber(  # fleet surveys (survey/<id>/{plan,lines,coverage})
            f"{fleet_prefix(self.fleet)}/survey/**",
            lambda s: (
                put(Received("sub", str(s.key_expr), s.payload.to_bytes(), _stamp(s)))
                if s.kind == zenoh.SampleKind.PUT
                else None
            ),
        )
        self.session.declare_subscriber(  # the radios' own reports (network/<n>/radio)
            network_key(self.fleet, "*"),
            lambda s: (
                put(Received("sub", str(s.key_expr), s.payload.to_bytes(), _stamp(s)))
                if s.kind == zenoh.SampleKind.PUT
                else None
            ),
        )
        self.session.liveliness().declare_subscriber(
            every_vessel(self.fleet, ALIVE),
            lambda s: put(VesselPresence(str(s.key_expr), s.kind == zenoh.SampleKind.PUT)),
            history=True,
        )
        # Which GCS owns which network (gcs.bus.claims).
        self.session.liveliness().declare_subscriber(
            gcs_key(self.fleet, "*", "**"),
            lambda s: put(GcsPresence(str(s.key_expr), s.kind == zenoh.SampleKind.PUT)),
            history=True,
        )
        for kind in KINDS:
            querier = self.session.declare_querier(
                every_vessel(self.fleet, kind),
                target=zenoh.QueryTarget.ALL,
                consolidation=zenoh.ConsolidationMode.NONE,
                timeout=self.timeout_s,
            )
            self._queriers[kind] = querier
            self.matching[kind] = querier.matching_status.matching
            querier.declare_matching_listener(
                lambda st, kind=kind: put(SourceMatching(kind, st.matching))
            )
        self.ask(KINDS)
        self._query(
            self.session.liveliness().get(every_vessel(self.fleet, ALIVE), timeout=self.timeout_s),
            lambda r: VesselPresence(str(r.ok.key_expr), True),
            PresenceSynced,
        )
        return self

    def ask(self, kinds: Iterable[str]) -> None:
        """Query the latest values of these kinds again (replies come as
        ``Received("get", ...)``)."""
        for kind in kinds:
            self._query(
                self._queriers[kind].get(),
                lambda r: Received(
                    "get", str(r.ok.key_expr), r.ok.payload.to_bytes(), _stamp(r.ok)
                ),
            )

    def sweep_fleets(self) -> None:
        """Ask for the tokens of every fleet (no payloads to carry); ends with
        :class:`FleetsSeen`."""
        keys: list[str] = []
        self._query(
            self.session.liveliness().get(EVERY_FLEET_ALIVE, timeout=self.timeout_s),
            lambda r: keys.append(str(r.ok.key_expr)),
            lambda: FleetsSeen(tuple(keys)),
        )

    @property
    def idle(self) -> bool:
        """No query is running and every event has been taken."""
        return self._pending <= 0 and self.events.empty()

    def next_event(self, timeout_s: float | None) -> WatchEvent | None:
        """The next event, waiting at most ``timeout_s`` (s; None: no wait); None if there is
        none."""
        try:
            if timeout_s is None:
                return self.events.get_nowait()
            return self.events.get(timeout=timeout_s)
        except queue.Empty:
            return None

    def _query(self, replies, event: Callable, end: Callable | None = None) -> None:
        with self._lock:
            self._pending += 1
        threading.Thread(target=self._drain, args=(replies, event, end), daemon=True).start()

    def _drain(self, replies, event: Callable, end: Callable | None) -> None:
        # A callback's drop may run before its last replies do, so the replies are read
        # from zenoh's channel here, in order, and the end of the query comes after them.
        for reply in replies:
            if reply.ok is not None:
                item = event(reply)
                if item is not None:
                    self.events.put(item)
        if end is not None:
            self.events.put(end())
        with self._lock:
            self._pending -= 1
        self.events.put(QueryDone())
