"""The GCS's zenoh session: vessel puts, latest-value queryables, liveliness tokens, commands.

:class:`FleetBus` is a thin wrapper around one zenoh session. The GCS hands it plain dicts
(one per vessel estimate, path change or link report); the bus adds the ``schema`` field,
encodes JSON once and puts it on ``oceano/<fleet>/vessel/<vessel>/<kind>`` through a
publisher declared once per key with congestion control *drop*, so a slow or stuck console
costs the caller (the fusion loop) nothing. The latest payload of every key is kept and
served by queryables, so a console that joins late gets the whole fleet with one ``get``.
A liveliness token per vessel (``.../alive``) tells consoles which vessels the GCS considers
present. Operator commands arrive as queries on ``oceano/<fleet>/command`` and are answered
with a JSON envelope (:mod:`gcs.bus.payloads`). Zenoh runs queryable callbacks (and so the
command handler) on its own threads, never on the caller's asyncio loop: see
:func:`gcs.bus.asyncio_handler`.

**Keys reserved ahead** (:meth:`FleetBus.reserve`). Inside a running GCS, declaring a vessel's
publisher cost 177-492 µs of the loop (growing with the publishers declared), 1 408 of them in
the second a fleet of 1 000 is found. Before it is ready, the GCS declares the key expressions of
every vessel its networks can hold (``declare_keyexpr``, at most :data:`RESERVE_MAX_KEYS`); a
reserved key needs no publisher: its puts go through the session on the declared expression
(``session.put``), so finding a vessel costs 8-9 µs a key instead (``benchmarks/gcs.py
--in-process``, the same run's counts). A put through the session costs a little more than one
through a publisher (10.8-13.8 µs against 8.5-9.7, JSON included), so once the found fleet is in,
:meth:`FleetBus.settle` gives those keys their publishers a few at a time (the service: a few a
loop step, after the tokens). A key outside the reservation gets a publisher at its first put,
as before. A reserved key is a resource of this session's router only: nothing is put on it
until its vessel is found, no console sees it.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import zenoh

from .config import BusConfig, split_endpoint, zenoh_reason
from .errors import (
    BusClosedError,
    BusError,
    BusKeyError,
    BusOpenError,
    BusPayloadError,
    CommandRefused,
)
from .gate import LoginGate, LoginThrottle, free_loopback_port
from .keys import ALIVE, KINDS, command_key, every_vessel, fleet_prefix, gcs_key, vessel_key
from .payloads import (
    check_command_size,
    decode_command,
    encode_json,
    encode_payload,
    error_envelope,
)

#: At most this many key expressions :meth:`FleetBus.reserve` declares: 4 networks of 254 vessels,
#: 4 keys each (0.1-0.3 s at start-up; it grows with the square of the keys).
RESERVE_MAX_KEYS = 4096

#: What :meth:`FleetBus.serve_commands` calls: the decoded command in, the result dict out.
CommandHandler = Callable[[dict], Mapping[str, Any]]


@dataclass(frozen=True)
class BusStats:
    """A snapshot of what a :class:`FleetBus` has done since it was opened."""

    puts_state: int = 0
    puts_path: int = 0
    puts_link: int = 0
    puts_survey: int = 0
    puts_radio: int = 0
    path_unchanged: int = 0
    nonfinite_replaced: int = 0
    queries_answered: int = 0
    replies_sent: int = 0
    query_errors: int = 0
    commands_handled: int = 0
    #: Commands answered with an error (``commands_refused`` included).
    commands_failed: int = 0
    #: Commands refused unparsed: over :data:`~gcs.bus.payloads.MAX_COMMAND_BYTES` or
    #: ``MAX_COMMAND_DEPTH``.
    commands_refused: int = 0
    alive_tokens: int = 0
    #: Vessel keys with a publisher declared (``state``, ``path``, ``link``: one each; a reserved
    #: key's put through the session counts as one).
    publishers: int = 0
    #: Vessel keys declared ahead (:meth:`FleetBus.reserve`).
    keys_reserved: int = 0
    #: Sessions (logins) the login gate let through and refused (:class:`gcs.bus.gate.GateStats`).
    sessions_admitted: int = 0
    sessions_refused_rate: int = 0
    sessions_refused_busy: int = 0
    sessions_failed: int = 0


class _ReservedPut:
    """A reserved key's puts: through the session on its declared expression (no publisher)."""

    __slots__ = ("key_expr", "session")

    def __init__(self, session: zenoh.Session, key_expr: zenoh.KeyExpr) -> None:
        self.session, self.key_expr = session, key_expr

    def put(self, data: bytes, timestamp: zenoh.Timestamp) -> None:
        self.session.put(
            self.key_expr,
            data,
            encoding=zenoh.Encoding.APPLICATION_JSON,
            congestion_control=zenoh.CongestionControl.DROP,
            timestamp=timestamp,
        )

    def undeclare(self) -> None:
        """Nothing: the key stays reserved (its vessel may come back) until the bus closes."""


class _Slot:
    """One vessel key: its publisher and the latest payload (for the queryable)."""

    __slots__ = ("key", "key_expr", "latest", "publisher")

    def __init__(self, key: str, publisher: zenoh.Publisher | _ReservedPut) -> None:
        self.key = key
        self.key_expr = zenoh.KeyExpr(key)
        self.publisher = publisher
        # (json bytes, zenoh timestamp), replaced as one tuple so readers on zenoh
        # threads never see a payload paired with another payload's timestamp.
        self.latest: tuple[bytes, zenoh.Timestamp] | None = None


class FleetBus:
    """The GCS's zenoh session: vessel puts, latest-value queryables, liveliness, commands.

    ``FleetBus(config)`` does no I/O; :meth:`open` (or ``with FleetBus(cfg) as bus:``)
    opens the session and :meth:`close` (or leaving the ``with``) always closes it.
    The put methods may be called from any thread; they never wait on a subscriber.

    Parameters
    ----------
    config : BusConfig
        Mode, endpoints and fleet name.
    """

    def __init__(self, config: BusConfig | None = None) -> None:
        self._config = config if config is not None else BusConfig()
        self._prefix = fleet_prefix(self._config.fleet)
        self._session: zenoh.Session | None = None
        self._closed = False
        self._lock = threading.Lock()
        self._slots: dict[tuple[str, int], _Slot] = {}
        self._tokens: dict[int, zenoh.LivelinessToken] = {}
        self._reserved: dict[str, zenoh.KeyExpr] = {}  # key -> its declared expression
        self._unsettled: dict[tuple[str, int], None] = {}  # slots putting through the session
        self._queryables: list[zenoh.Queryable] = []
        self._command_queryables: list[zenoh.Queryable] = []
        self._counts: dict[str, int] = dict.fromkeys(BusStats.__dataclass_fields__, 0)
        self._gates: list[LoginGate] = []

    # -- lifecycle ----------------------------------------------------------------

    @property
    def config(self) -> BusConfig:
        return self._config

    @property
    def fleet(self) -> str:
        return self._config.fleet

    @property
    def prefix(self) -> str:
        """``oceano/<fleet>``."""
        return self._prefix

    @property
    def session(self) -> zenoh.Session:
        """The open zenoh session (to declare more entities); raises if not open."""
        return self._require_open()

    @property
    def is_open(self) -> bool:
        return self._session is not None and not self._closed

    def open(self) -> FleetBus:
        """Open the session and declare the latest-value queryables; returns ``self``."""
        if self._closed:
            raise BusClosedError("FleetBus.open: this bus was closed; make a new FleetBus")
        if self._session is not None:
            return self
        listen = self._plan_gates()
        try:
            session = zenoh.open(self._config.to_zenoh(listen))
        except Exception as exc:
            c = self._config
            reason = zenoh_reason(exc)
            if reason.startswith("Unable to connect"):
                reason += " (is a GCS or zenohd listening there, and does it accept this login?)"
            raise BusOpenError(
                f"zenoh.open(mode={c.mode!r}, listen={list(c.listen)}, "
                f"connect={list(c.connect)}): {reason}"
            ) from exc
        self._session = session
        try:
            for gate in self._gates:  # once zenoh listens behind them: no session admitted in vain
                gate.open()
            for kind in KINDS:
                self._queryables.append(
                    session.declare_queryable(
                        every_vessel(self.fleet, kind),
                        lambda query, kind=kind: self._on_query(kind, query),
                    )
                )
        except BaseException:
            self.close()
            raise
        return self

    def _plan_gates(self) -> tuple[str, ...]:
        """A login gate (not open yet) for each gated endpoint (:meth:`BusConfig.gated`); zenoh's
        listen endpoints: the others, and each gate's loopback target."""
        c = self._config
        gated = c.gated()
        if not gated:
            return c.listen
        throttle = LoginThrottle(c.logins_per_s, c.login_burst, c.login_exempt)
        listen = []
        for endpoint in c.listen:
            if endpoint not in gated:
                listen.append(endpoint)
                continue
            protocol, host, port, tail = split_endpoint(endpoint)
            inner = free_loopback_port()
            self._gates.append(LoginGate((host, port), ("127.0.0.1", inner), throttle))
            listen.append(
                f"{protocol}/127.0.0.1:{inner}{tail}"
            )  # zenoh's ?metadata#config stay with it
        return tuple(listen)

    def _close_gates(self) -> None:
        for gate in self._gates:  # kept, closed, for their counts in stats()
            gate.close()

    def close(self) -> None:
        """Undeclare everything and close the session. Idempotent.

        zenoh waits for callbacks still running (a command handler, say) before it
        closes; if they outlast its close timeout this raises :class:`BusError`, and the
        bus counts as closed anyway.
        """
        if self._closed:
            return
        self._closed = True
        session, self._session = self._session, None
        with self._lock:
            tokens = list(self._tokens.values())
            self._tokens.clear()
            slots = list(self._slots.values())
            self._slots.clear()
        entities = tokens + [s.publisher for s in slots] + self._queryables
        entities += self._command_queryables
        self._queryables = []
        self._command_queryables = []
        for entity in entities:
            try:
                entity.undeclare()
            except Exception:  # already gone with a dying session: nothing left to free
                pass
        reserved, self._reserved = list(self._reserved.values()), {}
        for key_expr in reserved if session is not None else ():
            try:
                session.undeclare(key_expr)
            except Exception:
                pass
        try:
            if session is not None:
                session.close()
        except Exception as exc:
            raise BusError(f"closing the zenoh session of fleet {self.fleet!r}: {exc}") from exc
        finally:
            self._close_gates()

    def __enter__(self) -> FleetBus:
        return self.open()

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def _require_open(self) -> zenoh.Session:
        if self._session is None or self._closed:
            state = "closed" if self._closed else "not open yet"
            raise BusClosedError(f"FleetBus for fleet {self.fleet!r} is {state}")
        return self._session

    # -- vessel data --------------------------------------------------------------

    def key(self, vessel: int, kind: str) -> str:
        """The key of one vessel's ``kind`` (``state``, ``path``, ``link`` or ``alive``)."""
        return vessel_key(self.fleet, vessel, kind)

    def put_state(self, vessel: int, state: Mapping[str, Any]) -> None:
        """Put one fused estimate on ``vessel/<vessel>/state`` (call at every estimate)."""
        self.put(vessel, "state", state)

    def put(self, vessel: int, kind: str, payload: Mapping[str, Any]) -> bool:
        """Encode and put one payload of ``kind``; returns whether it was put.

        Never blocks on a slow subscriber: with congestion control *drop*, a put to a
        full transmission queue waits at most zenoh's
        ``transport/link/tx/queue/congestion_control/drop/wait_before_drop`` (1 ms by
        default) and then drops that sample for that subscriber only.

        Raises
        ------
        BusClosedError
            The bus is not open.
        BusKeyError, BusPayloadError
            Bad ``vessel``/``kind``, or a payload that is not a JSON object of that kind.
        """
        session = self._require_open()
        if kind not in KINDS:
            raise BusKeyError(f"kind={kind!r}: must be one of {KINDS}")
        slot = self._slots.get((kind, vessel))
        if slot is None:
            slot = self._slot(session, kind, vessel)
        data, replaced = encode_payload(kind, payload)
        previous = slot.latest
        if kind == "path" and previous is not None and previous[0] == data:
            with self._lock:
                self._counts["path_unchanged"] += 1
            return False
        stamp = session.new_timestamp()
        slot.latest = (data, stamp)
        try:
            slot.publisher.put(data, timestamp=stamp)
        except Exception as exc:
            if self._closed:
                raise BusClosedError(f"FleetBus for fleet {self.fleet!r} is closed") from exc
            raise BusError(f"put on {slot.key}: {exc}") from exc
        with self._lock:
            self._counts[f"puts_{kind}"] += 1
            if replaced:
                self._counts["nonfinite_replaced"] += 1
        return True

    def prepare(self, vessel: int, kind: str) -> None:
        """Declare the publisher of ``vessel``'s ``kind`` ahead of its first put (which would
        declare it otherwise): a caller that paces declarations (:mod:`gcs.service.publisher`)
        takes them out of the put. Idempotent."""
        if kind not in KINDS:
            raise BusKeyError(f"kind={kind!r}: must be one of {KINDS}")
        if (kind, vessel) not in self._slots:
            self._slot(self._require_open(), kind, vessel)

    def reserve(self, vessels: Iterable[int], limit: int = RESERVE_MAX_KEYS) -> int:
        """Declare the key expressions of ``vessels``' keys (``state``, ``path``, ``link``,
        ``alive``), in order, until ``limit`` keys are reserved (module docstring: *Keys reserved
        ahead*); how many were declared now. Idempotent. For start-up: it takes 0.1-0.3 s for
        4 096 keys, time that grows with the square of the keys."""
        session = self._require_open()
        declared = 0
        for vessel in vessels:
            for kind in (*KINDS, ALIVE):
                key = self.key(vessel, kind)
                if key in self._reserved:
                    continue
                if len(self._reserved) >= limit:
                    return declared
                try:
                    self._reserved[key] = session.declare_keyexpr(key)
                except Exception as exc:
                    raise BusError(f"declaring {key}: {exc}") from exc
                declared += 1
        return declared

    def put_survey(self, survey_id: str, kind: str, payload: Mapping[str, Any]) -> None:
        """Put a survey payload on ``survey/<id>/<kind>`` (:data:`~gcs.bus.keys.SURVEY_KINDS`), on
        change."""
        from .keys import survey_key
        from .payloads import encode_survey_payload

        key = survey_key(self.fleet, survey_id, kind)
        self._put_json(key, encode_survey_payload(kind, payload), "puts_survey")

    def put_radio(self, network: int, payload: Mapping[str, Any]) -> None:
        """Put a radio's report (``oceano.radio/1``) on ``network/<n>/radio``."""
        from .keys import network_key

        data, _ = encode_payload("radio", payload)
        self._put_json(network_key(self.fleet, network), data, "puts_radio")

    def _put_json(self, key: str, data: bytes, counter: str) -> None:
        """One JSON put on ``key`` through the session (a key without a publisher of its own:
        surveys and radios put seldom), counted in ``counter``."""
        session = self._require_open()
        try:
            session.put(
                key,
                data,
                encoding=zenoh.Encoding.APPLICATION_JSON,
                congestion_control=zenoh.CongestionControl.DROP,
            )
        except Exception as exc:
            raise BusError(f"put on {key}: {exc}") from exc
        with self._lock:
            self._counts[counter] += 1

    def _slot(self, session: zenoh.Session, kind: str, vessel: int) -> _Slot:
        key = self.key(vessel, kind)
        with self._lock:
            slot = self._slots.get((kind, vessel))
            if slot is None:
                reserved = self._reserved.get(key)
                if reserved is not None:  # no declaration at all: module docstring
                    slot = self._slots[(kind, vessel)] = _Slot(key, _ReservedPut(session, reserved))
                    self._unsettled[(kind, vessel)] = None
                    return slot
                publisher = session.declare_publisher(
                    key,
                    encoding=zenoh.Encoding.APPLICATION_JSON,
                    congestion_control=zenoh.CongestionControl.DROP,
                )
                slot = self._slots[(kind, vessel)] = _Slot(key, publisher)
        return slot

    def latest(self, vessel: int, kind: str) -> dict | None:
        """The last payload put for one vessel and kind, decoded; None if none yet."""
        slot = self._slots.get((kind, vessel))
        if slot is None or slot.latest is None:
            return None
        return json.loads(slot.latest[0])

    def settle(self, limit: int) -> int:
        """Give up to ``limit`` of the keys that put through the session (reserved keys, found)
        a publisher of their own, the oldest first (module docstring); how many."""
        if not self._unsettled:
            return 0
        session = self._require_open()
        done = 0
        while self._unsettled and done < limit:
            with self._lock:
                kind, vessel = next(iter(self._unsettled))
                del self._unsettled[(kind, vessel)]
                slot = self._slots.get((kind, vessel))
                if slot is None or not isinstance(slot.publisher, _ReservedPut):
                    continue
                key_expr = slot.publisher.key_expr
            try:
                publisher = session.declare_publisher(
                    key_expr,
                    encoding=zenoh.Encoding.APPLICATION_JSON,
                    congestion_control=zenoh.CongestionControl.DROP,
                )
            except Exception as exc:
                raise BusError(f"declaring a publisher on {slot.key}: {exc}") from exc
            slot.publisher = publisher  # one reference swapped: a put uses one or the other
            done += 1
        return done

    def forget(self, vessel: int) -> None:
        """Drop a vessel's publishers, latest values and token (it left the fleet)."""
        self.undeclare_alive(vessel)
        with self._lock:
            for kind in KINDS:
                self._unsettled.pop((kind, vessel), None)
            slots = [
                self._slots.pop((kind, vessel)) for kind in KINDS if (kind, vessel) in self._slots
            ]
        for slot in slots:
            slot.publisher.undeclare()

    def _on_query(self, kind: str, query: zenoh.Query) -> None:
        # Runs on a zenoh thread. Any exception here would only be logged by zenoh, and
        # the querier would wait for its timeout: so count it and always finalise.
        try:
            asked = query.key_expr
            with self._lock:
                slots = [s for (k, _), s in self._slots.items() if k == kind]
            sent = 0
            for slot in slots:
                latest = slot.latest
                if latest is not None and slot.key_expr.intersects(asked):
                    query.reply(
                        slot.key,
                        latest[0],
                        encoding=zenoh.Encoding.APPLICATION_JSON,
                        timestamp=latest[1],
                    )
                    sent += 1
            with self._lock:
                self._counts["queries_answered"] += 1
                self._counts["replies_sent"] += sent
        except Exception:
            with self._lock:
                self._counts["query_errors"] += 1
        finally:
            query.drop()

    # -- liveliness -----------------------------------------------------------------

    def declare_alive(self, vessel: int) -> None:
        """Declare ``vessel/<vessel>/alive`` (the vessel was found). Idempotent."""
        session = self._require_open()
        key = self.key(vessel, ALIVE)
        with self._lock:
            if vessel in self._tokens:
                return
            self._tokens[vessel] = session.liveliness().declare_token(self._reserved.get(key, key))

    def undeclare_alive(self, vessel: int) -> None:
        """Withdraw ``vessel/<vessel>/alive`` (the vessel was declared lost). Idempotent."""
        with self._lock:
            token = self._tokens.pop(vessel, None)
        if token is not None:
            token.undeclare()

    def alive(self) -> tuple[int, ...]:
        """Vessel ids whose liveliness token is declared, ascending."""
        with self._lock:
            return tuple(sorted(self._tokens))

    # -- operator commands -----------------------------------------------------------

    def serve_commands(self, handler: CommandHandler, gcs_name: str | None = None) -> None:
        """Answer operator commands on ``oceano/<fleet>/command`` (and ``command/<verb>``).

        With ``gcs_name`` also on this GCS's own ``oceano/<fleet>/gcs/<name>/command`` (and
        ``.../command/<verb>``): where a client that routes by owner (:func:`send_command`, with
        several GCS processes on the mesh) sends it commands.

        ``handler(payload) -> dict`` gets the decoded JSON object of each query, e.g.
        ``{"verb": "hold", "vessel": 2}``, and returns the result dict. It runs on a zenoh
        thread, not on the caller's asyncio loop: wrap a coroutine function with
        :func:`asyncio_handler`. Whatever it raises becomes an error reply; the queryable
        keeps serving. A query on ``command/<verb>`` without a ``verb`` field gets that
        verb. Queries with a wildcard key and no payload (a sweep of the key space) are
        not commands and get no reply.
        """
        if not callable(handler):
            raise BusError(f"serve_commands: handler={handler!r} is not callable")
        session = self._require_open()
        if self._command_queryables:
            raise BusError(f"serve_commands: already serving commands for fleet {self.fleet!r}")
        bases = [command_key(self.fleet)] + (
            [gcs_key(self.fleet, gcs_name, "command")] if gcs_name else []
        )
        for base in bases:
            self._command_queryables.append(
                session.declare_queryable(
                    f"{base}/**", lambda query, base=base: self._on_command(handler, query, base)
                )
            )

    def _on_command(self, handler: CommandHandler, query: zenoh.Query, base: str) -> None:
        try:
            asked = str(query.key_expr)
            concrete = not any(c in asked for c in "*$")
            raw = query.payload
            if raw is None and not concrete:
                return
            reply_key = asked if concrete else base
            refused = False
            try:
                envelope = {"ok": True, "result": self._run_command(handler, asked, raw, base)}
                failed = False
            except Exception as exc:
                envelope, failed, refused = (
                    error_envelope(exc),
                    True,
                    isinstance(exc, CommandRefused),
                )
            try:
                data = encode_json(envelope)
            except (TypeError, ValueError) as exc:
                envelope, failed = (
                    error_envelope(
                        BusPayloadError(f"command result is not JSON serialisable: {exc}")
                    ),
                    True,
                )
                data = encode_json(envelope)
            with self._lock:
                self._counts["commands_failed" if failed else "commands_handled"] += 1
                self._counts["commands_refused"] += refused
            query.reply(reply_key, data, encoding=zenoh.Encoding.APPLICATION_JSON)
        except Exception:
            with self._lock:
                self._counts["query_errors"] += 1
        finally:
            query.drop()

    def _run_command(
        self, handler: CommandHandler, key: str, raw: zenoh.ZBytes | None, base: str
    ) -> dict:
        size = 0 if raw is None else len(raw)
        check_command_size(size)  # before the bytes are copied out of zenoh
        suffix = key[len(base) + 1 :] if key.startswith(base + "/") else ""
        payload = decode_command(raw.to_bytes() if size else b"", key, suffix)
        result = handler(payload)
        if result is None:
            result = {}
        if not isinstance(result, Mapping):
            raise BusPayloadError(
                f"command handler returned {type(result).__name__}, expected a dict"
            )
        return dict(result)

    # -- stats -----------------------------------------------------------------------

    def stats(self) -> BusStats:
        """A consistent snapshot of the counters."""
        with self._lock:
            counts = dict(self._counts)
            counts["alive_tokens"] = len(self._tokens)
            counts["publishers"] = len(self._slots)
            counts["keys_reserved"] = len(self._reserved)
        for gate in self._gates:
            for name, value in vars(gate.stats()).items():
                counts[name] += value
        return BusStats(**counts)
