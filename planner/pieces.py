"""The exact shape of a planned path: its pieces and its turns, as plain records.

:class:`PathPieces` describes the curve piece by piece (lines, entry and exit clothoids, arcs)
so it can be evaluated at any arc length; :class:`TurnRecord` describes one corner. They are
what :mod:`planner.path` builds and what :mod:`planner.hermite` refits, so both import them
from here and neither imports the other's module for them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from planner.turns import clothoid_xy

PIECE_LINE, PIECE_ENTRY, PIECE_ARC, PIECE_EXIT = 0, 1, 2, 3


@dataclass(frozen=True)
class PathPieces:
    """Exact piecewise description of a path (P pieces of nonzero length, in path order).

    Kinds: line (0), entry clothoid from κ = 0 (1), circular arc (2), exit clothoid to
    κ = 0 (3). Curvature is linear in arc length on every piece:
    ``κ(s) = kappa0 + dkappa · (s - s0)``.

    Attributes
    ----------
    kind : ndarray of int, shape (P,)
    s0_m, length_m : ndarray, shape (P,)
        Start arc length and length of each piece, m.
    x0_m, y0_m, heading0_rad : ndarray, shape (P,)
        Start pose (used for lines, entry clothoids and arcs). Headings are unwrapped.
    x1_m, y1_m, heading1_rad : ndarray, shape (P,)
        End pose (used for lines and exit clothoids).
    kappa0_1pm, dkappa_1pm2 : ndarray, shape (P,)
        Signed curvature at the piece start and its rate, 1/m and 1/m².
    element_is_turn : ndarray of bool, shape (P,)
    element_index : ndarray of int, shape (P,)
        For a line the leg index; for a turn piece the index of the waypoint it turns at.
    waypoint_count : int
        Number of waypoints (to name legs).
    closed : bool
    """

    kind: np.ndarray
    s0_m: np.ndarray
    length_m: np.ndarray
    x0_m: np.ndarray
    y0_m: np.ndarray
    heading0_rad: np.ndarray
    x1_m: np.ndarray
    y1_m: np.ndarray
    heading1_rad: np.ndarray
    kappa0_1pm: np.ndarray
    dkappa_1pm2: np.ndarray
    element_is_turn: np.ndarray
    element_index: np.ndarray
    waypoint_count: int
    closed: bool

    @property
    def total_m(self) -> float:
        """Total arc length, m."""
        return float(self.s0_m[-1] + self.length_m[-1])

    def piece_index(self, s_m: np.ndarray) -> np.ndarray:
        """Index of the piece holding each arc length (clipped to the path), shape (K,)."""
        idx = np.searchsorted(self.s0_m, s_m, side="right") - 1
        return np.clip(idx, 0, len(self.s0_m) - 1)

    def evaluate(self, s_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Exact pose and curvature at arc lengths ``s_m``.

        Parameters
        ----------
        s_m : array_like, shape (K,)
            Arc lengths in ``[0, total_m]``, m.

        Returns
        -------
        x_m, y_m, heading_rad, curvature_1pm : ndarray, shape (K,)
            Position (ENU, m), unwrapped heading (rad, CCW from east), signed curvature (1/m,
            positive turning left).
        """
        s = np.clip(np.asarray(s_m, dtype=float), 0.0, self.total_m)
        idx = self.piece_index(s)
        u = np.clip(s - self.s0_m[idx], 0.0, self.length_m[idx])
        kind = self.kind[idx]
        x = np.empty_like(s)
        y = np.empty_like(s)
        th = np.empty_like(s)
        kap = self.kappa0_1pm[idx] + self.dkappa_1pm2[idx] * u

        m = kind == PIECE_LINE
        if m.any():
            i, f = idx[m], u[m] / self.length_m[idx[m]]
            x[m] = self.x0_m[i] + f * (self.x1_m[i] - self.x0_m[i])
            y[m] = self.y0_m[i] + f * (self.y1_m[i] - self.y0_m[i])
            th[m] = self.heading0_rad[i]
        m = kind == PIECE_ENTRY
        if m.any():
            i, w = idx[m], u[m]
            dk = self.dkappa_1pm2[i]
            sgn = np.sign(dk)
            lx, ly = clothoid_xy(w, np.abs(dk))
            ly = sgn * ly
            c, sn = np.cos(self.heading0_rad[i]), np.sin(self.heading0_rad[i])
            x[m] = self.x0_m[i] + c * lx - sn * ly
            y[m] = self.y0_m[i] + sn * lx + c * ly
            th[m] = self.heading0_rad[i] + 0.5 * dk * w * w
        m = kind == PIECE_ARC
        if m.any():
            i, w = idx[m], u[m]
            k = self.kappa0_1pm[i]
            t0 = self.heading0_rad[i]
            t = t0 + k * w
            x[m] = self.x0_m[i] + (np.sin(t) - np.sin(t0)) / k
            y[m] = self.y0_m[i] - (np.cos(t) - np.cos(t0)) / k
            th[m] = t
        m = kind == PIECE_EXIT
        if m.any():
            i = idx[m]
            w = self.length_m[i] - u[m]  # distance before the piece's end
            dk = self.dkappa_1pm2[i]
            sgn = -np.sign(dk)  # turn direction: κ falls towards 0
            lx, ly = clothoid_xy(w, np.abs(dk))
            ly = -sgn * ly
            c, sn = np.cos(self.heading1_rad[i]), np.sin(self.heading1_rad[i])
            x[m] = self.x1_m[i] - (c * lx - sn * ly)
            y[m] = self.y1_m[i] - (sn * lx + c * ly)
            th[m] = self.heading1_rad[i] - 0.5 * sgn * np.abs(dk) * w * w
        return x, y, th, kap

    def curvature_knots(self) -> tuple[np.ndarray, np.ndarray]:
        """Curvature profile as knots of a piecewise-linear function of arc length.

        Returns
        -------
        s_m, curvature_1pm : ndarray, shape (2P,)
            Start and end of every piece (so a jump would show as two knots at one ``s``).
        """
        s_end = self.s0_m + self.length_m
        k_end = self.kappa0_1pm + self.dkappa_1pm2 * self.length_m
        s = np.column_stack([self.s0_m, s_end]).ravel()
        k = np.column_stack([self.kappa0_1pm, k_end]).ravel()
        return s, k

    def describe_element(self, s_m: float) -> str:
        """Name the leg or turn at arc length ``s_m`` (e.g. ``"leg 2 (waypoint 2 → 3)"``)."""
        i = int(self.piece_index(np.array([s_m]))[0])
        n = self.waypoint_count
        k = int(self.element_index[i])
        if self.element_is_turn[i]:
            prev_leg = (k - 1) % n
            return f"turn at waypoint {k} (between leg {prev_leg} and leg {k})"
        nxt = (k + 1) % n if self.closed else k + 1
        return f"leg {k} (waypoint {k} → {nxt})"


@dataclass(frozen=True)
class TurnRecord:
    """One corner of the route.

    Attributes
    ----------
    waypoint_index : int
        Index of the waypoint (corner) in the waypoints as passed.
    deflection_rad : float
        Signed heading change, rad (positive = left / counter-clockwise).
    kind : str
        ``"none"`` (collinear, no turn), ``"clothoids"`` (two mirrored clothoids, Fig. 2) or
        ``"clothoid-arc-clothoid"`` (Fig. 3).
    speed_mps : float
        Speed the turn is designed for (and the speed reference over its span), m/s.
    speed_lowered : bool
        True if the legs were too short for the cruise-speed turn.
    kappa_max_1pm, sigma_1pm2 : float
        Curvature limit and sharpness at ``speed_mps``.
    kappa_peak_1pm : float
        Largest absolute curvature on the turn, 1/m.
    tangent_m : float
        Distance from the corner to the tangent points A and E, m.
    s_start_m, s_end_m : float
        Arc length of A and E along the path, m.
    key_points : dict[str, tuple[float, float]]
        The paper's key points in the local frame, m: A3, C3, E3 or A5, B5, C5, D5, E5.
    key_s_m : dict[str, float]
        Arc length of each key point, m.
    hermite_deviation_m : float or None
        With ``turn_model="hermite"``: largest distance between the Hermite fit and the
        exact curve at the samples of this turn, m.
    """

    waypoint_index: int
    deflection_rad: float
    kind: str
    speed_mps: float
    speed_lowered: bool
    kappa_max_1pm: float
    sigma_1pm2: float
    kappa_peak_1pm: float
    tangent_m: float
    s_start_m: float
    s_end_m: float
    key_points: dict[str, tuple[float, float]] = field(default_factory=dict)
    key_s_m: dict[str, float] = field(default_factory=dict)
    hermite_deviation_m: float | None = None
