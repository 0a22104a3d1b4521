"""One browser's pending messages: latest value per key, bounded, so a slow browser costs only
itself.

The server puts every message for a browser here and the browser's sender takes them all at
once when its socket is free (:meth:`Outbox.take`). A message with a key (a vessel's state,
path, link or presence) replaces the pending one of the same key in place: a browser that reads
slowly gets fewer, newer states rather than a growing backlog. Messages without a key (alerts,
command replies) are kept in order up to ``max_events``; beyond it the oldest is dropped and
counted. If more than ``max_keys`` distinct keys are pending (a fleet far bigger than planned)
everything pending is dropped and :attr:`Outbox.resync` asks the sender for a fresh snapshot
instead. Nothing here does I/O or knows what a message holds.
"""

from __future__ import annotations

from collections import OrderedDict, deque
from collections.abc import Hashable
from typing import Any


class Outbox:
    """Pending messages of one browser, coalesced by key and bounded.

    Parameters
    ----------
    max_keys : int
        Most distinct keyed messages pending at once (about vessels x 4).
    max_events : int
        Most unkeyed messages (alerts, replies) pending at once.
    """

    def __init__(self, max_keys: int = 20_000, max_events: int = 256) -> None:
        if max_keys < 1 or max_events < 1:
            raise ValueError(
                f"Outbox: max_keys={max_keys!r} and max_events={max_events!r} must be >= 1"
            )
        self.max_keys = int(max_keys)
        self.max_events = int(max_events)
        self._keyed: OrderedDict[Hashable, Any] = OrderedDict()
        self._events: deque[Any] = deque()
        #: Everything pending was dropped for too many keys: send a snapshot next.
        self.resync = False
        #: Messages replaced by a newer one of the same key before they were sent.
        self.coalesced = 0
        #: Unkeyed messages dropped (oldest first) over ``max_events``.
        self.events_dropped = 0
        #: Times everything pending was dropped over ``max_keys``.
        self.overflows = 0

    def __len__(self) -> int:
        return len(self._keyed) + len(self._events)

    def put(self, key: Hashable | None, message: Any) -> None:
        """Queue ``message``; with a ``key`` it replaces the pending message of that key."""
        if key is None:
            self._events.append(message)
            if len(self._events) > self.max_events:
                self._events.popleft()
                self.events_dropped += 1
            return
        if key in self._keyed:
            self._keyed[key] = message
            self.coalesced += 1
            return
        if len(self._keyed) >= self.max_keys:
            self._keyed.clear()
            self.overflows += 1
            self.resync = True
            return
        self._keyed[key] = message

    def take(self) -> list[Any]:
        """Every pending message, events first (in order), then keyed ones (in first-put order)."""
        out = list(self._events)
        out.extend(self._keyed.values())
        self._events.clear()
        self._keyed.clear()
        return out

    def take_resync(self) -> bool:
        """Whether a snapshot is due (and clear the flag)."""
        due, self.resync = self.resync, False
        return due
