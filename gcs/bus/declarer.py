"""The vessels' zenoh entities, declared on a thread of their own rather than the fusion loop's.

A vessel on the bus is three zenoh entities: a publisher for its ``state`` and one for its
``link`` key (a put through a declared publisher is a few µs; a put on a key nobody declared has
zenoh compute its route each time) and its liveliness token. zenoh's cost of declaring an entity
grows with the entities its router holds (zenoh 1.10, measured: 9 µs each for the first 500
tokens, 150-290 µs each past 2 500, the same for publishers), so a fleet found at once costs
O(n²): the 3 000 declarations of 1 000 vessels took ~0.2-0.45 s of the loop's CPU in the second
they were found in, while every frame of that second waited behind them. zenoh releases the GIL
while it declares, so a thread that declares costs the loop only the queue append.

:class:`Declarer` is that thread. The bus says what it wants (:meth:`Declarer.want_token`: a
vessel's token declared or withdrawn; :meth:`Declarer.want_publisher`: a key's publisher) and
the thread reconciles, in the order asked: a token asked for and withdrawn before its turn costs
nothing, a vessel found again finds its publishers still there. A put that comes before its
key's publisher goes through the session (the bus counts it, ``puts_undeclared``): the bus asks
for the publishers of a network's every system id when the network's first vessel is heard
(:meth:`gcs.bus.FleetBus._prepare`), so that the vessels found after it find theirs declared.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable
from typing import Any

import zenoh


class PublisherSlot:
    """One key's publisher: None until the declarer has declared it (read by any thread: one
    attribute, replaced whole)."""

    __slots__ = ("dropped", "key", "publisher")

    def __init__(self, key: str) -> None:
        self.key = key
        self.publisher: zenoh.Publisher | None = None
        self.dropped = False  # the vessel was forgotten: never declare it, undeclare it if it was


class Declarer:
    """Declares and withdraws per-vessel zenoh entities on its own thread (see the module
    docstring). ``count`` is told each entity declared (the bus's ``declared`` counter)."""

    def __init__(self, session: zenoh.Session, count: Callable[[], None]) -> None:
        self._session = session
        self._count = count
        self._cond = threading.Condition()
        self._work: deque[tuple[str, Any]] = deque()
        self._busy = False
        self._closed = False
        self._wanted: dict[int, str] = {}  # vessel -> the key of the token it should have
        self.tokens: dict[int, zenoh.LivelinessToken] = {}  # as declared (the thread's)
        self._thread = threading.Thread(target=self._run, name="oceano-bus-declarer", daemon=True)
        self._thread.start()

    # -- what the bus asks for (any thread) -------------------------------------------

    def want_token(self, vessel: int, key: str | None) -> bool:
        """Vessel ``vessel``'s token on ``key`` (None: withdrawn); False when nothing changes."""
        with self._cond:
            if (self._wanted.get(vessel) == key) if key else vessel not in self._wanted:
                return False
            if key:
                self._wanted[vessel] = key
            else:
                del self._wanted[vessel]
            self._push(("token", vessel))
        return True

    def want_publisher(self, slot: PublisherSlot) -> None:
        with self._cond:
            self._push(("publisher", slot))

    def drop_publisher(self, slot: PublisherSlot) -> None:
        """The key is gone: its publisher (if declared, or once declared) is undeclared."""
        with self._cond:
            slot.dropped = True
            self._push(("drop", slot))

    def alive(self) -> tuple[int, ...]:
        """Vessels whose token is wanted (declared, or about to be), ascending."""
        with self._cond:
            return tuple(sorted(self._wanted))

    def idle(self, timeout_s: float) -> bool:
        """Wait until everything asked has been done (or ``timeout_s`` passed); whether it has."""
        with self._cond:
            return self._cond.wait_for(lambda: not self._work and not self._busy, timeout_s)

    def close(self, timeout_s: float = 5.0) -> list[Any]:
        """Stop the thread (what it has not done is dropped); the entities it declared, for the
        bus to undeclare with its session."""
        with self._cond:
            self._closed = True
            self._work.clear()
            self._cond.notify_all()
        self._thread.join(timeout_s)
        with self._cond:
            tokens = list(self.tokens.values())
            self.tokens.clear()
            self._wanted.clear()
        return tokens

    # -- the thread ---------------------------------------------------------------------

    def _push(self, item: tuple[str, Any]) -> None:
        if not self._closed:
            self._work.append(item)
            self._cond.notify_all()

    def _run(self) -> None:
        while True:
            with self._cond:
                self._busy = False
                self._cond.notify_all()
                self._cond.wait_for(lambda: self._work or self._closed)
                if self._closed:
                    return
                what, item = self._work.popleft()
                self._busy = True
            try:
                self._do(what, item)
            except Exception:  # a dying session: the bus is closing, nothing left to declare
                pass

    def _do(self, what: str, item: Any) -> None:
        if what == "token":
            with self._cond:
                key, have = self._wanted.get(item), item in self.tokens
            if key and not have:
                token = self._session.liveliness().declare_token(key)
                with self._cond:
                    self.tokens[item] = token
                self._count()
            elif not key and have:
                with self._cond:
                    token = self.tokens.pop(item)
                token.undeclare()
        elif what == "publisher":
            if item.publisher is None and not item.dropped:
                item.publisher = self._session.declare_publisher(
                    item.key,
                    encoding=zenoh.Encoding.APPLICATION_JSON,
                    congestion_control=zenoh.CongestionControl.DROP,
                )
                self._count()
        elif item.publisher is not None:  # drop
            publisher, item.publisher = item.publisher, None
            publisher.undeclare()


__all__ = ["Declarer", "PublisherSlot"]
