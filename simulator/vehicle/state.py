"""What the vehicle believes about its boat, and the words its parts share about it.

:class:`BoatState` is the navigation estimate the owner hands in every control tick;
:class:`Whereabouts` adds what the autopilot keeps beside it (the GNSS receiver's last fix and
the home position); :class:`ReportedFrame` converts between the physics frame and the local
frame the boat reports in (the GCS may move its origin). :class:`Following` names what the
follower is following, and :data:`MISSION_PATH_ID` the path id of a mission planned on board.
These are the collaborators the transmitter, telemetry, helm, command and uplink parts are
given explicitly, so none of them reaches into another's attributes.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from dialect.modes import RoverMode
from planner import GeoOrigin, to_geodetic, to_local

#: Path id the boat uses for a standard mission it planned itself (never sent in PATH_ACK).
MISSION_PATH_ID = 65535

#: Rover modes in which the boat steers itself back home, and those with the thrust left to a pilot.
RETURN_MODES = (RoverMode.RTL, RoverMode.SMART_RTL)
MANUAL_MODES = (RoverMode.MANUAL, RoverMode.ACRO, RoverMode.STEERING)


class Following(enum.StrEnum):
    """What the follower holds: an oceano path (windows from the GCS), a planned mission, or a
    guided goto's path (DO_REPOSITION and the like, followed in GUIDED)."""

    PATH = "path"
    MISSION = "mission"
    GUIDED = "guided"


@dataclass(frozen=True)
class BoatState:
    """What the autopilot believes about its boat (its navigation estimate), local ENU.

    Attributes
    ----------
    t_s : float
    x_m, y_m : float
        Position in the physics frame (m).
    vx_mps, vy_mps : float
        Velocity over ground (m/s).
    heading_rad : float
        ENU yaw (rad).
    yaw_rate_radps : float
        CCW positive (rad/s).
    """

    t_s: float  # time of the estimate (s, simulated clock)
    x_m: float = 0.0
    y_m: float = 0.0
    vx_mps: float = 0.0
    vy_mps: float = 0.0
    heading_rad: float = 0.0
    yaw_rate_radps: float = 0.0

    @property
    def ground_speed_mps(self) -> float:
        return math.hypot(self.vx_mps, self.vy_mps)


@dataclass(frozen=True)
class GnssFix:
    """The GNSS receiver's own fix (physics frame), as GPS_RAW_INT reports it."""

    x_m: float
    y_m: float
    t_s: float


@dataclass
class Whereabouts:
    """The navigation estimate, the last GNSS fix (None before the first) and home (None until
    set)."""

    state: BoatState
    gnss: GnssFix | None = None
    home: tuple[float, float] | None = None  # lat, lon (deg)


class ReportedFrame:
    """The physics frame (ENU at ``world_origin``) and the frame the boat reports in.

    The reported frame starts as the physics frame; :meth:`set_origin` moves it. Nearby ENU
    frames differ by a translation to within a rotation of Δλ·sin φ (1e-4 rad for a
    kilometre), so the change is applied as the translation of its origin (:attr:`offset`:
    reported = physics − offset).
    """

    def __init__(self, world_origin: GeoOrigin) -> None:
        self.world_origin = world_origin
        self.origin = world_origin
        self.offset = np.zeros(2)
        self.from_gcs = False  # the GCS has set the origin (the boat stops reporting its own)

    def latlon(self, x: float, y: float) -> tuple[float, float]:
        """Physics-frame position → (lat, lon) in degrees."""
        lat, lon = to_geodetic(np.array([x]), np.array([y]), self.world_origin)
        return float(lat[0]), float(lon[0])

    def local(self, lat_deg, lon_deg) -> tuple[np.ndarray, np.ndarray]:
        """(lat, lon) in degrees → physics-frame (x, y) in metres."""
        return to_local(np.asarray(lat_deg, float), np.asarray(lon_deg, float), self.world_origin)

    def to_reported(self, x: float, y: float) -> tuple[float, float]:
        return x - self.offset[0], y - self.offset[1]

    def set_origin(self, origin: GeoOrigin, *, from_gcs: bool = False) -> None:
        """Make ``origin`` the frame of reported and received local coordinates."""
        ox, oy = self.local([origin.lat_deg], [origin.lon_deg])
        self.offset = np.array([float(ox[0]), float(oy[0])])
        self.origin = origin
        if from_gcs:
            self.from_gcs = True


__all__ = [
    "MANUAL_MODES",
    "MISSION_PATH_ID",
    "RETURN_MODES",
    "BoatState",
    "Following",
    "GnssFix",
    "ReportedFrame",
    "Whereabouts",
]
