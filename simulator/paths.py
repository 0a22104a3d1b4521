"""Reference paths for testing the guidance, and the cross-track error metric.

The guidance's own tests and benchmark follow paths built here, independent of the planner:
straight legs joined by circular arcs of a given radius (≥ 8 m for the default boat),
sampled evenly in arc length. They use the same plain arrays as planner output
(``x_m``, ``y_m``, ``speed_mps``, ``heading_rad``, ``curvature_1pm``), so the follower
cannot tell them apart. The arcs have a curvature step at each end, which is harder to
follow than the planner's Euler spirals, so a pass here is a conservative check; the
planner's own paths are followed in the vehicle and Limfjord tests.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simulator.errors import SimulatorParameterError, SimulatorShapeError


@dataclass(frozen=True, eq=False)
class ReferencePath:
    """Sub-waypoints of a path, shape (n,) each (local ENU, SI units)."""

    x_m: np.ndarray
    y_m: np.ndarray
    speed_mps: np.ndarray
    heading_rad: np.ndarray
    curvature_1pm: np.ndarray

    def __len__(self) -> int:
        return int(self.x_m.size)

    def window(self, first: int, count: int) -> dict[str, np.ndarray | int]:
        """Keyword arguments of ``PathFollower.load_window`` for sub-waypoints
        first..first+count−1."""
        sl = slice(first, first + count)
        return {
            "first_index": first,
            "x_m": self.x_m[sl],
            "y_m": self.y_m[sl],
            "speed_mps": self.speed_mps[sl],
            "heading_rad": self.heading_rad[sl],
            "curvature_1pm": self.curvature_1pm[sl],
        }


def filleted_path(
    waypoints_m: np.ndarray,
    radius_m: float = 10.0,
    spacing_m: float = 1.0,
    speed_mps: float = 2.0,
) -> ReferencePath:
    """Straight legs between ``waypoints_m`` with each corner rounded by an arc.

    Parameters
    ----------
    waypoints_m : ndarray, shape (K, 2)
        Corners (east, north), K ≥ 2.
    radius_m : float
        Arc radius (m) of every corner.
    spacing_m : float
        Arc-length spacing of the sub-waypoints (m).
    speed_mps : float
        Speed at every sub-waypoint except the last, which is 0.

    Raises
    ------
    SimulatorParameterError
        When two corners are too close for their arcs.
    """
    w = np.asarray(waypoints_m, dtype=float)
    if w.ndim != 2 or w.shape[1] != 2 or w.shape[0] < 2:
        raise SimulatorShapeError(f"waypoints_m has shape {w.shape}: need (K >= 2, 2)")
    d = np.diff(w, axis=0)
    leg = np.hypot(d[:, 0], d[:, 1])
    head = np.arctan2(d[:, 1], d[:, 0])
    turn = np.angle(np.exp(1j * np.diff(head)))  # signed corner angles, shape (K-2,)
    tangent = radius_m * np.tan(np.abs(turn) / 2.0)
    t_in = np.concatenate([[0.0], tangent])
    t_out = np.concatenate([tangent, [0.0]])
    straight = leg - t_in - t_out
    if np.any(straight < -1e-9):
        i = int(np.argmin(straight))
        raise SimulatorParameterError(
            f"waypoints_m[{i}]..[{i + 1}] is {leg[i]:.2f} m long: the arcs of radius "
            f"{radius_m} m at its ends need {t_in[i] + t_out[i]:.2f} m"
        )
    # Pieces as (length, start point, start heading, curvature).
    pieces = []
    for i in range(len(leg)):
        start = w[i] + t_in[i] * np.array([np.cos(head[i]), np.sin(head[i])])
        pieces.append((max(straight[i], 0.0), start, head[i], 0.0))
        if i < len(turn):
            arc_start = w[i + 1] - tangent[i] * np.array([np.cos(head[i]), np.sin(head[i])])
            kappa = np.sign(turn[i]) / radius_m
            pieces.append((abs(turn[i]) * radius_m, arc_start, head[i], kappa))
    lengths = np.array([p[0] for p in pieces])
    bounds = np.concatenate([[0.0], np.cumsum(lengths)])
    total = bounds[-1]
    n = int(np.floor(total / spacing_m + 1e-9)) + 1
    s = np.arange(n) * spacing_m
    if total - s[-1] > 1e-6:
        s = np.append(s, total)
    idx = np.clip(np.searchsorted(bounds, s, side="right") - 1, 0, len(pieces) - 1)
    x = np.empty_like(s)
    y = np.empty_like(s)
    h = np.empty_like(s)
    k = np.empty_like(s)
    for j, (_length, start, h0, kappa) in enumerate(pieces):
        m = idx == j
        u = s[m] - bounds[j]
        if kappa == 0.0:
            x[m] = start[0] + u * np.cos(h0)
            y[m] = start[1] + u * np.sin(h0)
            h[m] = h0
        else:
            hh = h0 + kappa * u
            x[m] = start[0] + (np.sin(hh) - np.sin(h0)) / kappa
            y[m] = start[1] - (np.cos(hh) - np.cos(h0)) / kappa
            h[m] = hh
        k[m] = kappa
    speed = np.full_like(s, float(speed_mps))
    speed[-1] = 0.0
    return ReferencePath(x, y, speed, np.angle(np.exp(1j * h)), k)


def demo_survey_path(
    speed_mps: float = 2.0, spacing_m: float = 1.0, radius_m: float = 8.0
) -> ReferencePath:
    """A survey-like test path: a transit leg, a lawnmower of three lines, a return.

    About 1 km long, with corners of 45° to 90°, left and right, all
    rounded with ``radius_m``.
    """
    corners = np.array(
        [
            [0.0, 0.0],
            [80.0, 0.0],
            [140.0, 60.0],
            [140.0, 180.0],
            [165.0, 180.0],
            [165.0, 60.0],
            [190.0, 60.0],
            [190.0, 180.0],
            [120.0, 220.0],
            [20.0, 120.0],
        ]
    )
    return filleted_path(corners, radius_m=radius_m, spacing_m=spacing_m, speed_mps=speed_mps)


def cross_track_error(
    x_m: np.ndarray,
    y_m: np.ndarray,
    path_x_m: np.ndarray,
    path_y_m: np.ndarray,
    chunk: int = 512,
) -> np.ndarray:
    """Distance from each point to the nearest segment of a polyline (m).

    Parameters
    ----------
    x_m, y_m : ndarray, shape (M,)
        Points, e.g. the true track.
    path_x_m, path_y_m : ndarray, shape (n,)
        The path's vertices.

    Returns
    -------
    ndarray, shape (M,)
    """
    px, py = np.asarray(x_m, float), np.asarray(y_m, float)
    ax, ay = np.asarray(path_x_m, float)[:-1], np.asarray(path_y_m, float)[:-1]
    dx, dy = np.diff(path_x_m), np.diff(path_y_m)
    L2 = np.maximum(dx * dx + dy * dy, 1e-18)
    out = np.empty(px.size)
    for i in range(0, px.size, chunk):
        qx, qy = px[i : i + chunk, None] - ax, py[i : i + chunk, None] - ay
        t = np.clip((qx * dx + qy * dy) / L2, 0.0, 1.0)
        out[i : i + chunk] = np.sqrt(np.min((qx - t * dx) ** 2 + (qy - t * dy) ** 2, axis=1))
    return out
