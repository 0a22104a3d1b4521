"""Vehicle limits and the turn geometry they imply.

A boat at speed ``v`` with lateral-acceleration limit ``a_max`` may fly curvature up to
``κ_max = a_max / v²``; with yaw-acceleration limit ``α_max`` its curvature may change by at
most ``σ = α_max / v²`` per metre of arc (the paper's eq. 2, since yaw acceleration is
``v² dκ/ds`` at constant speed). One clothoid that climbs from 0 to ``κ_max`` turns the
heading by ``ε_max = κ_max² / (2σ)`` (eq. 3). Defaults are the project's simulated ~2 m
survey boat.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from planner.errors import PlannerInputError


def _check_positive(name: str, value: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise PlannerInputError(f"{name} must be a number, got {value!r}")
    if not math.isfinite(value) or value <= 0.0:
        raise PlannerInputError(f"{name} = {value!r} must be finite and > 0")


@dataclass(frozen=True)
class VehicleLimits:
    """Kinematic limits of one boat.

    Attributes
    ----------
    speed_mps : float
        Cruise speed on straight legs, m/s.
    lateral_accel_mps2 : float
        Lateral (centripetal) acceleration limit ``a_max``, m/s².
    yaw_accel_radps2 : float
        Yaw acceleration limit ``α_max``, rad/s².
    min_speed_mps : float
        Lowest speed the planner may command in a turn whose legs are too short for the
        cruise-speed turn (the boat needs steerage way), m/s.
    longitudinal_accel_mps2 : float
        Acceleration/deceleration used to ramp the speed reference into and out of a
        slowed turn, m/s² (a planner assumption, not from the paper).
    """

    speed_mps: float = 2.0
    lateral_accel_mps2: float = 0.5
    yaw_accel_radps2: float = 0.1
    min_speed_mps: float = 0.5
    longitudinal_accel_mps2: float = 0.2

    def __post_init__(self) -> None:
        for f in fields(self):
            _check_positive(f.name, getattr(self, f.name))
        if self.min_speed_mps > self.speed_mps:
            raise PlannerInputError(
                f"min_speed_mps = {self.min_speed_mps!r} must be <= speed_mps = {self.speed_mps!r}"
            )

    def kappa_max_1pm(self, speed_mps: float | None = None) -> float:
        """Largest curvature ``a_max / v²`` at ``speed_mps`` (default: cruise), 1/m."""
        v = self.speed_mps if speed_mps is None else speed_mps
        return self.lateral_accel_mps2 / (v * v)

    def sharpness_1pm2(self, speed_mps: float | None = None) -> float:
        """Clothoid sharpness ``σ = α_max / v²`` (curvature change per metre of arc), 1/m²."""
        v = self.speed_mps if speed_mps is None else speed_mps
        return self.yaw_accel_radps2 / (v * v)

    def threshold_angle_rad(self, speed_mps: float | None = None) -> float:
        """Eq. (3): heading change ``κ_max² / (2σ)`` of one clothoid from 0 to ``κ_max``, rad.

        A turn whose deflection is at most twice this is two mirrored clothoids; a larger one
        has a circular arc of radius ``1/κ_max`` between them.
        """
        k = self.kappa_max_1pm(speed_mps)
        return k * k / (2.0 * self.sharpness_1pm2(speed_mps))

    def replace(self, **changes: float) -> VehicleLimits:
        """A copy with some fields changed (validated again)."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        unknown = set(changes) - set(values)
        if unknown:
            raise PlannerInputError(
                f"unknown VehicleLimits field(s) {sorted(unknown)}; allowed: {sorted(values)}"
            )
        values.update(changes)
        return VehicleLimits(**values)
