"""One GCS's presence on a Zenoh mesh of several: its tokens, and what it sees of the others.

Each GCS has a name (:func:`default_name` unless it is given one) and says on the bus that it
runs (a liveliness token ``oceano/<fleet>/gcs/<name>/alive``) and which networks it serves: one
liveliness token per network, ``oceano/<fleet>/gcs/<name>/owns/<network>/<term>`` (the claims,
read by every client through :mod:`gcs.bus.claims`). Tokens vanish with the session that declared
them (a process killed, a link cut), so a claim never outlives its GCS.

:class:`Presence` is one GCS's side: its tokens, and what it sees of the others as
:data:`~gcs.mesh.role.MeshEvent` values on a queue its caller drains (the I/O of the mesh; the
decisions are :class:`gcs.mesh.role.MeshRole`'s).
"""

from __future__ import annotations

import os
import queue
import re
import socket
import threading
import time
from collections.abc import Iterable

import zenoh

from ..bus.claims import Claim, claims, claims_of, winners
from ..bus.keys import check_gcs_name, claim_key, every_claim, gcs_key, parse_gcs_alive_key
from ..errors import NetworkClaimed
from .role import ClaimSeen, GcsSeen, MeshEvent

_NOT_IN_NAME = re.compile(r"[/*$?#\s]+")


def default_name(host: str | None = None, pid: int | None = None) -> str:
    """``gcs-<host>-<pid>``: unique per process on a mesh of machines with distinct host names."""
    host = (
        _NOT_IN_NAME.sub("-", host if host is not None else socket.gethostname()).strip("-")
        or "host"
    )
    name = f"gcs-{host}-{os.getpid() if pid is None else pid}"
    return check_gcs_name(name)


def wait_for_transport(session: zenoh.Session, timeout_s: float, step_s: float = 0.01) -> bool:
    """Wait until ``session`` has a transport to a router or a peer (at most ``timeout_s``);
    True if it has one. Zenoh opens a peer before it has connected, and until then every
    liveliness query is answered empty."""
    end = time.monotonic() + timeout_s
    info = session.info
    while not (list(info.routers_zid()) or list(info.peers_zid())):
        if time.monotonic() >= end:
            return False
        time.sleep(step_s)
    return True


class Presence:
    """One GCS's tokens on the bus and its view of the others (events on :attr:`events`).

    ``Presence(session, fleet, name).start()`` declares the ``alive`` token and subscribes (with
    history) to every GCS's ``alive`` and claim tokens; zenoh's callbacks only put
    :data:`MeshEvent` values on :attr:`events`, which the caller drains on its own thread.
    :meth:`claim` declares the claim tokens, after checking that nobody else owns the networks.
    """

    def __init__(self, session: zenoh.Session, fleet: str, name: str) -> None:
        self.session = session
        self.fleet = fleet
        self.name = check_gcs_name(name)
        self.events: queue.Queue[MeshEvent] = queue.Queue()
        self._lock = threading.Lock()
        self._tokens: dict[int, zenoh.LivelinessToken] = {}
        self._alive: zenoh.LivelinessToken | None = None
        self._subscribers: list = []

    def start(self) -> Presence:
        put = self.events.put
        live = self.session.liveliness()
        self._alive = live.declare_token(gcs_key(self.fleet, self.name, "alive"))

        def on_alive(s: zenoh.Sample) -> None:
            name = parse_gcs_alive_key(str(s.key_expr))
            if name is not None and name != self.name:
                put(GcsSeen(name, s.kind == zenoh.SampleKind.PUT))

        def on_claim(s: zenoh.Sample) -> None:
            found = claims_of([_AsReply(s)])
            if found and found[0].name != self.name:
                put(ClaimSeen(found[0], s.kind == zenoh.SampleKind.PUT))

        self._subscribers.append(
            live.declare_subscriber(gcs_key(self.fleet, "*", "alive"), on_alive, history=True)
        )
        self._subscribers.append(
            live.declare_subscriber(every_claim(self.fleet), on_claim, history=True)
        )
        return self

    def others(
        self, timeout_s: float = 2.0, queries: int = 2, gap_s: float = 0.1
    ) -> dict[int, Claim]:
        """The owner of each network among the other GCS processes' claims: the union of
        ``queries`` liveliness queries ``gap_s`` apart and of what a liveliness subscriber with
        history, declared for the while, has been told. On a loaded machine a lone query now and
        then comes back without claims another one just saw (CI, once in five runs; two queries
        in a row, once in about 360 checks on a loaded development machine), and a claim check
        that misses a claim would let two GCS serve one network."""
        pushed: list[Claim] = []

        def on_claim(s: zenoh.Sample) -> None:
            if s.kind == zenoh.SampleKind.PUT:
                pushed.extend(claims_of([_AsReply(s)]))

        sub = self.session.liveliness().declare_subscriber(
            every_claim(self.fleet), on_claim, history=True
        )
        try:
            seen: list[Claim] = []
            for k in range(max(1, queries)):
                if k:
                    time.sleep(gap_s)
                seen += claims(self.session, self.fleet, timeout_s)
        finally:
            sub.undeclare()
        return winners([c for c in seen + pushed if c.name != self.name])

    def settle(self, timeout_s: float = 2.0, step_s: float = 0.1, connects: bool = False) -> None:
        """Wait until two queries of the claims, ``step_s`` apart, agree (at most ``timeout_s``).

        A session that has just joined a mesh gets an empty answer to its first query before the
        routes to the others' tokens are in place; the second one sees them. A session that
        ``connects`` to a mesh (``BusConfig.connect``) first waits for its first router or peer:
        zenoh opens a peer before its transport is up, and until then every query is empty, so two
        empty answers in a row prove nothing (CI: both came back empty 0.1 s apart on a loaded
        machine, and a claimed network looked free).
        """
        end = time.monotonic() + timeout_s
        if connects:
            wait_for_transport(self.session, timeout_s)
        last = None
        while time.monotonic() < end:
            found = set(claims(self.session, self.fleet, timeout_s))
            if found == last:
                return
            last = found
            time.sleep(step_s)

    def check_free(self, networks: Iterable[int], timeout_s: float = 2.0) -> dict[int, Claim]:
        """Raise :class:`NetworkClaimed` if another GCS owns one of ``networks`` now (a GCS that
        starts never takes a network over: only a standby does, when its primary is gone). Call
        :meth:`settle` first on a session that has just joined.
        Returns the owners of the other networks."""
        taken = self.others(timeout_s)
        for n in sorted(set(networks)):
            c = taken.get(n)
            if c is not None:
                raise NetworkClaimed(
                    f"network {n}: already owned by GCS {c.name!r} (term {c.term}) on fleet "
                    f"{self.fleet!r}; GCS {self.name!r} refuses to serve it "
                    f"(another --link network, or --standby-for {c.name})"
                )
        return taken

    def claim(self, networks: Iterable[int], term: int) -> None:
        """Declare this GCS's claims of ``networks`` in ``term`` (replacing older claims of
        them)."""
        for n in sorted(set(networks)):
            token = self.session.liveliness().declare_token(
                claim_key(self.fleet, self.name, n, term)
            )
            with self._lock:
                old, self._tokens[n] = self._tokens.get(n), token
            if old is not None:
                old.undeclare()

    def release(self, networks: Iterable[int]) -> None:
        """Withdraw the claims of ``networks`` (this GCS no longer serves them)."""
        for n in set(networks):
            with self._lock:
                token = self._tokens.pop(n, None)
            if token is not None:
                token.undeclare()

    @property
    def claimed(self) -> tuple[int, ...]:
        with self._lock:
            return tuple(sorted(self._tokens))

    def close(self) -> None:
        with self._lock:
            entities = [*self._tokens.values(), *self._subscribers] + (
                [self._alive] if self._alive else []
            )
            self._tokens.clear()
            self._subscribers.clear()
            self._alive = None
        for e in entities:
            try:
                e.undeclare()
            except Exception:  # a closing session took it already
                pass


class _AsReply:
    """A liveliness sample seen through the face of a query reply (``ok.key_expr``)."""

    def __init__(self, sample: zenoh.Sample) -> None:
        self.ok = sample


__all__ = ["Presence", "default_name", "wait_for_transport"]
