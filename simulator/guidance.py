"""Guidance on the boat: follow the window of sub-waypoints it holds, or hold station.

The GCS sends a path as numbered sub-waypoints (arrays ``x_m``, ``y_m``, ``speed_mps`` and,
from the planner, ``heading_rad`` and ``curvature_1pm``) a window at a time;
:meth:`PathFollower.load_window` appends to or replaces the window and
:attr:`PathFollower.progress` reports which path and index the boat holds and has reached,
which is what the vehicle acknowledges over MAVLink.

Following is line-of-sight guidance with curvature feed-forward: the heading reference is
the path tangent at the boat's projection, turned towards the path by ``atan(−e/Δ)`` for a
cross-track error ``e`` and a lookahead ``Δ`` proportional to speed, minus the crab angle
(course over ground minus heading, low-pass filtered) so that current and leeway do not
leave a steady offset; the yaw-rate reference is ``v κ`` with the curvature taken a short
preview ahead, so that the heading loop is already turning when the turn begins.

A boat nearly at rest and pointing far from its heading reference turns on the spot first (a
pivot turn, as ArduPilot Rover's ``WP_PIVOT_ANGLE``), so that it does not set off across the
path while it turns.

The speed reference is capped so that the boat can stop at the last sub-waypoint it holds
(``v ≤ √(2 a d)`` at ``d`` metres from it, as ArduPilot Rover slows for its last waypoint with
``ATC_DECEL_MAX``): at the end of a path, and where the next window is late, it arrives slowly
and stops there instead of running past at cruise speed and looping back (seen as a 6 m swing
off the path in a survey demo whose windows were late after a reallocation). With windows on
time the held end is tens of metres ahead and the cap never binds.

Failsafe, as ArduPilot's ``FS_GCS_TIMEOUT``: once a GCS heartbeat has been heard, silence
for longer than ``gcs_timeout_s`` sets :attr:`Progress.failsafe`; the boat finishes the
sub-waypoints it holds and then holds station at the last one. When heartbeats return the
failsafe clears, and a newly loaded window is followed again. Holding station lets the
boat drift inside ``hold_radius_m`` with thrust off and re-approaches the hold point when
it drifts out; a boat that has just passed the last sub-waypoint it holds drifts from there
(a commanded hold approaches its point first).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from dialect.angles import wrap_angle
from simulator.errors import SimulatorParameterError, WindowError


class Mode(enum.IntEnum):
    """What the guidance is doing."""

    IDLE = 0
    FOLLOW = 1
    HOLD = 2


@dataclass(frozen=True)
class GuidanceParams:
    """Tuning of the path follower and of station keeping.

    Attributes
    ----------
    lookahead_min_m : float
        Smallest line-of-sight lookahead Δ (m).
    lookahead_time_s : float
        Δ = max(lookahead_min_m, lookahead_time_s · v).
    preview_s : float
        How far ahead (in time at the current speed) the curvature feed-forward looks.
    crab_tau_s : float
        Time constant of the crab-angle low-pass filter (s).
    integral_gain_1ps, integral_limit_m, integral_band_m : float
        Integral line of sight: the error steered on is ``e + k_i ∫e dt``; ``k_i ∫e``
        is clamped to ±``integral_limit_m`` and integrates only while ``|e|`` is under
        ``integral_band_m`` (no wind-up while joining the path).
    gcs_timeout_s : float
        Silence after which the GCS counts as lost (s).
    hold_radius_m : float
        Drift allowed around the hold point before re-approaching (m).
    hold_arrive_m : float
        Distance at which a re-approach ends and the boat drifts again (m).
    hold_speed_mps : float
        Top speed of a re-approach (m/s).
    stop_decel_mps2 : float
        Deceleration the speed reference allows for stopping at the last held sub-waypoint
        (m/s²); the cap is ``max(√(2 a d), stop_creep_mps)`` at ``d`` metres from it.
    stop_creep_mps : float
        Speed the cap leaves near the end, so that the boat reaches it (m/s).
    pivot_angle_rad, pivot_done_rad, pivot_speed_mps : float
        Pivot turn, as ArduPilot Rover's ``WP_PIVOT_ANGLE``: a boat slower over ground than
        ``pivot_speed_mps`` whose heading is more than ``pivot_angle_rad`` off its heading
        reference turns on the spot (speed reference 0) until it is within
        ``pivot_done_rad``. A boat that sets off pointing elsewhere (resuming after a hold
        that turned it towards home, say) sails metres off the path while it turns at speed.
    """

    lookahead_min_m: float = 3.0
    lookahead_time_s: float = 2.5
    preview_s: float = 0.8
    crab_tau_s: float = 4.0
    integral_gain_1ps: float = 0.15
    integral_limit_m: float = 3.0
    integral_band_m: float = 2.0
    gcs_timeout_s: float = 5.0
    hold_radius_m: float = 3.0
    hold_arrive_m: float = 0.8
    hold_speed_mps: float = 0.8
    stop_decel_mps2: float = 0.25
    stop_creep_mps: float = 0.3
    pivot_angle_rad: float = float(np.radians(60.0))
    pivot_done_rad: float = float(np.radians(10.0))
    pivot_speed_mps: float = 0.5

    def __post_init__(self) -> None:
        for name in (
            "lookahead_min_m",
            "crab_tau_s",
            "gcs_timeout_s",
            "hold_radius_m",
            "hold_arrive_m",
            "hold_speed_mps",
            "stop_decel_mps2",
            "stop_creep_mps",
            "pivot_done_rad",
            "pivot_speed_mps",
        ):
            if not getattr(self, name) > 0:
                raise SimulatorParameterError(
                    f"GuidanceParams.{name} = {getattr(self, name)!r}: must be > 0"
                )
        if not self.pivot_done_rad < self.pivot_angle_rad:
            raise SimulatorParameterError(
                f"GuidanceParams.pivot_done_rad = {self.pivot_done_rad!r}: must be < "
                f"pivot_angle_rad = {self.pivot_angle_rad!r}"
            )
        if not self.hold_arrive_m < self.hold_radius_m:
            raise SimulatorParameterError(
                f"GuidanceParams.hold_arrive_m = {self.hold_arrive_m!r}: must be < "
                f"hold_radius_m = {self.hold_radius_m!r}"
            )


@dataclass(frozen=True)
class Progress:
    """Which path the boat holds and how far along it is.

    Attributes
    ----------
    path_id : int or None
        Id of the held path (None before the first window).
    first_index, last_index : int
        Indices of the first and last sub-waypoints still held (−1 if none).
    current_index : int
        Index of the sub-waypoint the boat is heading for (−1 if none); equals
        ``last_index`` on the final leg.
    finished : bool
        The last held sub-waypoint has been passed.
    mode : Mode
    failsafe : bool
        GCS heartbeats have been missing for longer than the timeout.
    """

    path_id: int | None
    first_index: int
    last_index: int
    current_index: int
    finished: bool
    mode: Mode
    failsafe: bool


@dataclass(frozen=True)
class GuidanceOutput:
    """References for the inner loop and what the guidance measured.

    ``cross_track_m`` is positive when the boat is left of the path (NaN when not following).
    """

    speed_mps: float
    heading_rad: float
    yaw_rate_radps: float
    cross_track_m: float
    mode: Mode


def path_geometry(x_m: np.ndarray, y_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Arc length, unwrapped vertex heading and vertex curvature of a polyline.

    Parameters
    ----------
    x_m, y_m : ndarray, shape (n,)
        Vertices (n ≥ 2, no two consecutive equal).

    Returns
    -------
    s_m, heading_rad, curvature_1pm : ndarray, shape (n,)
        Heading at a vertex bisects its two segments; curvature is the heading change over
        the mean of the two segment lengths (0 at the ends).
    """
    dx, dy = np.diff(x_m), np.diff(y_m)
    seg_len = np.hypot(dx, dy)
    seg_head = np.unwrap(np.arctan2(dy, dx))
    s = np.concatenate([[0.0], np.cumsum(seg_len)])
    head = np.empty(len(x_m))
    head[0], head[-1] = seg_head[0], seg_head[-1]
    head[1:-1] = 0.5 * (seg_head[:-1] + seg_head[1:])
    kappa = np.zeros(len(x_m))
    kappa[1:-1] = np.diff(seg_head) / (0.5 * (seg_len[:-1] + seg_len[1:]))
    return s, head, kappa


class PathFollower:
    """Guidance of one boat over the sub-waypoint window it holds.

    Parameters
    ----------
    params : GuidanceParams
    """

    def __init__(self, params: GuidanceParams | None = None) -> None:
        self.params = GuidanceParams() if params is None else params
        self.mode = Mode.IDLE
        self.path_id: int | None = None
        self._first = 0
        self._x = np.zeros(0)
        self._y = np.zeros(0)
        self._speed = np.zeros(0)
        self._head_in: np.ndarray | None = None
        self._kappa_in: np.ndarray | None = None
        self._seg = 0  # local index of the segment start
        self._finished = False
        self._last_hb_s: float | None = None
        self._failsafe = False
        self._crab = 0.0
        self._e_int = 0.0
        self._t_prev: float | None = None
        self._hold_xy = np.zeros(2)
        self._hold_heading = 0.0
        self._hold_approach = False
        self._commanded_hold = False
        self._pivoting = False

    # -- window -------------------------------------------------------------------------
    def load_window(
        self,
        path_id: int,
        first_index: int,
        x_m: np.ndarray,
        y_m: np.ndarray,
        speed_mps: np.ndarray | float,
        heading_rad: np.ndarray | None = None,
        curvature_1pm: np.ndarray | None = None,
    ) -> Progress:
        """Append sub-waypoints to the held path, or replace it.

        A different ``path_id`` replaces the window and the boat starts at its first
        sub-waypoint. The same ``path_id`` keeps held sub-waypoints before ``first_index``
        and replaces those from it on; ``first_index`` may not leave a gap after the last
        held index. Sub-waypoints the boat has already passed are dropped, except the start
        of the current leg.

        Parameters
        ----------
        path_id : int
        first_index : int
            Index (in the whole path) of ``x_m[0]``.
        x_m, y_m : ndarray, shape (n,)
            Local ENU position (m).
        speed_mps : ndarray, shape (n,), or float
        heading_rad, curvature_1pm : ndarray, shape (n,), optional
            Path tangent (ENU, rad) and signed curvature (1/m, left positive); computed from
            the polyline when absent (both or neither must be given).

        Returns
        -------
        Progress
        """
        x = np.asarray(x_m, dtype=float).ravel()
        y = np.asarray(y_m, dtype=float).ravel()
        n = x.size
        sp = np.broadcast_to(np.asarray(speed_mps, dtype=float), (n,)).copy() if n else np.zeros(0)
        if y.size != n or n == 0:
            raise WindowError(f"x_m has {n} entries and y_m {y.size}: need the same number, >= 1")
        if (heading_rad is None) != (curvature_1pm is None):
            raise WindowError("heading_rad and curvature_1pm: give both or neither")
        hd = None if heading_rad is None else np.asarray(heading_rad, float).ravel()
        kp = None if curvature_1pm is None else np.asarray(curvature_1pm, float).ravel()
        for name, arr in (("heading_rad", hd), ("curvature_1pm", kp)):
            if arr is not None and arr.size != n:
                raise WindowError(f"{name} has {arr.size} entries: need {n} like x_m")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y)) and np.all(np.isfinite(sp))):
            raise WindowError("x_m, y_m, speed_mps: all entries must be finite")
        if np.any(sp < 0):
            raise WindowError(f"speed_mps min = {sp.min()!r}: must be >= 0")
        if first_index < 0:
            raise WindowError(f"first_index = {first_index!r}: must be >= 0")
        last = self._first + self._x.size - 1
        if path_id == self.path_id and self._x.size and first_index > last + 1:
            raise WindowError(
                f"first_index = {first_index}: path {path_id} holds indices "
                f"{self._first}..{last}, so the next window must start at <= {last + 1}"
            )
        # Build the new window aside and commit it only once it is known to be valid: a window
        # refused half-way must leave the held path exactly as it was.
        seg, e_int, first = self._seg, self._e_int, self._first
        if path_id != self.path_id or self._x.size == 0 or first_index <= self._first:
            # A new path, or a resend from before everything held: start over at its
            # first sub-waypoint; the follower skips legs already passed on its own.
            keep = 0
            seg, e_int, first = 0, 0.0, int(first_index)
            old = (np.zeros(0),) * 3 + (None, None)
        else:
            n_before = first_index - self._first
            # Drop what the boat has passed, keeping the start of its current leg.
            drop = min(self._seg, n_before)
            keep = n_before - drop
            seg -= drop
            first += drop
            sl = slice(drop, n_before)
            old = (
                self._x[sl],
                self._y[sl],
                self._speed[sl],
                None if self._head_in is None else self._head_in[sl],
                None if self._kappa_in is None else self._kappa_in[sl],
            )
        new_x = np.concatenate([old[0], x])
        new_y = np.concatenate([old[1], y])
        if new_x.size >= 2:
            step = np.hypot(np.diff(new_x), np.diff(new_y))
            if np.any(step <= 1e-9):
                raise WindowError("x_m, y_m: consecutive sub-waypoints must differ")
        self.path_id = int(path_id)
        self._seg, self._e_int, self._first = seg, e_int, first
        self._x, self._y = new_x, new_y
        self._speed = np.concatenate([old[2], sp])
        if hd is not None and (keep == 0 or old[3] is not None):
            self._head_in = hd if keep == 0 else np.concatenate([old[3], hd])
            self._kappa_in = kp if keep == 0 else np.concatenate([old[4], kp])
        else:
            self._head_in = self._kappa_in = None
        self._seg = min(self._seg, max(self._x.size - 2, 0))
        self._update_geometry()
        self._finished = False
        if not self._commanded_hold:
            self.mode = Mode.FOLLOW
        return self.progress

    def _update_geometry(self) -> None:
        if self._x.size >= 2:
            s, head, kappa = path_geometry(self._x, self._y)
            if self._head_in is not None:
                head = np.unwrap(self._head_in)
                kappa = self._kappa_in
            self._s, self._head, self._kappa = s, head, kappa
        else:
            self._s = np.zeros(1)
            self._head = np.zeros(1)
            self._kappa = np.zeros(1)

    # -- GCS link and commands ----------------------------------------------------------
    def gcs_heartbeat(self, t_s: float) -> None:
        """Record a heartbeat from the GCS at ``t_s``; clears the failsafe."""
        self._last_hb_s = float(t_s)
        if self._failsafe:
            self._failsafe = False
            if not self._finished and self._x.size and not self._commanded_hold:
                self.mode = Mode.FOLLOW

    def hold(self, x_m: float, y_m: float, heading_rad: float = 0.0) -> None:
        """Hold station at ``(x_m, y_m)`` until :meth:`resume` (a GCS command)."""
        self._commanded_hold = True
        self._enter_hold(np.array([x_m, y_m], float), heading_rad)

    def resume(self) -> None:
        """End a commanded hold; follow the held window if any of it is left."""
        self._commanded_hold = False
        if self._x.size and not self._finished:
            self.mode = Mode.FOLLOW

    def _enter_hold(self, xy: np.ndarray, heading_rad: float, approach: bool = True) -> None:
        """Hold station at ``xy``; ``approach``: sail to it first (else drift until the boat is
        ``hold_radius_m`` from it)."""
        self.mode = Mode.HOLD
        self._hold_xy = np.asarray(xy, float).copy()
        self._hold_heading = float(heading_rad)
        self._hold_approach = approach

    @property
    def failsafe(self) -> bool:
        """GCS heartbeats missing for longer than ``gcs_timeout_s``."""
        return self._failsafe

    @property
    def hold_point(self) -> np.ndarray:
        """Where the boat holds station (m), shape (2,); meaningful in ``Mode.HOLD``."""
        return self._hold_xy.copy()

    @property
    def progress(self) -> Progress:
        """Held path and index reached (see :class:`Progress`)."""
        n = self._x.size
        if n == 0:
            return Progress(self.path_id, -1, -1, -1, self._finished, self.mode, self._failsafe)
        last = self._first + n - 1
        current = last if self._finished else min(self._first + self._seg + 1, last)
        return Progress(
            self.path_id, self._first, last, current, self._finished, self.mode, self._failsafe
        )

    # -- the guidance law ---------------------------------------------------------------
    def update(
        self,
        t_s: float,
        position_m: np.ndarray,
        velocity_mps: np.ndarray,
        heading_rad: float,
    ) -> GuidanceOutput:
        """References for the inner loop from the boat's navigation estimate.

        Parameters
        ----------
        t_s : float
        position_m : ndarray, shape (2,)
            Estimated east, north (m).
        velocity_mps : ndarray, shape (2,)
            Estimated velocity over ground (m/s).
        heading_rad : float
            Estimated heading (ENU, rad).
        """
        p = self.params
        dt = 0.0 if self._t_prev is None else max(t_s - self._t_prev, 0.0)
        self._t_prev = t_s
        if self._last_hb_s is not None and t_s - self._last_hb_s > p.gcs_timeout_s:
            self._failsafe = True
        pos = np.asarray(position_m, dtype=float)
        vel = np.asarray(velocity_mps, dtype=float)
        ground_speed = float(np.hypot(vel[0], vel[1]))
        if ground_speed > 0.3:
            crab = wrap_angle(np.arctan2(vel[1], vel[0]) - heading_rad)
            a = dt / (p.crab_tau_s + dt)
            self._crab += a * (crab - self._crab)
        if self.mode is Mode.FOLLOW and self._x.size == 1:
            self._finished = True
            self._enter_hold(np.array([self._x[0], self._y[0]]), heading_rad)
        if self.mode is Mode.FOLLOW:
            out = self._follow(pos, vel, heading_rad, dt)
            if out is not None:
                return out
        if self.mode is Mode.HOLD:
            return self._station(pos, heading_rad)
        return GuidanceOutput(0.0, float(heading_rad), 0.0, np.nan, self.mode)

    def _follow(
        self,
        pos: np.ndarray,
        vel: np.ndarray,
        heading: float,
        dt: float,
    ) -> GuidanceOutput | None:
        p = self.params
        x, y = self._x, self._y
        last_seg = x.size - 2
        while True:
            k = self._seg
            d = np.array([x[k + 1] - x[k], y[k + 1] - y[k]])
            r = pos - np.array([x[k], y[k]])
            L2 = float(d @ d)
            tau = float(r @ d) / L2
            if tau > 1.0 and k < last_seg:
                self._seg += 1
                continue
            break
        if tau >= 1.0:
            self._finished = True
            # Just past the last held sub-waypoint: drift there. Approaching a point a metre
            # behind would turn the boat round on the spot, and a window that comes a moment
            # later would find it pointing back along its path.
            self._enter_hold(np.array([x[-1], y[-1]]), float(self._head[-1]), approach=False)
            return None
        L = np.sqrt(L2)
        e = float(d[0] * r[1] - d[1] * r[0]) / L
        s_here = self._s[k] + max(tau, 0.0) * L
        speed_ref = float(np.interp(s_here, self._s, self._speed))
        to_end = max(float(self._s[-1]) - s_here, 0.0)
        speed_ref = min(
            speed_ref, max(float(np.sqrt(2.0 * p.stop_decel_mps2 * to_end)), p.stop_creep_mps)
        )
        chi = float(np.interp(s_here, self._s, self._head))
        v_along = max(float(vel @ d) / L, 0.0)
        delta = max(p.lookahead_min_m, p.lookahead_time_s * max(v_along, speed_ref))
        kappa = float(np.interp(s_here + p.preview_s * v_along, self._s, self._kappa))
        if abs(e) < p.integral_band_m and p.integral_gain_1ps > 0:
            # A yaw moment (wind) leaves a steady heading error under a pure state
            # feedback; the integral of the cross-track error removes its offset.
            lim = p.integral_limit_m / p.integral_gain_1ps
            self._e_int = float(np.clip(self._e_int + e * dt, -lim, lim))
        e_eff = e + p.integral_gain_1ps * self._e_int
        heading_ref = wrap_angle(chi + np.arctan2(-e_eff, delta) - self._crab)
        off = abs(float(wrap_angle(heading_ref - heading)))
        if self._pivoting:
            self._pivoting = off > p.pivot_done_rad
        else:
            self._pivoting = (
                off > p.pivot_angle_rad and float(np.hypot(vel[0], vel[1])) < p.pivot_speed_mps
            )
        if self._pivoting:
            return GuidanceOutput(0.0, heading_ref, 0.0, e, Mode.FOLLOW)
        return GuidanceOutput(speed_ref, heading_ref, v_along * kappa, e, Mode.FOLLOW)

    def _station(self, pos: np.ndarray, heading: float) -> GuidanceOutput:
        p = self.params
        off = self._hold_xy - pos
        dist = float(np.hypot(off[0], off[1]))
        if self._hold_approach and dist < p.hold_arrive_m:
            self._hold_approach = False
            self._hold_heading = float(heading)
        elif not self._hold_approach and dist > p.hold_radius_m:
            self._hold_approach = True
        if not self._hold_approach:
            return GuidanceOutput(0.0, self._hold_heading, 0.0, np.nan, Mode.HOLD)
        bearing = float(np.arctan2(off[1], off[0]))
        err = wrap_angle(bearing - heading)
        speed = min(p.hold_speed_mps, 0.4 * dist) * max(np.cos(err), 0.0) ** 2
        return GuidanceOutput(speed, bearing, 0.0, np.nan, Mode.HOLD)
