"""Exact Euler-spiral turn geometry, vectorised over many turns.

A turn of deflection ``ε`` is symmetric about its bisector. Its canonical frame puts the
entry tangent point ``A`` at the origin with heading 0 and turns left (a right turn is the
mirror image, ``y → -y``). If ``|ε| ≤ 2 ε_max`` it is two clothoids of sharpness ``σ`` that
meet at the apex ``C`` with curvature ``√(σ|ε|)`` (Fig. 2: key points A3, C3, E3); otherwise
a clothoid climbs to ``κ_max``, a circular arc of radius ``1/κ_max`` turns the remaining
``|ε| - 2 ε_max`` and a mirrored clothoid descends (Fig. 3: A5, B5, C5, D5, E5). The
clothoid is evaluated with ``scipy.special.fresnel`` (returns ``(S, C)`` with the
``π t²/2`` normalisation), so ``x(s) = √(π/σ) C(s√(σ/π))``, ``y(s) = √(π/σ) S(s√(σ/π))``.
``T`` is the tangent length: the distance from the waypoint (the corner) back along the
incoming leg to ``A``, and forward along the outgoing leg to ``E``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import fresnel

_SQRT_PI = float(np.sqrt(np.pi))


def clothoid_xy(length_m: np.ndarray, sigma_1pm2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Point at arc length ``length_m`` of a left clothoid from the origin, heading 0, κ = 0.

    Parameters
    ----------
    length_m : ndarray, shape (K,)
        Arc length along the clothoid, m (>= 0).
    sigma_1pm2 : ndarray, shape (K,) or scalar
        Sharpness dκ/ds, 1/m² (> 0).

    Returns
    -------
    x, y : ndarray, shape (K,)
        Position in the clothoid's frame, m. Heading there is ``σ s²/2``.
    """
    root = np.sqrt(sigma_1pm2)
    scale = _SQRT_PI / root
    s_f, c_f = fresnel(np.asarray(length_m) * root / _SQRT_PI)
    return scale * c_f, scale * s_f


@dataclass(frozen=True)
class TurnShape:
    """Canonical-frame geometry of K symmetric left turns (all arrays shape (K,)).

    Attributes
    ----------
    abs_eps_rad : absolute deflection ``|ε|``.
    speed_mps : speed the turn was designed for.
    kappa_max_1pm, sigma_1pm2 : curvature limit and sharpness at that speed.
    kappa_peak_1pm : largest curvature reached (``κ_max`` if there is an arc).
    clothoid_m : length of each of the two clothoids.
    arc_rad : heading change on the circular arc (0 for the two-clothoid case).
    arc_m : arc length of the circular arc.
    tangent_m : tangent length ``T`` (corner to ``A`` and corner to ``E``).
    has_arc : True for the five-key-point case.
    bx, by : end of the entry clothoid (B5, or C3 when there is no arc).
    cx, cy : middle of the turn (C3 / C5).
    """

    abs_eps_rad: np.ndarray
    speed_mps: np.ndarray
    kappa_max_1pm: np.ndarray
    sigma_1pm2: np.ndarray
    kappa_peak_1pm: np.ndarray
    clothoid_m: np.ndarray
    arc_rad: np.ndarray
    arc_m: np.ndarray
    tangent_m: np.ndarray
    has_arc: np.ndarray
    bx: np.ndarray
    by: np.ndarray
    cx: np.ndarray
    cy: np.ndarray

    @property
    def length_m(self) -> np.ndarray:
        """Arc length of the whole turn from A to E, m."""
        length: np.ndarray = 2.0 * self.clothoid_m + self.arc_m
        return length


def turn_shape(
    abs_eps_rad: np.ndarray,
    speed_mps: np.ndarray | float,
    lateral_accel_mps2: float,
    yaw_accel_radps2: float,
) -> TurnShape:
    """Geometry of symmetric turns of deflection ``|ε|`` flown at ``speed_mps``.

    Parameters
    ----------
    abs_eps_rad : ndarray, shape (K,)
        Absolute deflection, rad, in [0, π).
    speed_mps : ndarray, shape (K,) or scalar
        Design speed of each turn, m/s.
    lateral_accel_mps2, yaw_accel_radps2 : float
        ``a_max`` and ``α_max``.
    """
    eps = np.asarray(abs_eps_rad, dtype=float)
    v = np.broadcast_to(np.asarray(speed_mps, dtype=float), eps.shape)
    kmax = lateral_accel_mps2 / (v * v)
    sigma = yaw_accel_radps2 / (v * v)
    eps_max = kmax * kmax / (2.0 * sigma)
    has_arc = eps > 2.0 * eps_max
    clothoid = np.where(has_arc, kmax / sigma, np.sqrt(eps / sigma))
    theta_b = np.where(has_arc, eps_max, 0.5 * eps)
    kpeak = np.where(has_arc, kmax, sigma * clothoid)
    arc_rad = np.where(has_arc, eps - 2.0 * eps_max, 0.0)
    radius = 1.0 / kmax
    arc_m = np.where(has_arc, arc_rad * radius, 0.0)
    bx, by = clothoid_xy(clothoid, sigma)
    # Arc centre O5, then the arc's middle C5 at heading |ε|/2; without an arc C = B.
    ox = bx - radius * np.sin(theta_b)
    oy = by + radius * np.cos(theta_b)
    half = 0.5 * eps
    cx = np.where(has_arc, ox + radius * np.sin(half), bx)
    cy = np.where(has_arc, oy - radius * np.cos(half), by)
    # The bisector is the normal at C, so the corner lies where it meets y = 0.
    tangent = cx + cy * np.tan(half)
    return TurnShape(
        abs_eps_rad=eps,
        speed_mps=np.array(v),
        kappa_max_1pm=kmax,
        sigma_1pm2=sigma,
        kappa_peak_1pm=kpeak,
        clothoid_m=clothoid,
        arc_rad=arc_rad,
        arc_m=arc_m,
        tangent_m=tangent,
        has_arc=has_arc,
        bx=bx,
        by=by,
        cx=cx,
        cy=cy,
    )


def tangent_length_m(
    abs_eps_rad: np.ndarray,
    speed_mps: np.ndarray | float,
    lateral_accel_mps2: float,
    yaw_accel_radps2: float,
) -> np.ndarray:
    """Tangent length ``T`` of turns of deflection ``|ε|`` at ``speed_mps``, m, shape (K,)."""
    return turn_shape(abs_eps_rad, speed_mps, lateral_accel_mps2, yaw_accel_radps2).tangent_m


def max_speed_for_tangent(
    abs_eps_rad: np.ndarray,
    budget_m: np.ndarray,
    min_speed_mps: float,
    max_speed_mps: float,
    lateral_accel_mps2: float,
    yaw_accel_radps2: float,
    iterations: int = 48,
) -> np.ndarray:
    """Largest speed in ``[min, max]`` whose turn has ``T <= budget_m`` (bisection).

    The caller guarantees ``T(min_speed) <= budget``. ``T`` grows with speed (for the
    two-clothoid case every length scales with ``v``; the arc radius grows as ``v²``), and
    the bisection keeps its lower end feasible in any case, so the answer always fits.

    Returns
    -------
    ndarray, shape (K,)
        Speed, m/s.
    """
    lo = np.full(np.shape(abs_eps_rad), float(min_speed_mps))
    hi = np.full(np.shape(abs_eps_rad), float(max_speed_mps))
    ok_hi = tangent_length_m(abs_eps_rad, hi, lateral_accel_mps2, yaw_accel_radps2) <= budget_m
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        fits = tangent_length_m(abs_eps_rad, mid, lateral_accel_mps2, yaw_accel_radps2) <= budget_m
        lo = np.where(fits, mid, lo)
        hi = np.where(fits, hi, mid)
    return np.where(ok_hi, max_speed_mps, lo)
