"""The MAVLink vehicle of the SITL boat: :class:`VehicleCore` and what its users import.

One boat's autopilot as a sans-IO core (bytes in, bytes out, on simulated time), cut into one
module per role: :mod:`~simulator.vehicle.core` composes the parts and is their public face,
:mod:`~simulator.vehicle.transmitter` queues and sends on the boat's turn,
:mod:`~simulator.vehicle.telemetry` builds what it reports, :mod:`~simulator.vehicle.helm` keeps
its mode and what it follows, :mod:`~simulator.vehicle.commands` answers commands and
parameters, :mod:`~simulator.vehicle.missions` serves the mission protocol and
:mod:`~simulator.vehicle.uplink` takes the oceano uplink; :mod:`~simulator.vehicle.config` and
:mod:`~simulator.vehicle.state` hold the settings and the shared vocabulary.
"""

from dialect.modes import RoverMode
from simulator.vehicle.commands import Param
from simulator.vehicle.config import VehicleConfig
from simulator.vehicle.core import VehicleCore
from simulator.vehicle.helm import VehicleGuidance
from simulator.vehicle.missions import MissionItem, MissionServer
from simulator.vehicle.state import MISSION_PATH_ID, BoatState
from simulator.vehicle.telemetry import ARDUPILOT_INTERVALS_S, STANDARD_STREAMS

__all__ = [
    "ARDUPILOT_INTERVALS_S",
    "MISSION_PATH_ID",
    "STANDARD_STREAMS",
    "BoatState",
    "MissionItem",
    "MissionServer",
    "Param",
    "RoverMode",
    "VehicleConfig",
    "VehicleCore",
    "VehicleGuidance",
]
