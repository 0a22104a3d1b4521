"""How the GCS or a console joins Zenoh: :class:`BusConfig`, endpoints and ``--cfg`` overrides.

A :class:`BusConfig` is immutable and checked when it is made (fleet name, mode, endpoint
forms, timeouts, accounts), so a bad setting is reported with its field before any session
opens. :meth:`BusConfig.to_zenoh` layers the zenoh configuration: the optional config file,
then the fields, then the ``--cfg KEY:VALUE`` overrides. :func:`zenoh_reason` turns zenoh's
Rust-flavoured errors into one readable line.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import zenoh

from .acl import GCS_USER, access_control, auth_settings, check_private, read_users_file
from .errors import BusConfigError, BusKeyError
from .gate import LOOPBACK, in_networks, parse_networks
from .keys import check_fleet

MODES = ("router", "peer", "client")
#: Zenoh link protocols, and those whose address is HOST:PORT.
ENDPOINT_PROTOCOLS = (
    "tcp",
    "udp",
    "tls",
    "quic",
    "ws",
    "unixsock-stream",
    "unixpipe",
    "serial",
    "vsock",
)
_HOST_PORT_PROTOCOLS = {"tcp", "udp", "tls", "quic", "ws"}
ENDPOINT_FORM = "a Zenoh endpoint is PROTOCOL/HOST:PORT, e.g. tcp/127.0.0.1:7447"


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
    """Return ``endpoint`` if it has the form of a Zenoh endpoint, else raise
    :class:`BusConfigError`.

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
        elif (":" in host and not bracketed) or ("[" in host and not bracketed):
            why = f"host {host!r}: an IPv6 address goes in brackets, e.g. tcp/[::1]:7447"
    if why is not None:
        raise BusConfigError(f"{what} {endpoint!r}: {why}; {ENDPOINT_FORM}")
    return endpoint


def split_endpoint(endpoint: str) -> tuple[str, str, int, str]:
    """``(protocol, host, port, tail)`` of a checked HOST:PORT endpoint: ``tls/[::]:7447#x=1`` is
    ``("tls", "::", 7447, "#x=1")``; ``tail`` is zenoh's ``?metadata#config``, if any."""
    protocol, _, rest = endpoint.partition("/")
    cut = min((i for i in (rest.find("?"), rest.find("#")) if i >= 0), default=len(rest))
    host, _, port = rest[:cut].rpartition(":")
    return protocol, host.strip("[]"), int(port), rest[cut:]


_RUST_LOCATION = re.compile(r"\s*\bat\s+\S+?\.rs:\d+(?::\d+)?\.?")
_JSON5_MESSAGE = re.compile(
    r'Json5Err\(Message \{ msg: "((?:[^"\\]|\\.)*)"(?:, location: (?:None|Some\(Location '
    r"\{[^{}]*\}\)))? \}\)"
)
_RUST_STR = re.compile(r'\bStr\("((?:[^"\\]|\\.)*)"\)')
_SINGLE = re.compile(r"\bSingle\(([^()]*)\)")


def zenoh_reason(exc: BaseException) -> str:
    """What a zenoh error says, for people: one line, without Rust source paths or Debug wrappers.

    ``ZError('Json5Err(Message { msg: " --> 1:1 ... = expected array..."... }) at
    .../zenoh-config/src/lib.rs:86.')`` becomes ``expected array, boolean, null, number,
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
    tls_ca: str | None = None
    tls_cert: str | None = None
    tls_key: str | None = None
    tls_mtls: bool = False
    logins_per_s: float = 1.0
    login_burst: int = 5
    login_exempt: tuple[str, ...] = LOOPBACK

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
        if self.credentials is not None and (
            len(self.credentials) != 2 or not all(self.credentials)
        ):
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
                    f"account(s) {both}: both an operator and the GCS's; give each one role"
                )
            users = read_users_file(self.users_file)
            missing = [u for u in self.operators if u not in users]
            if missing:
                raise BusConfigError(
                    f"users_file={self.users_file!r}: operator(s) {missing} have no password there"
                )
        self._check_tls()
        if (
            not (self.logins_per_s >= 0 and math.isfinite(self.logins_per_s))
            or self.login_burst < 1
        ):
            raise BusConfigError(
                f"logins_per_s={self.logins_per_s!r}, login_burst={self.login_burst!r}: "
                "need logins_per_s >= 0 (0: no limit) and login_burst >= 1"
            )
        object.__setattr__(self, "login_exempt", tuple(self.login_exempt))
        parse_networks(self.login_exempt)
        pairs = []
        for item in self.overrides:
            if isinstance(item, str):
                item = parse_cfg_override(item)
            if len(item) != 2 or not all(isinstance(v, str) and v for v in item):
                raise BusConfigError(f"overrides item {item!r}: must be (key, json5_value)")
            pairs.append((item[0], item[1]))
        object.__setattr__(self, "overrides", tuple(pairs))

    def _tls_endpoints(self) -> tuple[bool, bool]:
        """Whether this session listens on and connects to ``tls/`` endpoints."""
        listens = self.mode != "client" and any(e.startswith("tls/") for e in self.listen)
        return listens, any(e.startswith("tls/") for e in self.connect)

    def _check_tls(self) -> None:
        listens, connects = self._tls_endpoints()
        given = [n for n in ("tls_ca", "tls_cert", "tls_key") if getattr(self, n) is not None]
        if (given or self.tls_mtls) and not (listens or connects):
            raise BusConfigError(
                f"{', '.join(given) or 'tls_mtls'}: no tls/ endpoint to use it on "
                "(listen or connect tls/HOST:PORT)"
            )
        if (self.tls_cert is None) != (self.tls_key is None):
            raise BusConfigError(
                "tls_cert and tls_key: give both (the certificate and its private key) or neither"
            )
        if listens and self.tls_cert is None:
            raise BusConfigError(
                f"listen={list(self.listen)}: a tls/ endpoint needs tls_cert and tls_key "
                "(the router's certificate and private key)"
            )
        if (connects or self.tls_mtls) and self.tls_ca is None:
            why = "tls_mtls" if self.tls_mtls and not connects else f"connect={list(self.connect)}"
            raise BusConfigError(
                f"{why}: needs tls_ca (--tls-ca: the CA that signed the router's certificate)"
            )
        if self.tls_mtls and connects and self.tls_cert is None:
            raise BusConfigError(
                "tls_mtls: a client needs tls_cert and tls_key (its own certificate)"
            )
        for name in ("tls_ca", "tls_cert"):
            path = getattr(self, name)
            if path is not None and not Path(path).is_file():
                raise BusConfigError(f"{name} {path!r}: no such file")
        if self.tls_key is not None:
            check_private(self.tls_key, "tls_key")

    def tls_settings(self) -> list[tuple[str, str]]:
        """Zenoh's ``transport/link/tls`` settings of the ``tls_*`` fields (``(key, json5)``
        pairs)."""
        listens, connects = self._tls_endpoints()
        if not (listens or connects):
            return []
        tls: dict[str, object] = {"enable_mtls": self.tls_mtls, "verify_name_on_connect": True}
        if self.tls_ca is not None:
            tls["root_ca_certificate"] = str(Path(self.tls_ca).resolve())
        if self.tls_cert is not None:
            cert, key = str(Path(self.tls_cert).resolve()), str(Path(self.tls_key).resolve())
            if listens:
                tls.update(listen_certificate=cert, listen_private_key=key)
            if connects:
                tls.update(connect_certificate=cert, connect_private_key=key)
        return [("transport/link/tls", json.dumps(tls))]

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
        tls_ca: str | None = None,
        tls_cert: str | None = None,
        tls_key: str | None = None,
        tls_mtls: bool = False,
    ) -> BusConfig:
        """A console's configuration: client mode, no listening, quick reconnection."""
        return cls(
            fleet=fleet,
            mode="client",
            listen=(),
            connect=tuple(connect),
            connect_timeout_s=connect_timeout_s,
            reconnect_period_s=reconnect_period_s,
            overrides=tuple(overrides),
            config_file=config_file,
            credentials=credentials,
            tls_ca=tls_ca,
            tls_cert=tls_cert,
            tls_key=tls_key,
            tls_mtls=tls_mtls,
        )

    def access_control(self) -> dict:
        """The zenoh ``access_control`` section that gives every account of ``users_file``
        its role (GCS, operator, reader): see :func:`gcs.bus.acl.access_control`."""
        if self.users_file is None:
            raise BusConfigError(
                "access_control: needs a users_file (the accounts to give roles to)"
            )
        return access_control(
            self.fleet, read_users_file(self.users_file), self.operators, self.gcs_accounts
        )

    @property
    def gcs_accounts(self) -> tuple[str, ...]:
        """The accounts with the GCS's role (with ``users_file``): ``gcs_users``, and the
        ``credentials`` user (the account this router logs in to the mesh with)."""
        own = () if self.credentials is None else (self.credentials[0],)
        return tuple(dict.fromkeys(self.gcs_users + own))

    def gated(self) -> tuple[str, ...]:
        """The listen endpoints a login gate fronts (see ``logins_per_s``), when sessions log in: a
        router's tcp/ and tls/ ones, but those on an address of ``login_exempt`` (loopback: every
        source there would be exempt, and the relay only costs time)."""
        if self.mode == "client" or self.users_file is None or self.logins_per_s == 0:
            return ()

        exempt = parse_networks(self.login_exempt)

        def reachable(endpoint: str) -> bool:
            try:
                return not in_networks(split_endpoint(endpoint)[1], exempt)
            except ValueError:  # a host name: gated
                return True

        return tuple(
            e for e in self.listen if e.split("/", 1)[0] in ("tcp", "tls") and reachable(e)
        )

    def to_zenoh(self, listen: tuple[str, ...] | None = None) -> zenoh.Config:
        """Build the layered :class:`zenoh.Config` (file → fields → overrides).

        ``listen`` replaces the ``listen`` endpoints (those behind a login gate, :class:`FleetBus`).
        """
        if self.config_file is not None:
            try:
                conf = zenoh.Config.from_file(Path(self.config_file))
            except Exception as exc:  # zenoh raises ZError or OSError-like errors
                raise BusConfigError(
                    f"config_file={self.config_file!r}: {zenoh_reason(exc)}"
                ) from exc
        else:
            conf = zenoh.Config()
        settings: list[tuple[str, str]] = [("mode", json.dumps(self.mode))]
        if self.mode != "client":
            settings.append(
                ("listen/endpoints", json.dumps(list(self.listen if listen is None else listen)))
            )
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
            settings.append(
                (
                    "connect/retry",
                    json.dumps(
                        {
                            "period_init_ms": max(1, int(first * 1000)),
                            "period_max_ms": max(1, int(most * 1000)),
                            "period_increase_factor": 2,
                        }
                    ),
                )
            )
        acl = None if self.users_file is None else self.access_control()
        settings += auth_settings(self.credentials, self.users_file, self.gcs_users[0], acl)
        settings += self.tls_settings()
        for key, value in settings + list(self.overrides):
            try:
                conf.insert_json5(key, value)
            except Exception as exc:
                raise BusConfigError(f"zenoh config {key}={value}: {zenoh_reason(exc)}") from exc
        return conf
