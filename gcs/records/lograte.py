"""Log lines for a repeated condition, rate-limited with a count.

A full disk, a store that cannot be written, a peer that keeps failing: each repeats every
time the service tries again, and one line per try floods the log and the disk it is on.
:class:`RateLimitedLog` says the first occurrence of each kind (a key the caller chooses, such
as the errno) at once, then nothing more of that kind within the window; the next occurrence
after the window says how many were held back: ``... (41 more like this in the last 60 s)``.
Nothing is lost from the counts: :meth:`RateLimitedLog.counts` has every occurrence by kind.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Hashable
from dataclasses import dataclass

__all__ = ["WINDOW_S", "RateLimitedLog"]

#: The default window (seconds): one line per kind of condition per minute at most.
WINDOW_S = 60.0
#: Kinds remembered at once; the oldest is forgotten beyond this (a key an attacker can vary
#: must not grow the table without bound).
MAX_KINDS = 256


@dataclass
class _Kind:
    said_at_s: float  # clock seconds of the last line said
    held: int = 0  # occurrences since then, not said
    total: int = 0


class RateLimitedLog:
    """Say each kind of repeated condition at most once per ``window_s``, with a count.

    Parameters
    ----------
    logger : logging.Logger
        Where the lines go.
    window_s : float
        Seconds between two lines of one kind.
    clock : callable
        Monotonic seconds (the simulator's clock in tests).
    """

    def __init__(
        self,
        logger: logging.Logger,
        *,
        window_s: float = WINDOW_S,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not window_s > 0:
            raise ValueError(f"window_s = {window_s!r}: must be positive (seconds)")
        self.logger = logger
        self.window_s = window_s
        self._clock = clock
        self._kinds: dict[Hashable, _Kind] = {}

    def log(self, level: int, kind: Hashable, msg: str, *args: object, **kwargs: object) -> bool:
        """Log ``msg % args`` at ``level`` unless ``kind`` was said within the window; whether it
        was said. A line after held-back ones ends with their count (``exc_info`` and the other
        keywords go to :meth:`logging.Logger.log`)."""
        now = self._clock()
        k = self._kinds.get(kind)
        if k is not None and now - k.said_at_s < self.window_s:
            k.held += 1
            k.total += 1
            return False
        if k is None:
            if len(self._kinds) >= MAX_KINDS:
                self._kinds.pop(next(iter(self._kinds)))
            k = self._kinds[kind] = _Kind(said_at_s=now)
        elif k.held:
            msg = f"{msg} ({k.held} more like this in the last {now - k.said_at_s:.0f} s)"
        k.said_at_s, k.held = now, 0
        k.total += 1
        self.logger.log(level, msg, *args, **kwargs)
        return True

    def warning(self, kind: Hashable, msg: str, *args: object, **kwargs: object) -> bool:
        return self.log(logging.WARNING, kind, msg, *args, **kwargs)

    def error(self, kind: Hashable, msg: str, *args: object, **kwargs: object) -> bool:
        return self.log(logging.ERROR, kind, msg, *args, **kwargs)

    def counts(self) -> dict[str, int]:
        """Every occurrence by kind (said or held back), JSON-ready."""
        return {str(kind): k.total for kind, k in self._kinds.items()}
