"""What a person running the GCS is told: the service is up, a vessel found or lost, a mission done,
the fleet.

Two loggers: :data:`words` (``oceano.gcs.events``) is what the CLI shows without ``-v`` at INFO
(``-q`` silences it), :data:`log` (``oceano.gcs``) the rest, shown from WARNING. :class:`Narrator`
says the line that the service is up (where each link listens, Zenoh, MAVLink out, the mesh
role), each core :class:`~gcs.core.Notice` (a vessel found, lost or forgotten is news, said on
:data:`words`; the rest on :data:`log`), once that a mission finished, and every summary period
a line of the fleet since the last one (vessels heard and lost, samples/s, refusals, acks).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..config import GcsConfig
from ..core import GcsCore, Notice
from .stats import ServiceStats

log = logging.getLogger("oceano.gcs")
#: What a person running the GCS is told without ``-v``: the service is up, a vessel found, lost,
#: forgotten or done with its mission, and a periodic fleet summary (the CLI shows this logger at
#: INFO, the rest of ``oceano.gcs`` from WARNING; ``-q`` silences it).
words = logging.getLogger("oceano.gcs.events")

SUMMARY_PERIOD_S = 30.0  # GCS seconds between the fleet summaries
FINISHED_CHECK_S = 1.0  # GCS seconds between looks for missions that have finished
_LEVELS = {"info": logging.INFO, "warning": logging.WARNING, "error": logging.ERROR}


@dataclass(frozen=True)
class Tally:
    """The fleet's running totals at one moment (GCS s), for the periodic summary's differences."""

    t_s: float
    samples: int
    refused: int
    acked: int


class Narrator:
    """The words of one service over ``core``; ``mesh`` is its :class:`gcs.mesh.MeshShell` or
    None."""

    def __init__(
        self,
        core: GcsCore,
        config: GcsConfig,
        stats: ServiceStats,
        bus: Any,
        mesh: Any,
        clock: Callable[[], float],
        summary_period_s: float = SUMMARY_PERIOD_S,
    ) -> None:
        self.core = core
        self.config = config
        self.stats = stats
        self.bus = bus
        self.mesh = mesh
        self.summary_period_s = summary_period_s
        self._summary = Tally(clock(), 0, 0, 0)
        self._next_finished_check = 0.0
        self._finished_said: set[tuple[int, int]] = set()  # (vessel, path id) whose end was said

    def notice(self, a: Notice, news: set[int]) -> None:
        """A core notice: on :data:`words` when it is about a vessel in ``news`` (found, lost,
        forgotten)."""
        self.stats.notices += 1
        to = words if a.vid is not None and a.vid in news else log
        to.log(_LEVELS.get(a.level, logging.INFO), a.text)

    def restored(self) -> None:
        """The missions that had finished in the run that saw them end: not said again."""
        self._finished_said.update(self._finished_paths())

    def forget(self, vid: int) -> None:
        self._finished_said = {k for k in self._finished_said if k[0] != vid}

    def started(self, now_s: float) -> None:
        """Say that the service is up; the first summary counts from ``now_s``."""
        words.info("%s", self.describe_startup())
        self._summary = self.tally(now_s)

    def describe_startup(self) -> str:
        """The line that says the service is up: where each link listens, Zenoh, MAVLink out."""
        parts = []
        for i, lc in enumerate(self.config.links):
            kind = "stock MAVLink via MAVSDK" if lc.kind == "standard" else "oceano"
            net = f", network {lc.network}" if lc.network else ""
            parts.append(f"link{i} {lc.url} ({kind}{net})")
        z = self.config.zenoh
        if self.bus is None:
            parts.append("no Zenoh")
        elif z.connect:
            parts.append(f"Zenoh {z.mode} of {', '.join(z.connect)}, fleet {self.config.fleet}")
        else:
            parts.append(f"Zenoh {z.mode} on {', '.join(z.listen)}, fleet {self.config.fleet}")
        outs = [
            o.url + (f" (network {o.network})" if o.network else "")
            for o in self.config.mavlink_outs
        ]
        parts.append(f"MAVLink out {', '.join(outs)}" if outs else "no MAVLink out")
        if self.mesh is not None:
            r = self.mesh.role
            nets = ", ".join(map(str, sorted(r.networks)))
            parts.append(
                f"GCS {r.name!r} standing by for {r.standby_for!r} (network {nets}, listening only)"
                if r.standby
                else f"GCS {r.name!r} owning network {nets} (term {r.term})"
            )
        return "GCS up: " + "; ".join(parts)

    def _finished_paths(self) -> set[tuple[int, int]]:
        return {
            (v.vid, v.path.path_id)
            for v in self.core.vessels.values()
            if v.path is not None and v.path.finished
        }

    def say(self, now_s: float) -> None:
        """Say once that a mission finished, and the fleet summary every summary period."""
        if now_s >= self._next_finished_check:
            self._next_finished_check = now_s + FINISHED_CHECK_S
            finished = self._finished_paths()
            self._finished_said &= (
                finished  # the paths vessels hold now: bounded by the fleet, not the season
            )
            for key in sorted(finished - self._finished_said):
                self._finished_said.add(key)
                v = self.core.vessels[key[0]]
                total = v.path.total if v.path is not None else 0  # (finished: it holds a path)
                words.info(
                    "%s finished its mission (path %d, %d sub-waypoints)", v.name, key[1], total
                )
        if now_s - self._summary.t_s >= self.summary_period_s:
            tally = self.tally(now_s)
            words.info("%s", self.describe_summary(self._summary, tally))
            self._summary = tally

    def tally(self, now_s: float) -> Tally:
        acked = sum(
            v.path.counters()["windows_acked"]
            for v in self.core.vessels.values()
            if v.path is not None
        )
        return Tally(now_s, self.core.stats["samples"], sum(self.core.refused.values()), acked)

    def describe_summary(self, before: Tally, now: Tally) -> str:
        """One line of the fleet since ``before``: vessels heard and lost, samples/s, refusals,
        acks."""
        lost = sum(self.core.is_lost(vid) for vid in self.core.vessels)
        heard = len(self.core.vessels) - lost
        span_s = max(now.t_s - before.t_s, 1e-9)
        line = (
            f"fleet: {heard} vessel{'' if heard == 1 else 's'} heard, {lost} lost; "
            f"{(now.samples - before.samples) / span_s:.1f} samples/s, "
            f"{now.refused - before.refused} frames refused, "
            f"{max(now.acked - before.acked, 0)} uplink windows acked in the last {span_s:.0f} s"
        )
        faults = sum(self.stats.faults.values())
        if faults:
            line += f"; {faults} fault{'' if faults == 1 else 's'} so far (oceano command status)"
        return line


__all__ = ["SUMMARY_PERIOD_S", "Narrator", "Tally", "log", "words"]
