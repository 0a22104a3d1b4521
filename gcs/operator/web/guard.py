"""Who may open the web console: the host allow-list, the login (token or accounts), sessions,
throttling.

The policy is sans-IO, so every rule is testable without a socket; :mod:`gcs.operator.web.server`
asks it about each request. The attacks it answers (issue 32): a page of another site that rebinds
its name to this machine (DNS rebinding) sends ``Host`` and ``Origin`` both of its own name, so the
``Host`` must be one this server was told it answers to (:func:`allowed_hosts`) and the ``Origin``
(when a browser sends one) must be ``http(s)://`` one of them; a browser or a local process with no
login gets no WebSocket and no stats. Logins are like Jupyter's: a random token made at start (or
read from a file only its owner can read) printed once in the URL ``?token=...``, or a
``user:password`` from an accounts file; either buys a session (a random id in an HttpOnly,
SameSite=Strict cookie) that expires. Failed logins are counted per client address, and past
:data:`FREE_FAILURES` each address must wait an exponentially growing time before it may try again.
"""

from __future__ import annotations

import hmac
import os
import secrets
import stat
import time
from collections import OrderedDict
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlsplit

from gcs.errors import ConfigError, GcsError

#: Failed logins an address may make before it must wait.
FREE_FAILURES = 5
#: The longest wait after failures (s); it doubles from 1 s per failure past :data:`FREE_FAILURES`.
MAX_BACKOFF_S = 300.0
#: Most client addresses whose failures are remembered (the oldest forgotten first).
MAX_THROTTLED_ADDRESSES = 10_000
#: Most live sessions (the oldest ended first: a login flood cannot grow memory), and of one user
#: (so that one user's logins, a reader's, cannot end everybody else's).
MAX_SESSIONS = 1_024
MAX_SESSIONS_PER_USER = 64
#: How long a login lasts (s).
SESSION_TTL_S = 12 * 3600.0
LOOPBACK = ("127.0.0.1", "localhost", "::1")
ROLES = ("operator", "reader")


class WebAccessFileError(ConfigError):
    """A token or accounts file that cannot be used: missing, empty, malformed, or readable by
    others."""


@dataclass(frozen=True)
class Session:
    """One login: who (``token`` for the token's holder), whether it may command, when it ends
    (clock s)."""

    user: str
    can_command: bool
    expires_s: float


def _host_port(netloc: str, default_port: int) -> tuple[str, int] | None:
    """``name[:port]`` (IPv6 in brackets) as a lower-case name and a port; None if it does not
    parse."""
    try:
        parts = urlsplit("//" + netloc)
        name, port = parts.hostname, parts.port
    except ValueError:
        return None
    if not name or parts.username is not None or parts.path or parts.query:
        return None
    return name.lower(), default_port if port is None else port


def allowed_hosts(
    listen_host: str, port: int, extra: Iterable[str] = ()
) -> frozenset[tuple[str, int]]:
    """The ``(name, port)`` a request's ``Host`` may carry.

    The listen address itself (a loopback one in all its spellings; a wildcard ``0.0.0.0``/``::``
    only as loopback, since its other names are unknown here), and each ``NAME[:PORT]`` of
    ``extra`` (``--allow-host``; no port: the listen port). Raises :class:`ConfigError` on a bad
    name.
    """
    hosts = set()
    listen = listen_host.strip("[]").lower()
    if listen in LOOPBACK or listen in ("0.0.0.0", "::", ""):
        hosts.update((name, port) for name in LOOPBACK)
    else:
        hosts.add((listen, port))
    for text in extra:
        hp = _host_port(text.strip(), port)
        if hp is None or not text.strip():
            raise ConfigError(
                f"--allow-host {text!r}: expected NAME or NAME:PORT (IPv6 in brackets)"
            )
        hosts.add(hp)
    return frozenset(hosts)


def browser_host(host: str, port: int) -> str:
    """How a browser writes ``host:port`` in a URL (a wildcard listen: its loopback name)."""
    host = "127.0.0.1" if host in ("0.0.0.0", "", "::") else host
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"


def read_secret_file(path: Path, what: str) -> str:
    """A file's text, refused unless only its owner may read it (mode 0600 or stricter)."""
    try:
        info = path.stat()
        if not stat.S_ISREG(info.st_mode):
            raise WebAccessFileError(f"{what} {path.name!r}: not a regular file")
        if info.st_mode & 0o077:
            raise WebAccessFileError(
                f"{what} {path.name!r}: mode {stat.S_IMODE(info.st_mode):04o} lets "
                f"others read it; chmod 600 it"
            )
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise WebAccessFileError(f"{what} {path.name!r}: {exc.strerror}") from exc
    except UnicodeDecodeError as exc:
        raise WebAccessFileError(f"{what} {path.name!r}: not UTF-8 text") from exc


def read_token_file(path: Path) -> str:
    """The login token in ``path`` (one line, at least 16 characters; mode 0600)."""
    token = read_secret_file(path, "--token-file").strip()
    if len(token) < 16 or any(c.isspace() for c in token):
        raise WebAccessFileError(
            f"--token-file {path.name!r}: expected one token of 16 or more characters"
        )
    return token


def write_token_file(path: Path) -> str:
    """Make a new random token, write it to ``path`` readable by its owner only, return it."""
    token = secrets.token_urlsafe(32)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        os.fchmod(f.fileno(), 0o600)  # an existing file keeps its mode through O_CREAT
        f.write(token + "\n")
    return token


def read_accounts(path: Path) -> dict[str, tuple[str, str]]:
    """``--accounts``: ``{user: (role, password)}`` from ``user:password`` lines (role ``operator``)
    or ``user:reader:password`` / ``user:operator:password``; ``#`` comments and blank lines
    skipped."""
    accounts: dict[str, tuple[str, str]] = {}
    for n, line in enumerate(read_secret_file(path, "--accounts").splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        user, sep, rest = line.partition(":")
        role, sep2, password = rest.partition(":")
        if not (sep2 and role in ROLES):
            role, password = "operator", rest
        if not sep or not user or not password:
            raise WebAccessFileError(f"--accounts {path.name!r} line {n}: expected user:password")
        if user in accounts or user == "token":
            raise WebAccessFileError(
                f"--accounts {path.name!r} line {n}: user {user!r} again (or reserved)"
            )
        accounts[user] = (role, password)
    if not accounts:
        raise WebAccessFileError(f"--accounts {path.name!r}: no account in it")
    return accounts


class LoginThrottled(GcsError, PermissionError):
    """This address must wait ``retry_after_s`` (s) before its next login attempt."""

    def __init__(self, retry_after_s: float) -> None:
        super().__init__(retry_after_s)
        self.retry_after_s = retry_after_s


class Door:
    """The login policy of one server: its token, accounts, sessions and per-address failures.

    Parameters
    ----------
    hosts : frozenset of (name, port)
        :func:`allowed_hosts`.
    token : str or None
        The login token; None: a random one (``secrets.token_urlsafe(32)``).
    accounts : dict or None
        :func:`read_accounts`.
    anonymous_read : bool
        A browser without a login may watch (never command).
    session_ttl_s : float
        How long a login lasts (s).
    clock : callable
        Seconds, monotonic (tests pass their own).
    """

    def __init__(
        self,
        hosts: frozenset[tuple[str, int]],
        token: str | None = None,
        accounts: dict[str, tuple[str, str]] | None = None,
        anonymous_read: bool = False,
        session_ttl_s: float = SESSION_TTL_S,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.hosts = hosts
        self.token = token or secrets.token_urlsafe(32)
        self.accounts = dict(accounts or {})
        self.anonymous_read = anonymous_read
        self.session_ttl_s = float(session_ttl_s)
        self.clock = clock
        self._sessions: OrderedDict[str, Session] = OrderedDict()
        #: address -> (failures since its last success, clock s of its earliest next attempt)
        self._failures: OrderedDict[str, tuple[int, float]] = OrderedDict()

    # ------------------------------------------------------------------ where from
    def host_ok(self, host: str | None) -> bool:
        """The request's ``Host`` header is one this server answers to."""
        hp = _host_port(host, 80) if host else None
        return hp in self.hosts

    def origin_ok(self, origin: str) -> bool:
        """An ``Origin`` header is ``http(s)://`` an allowed host (``null`` and other schemes are
        not)."""
        try:
            parts = urlsplit(origin)
            port = parts.port
        except ValueError:
            return False
        if parts.scheme not in ("http", "https") or not parts.hostname or parts.path or parts.query:
            return False
        default = 443 if parts.scheme == "https" else 80
        return (parts.hostname.lower(), default if port is None else port) in self.hosts

    # ------------------------------------------------------------------ logins
    def check_throttle(self, address: str) -> None:
        """Raises :class:`LoginThrottled` if ``address`` must still wait before trying again."""
        entry = self._failures.get(address)
        if entry is not None and entry[1] > self.clock():
            raise LoginThrottled(entry[1] - self.clock())

    def _failed(self, address: str) -> None:
        failures, _ = self._failures.pop(address, (0, 0.0))
        failures += 1
        wait_s = (
            0.0
            if failures < FREE_FAILURES
            else min(MAX_BACKOFF_S, 2.0 ** (failures - FREE_FAILURES))
        )
        self._failures[address] = (failures, self.clock() + wait_s)
        while len(self._failures) > MAX_THROTTLED_ADDRESSES:
            self._failures.popitem(last=False)

    def failures(self, address: str) -> int:
        """Failed logins of ``address`` since its last success."""
        return self._failures.get(address, (0, 0.0))[0]

    def login(
        self,
        address: str,
        token: str | None = None,
        user: str | None = None,
        password: str | None = None,
    ) -> Session | None:
        """A session for a right token or user and password; None (a failure, counted) otherwise.

        Raises :class:`LoginThrottled` (without looking at the secret) while ``address`` must wait.
        """
        self.check_throttle(address)
        session = None
        if token is not None:
            if hmac.compare_digest(token.encode(), self.token.encode()):
                session = Session("token", True, self.clock() + self.session_ttl_s)
        elif user is not None and password is not None:
            role, known = self.accounts.get(user, ("reader", None))
            # Compared even for an unknown user, so the time taken does not say which users exist.
            right = hmac.compare_digest(
                password.encode(), (known or secrets.token_hex(16)).encode()
            )
            if right and known is not None:
                session = Session(user, role == "operator", self.clock() + self.session_ttl_s)
        if session is None:
            self._failed(address)
        else:
            self._failures.pop(address, None)
        return session

    def open_session(self, session: Session) -> str:
        """Keep ``session``; its id for the cookie."""
        sid = secrets.token_urlsafe(32)
        mine = [k for k, v in self._sessions.items() if v.user == session.user]  # oldest first
        for old in mine[: max(0, len(mine) + 1 - MAX_SESSIONS_PER_USER)]:
            del self._sessions[old]
        self._sessions[sid] = session
        while len(self._sessions) > MAX_SESSIONS:
            self._sessions.popitem(last=False)
        return sid

    def session(self, sid: str | None) -> Session | None:
        """The live session of a cookie's id (an expired one is ended here)."""
        if not sid or len(sid) > 64:
            return None
        found = self._sessions.get(sid)
        if found is not None and found.expires_s <= self.clock():
            del self._sessions[sid]
            return None
        return found

    def holds(self, session: Session | None, sid: str | None) -> bool:
        """Whether the login a socket came with still holds: not expired, and its cookie's (if it
        came with one) not logged out. A socket without a login (an anonymous reader) holds none:
        False."""
        if session is None or session.expires_s <= self.clock():
            return False
        return sid is None or self.session(sid) is session

    def end_session(self, sid: str | None) -> None:
        if sid:
            self._sessions.pop(sid, None)
