"""Under-keel safety: a survey boat heading into water shallower than its ``min_depth_m`` is held.

Two signs of shallow water, both from the boats' own soundings:

- **under the boat**: the nadir depth of a depth report (``DepthReport.nadir_m``, the sounder's
  centre beam, measured at most a few seconds before the frame) shallower than the vessel's
  ``min_depth_m``;
- **ahead of it**: a cell of the survey's live grid on the vessel's remaining path, within
  :data:`LOOKAHEAD_S` of sailing (and at least :data:`LOOKAHEAD_MIN_M`), whose depth is
  shallower than ``min_depth_m`` (its shallowest sounding, ``min_m``, so one honest shoal
  sounding is enough; a cell flagged as a flier is not believed).

Either holds the vessel (the core's own ``hold`` verb, as an operator would) and raises an
alert (a warning :class:`~gcs.core.Notice` naming the depth, where, and the limit) once per
approach: the boat stays held until the operator resumes it; the watch then looks again only
once the vessel has moved :data:`REARM_M` from where it was held, so a resume is not answered
by a hold at once. Nothing here does I/O: the desk feeds it reports, the vessel's path and its
position, and carries out the actions it returns.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from dialect.soundings import cell_of

#: How far ahead along its path a vessel's water is checked: this many seconds of sailing, s.
LOOKAHEAD_S = 20.0
#: ... and never less than this, m.
LOOKAHEAD_MIN_M = 30.0
#: A held vessel is checked again once it is this far from where it was held, m.
REARM_M = 15.0


@dataclass
class KeelAlert:
    """Why a vessel was held: ``what`` is ``nadir`` or ``ahead``; depth (m) and where (local
    ENU, m)."""

    vid: int
    what: str
    depth_m: float
    xy_m: tuple[float, float]
    min_depth_m: float

    def text(self, name: str) -> str:
        where = "under the boat" if self.what == "nadir" else "on its path ahead"
        return (
            f"{name}: held: {self.depth_m:.2f} m of water {where} at x {self.xy_m[0]:.0f} m, "
            f"y {self.xy_m[1]:.0f} m, shallower than its min_depth_m {self.min_depth_m:.2f} m "
            "(resume it when the way is safe)"
        )


@dataclass
class KeelWatch:
    """The watch over the vessels that have a ``min_depth_m`` (vessel id → m)."""

    min_depth_m: dict[int, float] = field(default_factory=dict)
    held_at: dict[int, tuple[float, float]] = field(default_factory=dict)
    alerts: list[KeelAlert] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=lambda: {"nadir": 0, "ahead": 0})

    def limit(self, vid: int) -> float | None:
        return self.min_depth_m.get(vid)

    def _armed(self, vid: int, xy: tuple[float, float] | None) -> bool:
        at = self.held_at.get(vid)
        if at is None:
            return True
        if xy is not None and math.hypot(xy[0] - at[0], xy[1] - at[1]) >= REARM_M:
            del self.held_at[vid]
            return True
        return False

    def nadir(self, vid: int, nadir_m: float, xy: tuple[float, float] | None) -> KeelAlert | None:
        """A depth report's nadir depth under vessel ``vid`` at ``xy`` (its fused position)."""
        limit = self.limit(vid)
        if limit is None or not math.isfinite(nadir_m) or nadir_m >= limit:
            return None
        if xy is None or not self._armed(vid, xy):
            return None  # (before its first fused position the boat is not under way on a survey)
        return self._hold(KeelAlert(vid, "nadir", nadir_m, xy, limit))

    def ahead(
        self,
        vid: int,
        xy: tuple[float, float],
        speed_mps: float,
        path_xy_m: np.ndarray,
        depth_at,
        cell_m: float,
    ) -> KeelAlert | None:
        """The grid's water along ``path_xy_m`` (the vessel's remaining sub-waypoints, (M, 2)
        local ENU m, from where it heads now) within the lookahead of ``xy``; ``depth_at(i, j)``
        gives arrays of each cell's shallowest believed depth (NaN: no data)."""
        limit = self.limit(vid)
        if limit is None or len(path_xy_m) == 0 or not self._armed(vid, xy):
            return None
        reach = max(LOOKAHEAD_MIN_M, LOOKAHEAD_S * max(speed_mps, 0.0))
        pts = np.vstack([np.asarray(xy, float)[None, :], np.asarray(path_xy_m, float)[:, :2]])
        seg = np.hypot(*np.diff(pts, axis=0).T)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        # Sample the path every half cell up to the reach.
        along = np.arange(0.0, min(reach, float(s[-1])) + 1e-9, cell_m / 2)
        if along.size == 0:
            return None
        x = np.interp(along, s, pts[:, 0])
        y = np.interp(along, s, pts[:, 1])
        i, j = np.floor(x / cell_m).astype(np.int64), np.floor(y / cell_m).astype(np.int64)
        d = np.asarray(depth_at(i, j), float)
        shallow = np.flatnonzero(np.isfinite(d) & (d < limit))
        if shallow.size == 0:
            return None
        k = int(shallow[0])
        ci, cj = cell_of(float(x[k]), float(y[k]), cell_m)
        centre = ((ci + 0.5) * cell_m, (cj + 0.5) * cell_m)
        alert = self._hold(KeelAlert(vid, "ahead", float(d[k]), centre, limit))
        self.held_at[vid] = (float(xy[0]), float(xy[1]))
        return alert

    def _hold(self, alert: KeelAlert) -> KeelAlert:
        self.counts[alert.what] += 1
        self.held_at[alert.vid] = alert.xy_m
        self.alerts = [*self.alerts[-49:], alert]
        return alert


__all__ = ["LOOKAHEAD_MIN_M", "LOOKAHEAD_S", "REARM_M", "KeelAlert", "KeelWatch"]
