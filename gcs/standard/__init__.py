"""Stock MAVLink boats (ArduPilot Rover, PX4) in the fleet, driven through MAVSDK.

The sans-IO parts, :mod:`~gcs.standard.samples` (standard telemetry → samples) and
:mod:`~gcs.standard.mission` (a planned path as windowed standard missions), turn what a boat
that knows no oceano dialect reports and flies into what the rest of the GCS handles;
:mod:`~gcs.standard.mavsdk` is the thin MAVSDK shell around them, run as tasks in the service's
loop.
"""

from .errors import StandardError, StandardTimeout
from .mavsdk import (
    MAVSDK_DEFAULT_TIMEOUT_S,
    StandardLink,
    StandardOp,
    StandardVessel,
    VesselIO,
    link_timeout_s,
    mavsdk_url,
    set_transfer_timeout,
    transfer_timeout_s,
)
from .mission import StandardMission, Upload, decimate, mission_items
from .samples import SampleBuilder

__all__ = [
    "MAVSDK_DEFAULT_TIMEOUT_S",
    "SampleBuilder",
    "StandardError",
    "StandardLink",
    "StandardMission",
    "StandardOp",
    "StandardTimeout",
    "StandardVessel",
    "Upload",
    "VesselIO",
    "decimate",
    "link_timeout_s",
    "mavsdk_url",
    "mission_items",
    "set_transfer_timeout",
    "transfer_timeout_s",
]
