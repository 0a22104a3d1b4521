"""Oceano's path planner: straight legs joined by Euler-spiral (clothoid) turns, sampled
into sub-waypoints evenly spaced in arc length, plus survey patterns, geodetic missions and
geofence checks. Pure geometry: no MAVLink, no sockets.
"""

from dialect.angles import wrap_angle
from planner.errors import (
    GeofenceViolationError,
    MissionFileError,
    PlannerDuplicateWaypointError,
    PlannerError,
    PlannerGeometryError,
    PlannerInputError,
    PlannerLegTooShortError,
    SurveyRouteError,
)
from planner.geodesy import GeoOrigin, to_geodetic, to_local
from planner.geofence import check_geofence, load_geofence
from planner.limits import VehicleLimits
from planner.mission import Mission, bundled_mission_path, load_mission, plan_mission
from planner.path import PlannedPath, plan_path
from planner.pieces import PathPieces, TurnRecord
from planner.survey import survey_lines, survey_waypoints

__all__ = [
    "GeoOrigin",
    "GeofenceViolationError",
    "Mission",
    "MissionFileError",
    "PathPieces",
    "PlannedPath",
    "PlannerDuplicateWaypointError",
    "PlannerError",
    "PlannerGeometryError",
    "PlannerInputError",
    "PlannerLegTooShortError",
    "SurveyRouteError",
    "TurnRecord",
    "VehicleLimits",
    "bundled_mission_path",
    "check_geofence",
    "load_geofence",
    "load_mission",
    "plan_mission",
    "plan_path",
    "survey_lines",
    "survey_waypoints",
    "to_geodetic",
    "to_local",
    "wrap_angle",
]
