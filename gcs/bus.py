"""The GCS's Zenoh side: fan the fused fleet state out to any number of consoles.

:class:`FleetBus` is a thin wrapper around one zenoh session. The GCS hands it plain dicts
(one per vessel estimate, path change or link report); the bus adds the ``schema`` field,
encodes JSON once and puts it on ``oceano/<fleet>/vessel/<vessel>/<kind>`` through a
publisher declared once per key with congestion control *drop*, so a slow or stuck console
costs the caller (the fusion loop) nothing. The latest payload of every key is kept and
served by queryables, so a console that joins late gets the whole fleet with one
``get``. A liveliness token per vessel (``.../alive``) tells consoles which vessels the GCS
considers present. Operator commands arrive as queries on ``oceano/<fleet>/command`` and
are answered with a JSON envelope ``{"ok": true, "result": {...}}`` or ``{"ok": false,
"error": {"type": ..., "message": ...}}``; :func:`send_command` is the client side. A
command payload over :data:`MAX_COMMAND_BYTES` or nested deeper than :data:`MAX_COMMAND_DEPTH`
is refused before it is parsed. With a users file, the access control of
:meth:`BusConfig.access_control` keeps each account to its role (GCS, operator, reader).

Threading: zenoh runs queryable callbacks (and so the command handler) on its own threads,
never on the caller's asyncio loop. :func:`asyncio_handler` turns a coroutine function into
a handler that runs on the GCS loop and waits for its result.

Payload contract (the GCS core builds them; all fields optional except ``schema``; the
console reads the ones named here and shows ``-`` for what is missing):

Every payload names its vessel by ``vessel`` (the vessel id in the key, :mod:`gcs.vessel_id`),
``network`` and ``sysid`` (its MAVLink system id on that network; equal to ``vessel`` on
network 0).

- ``oceano.state/1``: ``kind`` ("oceano" | "standard"), ``t_s``, ``x_m``, ``y_m``
  (local ENU), ``lat_deg``, ``lon_deg``, ``speed_mps``, ``heading_rad`` (ENU yaw, CCW from
  east), ``sigma_pos_m`` (or ``sigma_x_m`` and ``sigma_y_m``), ``mission``
  (``current_index``, ``total``, ``progress`` 0..1).
- ``oceano.path/1``: ``path_id``, ``points`` (a count, or a list of points),
  ``x_m``, ``y_m``, ``lat_deg``, ``lon_deg``.
- ``oceano.link/1``: ``loss`` (fraction 0..1), ``lost``, frame counts, airtime.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import inspect
import json
import math
import os
import re
import threading
import time
from collections.abc import Awaitable, Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import orjson
import zenoh

from gcs import vessel_id
from gcs.errors import GcsError

#: Payload kinds put per vessel, and the schema each one carries.
KINDS: tuple[str, ...] = ("state", "path", "link")
SCHEMAS: Mapping[str, str] = {
    "state": "oceano.state/1",
    "path": "oceano.path/1",
    "link": "oceano.link/1",
}
ALIVE = "alive"
KEY_ROOT = "oceano"
MODES = ("router", "peer", "client")
#: The messages zenoh's access control knows (zenoh 1.x ``access_control/rules/messages``).
ACL_MESSAGES = ("put", "delete", "declare_subscriber", "query", "declare_queryable", "reply",
                "liveliness_token", "declare_liveliness_subscriber", "liveliness_query")
#: The GCS's own Zenoh account, when the configuration names none.
GCS_USER = "oceano-gcs"
#: The largest command payload the GCS reads (bytes); a bigger one is refused unread.
MAX_COMMAND_BYTES = 64 * 1024
#: The deepest nesting of arrays and objects a command payload may have. Python's json
#: recurses per level (100 000 levels raise RecursionError deep in a zenoh thread), and
#: no command needs more than a few.
MAX_COMMAND_DEPTH = 32
#: Zenoh link protocols, and those whose address is HOST:PORT.
ENDPOINT_PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws", "unixsock-stream", "unixpipe",
                      "serial", "vsock")
_HOST_PORT_PROTOCOLS = {"tcp", "udp", "tls", "quic", "ws"}
ENDPOINT_FORM = "a Zenoh endpoint is PROTOCOL/HOST:PORT, e.g. tcp/127.0.0.1:7447"
_FORBIDDEN_IN_CHUNK = set("/*$?#")

CommandHandler = Callable[[dict], Mapping[str, Any]]


# --------------------------------------------------------------------------- errors


class BusError(GcsError):
    """Root of the errors raised by the Zenoh side of the GCS."""


class BusConfigError(BusError, ValueError):
    """A bus configuration field or ``--cfg`` override is invalid."""


class BusOpenError(BusError, ConnectionError):
    """The zenoh session could not be opened (endpoint busy, router unreachable...)."""


class BusClosedError(BusError, RuntimeError):
    """The bus is used before :meth:`FleetBus.open` or after :meth:`FleetBus.close`."""


class BusPayloadError(BusError, TypeError):
    """A payload cannot be encoded as a JSON object of the expected schema."""


class BusKeyError(BusError, ValueError):
    """A system id or fleet name cannot form a key of the Oceano key space."""


class CommandTimeout(BusError, TimeoutError):
    """No reply to an operator command arrived within the timeout."""


class CommandPayloadError(BusError, ValueError):
    """An operator command is not a JSON object with a non-empty string ``verb``."""


class CommandRefused(CommandPayloadError):
    """An operator command over a bound (:data:`MAX_COMMAND_BYTES`, :data:`MAX_COMMAND_DEPTH`), refused unparsed."""


class CommandReplyError(BusError, ValueError):
    """A reply to an operator command is not the expected JSON envelope."""


# --------------------------------------------------------------------------- key space


def check_fleet(fleet: str) -> str:
    """Return ``fleet`` if it is one non-empty key chunk without wildcards, else raise."""
    if not isinstance(fleet, str) or not fleet or _FORBIDDEN_IN_CHUNK & set(fleet):
        raise BusKeyError(
            f"fleet={fleet!r}: must be a non-empty string without any of '/*$?#'"
        )
    return fleet


def check_vessel(vid: int) -> int:
    """Return ``vid`` if it is a vessel id (:mod:`gcs.vessel_id`), else raise :class:`BusKeyError`."""
    try:
        return vessel_id.check(vid)
    except vessel_id.VesselIdError as exc:
        raise BusKeyError(str(exc)) from None


def fleet_prefix(fleet: str) -> str:
    """``oceano/<fleet>``: the prefix of every key of one fleet."""
    return f"{KEY_ROOT}/{check_fleet(fleet)}"


def vessel_key(fleet: str, vid: int, kind: str) -> str:
    """``oceano/<fleet>/vessel/<vessel id>/<kind>`` for ``kind`` in :data:`KINDS` or ``"alive"``."""
    if kind not in KINDS and kind != ALIVE:
        raise BusKeyError(f"kind={kind!r}: must be one of {KINDS + (ALIVE,)}")
    return f"{fleet_prefix(fleet)}/vessel/{check_vessel(vid)}/{kind}"


def command_key(fleet: str) -> str:
    """``oceano/<fleet>/command``: where operator commands are sent."""
    return f"{fleet_prefix(fleet)}/command"


def parse_vessel_key(key: str) -> tuple[str, int, str] | None:
    """Split ``oceano/<fleet>/vessel/<vessel id>/<kind>`` into ``(fleet, vessel id, kind)``.

    Returns None for any other key (including an id that is not a decimal integer).
    """
    parts = str(key).split("/")
    if len(parts) != 5 or parts[0] != KEY_ROOT or parts[2] != "vessel":
        return None
    if not parts[3].isdigit():
        return None
    return parts[1], int(parts[3]), parts[4]


# --------------------------------------------------------------------------- config


def read_users_file(path: str) -> dict[str, str]:
    """``user:password`` lines (zenoh's dictionary format); errors name the file and line."""
    users: dict[str, str] = {}
    try:
        lines = Path(path).read_text().splitlines()
    except OSError as exc:
        raise BusConfigError(f"users_file={path!r}: {exc.strerror or exc}") from exc
    for n, line in enumerate(lines, 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        user, sep, password = line.strip().partition(":")
        if not sep or not user or not password:
            raise BusConfigError(f"{path}:{n}: expected user:password")
        users[user] = password
    return users


def read_credentials(user: str, password_file: str | None) -> tuple[str, str]:
    """``(user, password)`` with the password read from a file (never from the command line)."""
    if password_file is None:
        raise BusConfigError(f"user {user!r}: needs a password file")
    try:
        password = Path(password_file).read_text().strip()
    except OSError as exc:
        raise BusConfigError(f"password file {password_file!r}: {exc.strerror or exc}") from exc
    if not password:
        raise BusConfigError(f"password file {password_file!r} is empty")
    return user, password


def parse_cfg_override(text: str) -> tuple[str, str]:
    """Split a ``--cfg KEY:VALUE`` argument (VALUE is JSON5) at its first colon.

    As in the zenoh examples: ``--cfg 'scouting/multicast/enabled:true'``,
    ``--cfg 'connect/endpoints:["tcp/10.0.0.1:7447"]'``.
    """
    key, sep, value = str(text).partition(":")
    if not sep or not key or not value:
        raise BusConfigError(f"--cfg {text!r}: expected KEY:VALUE, e.g. 'mode:\"peer\"'")
    return key, value


def check_endpoint(endpoint: str, what: str = "endpoint") -> str:
    """Return ``endpoint`` if it has the form of a Zenoh endpoint, else raise :class:`BusConfigError`.

    ``PROTOCOL/ADDRESS[?METADATA][#CONFIG]``; for tcp, udp, tls, quic and ws the address is
    ``HOST:PORT`` (an IPv6 host in brackets). ``what`` names the setting in the message
    (``connect``, ``--connect``...). Zenoh would say the same at ``insert_json5`` or only
    at ``open`` (an endpoint without a port is "Unable to connect").
    """
    protocol, sep, rest = str(endpoint).partition("/")
    address = rest.split("?", 1)[0].split("#", 1)[0]
    why = None
    if not sep or not protocol:
        why = "no protocol"
    elif not address:
        why = "no address"
    elif protocol not in ENDPOINT_PROTOCOLS:
        why = f"unknown protocol {protocol!r} (one of {', '.join(ENDPOINT_PROTOCOLS)})"
    elif protocol in _HOST_PORT_PROTOCOLS:
        host, colon, port = address.rpartition(":")
        bracketed = host.startswith("[") and host.endswith("]") and len(host) > 2
        if not colon:
            why = "no port"
        elif not host:
            why = "no host"
        elif not (port.isdigit() and int(port) <= 65535):
            why = f"port {port!r} is not 0..65535"
        elif ":" in host and not bracketed or "[" in host and not bracketed:
            why = f"host {host!r}: an IPv6 address goes in brackets, e.g. tcp/[::1]:7447"
    if why is not None:
        raise BusConfigError(f"{what} {endpoint!r}: {why}; {ENDPOINT_FORM}")
    return endpoint


_RUST_LOCATION = re.compile(r"\s*\bat\s+\S+?\.rs:\d+(?::\d+)?\.?")
_JSON5_MESSAGE = re.compile(
    r'Json5Err\(Message \{ msg: "((?:[^"\\]|\\.)*)"(?:, location: (?:None|Some\(Location \{[^{}]*\}\)))? \}\)')
_RUST_STR = re.compile(r'\bStr\("((?:[^"\\]|\\.)*)"\)')
_SINGLE = re.compile(r"\bSingle\(([^()]*)\)")


def zenoh_reason(exc: BaseException) -> str:
    """What a zenoh error says, for people: one line, without Rust source paths or Debug wrappers.

    ``ZError('Json5Err(Message { msg: " --> 1:1 ... = expected array..."... }) at
    /root/.cargo/.../config.rs:86.')`` becomes ``expected array, boolean, null, number,
    object, or string``.
    """
    text = str(exc)
    text = _RUST_LOCATION.sub("", text)

    def json5(match: re.Match) -> str:
        msg = match.group(1).encode().decode("unicode_escape", errors="replace")
        # pest's parse errors draw the input; their last "= ..." line says what was wrong
        lines = [line.strip() for line in msg.splitlines() if line.strip()]
        said = [line[1:].strip() for line in lines if line.startswith("=")]
        return said[-1] if said else " ".join(lines)

    text = _JSON5_MESSAGE.sub(json5, text)
    text = _RUST_STR.sub(lambda m: m.group(1), text)
    text = _SINGLE.sub(lambda m: m.group(1), text)
    text = " ".join(text.split())
    return text.rstrip(" !.") or type(exc).__name__


@dataclass(frozen=True)
class BusConfig:
    """How the GCS (or a console) joins Zenoh.

    The zenoh configuration is layered: the optional zenoh config file, then these fields
    (they always win over the file), then ``overrides`` (``--cfg KEY:VALUE`` pairs, JSON5
    values, applied last so they win over everything).

    Attributes
    ----------
    fleet : str
        Key-space prefix ``oceano/<fleet>``; one key chunk, no wildcards.
    mode : {"router", "peer", "client"}
        Zenoh mode. The GCS is an embedded router by default; consoles are clients.
    listen : tuple of str
        Endpoints to listen on (ignored in client mode, where zenoh does not listen).
    connect : tuple of str
        Endpoints to connect to (a ``zenohd`` mesh, or the GCS for a console).
    multicast_scouting : bool
        Multicast scouting is off by default so that tests and one-machine runs never
        join another machine's zenoh. Off also sets ``scouting/delay`` to 0, since there is
        nothing to wait for, which makes ``open`` return at once instead of after 0.5 s.
    connect_timeout_s : float or None
        How long ``open`` keeps trying the ``connect`` endpoints (s); ``math.inf`` waits
        forever, 0 tries once; None keeps zenoh's default (a client fails at once).
        Once connected, a client reconnects by itself whenever its router comes back.
    reconnect_period_s : (float, float) or None
        Initial and maximum delay between connection attempts (s); doubles in between.
    config_file : str or None
        A zenoh JSON5 config file, loaded first.
    overrides : tuple of (str, str)
        ``(key, json5_value)`` pairs inserted last (see :func:`parse_cfg_override`).
    credentials : (str, str) or None
        ``(user, password)`` this session logs in with.
    users_file : str or None
        ``user:password`` lines: with it this router makes every session log in and gives
        each account its role (:meth:`access_control`).
    operators : tuple of str
        Accounts of ``users_file`` that may send commands.
    gcs_users : tuple of str
        Accounts with the GCS's role (put vessel data, serve queryables, declare tokens):
        the GCS's own account when it connects to a ``zenohd`` mesh, and the other routers
        of the mesh. The first is the name an embedded router without ``credentials`` logs
        in to other routers with.
    """

    fleet: str = "default"
    mode: Literal["router", "peer", "client"] = "router"
    listen: tuple[str, ...] = ("tcp/127.0.0.1:7447",)
    connect: tuple[str, ...] = ()
    multicast_scouting: bool = False
    connect_timeout_s: float | None = None
    reconnect_period_s: tuple[float, float] | None = None
    config_file: str | None = None
    overrides: tuple[tuple[str, str], ...] = field(default=())
    credentials: tuple[str, str] | None = None
    users_file: str | None = None
    operators: tuple[str, ...] = ("operator",)
    gcs_users: tuple[str, ...] = (GCS_USER,)

    def __post_init__(self) -> None:
        try:
            check_fleet(self.fleet)
        except BusKeyError as exc:
            raise BusConfigError(str(exc)) from None
        if self.mode not in MODES:
            raise BusConfigError(f"mode={self.mode!r}: must be one of {MODES}")
        for name in ("listen", "connect"):
            value = getattr(self, name)
            if isinstance(value, str) or not all(isinstance(e, str) and e for e in value):
                raise BusConfigError(
                    f"{name}={value!r}: must be a tuple of endpoint strings like "
                    "'tcp/127.0.0.1:7447'"
                )
            for endpoint in value:
                check_endpoint(endpoint, name)
            object.__setattr__(self, name, tuple(value))
        if self.mode == "client" and not self.connect:
            raise BusConfigError("connect=(): a client needs at least one endpoint to connect to")
        t = self.connect_timeout_s
        if t is not None and not (t >= 0):
            raise BusConfigError(f"connect_timeout_s={t!r}: must be >= 0 (math.inf: forever)")
        p = self.reconnect_period_s
        if p is not None and not (len(p) == 2 and 0 < p[0] <= p[1] < math.inf):
            raise BusConfigError(
                f"reconnect_period_s={p!r}: must be (initial, max) with 0 < initial <= max"
            )
        if self.credentials is not None and (len(self.credentials) != 2 or not all(self.credentials)):
            raise BusConfigError("credentials: must be (user, password), both non-empty")
        for name in ("operators", "gcs_users"):
            value = getattr(self, name)
            if isinstance(value, str) or not all(isinstance(u, str) and u for u in value):
                raise BusConfigError(f"{name}={value!r}: must be a tuple of account names")
            object.__setattr__(self, name, tuple(value))
        if not self.gcs_users:
            raise BusConfigError("gcs_users=(): needs the GCS's own account name")
        if self.users_file is not None:
            both = sorted(set(self.operators) & set(self.gcs_accounts))
            if both:
                raise BusConfigError(
                    f"account(s) {both}: both an operator and the GCS's; give each one role")
            users = read_users_file(self.users_file)
            missing = [u for u in self.operators if u not in users]
            if missing:
                raise BusConfigError(f"users_file={self.users_file!r}: operator(s) {missing} have no password there")
        pairs = []
        for item in self.overrides:
            if isinstance(item, str):
                item = parse_cfg_override(item)
            if len(item) != 2 or not all(isinstance(v, str) and v for v in item):
                raise BusConfigError(f"overrides item {item!r}: must be (key, json5_value)")
            pairs.append((item[0], item[1]))
        object.__setattr__(self, "overrides", tuple(pairs))

    @classmethod
    def client(
        cls,
        connect: tuple[str, ...] | list[str] = ("tcp/127.0.0.1:7447",),
        *,
        fleet: str = "default",
        connect_timeout_s: float | None = 5.0,
        reconnect_period_s: tuple[float, float] | None = (0.2, 2.0),
        overrides: tuple = (),
        config_file: str | None = None,
        credentials: tuple[str, str] | None = None,
    ) -> BusConfig:
        """A console's configuration: client mode, no listening, quick reconnection."""
        return cls(fleet=fleet, mode="client", listen=(), connect=tuple(connect),
                   connect_timeout_s=connect_timeout_s,
                   reconnect_period_s=reconnect_period_s, overrides=tuple(overrides),
                   config_file=config_file, credentials=credentials)

    def access_control(self) -> dict:
        """The zenoh ``access_control`` section that gives every account of the fleet its role.

        Three roles, by account name (zenoh ``usrpwd`` login):

        - the GCS (``gcs_users``, plus the ``credentials`` account): everything on
          ``oceano/<fleet>/**``, both ways: it puts ``vessel/**`` and ``survey/**``,
          declares the queryables (``command``, the latest values) and the liveliness
          tokens, and gets the queries for them;
        - operators (``operators``): what a reader may, and queries on ``command``;
        - readers (every other account of ``users_file``, e.g. a console's): subscribe
          and liveliness-subscribe on the fleet, query and liveliness-query its
          ``vessel/**`` and ``survey/**`` keys; nothing else.

        The permission is *deny* by default and rules only allow, so what is not listed
        here (a reader's put, queryable, reply or token; a query on another fleet or on
        the admin space) is dropped by the router where the session connects. ``ingress``
        is what the account sends; ``egress`` is what the router sends it: readers are sent
        the puts, the replies to their queries, the tokens and the queryables' declarations
        (a querier's matching status needs them), never a query. The router's own session
        (the GCS when it is the embedded router) does not pass through a transport, so no
        rule applies to it; when the GCS connects to a ``zenohd`` mesh instead, this
        section belongs in the config of the ``zenohd`` it connects to.
        """
        if self.users_file is None:
            raise BusConfigError("access_control: needs a users_file (the accounts to give roles to)")
        prefix = fleet_prefix(self.fleet)
        data = [f"{prefix}/vessel/**", f"{prefix}/survey/**"]
        commands = [f"{prefix}/command", f"{prefix}/command/**"]
        gcs = self.gcs_accounts
        readers = [u for u in read_users_file(self.users_file)
                   if u not in self.operators and u not in gcs]
        rules = [
            {"id": "gcs", "permission": "allow", "flows": ["ingress", "egress"],
             "messages": list(ACL_MESSAGES), "key_exprs": [f"{prefix}/**"]},
            {"id": "subscribe", "permission": "allow", "flows": ["ingress"],
             "messages": ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"],
             "key_exprs": [f"{prefix}/**"]},
            {"id": "get", "permission": "allow", "flows": ["ingress"], "messages": ["query"],
             "key_exprs": data},
            {"id": "receive", "permission": "allow", "flows": ["egress"],
             "messages": ["put", "reply", "liveliness_token", "declare_queryable"], "key_exprs": data},
            {"id": "command", "permission": "allow", "flows": ["ingress"], "messages": ["query"],
             "key_exprs": commands},
            {"id": "command-reply", "permission": "allow", "flows": ["egress"],
             "messages": ["reply", "declare_queryable"], "key_exprs": commands},
        ]
        # zenoh refuses a subject without any name; no account of a users file can be
        # called ":nobody" (its name ends at the first colon), so an empty role stays empty.
        subjects = [
            {"id": "gcs", "usernames": list(gcs)},
            {"id": "operators", "usernames": list(self.operators) or [":nobody"]},
            {"id": "readers", "usernames": readers or [":nobody"]},
        ]
        policies = [
            {"rules": ["gcs"], "subjects": ["gcs"]},
            {"rules": ["subscribe", "get", "receive", "command", "command-reply"],
             "subjects": ["operators"]},
            {"rules": ["subscribe", "get", "receive"], "subjects": ["readers"]},
        ]
        return {"enabled": True, "default_permission": "deny", "rules": rules,
                "subjects": subjects, "policies": policies}

    @property
    def gcs_accounts(self) -> tuple[str, ...]:
        """The accounts with the GCS's role (with ``users_file``): ``gcs_users``, and the
        ``credentials`` user (the account this router logs in to the mesh with)."""
        own = () if self.credentials is None else (self.credentials[0],)
        return tuple(dict.fromkeys(self.gcs_users + own))

    def _auth_settings(self) -> list[tuple[str, str]]:
        """Zenoh's user/password authentication and, on the GCS, its access control.

        With ``users_file`` every session must log in (zenoh refuses the others at the
        transport), and :meth:`access_control` gives each account its role. A router
        without ``credentials`` logs in to other routers as ``gcs_users[0]`` with a random
        password (zenoh needs one; nobody else can learn it).
        """
        out: list[tuple[str, str]] = []
        usrpwd: dict[str, str] = {}
        if self.credentials is not None:
            usrpwd.update(user=self.credentials[0], password=self.credentials[1])
        if self.users_file is not None:
            usrpwd["dictionary_file"] = str(Path(self.users_file).resolve())
            if "user" not in usrpwd:  # a router authenticates itself to other routers too
                usrpwd.update(user=self.gcs_users[0], password=os.urandom(16).hex())
            out.append(("access_control", json.dumps(self.access_control())))
        if usrpwd:
            out.append(("transport/auth/usrpwd", json.dumps(usrpwd)))
        return out

    def to_zenoh(self) -> zenoh.Config:
        """Build the layered :class:`zenoh.Config` (file → fields → overrides)."""
        if self.config_file is not None:
            try:
                conf = zenoh.Config.from_file(Path(self.config_file))
            except Exception as exc:  # zenoh raises ZError or OSError-like errors
                raise BusConfigError(f"config_file={self.config_file!r}: {zenoh_reason(exc)}") from exc
        else:
            conf = zenoh.Config()
        settings: list[tuple[str, str]] = [("mode", json.dumps(self.mode))]
        if self.mode != "client":
            settings.append(("listen/endpoints", json.dumps(list(self.listen))))
        if self.connect:
            settings.append(("connect/endpoints", json.dumps(list(self.connect))))
        settings.append(("scouting/multicast/enabled", json.dumps(self.multicast_scouting)))
        if not self.multicast_scouting:
            settings.append(("scouting/delay", "0"))
        if self.connect_timeout_s is not None:
            ms = -1 if math.isinf(self.connect_timeout_s) else int(self.connect_timeout_s * 1000)
            settings.append(("connect/timeout_ms", str(ms)))
            # A client that may retry must not give up at the first refused attempt.
            settings.append(("connect/exit_on_failure", "true" if ms == 0 else "false"))
        if self.reconnect_period_s is not None:
            first, most = self.reconnect_period_s
            settings.append(("connect/retry", json.dumps({
                "period_init_ms": max(1, int(first * 1000)),
                "period_max_ms": max(1, int(most * 1000)),
                "period_increase_factor": 2,
            })))
        settings += self._auth_settings()
        for key, value in settings + list(self.overrides):
            try:
                conf.insert_json5(key, value)
            except Exception as exc:
                raise BusConfigError(f"zenoh config {key}={value}: {zenoh_reason(exc)}") from exc
        return conf


# --------------------------------------------------------------------------- encoding


def _json_default(obj: Any) -> Any:
    # numpy scalars and arrays (the estimator's output) know how to become Python values.
    tolist = getattr(obj, "tolist", None)
    if callable(tolist):
        return tolist()
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


_ENCODER = json.JSONEncoder(separators=(",", ":"), allow_nan=False, default=_json_default)


def _nonfinite(obj: Any) -> bool:
    """Whether ``obj`` holds a NaN or ±inf anywhere (orjson would write them as null).

    A plain loop with exact type tests: this runs on every payload the GCS publishes.
    """
    kind = type(obj)
    if kind is float:
        return not math.isfinite(obj)
    if kind is dict or isinstance(obj, Mapping):
        obj = obj.values()
    elif not (kind is list or kind is tuple):
        tolist = getattr(obj, "tolist", None)  # numpy arrays and scalars
        return callable(tolist) and _nonfinite(tolist())
    for v in obj:
        kind = type(v)
        if kind is float:
            if not math.isfinite(v):
                return True
        elif kind is not int and kind is not str and kind is not bool and v is not None and _nonfinite(v):
            return True
    return False


_ORJSON_OPTIONS = orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_NON_STR_KEYS


def encode_payload(kind: str, payload: Mapping[str, Any]) -> tuple[bytes, bool]:
    """Encode one payload as compact JSON with its ``schema``.

    orjson writes the same bytes as ``json.dumps(separators=(",", ":"))`` at about a
    seventh of the cost: with a thousand vessels the GCS encodes some 6 000 payloads a
    second, and the standard encoder alone took a tenth of its core.

    Returns
    -------
    data : bytes
        UTF-8 JSON object; ``schema`` first when it was added.
    replaced : bool
        True when non-finite numbers had to be replaced by ``null``.
    """
    if not isinstance(payload, Mapping):
        raise BusPayloadError(f"{kind} payload: expected a dict, got {type(payload).__name__}")
    schema = payload.get("schema")
    if schema is None:
        payload = {"schema": SCHEMAS[kind], **payload}
    elif not (isinstance(schema, str) and schema.startswith(f"oceano.{kind}/")):
        raise BusPayloadError(
            f"{kind} payload: schema={schema!r} is not an 'oceano.{kind}/<version>' schema"
        )
    try:
        # orjson writes NaN and ±inf as null itself (numpy's too): the scan only counts them
        return orjson.dumps(payload, option=_ORJSON_OPTIONS), _nonfinite(payload)
    except TypeError as exc:  # orjson.JSONEncodeError: a value JSON cannot hold
        raise BusPayloadError(f"{kind} payload: {exc}") from exc


_JSON_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"?')  # an unterminated one runs to the end
_NOT_BRACKET = re.compile(rb"[^\[\]{}]+")
_BRACKET_STEP = bytes.maketrans(b"[{]}", b"\x01\x01\xff\xff")


def json_depth(data: bytes) -> int:
    """How deep arrays and objects nest in JSON text ``data`` (0 for a scalar), without parsing it.

    Brackets inside strings do not count. Linear in ``len(data)`` (two regular expression
    passes and a cumulative sum), so it can bound what :func:`json.loads` would recurse on;
    on text that is not JSON the number means nothing, but the parser refuses that text anyway.
    """
    brackets = _NOT_BRACKET.sub(b"", _JSON_STRING.sub(b"", data))
    if not brackets:
        return 0
    steps = np.frombuffer(brackets.translate(_BRACKET_STEP), dtype=np.int8)
    return int(np.cumsum(steps, dtype=np.int64).max())


def _error_envelope(exc: BaseException) -> dict:
    return {"ok": False, "error": {"type": type(exc).__name__, "message": str(exc)}}


# --------------------------------------------------------------------------- the bus


@dataclass(frozen=True)
class BusStats:
    """A snapshot of what a :class:`FleetBus` has done since it was opened."""

    puts_state: int = 0
    puts_path: int = 0
    puts_link: int = 0
    path_unchanged: int = 0
    nonfinite_replaced: int = 0
    queries_answered: int = 0
    replies_sent: int = 0
    query_errors: int = 0
    commands_handled: int = 0
    #: Commands answered with an error (``commands_refused`` included).
    commands_failed: int = 0
    #: Commands refused unparsed: over :data:`MAX_COMMAND_BYTES` or :data:`MAX_COMMAND_DEPTH`.
    commands_refused: int = 0
    alive_tokens: int = 0


class _Slot:
    """One vessel key: its publisher and the latest payload (for the queryable)."""

    __slots__ = ("key", "key_expr", "publisher", "latest")

    def __init__(self, key: str, publisher: zenoh.Publisher) -> None:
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
        self._queryables: list[zenoh.Queryable] = []
        self._command_queryable: zenoh.Queryable | None = None
        self._counts: dict[str, int] = dict.fromkeys(BusStats.__dataclass_fields__, 0)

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
        conf = self._config.to_zenoh()
        try:
            session = zenoh.open(conf)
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
            for kind in KINDS:
                self._queryables.append(session.declare_queryable(
                    f"{self._prefix}/vessel/*/{kind}",
                    lambda query, kind=kind: self._on_query(kind, query),
                ))
        except BaseException:
            self.close()
            raise
        return self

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
        if self._command_queryable is not None:
            entities.append(self._command_queryable)
        self._queryables = []
        self._command_queryable = None
        for entity in entities:
            try:
                entity.undeclare()
            except Exception:  # already gone with a dying session: nothing left to free
                pass
        if session is not None:
            try:
                session.close()
            except Exception as exc:
                raise BusError(f"closing the zenoh session of fleet {self.fleet!r}: {exc}") from exc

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

    def put_path(self, vessel: int, path: Mapping[str, Any]) -> bool:
        """Put the planned sub-waypoints on ``vessel/<vessel>/path``.

        Returns False (and puts nothing) when the encoded path equals the last one put,
        so the GCS may call this at every plan without flooding consoles.
        """
        return self.put(vessel, "path", path)

    def put_link(self, vessel: int, link: Mapping[str, Any]) -> None:
        """Put link statistics on ``vessel/<vessel>/link`` (about once a second)."""
        self.put(vessel, "link", link)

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

    def _slot(self, session: zenoh.Session, kind: str, vessel: int) -> _Slot:
        key = self.key(vessel, kind)
        with self._lock:
            slot = self._slots.get((kind, vessel))
            if slot is None:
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

    def forget(self, vessel: int) -> None:
        """Drop a vessel's publishers, latest values and token (it left the fleet)."""
        self.undeclare_alive(vessel)
        with self._lock:
            slots = [self._slots.pop((kind, vessel)) for kind in KINDS
                     if (kind, vessel) in self._slots]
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
                    query.reply(slot.key, latest[0],
                                encoding=zenoh.Encoding.APPLICATION_JSON, timestamp=latest[1])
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
            self._tokens[vessel] = session.liveliness().declare_token(key)

    def undeclare_alive(self, vessel: int) -> None:
        """Withdraw ``vessel/<vessel>/alive`` (the vessel was declared lost). Idempotent."""
        with self._lock:
            token = self._tokens.pop(vessel, None)
        if token is not None:
            token.undeclare()

    def alive(self) -> tuple[int, ...]:
        """System ids whose liveliness token is declared, ascending."""
        with self._lock:
            return tuple(sorted(self._tokens))

    # -- operator commands -----------------------------------------------------------

    def serve_commands(self, handler: CommandHandler) -> None:
        """Answer operator commands on ``oceano/<fleet>/command`` (and ``command/<verb>``).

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
        if self._command_queryable is not None:
            raise BusError(f"serve_commands: already serving commands for fleet {self.fleet!r}")
        self._command_queryable = session.declare_queryable(
            f"{command_key(self.fleet)}/**", lambda query: self._on_command(handler, query)
        )

    def _on_command(self, handler: CommandHandler, query: zenoh.Query) -> None:
        try:
            asked = str(query.key_expr)
            concrete = not any(c in asked for c in "*$")
            raw = query.payload
            if raw is None and not concrete:
                return
            reply_key = asked if concrete else command_key(self.fleet)
            refused = False
            try:
                envelope = {"ok": True, "result": self._run_command(handler, asked, raw)}
                failed = False
            except Exception as exc:
                envelope, failed, refused = _error_envelope(exc), True, isinstance(exc, CommandRefused)
            try:
                data = _ENCODER.encode(envelope).encode()
            except (TypeError, ValueError) as exc:
                envelope, failed = _error_envelope(
                    BusPayloadError(f"command result is not JSON serialisable: {exc}")), True
                data = _ENCODER.encode(envelope).encode()
            with self._lock:
                self._counts["commands_failed" if failed else "commands_handled"] += 1
                self._counts["commands_refused"] += refused
            query.reply(reply_key, data, encoding=zenoh.Encoding.APPLICATION_JSON)
        except Exception:
            with self._lock:
                self._counts["query_errors"] += 1
        finally:
            query.drop()

    def _run_command(self, handler: CommandHandler, key: str, raw: zenoh.ZBytes | None) -> dict:
        base = command_key(self.fleet)
        suffix = key[len(base) + 1:] if key.startswith(base + "/") else ""
        size = 0 if raw is None else len(raw)
        if size == 0:
            payload: Any = {}
        else:
            if size > MAX_COMMAND_BYTES:
                raise CommandRefused(
                    f"command payload of {size} bytes: over the bound of {MAX_COMMAND_BYTES} bytes")
            data = raw.to_bytes()
            depth = json_depth(data)
            if depth > MAX_COMMAND_DEPTH:
                raise CommandRefused(
                    f"command payload nests {depth} levels deep: over the bound of "
                    f"{MAX_COMMAND_DEPTH} levels")
            try:
                payload = json.loads(data)
            except (UnicodeDecodeError, ValueError) as exc:
                raise CommandPayloadError(f"command payload is not valid JSON: {exc}") from None
        if not isinstance(payload, dict):
            raise CommandPayloadError(
                f"command payload: expected a JSON object, got {type(payload).__name__}")
        if suffix and "/" not in suffix:
            if payload.setdefault("verb", suffix) != suffix:
                raise CommandPayloadError(
                    f"command verb={payload['verb']!r} disagrees with key {key!r}")
        if not isinstance(payload.get("verb"), str) or not payload["verb"]:
            raise CommandPayloadError(
                f"command payload: 'verb' must be a non-empty string, got {payload.get('verb')!r}")
        result = handler(payload)
        if result is None:
            result = {}
        if not isinstance(result, Mapping):
            raise BusPayloadError(
                f"command handler returned {type(result).__name__}, expected a dict")
        return dict(result)

    # -- stats -----------------------------------------------------------------------

    def stats(self) -> BusStats:
        """A consistent snapshot of the counters."""
        with self._lock:
            counts = dict(self._counts)
            counts["alive_tokens"] = len(self._tokens)
        return BusStats(**counts)


# --------------------------------------------------------------------------- helpers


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
    key = command_key(fleet)
    data = _ENCODER.encode(dict(payload)).encode()
    if isinstance(target, BusConfig):
        with FleetBus(target) as bus:
            return _ask(bus.session, key, data, payload, timeout_s)
    session = target.session if isinstance(target, FleetBus) else target
    return _ask(session, key, data, payload, timeout_s)


def _ask(session: zenoh.Session, key: str, data: bytes, payload: Mapping, timeout_s: float) -> dict:
    start = time.monotonic()
    replies = session.get(key, payload=data, encoding=zenoh.Encoding.APPLICATION_JSON,
                          timeout=timeout_s)
    for reply in replies:
        if reply.ok is not None:
            raw = reply.ok.payload.to_bytes()
            try:
                envelope = json.loads(raw)
            except ValueError as exc:
                raise CommandReplyError(f"reply on {key} is not JSON: {raw[:80]!r}") from exc
            if not isinstance(envelope, dict) or not isinstance(envelope.get("ok"), bool):
                raise CommandReplyError(f"reply on {key} is not an ok/error envelope: {raw[:80]!r}")
            return envelope
        err = reply.err
        return {"ok": False, "error": {"type": "ReplyError",
                                       "message": err.payload.to_string() if err else ""}}
    waited = time.monotonic() - start
    raise CommandTimeout(
        f"command {payload.get('verb')!r} on {key}: no reply after {waited:.1f} s "
        f"(timeout {timeout_s} s; is a GCS serving this fleet?)"
    )
