"""ArduPilot Rover's flight modes: the ``custom_mode`` numbers every oceano boat reports.

Standard clients (QGroundControl, MAVProxy, MAVSDK) key their behaviour on a
``MAV_AUTOPILOT_ARDUPILOTMEGA`` surface boat's ``custom_mode``; the SITL boat, the GCS's state
payloads and its stock-boat driver all use these numbers and names, from here.
"""

from __future__ import annotations

import enum


class RoverMode(enum.IntEnum):
    """ArduPilot Rover's ``custom_mode`` numbers."""

    MANUAL = 0
    ACRO = 1
    STEERING = 3
    HOLD = 4
    LOITER = 5
    AUTO = 10
    RTL = 11
    SMART_RTL = 12
    GUIDED = 15


#: custom_mode -> name, e.g. 10 -> "AUTO".
MODE_NAMES: dict[int, str] = {int(m): m.name for m in RoverMode}


def mode_name(custom_mode: int | None) -> str | None:
    """The mode's name, its number as text when it is not a Rover mode, None when unknown."""
    if custom_mode is None:
        return None
    return MODE_NAMES.get(custom_mode, str(custom_mode))


__all__ = ["MODE_NAMES", "RoverMode", "mode_name"]
