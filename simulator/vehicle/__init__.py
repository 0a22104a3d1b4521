"""The MAVLink vehicle of the SITL boat (see :mod:`simulator.vehicle.core`)."""

from simulator.vehicle.core import (
    ARDUPILOT_INTERVALS_S,
    MISSION_PATH_ID,
    STANDARD_STREAMS,
    BoatState,
    MissionItem,
    Param,
    RoverMode,
    VehicleConfig,
    VehicleCore,
    VehicleGuidance,
)

__all__ = ["ARDUPILOT_INTERVALS_S", "BoatState", "MISSION_PATH_ID", "MissionItem", "Param", "RoverMode",
           "STANDARD_STREAMS", "VehicleConfig", "VehicleCore", "VehicleGuidance"]
