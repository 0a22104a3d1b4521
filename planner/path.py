"""Plan a path through waypoints: straight legs joined by Euler-spiral turns, sampled evenly.

:func:`plan_path` is the planner's entry point for local (ENU, metres) waypoints. It finds
each corner's deflection, builds the exact turn (see :mod:`planner.turns`), lowers a turn's
speed when its legs are too short to hold the cruise-speed transition curves, and samples
sub-waypoints every ``spacing_m`` of arc length on turns and straights alike. The result,
:class:`PlannedPath`, holds numpy arrays of the sub-waypoints and the exact piecewise
description (:class:`PathPieces`) so the path can be evaluated anywhere.

Speed reference: cruise speed, except that a turn flown at a lowered speed ``v_i`` has
``v_i`` over its whole span and the reference ramps to and from it at the constant
longitudinal acceleration ``VehicleLimits.longitudinal_accel_mps2``
(``v(s) = √(v_i² + 2 a d)`` at distance ``d`` from the turn), so the boat decelerates before
the turn rather than in it. Everywhere else, including the start and end of the path unless a
slowed turn lies within its ramp of them, the reference is the cruise speed. When legs are
too short, the shortfall of each short leg is shared between its two turns in proportion
to how much tangent length each would need beyond its minimum-speed turn (a simple rule,
not the speed-optimal allocation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from dialect.angles import wrap_angle
from planner.errors import (
    PlannerDuplicateWaypointError,
    PlannerGeometryError,
    PlannerInputError,
    PlannerLegTooShortError,
)
from planner.limits import VehicleLimits
from planner.pieces import PIECE_ARC, PIECE_ENTRY, PIECE_EXIT, PIECE_LINE, PathPieces, TurnRecord
from planner.turns import max_speed_for_tangent, turn_shape

if TYPE_CHECKING:
    from planner.geodesy import GeoOrigin

DUPLICATE_TOLERANCE_M = 1e-6
COLLINEAR_TOLERANCE_RAD = 1e-9
REVERSAL_TOLERANCE_RAD = 1e-9
TURN_MODELS = ("exact", "hermite")


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=float)
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class PlannedPath:
    """Sub-waypoints of a planned path (all arrays shape (M,), read-only).

    Attributes
    ----------
    s_m : arc length from the start, m (steps of ``spacing_m``, the last one shorter).
    x_m, y_m : local ENU position, m.
    heading_rad : ENU yaw, CCW from east, wrapped to (-π, π].
    curvature_1pm : signed curvature, 1/m (positive = turning left).
    speed_mps : speed reference, m/s.
    lat_deg, lon_deg : WGS-84 position, degrees, or None until :meth:`with_geodetic`.
    waypoints_xy_m : ndarray, shape (N, 2), the waypoints planned through.
    closed : bool
        A closed loop starts and ends where the turn at waypoint 0 rejoins leg 0.
    spacing_m : float
    limits : VehicleLimits
    turn_model : str ("exact" or "hermite")
    turns : tuple of TurnRecord, one per corner (interior waypoints; all for a loop).
    notes : tuple of str, what the planner changed or noticed (e.g. lowered speeds).
    pieces : PathPieces, the exact curve.
    origin : GeoOrigin or None
    """

    s_m: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    heading_rad: np.ndarray
    curvature_1pm: np.ndarray
    speed_mps: np.ndarray
    waypoints_xy_m: np.ndarray
    closed: bool
    spacing_m: float
    limits: VehicleLimits
    turn_model: str
    turns: tuple[TurnRecord, ...]
    notes: tuple[str, ...]
    pieces: PathPieces
    lat_deg: np.ndarray | None = None
    lon_deg: np.ndarray | None = None
    origin: GeoOrigin | None = None

    @property
    def length_m(self) -> float:
        """Total arc length, m."""
        return float(self.s_m[-1])

    def __len__(self) -> int:
        return int(self.s_m.shape[0])

    def evaluate(self, s_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Exact ``x_m, y_m, heading_rad`` (wrapped), ``curvature_1pm`` at arc lengths ``s_m``."""
        x, y, th, k = self.pieces.evaluate(np.atleast_1d(s_m))
        return x, y, np.asarray(wrap_angle(th)), k

    def with_geodetic(self, origin: GeoOrigin) -> PlannedPath:
        """A copy with ``lat_deg``/``lon_deg`` filled in, the local frame ENU at ``origin``."""
        from planner.geodesy import to_geodetic

        lat, lon = to_geodetic(self.x_m, self.y_m, origin)
        return replace(self, lat_deg=_readonly(lat), lon_deg=_readonly(lon), origin=origin)

    def columns(self) -> dict[str, np.ndarray]:
        """The CSV columns ``s_m, x_m, y_m, heading_rad, curvature_1pm, speed_mps, lat_deg,
        lon_deg`` (lat/lon NaN without an origin)."""
        nan = np.full(len(self), np.nan)
        return {
            "s_m": self.s_m,
            "x_m": self.x_m,
            "y_m": self.y_m,
            "heading_rad": self.heading_rad,
            "curvature_1pm": self.curvature_1pm,
            "speed_mps": self.speed_mps,
            "lat_deg": nan if self.lat_deg is None else self.lat_deg,
            "lon_deg": nan if self.lon_deg is None else self.lon_deg,
        }


def _validate_waypoints(waypoints_xy_m: np.ndarray) -> np.ndarray:
    try:
        p = np.array(waypoints_xy_m, dtype=float)
    except (TypeError, ValueError) as exc:
        raise PlannerInputError(
            f"waypoints_xy_m must be an (N, 2) array of numbers: {exc}"
        ) from exc
    if p.ndim != 2 or p.shape[1] != 2:
        raise PlannerInputError(f"waypoints_xy_m must have shape (N, 2), got {p.shape}")
    if p.shape[0] < 2:
        raise PlannerInputError(f"waypoints_xy_m needs at least 2 waypoints, got {p.shape[0]}")
    bad = ~np.isfinite(p).all(axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise PlannerInputError(f"waypoint {i} = {p[i].tolist()} is not finite")
    return p


def _span_distance(s: np.ndarray, s_lo: float, s_hi: float) -> np.ndarray:
    distance: np.ndarray = np.maximum(np.maximum(s_lo - s, s - s_hi), 0.0)
    return distance


def _sample_grid(total_m: float, spacing_m: float) -> np.ndarray:
    n = int(math.floor(total_m / spacing_m + 1e-9))
    s = np.arange(n + 1, dtype=float) * spacing_m
    if s[-1] >= total_m - 1e-6:
        s[-1] = total_m
        if s.shape[0] == 1:
            s = np.array([0.0, total_m])
    else:
        s = np.append(s, total_m)
    return s


def plan_path(
    waypoints_xy_m: np.ndarray,
    limits: VehicleLimits | None = None,
    spacing_m: float = 1.0,
    closed: bool = False,
    turn_model: str = "exact",
) -> PlannedPath:
    """Plan straight legs and Euler-spiral turns through local waypoints and sample them.

    Parameters
    ----------
    waypoints_xy_m : array_like, shape (N, 2)
        Waypoints in the local ENU frame, m. Consecutive waypoints must differ. For a closed
        loop a last waypoint equal to the first is dropped.
    limits : VehicleLimits, optional
        Defaults to the simulated boat.
    spacing_m : float
        Arc length between sub-waypoints, m (> 0).
    closed : bool
        Return to the first waypoint and turn onto the first leg again.
    turn_model : {"exact", "hermite"}
        ``"exact"`` samples the clothoids and arcs in closed form. ``"hermite"`` replaces
        each turn by the paper's cubic Hermite fit through its key points (for comparison;
        it is not G2) and records its deviation from the exact curve.

    Returns
    -------
    PlannedPath

    Raises
    ------
    PlannerInputError
        Bad shape, non-finite values, bad spacing (subclass
        PlannerDuplicateWaypointError for coinciding consecutive waypoints).
    PlannerGeometryError
        A waypoint reverses the course exactly (180°: no tangent turn exists), or
        (PlannerLegTooShortError) a leg cannot hold its turns even at ``min_speed_mps``.
    """
    lim = VehicleLimits() if limits is None else limits
    if not isinstance(lim, VehicleLimits):
        raise PlannerInputError(f"limits must be a VehicleLimits, got {type(lim).__name__}")
    if (
        isinstance(spacing_m, bool)
        or not isinstance(spacing_m, (int, float))
        or not math.isfinite(spacing_m)
        or spacing_m <= 0
    ):
        raise PlannerInputError(f"spacing_m = {spacing_m!r} must be finite and > 0")
    if turn_model not in TURN_MODELS:
        raise PlannerInputError(f"turn_model = {turn_model!r} must be one of {TURN_MODELS}")
    p = _validate_waypoints(waypoints_xy_m)
    notes: list[str] = []
    if closed:
        if np.hypot(*(p[-1] - p[0])) < DUPLICATE_TOLERANCE_M and p.shape[0] > 2:
            p = p[:-1]
            notes.append("closed loop: last waypoint equals the first and was dropped")
        if p.shape[0] < 3:
            raise PlannerInputError(
                f"a closed loop needs at least 3 distinct waypoints, got {p.shape[0]}"
            )
    n = p.shape[0]
    nxt = np.roll(p, -1, axis=0) if closed else p[1:]
    d = nxt - p[: nxt.shape[0]]
    ell = np.hypot(d[:, 0], d[:, 1])
    n_legs = ell.shape[0]
    dup = ell < DUPLICATE_TOLERANCE_M
    if dup.any():
        j = int(np.argmax(dup))
        k = (j + 1) % n
        raise PlannerDuplicateWaypointError(
            f"waypoints {j} and {k} coincide (distance {ell[j]:.3g} m, must be >= "
            f"{DUPLICATE_TOLERANCE_M:g} m): leg {j} has no direction",
            j,
        )
    u = d / ell[:, None]
    theta_leg = np.arctan2(d[:, 1], d[:, 0])
    # eps[j] is the deflection at the end of leg j (no turn after the last leg of an open path).
    theta_next = np.roll(theta_leg, -1) if closed else np.append(theta_leg[1:], theta_leg[-1])
    eps = wrap_angle(theta_next - theta_leg)
    reversal = np.abs(np.abs(eps) - np.pi) < REVERSAL_TOLERANCE_RAD
    if reversal.any():
        j = int(np.argmax(reversal))
        k = (j + 1) % n
        raise PlannerGeometryError(
            f"waypoint {k} reverses the course exactly (deflection 180°, allowed < 180°): "
            "no turn can be tangent to both legs; add a waypoint beside it to make a U-turn"
        )
    has_turn = np.abs(eps) >= COLLINEAR_TOLERANCE_RAD
    for j in np.flatnonzero(~has_turn[: n_legs if closed else n_legs - 1]).tolist():
        notes.append(f"waypoint {(j + 1) % n} is collinear with its neighbours: no turn")
    eps = np.where(has_turn, eps, 0.0)
    abs_eps = np.abs(eps)
    a_lat, alpha = lim.lateral_accel_mps2, lim.yaw_accel_radps2
    cruise = lim.speed_mps

    def tangents(speed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t_end = np.where(has_turn, turn_shape(abs_eps, speed, a_lat, alpha).tangent_m, 0.0)
        t_start = np.roll(t_end, 1) if closed else np.concatenate([[0.0], t_end[:-1]])
        return t_start, t_end

    speed = np.full(n_legs, cruise)
    t_start, t_end = tangents(speed)
    short = t_start + t_end > ell + 1e-9
    if short.any():
        ts_min, te_min = tangents(np.full(n_legs, lim.min_speed_mps))
        impossible = ts_min + te_min > ell + 1e-9
        if impossible.any():
            j = int(np.argmax(impossible))
            k = (j + 1) % n
            least_m = float(ts_min[j] + te_min[j])
            raise PlannerLegTooShortError(
                f"leg {j} (waypoint {j} → {k}) is {ell[j]:.3f} m long but its turns need "
                f"{least_m:.3f} m even at min_speed_mps = {lim.min_speed_mps:g} m/s "
                f"(cruise needs {t_start[j] + t_end[j]:.3f} m)",
                j,
                float(ell[j]),
                least_m,
            )
        # Share what a short leg has beyond the minimum-speed demand in proportion to how
        # much each end would like to have in addition.
        slack = ell - ts_min - te_min
        want_s, want_e = t_start - ts_min, t_end - te_min
        frac_e = np.divide(
            want_e, want_s + want_e, out=np.full(n_legs, 0.5), where=(want_s + want_e) > 0
        )
        budget_end = np.where(short, te_min + slack * frac_e, np.inf)
        budget_start = np.where(short, ts_min + slack * (1.0 - frac_e), np.inf)
        next_start = np.roll(budget_start, -1) if closed else np.append(budget_start[1:], np.inf)
        budget = np.minimum(budget_end, next_start)
        need = has_turn & (budget < t_end)
        speed[need] = max_speed_for_tangent(
            abs_eps[need], budget[need], lim.min_speed_mps, cruise, a_lat, alpha
        )
    shape = turn_shape(abs_eps, speed, a_lat, alpha)
    t_end = np.where(has_turn, shape.tangent_m, 0.0)
    t_start = np.roll(t_end, 1) if closed else np.concatenate([[0.0], t_end[:-1]])
    straight = np.maximum(ell - t_start - t_end, 0.0)
    clo = np.where(has_turn, shape.clothoid_m, 0.0)
    arc = np.where(has_turn, shape.arc_m, 0.0)
    sgn = np.sign(eps)

    # Unwrapped heading of every leg, so headings stay continuous along the path.
    th_in = theta_leg[0] + np.concatenate([[0.0], np.cumsum(eps[:-1])])
    th_out = th_in + eps
    v_end = nxt[:n_legs]
    u_next = np.roll(u, -1, axis=0) if closed else np.vstack([u[1:], u[-1:]])
    line0 = p[:n_legs] + t_start[:, None] * u
    a_pt = v_end - t_end[:, None] * u
    e_pt = v_end + t_end[:, None] * u_next
    c_in, s_in = np.cos(th_in), np.sin(th_in)
    bxl, byl = shape.bx, sgn * shape.by
    b_pt = np.column_stack(
        [a_pt[:, 0] + c_in * bxl - s_in * byl, a_pt[:, 1] + s_in * bxl + c_in * byl]
    )
    th_b = th_in + sgn * 0.5 * shape.kappa_peak_1pm * shape.clothoid_m
    sig = sgn * shape.sigma_1pm2
    kpk = sgn * shape.kappa_peak_1pm
    if not closed:
        # The path ends exactly on the last waypoint.
        a_pt[-1] = p[-1]

    zeros = np.zeros(n_legs)
    # Block of four pieces per leg: the line, then the turn at its end.
    kind = np.tile([PIECE_LINE, PIECE_ENTRY, PIECE_ARC, PIECE_EXIT], n_legs)
    length = np.column_stack([straight, clo, arc, clo]).ravel()
    x0 = np.column_stack([line0[:, 0], a_pt[:, 0], b_pt[:, 0], zeros]).ravel()
    y0 = np.column_stack([line0[:, 1], a_pt[:, 1], b_pt[:, 1], zeros]).ravel()
    h0 = np.column_stack([th_in, th_in, th_b, zeros]).ravel()
    x1 = np.column_stack([a_pt[:, 0], zeros, zeros, e_pt[:, 0]]).ravel()
    y1 = np.column_stack([a_pt[:, 1], zeros, zeros, e_pt[:, 1]]).ravel()
    h1 = np.column_stack([th_in, zeros, zeros, th_out]).ravel()
    k0 = np.column_stack([zeros, zeros, kpk, kpk]).ravel()
    dk = np.column_stack([zeros, sig, zeros, -sig]).ravel()
    is_turn = np.tile([False, True, True, True], n_legs)
    legs = np.arange(n_legs)
    owner = np.column_stack([legs, (legs + 1) % n, (legs + 1) % n, (legs + 1) % n]).ravel()
    s_block = np.concatenate([[0.0], np.cumsum(length)[:-1]])
    # Pieces shorter than float resolution (a straight used up exactly) would only add noise.
    keep = length > 1e-9
    pieces = PathPieces(
        kind=kind[keep],
        s0_m=_readonly(s_block[keep]),
        length_m=_readonly(length[keep]),
        x0_m=_readonly(x0[keep]),
        y0_m=_readonly(y0[keep]),
        heading0_rad=_readonly(h0[keep]),
        x1_m=_readonly(x1[keep]),
        y1_m=_readonly(y1[keep]),
        heading1_rad=_readonly(h1[keep]),
        kappa0_1pm=_readonly(k0[keep]),
        dkappa_1pm2=_readonly(dk[keep]),
        element_is_turn=is_turn[keep],
        element_index=owner[keep],
        waypoint_count=n,
        closed=bool(closed),
    )
    total = pieces.total_m
    s = _sample_grid(total, float(spacing_m))
    x, y, th, kap = pieces.evaluate(s)
    start_pt = line0[0] if closed else p[0]
    x[0], y[0] = start_pt
    x[-1], y[-1] = start_pt if closed else p[-1]

    # Turn spans and key points (vectorised, then one record per corner).
    s_a = s_block.reshape(n_legs, 4)[:, 1]
    s_e = s_a + 2.0 * clo + arc
    key_s = np.column_stack([s_a, s_a + clo, s_a + clo + 0.5 * arc, s_a + clo + arc, s_e])
    kx, ky, _, _ = pieces.evaluate(key_s.ravel())
    kx, ky = kx.reshape(n_legs, 5), ky.reshape(n_legs, 5)
    kx[:, 0], ky[:, 0] = a_pt[:, 0], a_pt[:, 1]
    kx[:, 4], ky[:, 4] = e_pt[:, 0], e_pt[:, 1]

    corner_legs = legs if closed else legs[:-1]
    lowered = has_turn & (speed < cruise)
    speed_ref = np.full(s.shape, cruise)
    for j in np.flatnonzero(lowered).tolist():
        dist = _span_distance(s, s_a[j], s_e[j])
        if closed:
            dist = np.minimum(
                dist,
                np.minimum(
                    _span_distance(s + total, s_a[j], s_e[j]),
                    _span_distance(s - total, s_a[j], s_e[j]),
                ),
            )
        env = np.sqrt(speed[j] ** 2 + 2.0 * lim.longitudinal_accel_mps2 * dist)
        np.minimum(speed_ref, env, out=speed_ref)

    turns: list[TurnRecord] = []
    names3 = ("A3", None, "C3", None, "E3")
    names5 = ("A5", "B5", "C5", "D5", "E5")
    for j in corner_legs.tolist():
        k = (j + 1) % n
        if not has_turn[j]:
            turns.append(
                TurnRecord(
                    waypoint_index=k,
                    deflection_rad=0.0,
                    kind="none",
                    speed_mps=float(speed[j]),
                    speed_lowered=False,
                    kappa_max_1pm=float(shape.kappa_max_1pm[j]),
                    sigma_1pm2=float(shape.sigma_1pm2[j]),
                    kappa_peak_1pm=0.0,
                    tangent_m=0.0,
                    s_start_m=float(s_a[j]),
                    s_end_m=float(s_a[j]),
                    key_points={},
                    key_s_m={},
                )
            )
            continue
        names = names5 if shape.has_arc[j] else names3
        kp = {nm: (float(kx[j, i]), float(ky[j, i])) for i, nm in enumerate(names) if nm}
        ks = {nm: float(key_s[j, i]) for i, nm in enumerate(names) if nm}
        turns.append(
            TurnRecord(
                waypoint_index=k,
                deflection_rad=float(eps[j]),
                kind="clothoid-arc-clothoid" if shape.has_arc[j] else "clothoids",
                speed_mps=float(speed[j]),
                speed_lowered=bool(lowered[j]),
                kappa_max_1pm=float(shape.kappa_max_1pm[j]),
                sigma_1pm2=float(shape.sigma_1pm2[j]),
                kappa_peak_1pm=float(shape.kappa_peak_1pm[j]),
                tangent_m=float(t_end[j]),
                s_start_m=float(s_a[j]),
                s_end_m=float(s_e[j]),
                key_points=kp,
                key_s_m=ks,
            )
        )
        if lowered[j]:
            notes.append(
                f"turn at waypoint {k}: speed lowered from {cruise:g} to {speed[j]:.3f} m/s "
                f"because leg {j} ({ell[j]:.2f} m) and/or leg {(j + 1) % n_legs} "
                f"({ell[(j + 1) % n_legs]:.2f} m) cannot hold the cruise-speed turn"
            )

    if turn_model == "hermite":
        from planner.hermite import apply_hermite

        x, y, th, kap, turns = apply_hermite(s, x, y, th, kap, turns, pieces)

    return PlannedPath(
        s_m=_readonly(s),
        x_m=_readonly(x),
        y_m=_readonly(y),
        heading_rad=_readonly(np.asarray(wrap_angle(th))),
        curvature_1pm=_readonly(kap),
        speed_mps=_readonly(speed_ref),
        waypoints_xy_m=_readonly(p),
        closed=bool(closed),
        spacing_m=float(spacing_m),
        limits=lim,
        turn_model=turn_model,
        turns=tuple(turns),
        notes=tuple(notes),
        pieces=pieces,
    )
