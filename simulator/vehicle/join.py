"""A boat without a slot asking for one: binary exponential backoff in the GCS's join windows.

Each cycle the GCS announces a join window of minislots (``OCEANO_JOIN_WINDOW``, see
:mod:`gcs.core.join`). A boat that has heard one and holds no slot keeps off the channel except
for one minislot, in which it sends its request: the one its system id picks (modulo the
window's size) until that fails in a window of that size or of a multiple of it, then one
chosen at random. After a random pick it skips a random number of windows drawn from
``[0, cw)``, and ``cw`` doubles up to :data:`CW_MAX`, so that boats switched on together spread
out instead of colliding again and again. A window that lists the boat among those given a slot
stops the asking for :data:`HOLD_WINDOWS` windows (its link plan is on its way). Sans-IO: times
come from the caller, the randomness from a seeded generator.

A boat switched on listens first (``listen_s``, :data:`LISTEN_S` by default): it sends only its
1 Hz HEARTBEAT, which is what a GCS needs to know it is there, until it hears a beacon. Boats
switched on together used to flood the channel with their free streams, and the GCS's first
beacons and windows were lost under them (12 boats: 93 collisions before the first was heard,
1.4 s in).
"""

from __future__ import annotations

import numpy as np

from dialect.messages import JoinWindow

CW_MAX = 4
HOLD_WINDOWS = 3
#: Without a window heard for this long (s, times the link's time scale) the boat sends freely
#: again.
WINDOW_TIMEOUT_S = 5.0
#: After a beacon the boat keeps quiet this long for the window that follows it (s, scaled
#: likewise).
BEACON_HOLD_S = 2.0
#: After switch-on, without a beacon, the boat sends only its HEARTBEAT this long (s, scaled
#: likewise;
#: :attr:`simulator.vehicle.config.VehicleConfig.listen_s`).
LISTEN_S = WINDOW_TIMEOUT_S


class Joining:
    """The asking state of one boat (see the module docstring)."""

    def __init__(
        self, sysid: int, seed: list[int], boot_s: float = 0.0, listen_s: float = LISTEN_S
    ) -> None:
        self.sysid = sysid
        self.boot_s = boot_s
        self.listen_s = listen_s
        self._rng = np.random.default_rng([*seed, 0x701])
        self.cw = 1
        self.backoff = 0
        self.hold = 0
        self.heard_s: float | None = None
        self.beacon_s: float | None = None
        self.first_beacon_s = 0.0  # of the beacons heard without a window
        self.attempt: tuple[float, float] | None = None  # [start, end) of the minislot to ask in
        self.attempts = 0
        self.acked = 0
        self._fixed_n: int | None = (
            None  # the window size of the last request, if it took sysid mod n
        )
        self._fixed_failed: set[int] = set()  # window sizes in which sysid mod n went unanswered

    def active(self, now_s: float, scale: float = 1.0) -> bool:
        """Whether the boat asks only in minislots (a window was heard recently)."""
        return self.heard_s is not None and now_s - self.heard_s <= WINDOW_TIMEOUT_S * scale

    def quiet(self, now_s: float, scale: float = 1.0) -> bool:
        """Whether the boat holds its periodic telemetry back: a beacon was heard and its window
        may still follow (lost, or behind a collision). Answers still go; a GCS that offers no
        window at all is talked to freely after ``WINDOW_TIMEOUT_S``."""
        return (
            self.beacon_s is not None
            and now_s - self.beacon_s <= BEACON_HOLD_S * scale
            and now_s - self.first_beacon_s <= WINDOW_TIMEOUT_S * scale
        )

    def listening(self, now_s: float, scale: float = 1.0) -> bool:
        """Whether the boat, just switched on and with no beacon or window heard, sends only its
        HEARTBEAT (then, without a GCS that beacons, it talks freely)."""
        return (
            self.beacon_s is None
            and self.heard_s is None
            and now_s - self.boot_s < self.listen_s * scale
        )

    def beacon(self, now_s: float) -> None:
        """A GCS beacon: go quiet, a window is due right after it (it may have been lost)."""
        if self.beacon_s is None or (
            self.heard_s is None and now_s - self.beacon_s > WINDOW_TIMEOUT_S
        ):
            self.first_beacon_s = now_s
        self.beacon_s = now_s

    def window(self, w: JoinWindow, cycle_start_s: float, now_s: float, scale: float = 1.0) -> bool:
        """Take this cycle's window; True when the boat asks in it (``attempt`` is then set)."""
        self.heard_s = now_s
        if self.sysid in w.joined:
            self.acked += 1
            self.hold, self.cw, self.backoff, self.attempt, self._fixed_n = (
                HOLD_WINDOWS,
                1,
                0,
                None,
                None,
            )
            return False
        if self.hold > 0:
            self.hold -= 1
            return False
        if w.minislots == 0:
            return False
        if self.backoff > 0:
            self.backoff -= 1
            return False
        # A request goes in minislot sysid mod n while that has not failed in a window of n
        # minislots or of a multiple of n: a fleet numbered 1..N (as fleets are) switched on
        # together then asks without a single collision in a window of N, and the few left over
        # after a loss are apart again in a smaller one. Boats that share a residue draw at
        # random instead.
        if self._fixed_n is not None:
            self._fixed_failed.add(self._fixed_n)  # asking again: the last request went unanswered
        n = w.minislots
        # (Two ids that share a residue modulo m share it modulo every divisor of m.)
        self._fixed_n = n if all(m % n for m in self._fixed_failed) else None
        j = self.sysid % n if self._fixed_n is not None else int(self._rng.integers(n))
        start = cycle_start_s + (w.start_s + j * w.minislot_s) * scale
        self.attempt = (start, start + w.minislot_s * scale)
        self.attempts += 1
        if (
            self._fixed_n is None
        ):  # a fixed minislot that fails is left at once, without backing off
            self.backoff = int(self._rng.integers(self.cw))
            self.cw = min(2 * self.cw, CW_MAX)
        return True

    def slotted(self) -> None:
        """The boat holds a slot now: start afresh if it ever has to ask again."""
        self.cw, self.backoff, self.hold, self.attempt, self._fixed_n = 1, 0, 0, None, None
        self._fixed_failed.clear()


__all__ = ["BEACON_HOLD_S", "CW_MAX", "HOLD_WINDOWS", "LISTEN_S", "WINDOW_TIMEOUT_S", "Joining"]
