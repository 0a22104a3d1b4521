"""Simulated time for the SITL boat and the radio link.

Nothing in the physics reads the wall clock: everything takes a clock object or an explicit
``t_s``. :class:`SimClock` is advanced by its owner and therefore runs as fast as the
computer allows (tests, benchmarks). :class:`PacedClock` maps wall time to simulated time
with a ``speed`` factor (1 = real time, 10 = ten times faster), for runs that talk to real
ground stations; it tells its owner how long to wait instead of sleeping itself.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable

from simulator.errors import ClockError, SimulatorParameterError


class SimClock:
    """A clock that moves only when :meth:`advance` or :meth:`advance_to` is called.

    Parameters
    ----------
    start_t_s : float
        Initial simulated time (s).
    """

    def __init__(self, start_t_s: float = 0.0) -> None:
        self._t_s = float(start_t_s)

    def now(self) -> float:
        """Current simulated time (s)."""
        return self._t_s

    def advance(self, dt_s: float) -> float:
        """Move forward by ``dt_s`` (s, ≥ 0); return the new time."""
        if not dt_s >= 0.0:
            raise ClockError(f"dt_s = {dt_s!r}: a clock only moves forward (need dt_s >= 0)")
        self._t_s += float(dt_s)
        return self._t_s

    def advance_to(self, t_s: float) -> float:
        """Move forward to ``t_s`` (s, ≥ now); return the new time."""
        if not t_s >= self._t_s:
            raise ClockError(f"t_s = {t_s!r} is before now = {self._t_s!r}")
        self._t_s = float(t_s)
        return self._t_s


class PacedClock:
    """Simulated time paced to the wall clock: ``t = start + speed · (wall − wall0)``.

    Parameters
    ----------
    speed : float
        Simulated seconds per wall second (> 0); 1 is real time.
    start_t_s : float
        Simulated time at construction (s).
    wall : callable, optional
        Monotonic wall clock in seconds; defaults to :func:`time.monotonic`. Injected so
        that the pacing arithmetic can be tested without waiting.
    """

    def __init__(
        self,
        speed: float = 1.0,
        start_t_s: float = 0.0,
        wall: Callable[[], float] = time.monotonic,
    ) -> None:
        if not speed > 0.0:
            raise SimulatorParameterError(f"speed = {speed!r}: must be > 0")
        self.speed = float(speed)
        self._wall = wall
        self._wall0 = wall()
        self._start_t_s = float(start_t_s)

    def now(self) -> float:
        """Current simulated time (s)."""
        return self._start_t_s + self.speed * (self._wall() - self._wall0)

    def wall_delay_s(self, t_s: float) -> float:
        """Wall seconds until simulated time reaches ``t_s`` (0 if already past)."""
        return max(0.0, (t_s - self.now()) / self.speed)

    async def sleep_until(self, t_s: float) -> None:
        """Wait (asynchronously) until simulated time reaches ``t_s``."""
        delay = self.wall_delay_s(t_s)
        if delay > 0.0:
            await asyncio.sleep(delay)
