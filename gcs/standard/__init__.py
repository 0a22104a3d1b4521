"""Stock MAVLink boats (ArduPilot Rover, PX4) in the fleet: their telemetry and missions, sans-IO.

:mod:`~gcs.standard.samples` (standard telemetry → samples) and :mod:`~gcs.standard.mission` (a
planned path as windowed standard missions) turn what a boat that knows no oceano dialect reports
and flies into what the rest of the GCS handles; the core imports them. This face is those
sans-IO parts only: the thin MAVSDK shell around them, run as tasks in the service's loop, is
:mod:`gcs.standard.mavsdk` (asyncio and MAVSDK), imported by its own name by the service alone,
so that importing the core loads neither.
"""

from .errors import StandardError, StandardTimeout
from .mission import MissionWindow, StandardMission, decimate, mission_items
from .samples import SampleBuilder

__all__ = [
    "MissionWindow",
    "SampleBuilder",
    "StandardError",
    "StandardMission",
    "StandardTimeout",
    "decimate",
    "mission_items",
]
