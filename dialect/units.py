"""Units and conventions: each fact of the wire and the world written once, for every package.

MAVLink and the project's own arithmetic share a handful of facts that used to be written by
hand wherever they were needed; they live here, at the bottom of the house, so that the dialect,
the estimator, the planner, the simulator and the GCS all read the same ones:

- **Degrees x 1e7.** ``*_INT`` fields (GLOBAL_POSITION_INT, MISSION_ITEM_INT, COMMAND_INT, ...)
  carry latitude and longitude as integer counts of 1e-7 degree. :func:`deg_to_e7` rounds to
  the nearest count (never truncates: truncation moves every fix towards the equator by up to
  1.1 cm), :func:`e7_to_deg` scales back.
- **Compass heading <-> ENU yaw.** The project thinks in local ENU: a heading is the angle from
  east, counter-clockwise (rad). MAVLink and people use the compass: from north, clockwise. The
  map is its own inverse, ``theta -> pi/2 - theta``; :func:`compass_rad` gives [0, 2*pi) (a
  compass reading), :func:`enu_from_compass` the project's wrapped (-pi, pi] (``dialect.angles``).
- **Gravity.** Standard gravity, ``scipy.constants.g`` (9.80665 m/s^2): MAVLink's milli-g
  accelerations and ArduPilot's ``*_G`` parameters are in it.
- **The radio's framing.** The fleet's radio runs at 9 600 baud, 8N1: a start bit, 8 data bits
  and a stop bit, 10 bits on the air per byte, so 960 bytes/s for everything on the channel.

The angle wrap itself stays in :mod:`dialect.angles` (the estimator keeps a compiled twin of it,
tested equal): this module re-exports it, so one import gives every convention.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.constants import g as _STANDARD_GRAVITY

from .angles import TAU, wrap_angle

#: Degrees in one count of a MAVLink ``*_INT`` latitude or longitude.
DEG_PER_E7 = 1e-7
#: Counts of a MAVLink ``*_INT`` latitude or longitude per degree.
E7_PER_DEG = 1e7

#: Standard gravity (m/s^2), from scipy.constants.
G_MPS2: float = float(_STANDARD_GRAVITY)

#: The fleet radio's rate (bits/s on the air).
BAUD = 9600
#: Under a link plan a boat beats (a HEARTBEAT in its own slot) this often for its radio's
#: RADIO_STATUS (s): the boat sends it (simulator.vehicle.radioflow), the GCS budgets it on a SiK
#: radio (gcs.core.radioplan).
RADIO_HEARTBEAT_S = 5.0
#: Bits on the air per byte with 8N1 framing: start bit, 8 data bits, stop bit.
BITS_PER_BYTE_8N1 = 10
#: The channel's capacity (bytes/s) at :data:`BAUD` with 8N1 framing: 960.
BYTES_PER_S = BAUD / BITS_PER_BYTE_8N1


def deg_to_e7(deg: float) -> int:
    """Degrees as the nearest integer count of 1e-7 degree (a MAVLink ``*_INT`` lat/lon)."""
    return int(round(deg * E7_PER_DEG))


def e7_to_deg(counts: int | float) -> float:
    """A MAVLink ``*_INT`` lat/lon (counts of 1e-7 degree) in degrees."""
    return counts * DEG_PER_E7


def bytes_per_s(baud: float, bits_per_byte: int = BITS_PER_BYTE_8N1) -> float:
    """A serial channel's capacity (bytes/s) at ``baud``, ``bits_per_byte`` on the air a byte."""
    return baud / bits_per_byte


def compass_rad(heading_enu_rad: float) -> float:
    """The compass reading of an ENU heading: from north, clockwise, in [0, 2*pi) (rad)."""
    return (math.pi / 2 - heading_enu_rad) % TAU


def compass_deg(heading_enu_rad: np.ndarray | float) -> np.ndarray | float:
    """The compass reading of ENU headings in degrees, [0, 360) (arrays element-wise)."""
    if np.ndim(heading_enu_rad) == 0:
        return (90.0 - math.degrees(heading_enu_rad)) % 360.0
    return np.mod(90.0 - np.degrees(heading_enu_rad), 360.0)


def compass_cdeg(heading_enu_rad: float) -> int:
    """The compass reading of an ENU heading in centidegrees, 0..35999 (MAVLink ``hdg``)."""
    return round(math.degrees(compass_rad(heading_enu_rad)) * 100) % 36000


def enu_from_compass(compass: float) -> float:
    """The ENU heading (rad, wrapped to (-pi, pi]) of a compass reading (rad from north, clockwise).

    The same map turns an ENU heading into a signed NED yaw (MAVLink ATTITUDE's ``yaw``).
    """
    return float(wrap_angle(math.pi / 2 - compass))


def enu_from_compass_deg(compass_deg_: float) -> float:
    """The ENU heading (rad, wrapped to (-pi, pi]) of a compass reading in degrees."""
    return enu_from_compass(math.radians(compass_deg_))


__all__ = [
    "BAUD",
    "BITS_PER_BYTE_8N1",
    "BYTES_PER_S",
    "DEG_PER_E7",
    "E7_PER_DEG",
    "G_MPS2",
    "RADIO_HEARTBEAT_S",
    "TAU",
    "bytes_per_s",
    "compass_cdeg",
    "compass_deg",
    "compass_rad",
    "deg_to_e7",
    "e7_to_deg",
    "enu_from_compass",
    "enu_from_compass_deg",
    "wrap_angle",
]
