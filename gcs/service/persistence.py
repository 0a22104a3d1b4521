"""The service's state DB: what the core restores at start, and its changes written as it runs.

:class:`Persistence` is the service's side of :class:`gcs.records.store.Store`: it opens the DB (a
DB that cannot be used is a :class:`~gcs.errors.StoreError` before any link opens), hands the core
what a previous run stored, writes what changed (missions and progress at once, estimates about
once a second), and keeps going when the disk is full: the changes stay dirty in the core and
are tried again every second, the failure said once a minute with a count.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from ..core import Action, GcsCore, Publish
from ..errors import StoreError
from ..records.lograte import RateLimitedLog

log = logging.getLogger("oceano.gcs")
ESTIMATES_PERIOD_S = 1.0  # GCS seconds between writes of every vessel's estimate
RETRY_S = 1.0  # GCS seconds between tries after a failed write


class Persistence:
    """The state DB at ``path`` for ``core`` (None: nothing is stored); ``clock`` in GCS s."""

    def __init__(
        self,
        core: GcsCore,
        path: str | None,
        fresh: bool,
        clock: Callable[[], float],
        fault: Callable[[str, BaseException], None] = lambda where, exc: None,
    ) -> None:
        self.core = core
        self.fault = fault
        self.store = None
        if path:
            from ..records.store import Store

            self.store = Store(path, fresh=fresh)
        self._stats = self.store.stats if self.store is not None else None  # outlives close()
        self._retry_at = 0.0
        self._last_estimates = 0.0
        self._said = RateLimitedLog(log, clock=clock)  # a full disk: once a minute, with a count

    def restore(self) -> tuple[list, list[Action]]:
        """What a previous run stored, into the core: ``(vessel records, the core's actions)``."""
        if self.store is None:
            return [], []
        records = self.store.load()
        # Above every id a boat may hold, also of vessels deleted since or lost with a set-aside
        # file.
        self.core.path_id_floor(self.store.next_path_id_floor())
        # (with each network's plan: the boats keep their slots, at the phase they keep)
        return records, self.core.restore(records, self.store.channels())

    def tick(self, now_s: float, force: bool = False) -> None:
        """Write what changed (missions, progress) at once, estimates about once a second."""
        if self.store is None:
            return
        core = self.core
        if force or now_s - self._last_estimates >= ESTIMATES_PERIOD_S:
            self._last_estimates = now_s
            core.mark_estimates_dirty()
        if (core.dirty or core.dirty_channels) and (force or now_s >= self._retry_at):
            dirty, channels = core.take_dirty(), core.take_dirty_channels()
            try:
                self.store.save(core.snapshot(sorted(dirty)))
                self.store.save_channels(channels)
            except (
                StoreError
            ) as exc:  # a full disk must not stop fusion: keep it dirty, retry in 1 s
                core.mark_dirty(dirty)
                core.dirty_channels.update(c.network for c in channels)
                self._retry_at = now_s + RETRY_S
                self._said.error(str(exc.__cause__ or exc), "%s; retrying every second", exc)

    def ahead_of(self, actions: list[Action], now_s: float) -> None:
        """Write-ahead: what ``actions`` publish (a boat's progress, a new path) is in the DB
        first, so a GCS killed right after a console saw it resumes from there, not from the
        window before (seen under load: published ``held_end`` 75, restored 61)."""
        if self.core.dirty and any(isinstance(a, Publish) for a in actions):
            self.tick(now_s)

    def forget(self, vid: int) -> None:
        """A vessel gone for the retention time: out of the DB (a failure is counted, never
        raised)."""
        if self.store is not None:
            try:
                self.store.delete([vid])
            except Exception as exc:
                self.fault("store.delete", exc)

    def close(self, now_s: float, before: Callable[[], None] = lambda: None) -> None:
        """The last changes written (a failure is logged and counted, never raised), ``before``
        the DB closes (the survey's own records), then the DB closed."""
        if self.store is None:
            return
        self.tick(now_s, force=True)
        before()
        self.store.close()
        self.store = None

    def status(self) -> dict | None:
        """The DB's counters (writes, save errors, ...), also after close; None without a DB."""
        return self._stats() if self._stats is not None else None


__all__ = ["Persistence"]
