"""How an ``oceano`` process says that it stops: one line on stderr, why, and the files it wrote.

Every long-running subcommand stops for one of three reasons, the first that comes: a signal
(``Ctrl-C`` is SIGINT, a service manager's stop is SIGTERM), the end of its ``--duration``, or its
own end (a mission done, a peer gone). :class:`StopReason` keeps the first; :func:`stop_words` words
it with the files written::

    oceano sim: stopped by SIGTERM after 42 simulated s; wrote truth.csv, summary.json

so a person (or a log) always learns that a process ended on purpose, and where its output is.
"""

from __future__ import annotations

import asyncio
import contextlib
import signal
from collections.abc import Callable, Iterable
from pathlib import Path

#: How each stop signal is named to a person.
SIGNAL_WORDS = {signal.SIGINT: "Ctrl-C (SIGINT)", signal.SIGTERM: "SIGTERM"}


class StopReason:
    """The first reason given for a stop (later ones are the same stop, and are dropped)."""

    def __init__(self) -> None:
        self.why: str | None = None

    def __call__(self, why: str) -> None:
        if self.why is None:
            self.why = why

    def signal(self, signum: int) -> None:
        """A stop signal arrived: ``by SIGTERM``."""
        self(f"by {SIGNAL_WORDS.get(signal.Signals(signum), signal.Signals(signum).name)}")

    def duration(self, duration_s: float, unit: str = "s") -> None:
        """The ``--duration`` ran out: ``at the end of --duration 60 s``."""
        self(f"at the end of --duration {duration_s:g} {unit}")

    def install(
        self,
        loop: asyncio.AbstractEventLoop,
        stop: Callable[[], None],
        duration_s: float | None = None,
    ) -> None:
        """SIGINT and SIGTERM (and ``duration_s`` wall seconds, if given) call ``stop`` once the
        reason is kept; where the loop takes no signal handlers (not the main thread), only the
        duration stops it."""

        def on_signal(signum: int) -> None:
            self.signal(signum)
            stop()

        def on_time() -> None:
            assert duration_s is not None
            self.duration(duration_s)
            stop()

        for sig in SIGNAL_WORDS:
            with contextlib.suppress(NotImplementedError, RuntimeError, ValueError):
                loop.add_signal_handler(sig, on_signal, sig)
        if duration_s is not None:
            loop.call_later(duration_s, on_time)


def wrote(paths: Iterable[str | Path | None]) -> list[str]:
    """The paths given that exist now, once each, in order."""
    out: list[str] = []
    for p in paths:
        if p is not None and str(p) not in out and Path(p).exists():
            out.append(str(p))
    return out


def stop_words(why: str | None, files: Iterable[str | Path | None] = (), after: str = "") -> str:
    """``stopped by SIGTERM after 42 simulated s; wrote a.csv, b.json``: ``why`` is a
    :class:`StopReason`'s (None: ``at its end``), ``after`` the run's length in words (left out
    when the reason is the ``--duration``, which says it), ``files`` those it may have written (the
    ones that exist are named)."""
    named = wrote(files)
    why = why or "at its end"
    return (
        f"stopped {why}"
        + (f" after {after}" if after and "--duration" not in why else "")
        + (f"; wrote {', '.join(named)}" if named else "")
    )
