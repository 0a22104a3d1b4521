"""Missions: geodetic waypoints, an origin, limits and an optional geofence, read from files.

TOML mission format (all lengths in metres, angles in degrees)::

    name = "Limfjord survey"          # optional
    closed = false                    # optional: return to the first waypoint
    spacing_m = 1.0                   # optional: sub-waypoint spacing (default 1 m)
    geofence = "limfjord_water.geojson"   # optional, relative to this file

    [origin]                          # required: the local ENU frame's origin
    lat_deg = 57.0536
    lon_deg = 9.9180
    alt_m = 0.0                       # optional

    [limits]                          # optional: any VehicleLimits field
    speed_mps = 2.0
    lateral_accel_mps2 = 0.5
    yaw_accel_radps2 = 0.1
    min_speed_mps = 0.5
    longitudinal_accel_mps2 = 0.2

    [[waypoint]]                      # zero or more, in order
    lat_deg = 57.0530
    lon_deg = 9.9150                  # or: x_m = ..., y_m = ... (local ENU)

    [survey]                          # optional: lines appended after the waypoints
    line_spacing_m = 25.0
    angle_deg = 0.0                   # direction of the lines, CCW from east
    run_out_m = 0.0
    [[survey.vertex]]                 # >= 3, the polygon to cover (lat/lon or x/y)
    lat_deg = 57.0530
    lon_deg = 9.9150

A GeoJSON mission is a LineString (bare, in a Feature, or the first LineString Feature of
a FeatureCollection) of ``[lon, lat]`` positions. The Feature's ``properties`` may hold
``name``, ``closed``, ``spacing_m``, ``limits`` (a table as above), ``geofence`` and
``origin`` (``{"lat_deg": ..., "lon_deg": ..., "alt_m": ...}``); without an origin the
first position is the origin. Errors name the file and the key (or line, for syntax).

A mission is named by a path or a bundled name (``limfjord``), resolved and read by one
:class:`planner.files.FileAccess` (a file of that name first, then the bundled one): the trusted
reader of a command line by default, the GCS's folder-bound reader for an operator's name.
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
from shapely.geometry import MultiPolygon, Polygon

from planner.errors import FileRefusedError, MissionFileError, PlannerError
from planner.files import TRUSTED, FileAccess, OpenedFile, bundled_path
from planner.geodesy import GeoOrigin, to_local
from planner.limits import VehicleLimits
from planner.path import PlannedPath, plan_path

_LIMIT_FIELDS = tuple(f.name for f in fields(VehicleLimits))
#: Missions shipped in ``planner/data`` (name → file).
BUNDLED_MISSIONS = {"limfjord": "limfjord_mission.toml"}
#: One line per bundled mission, for the messages that list them.
BUNDLED_DESCRIPTIONS = {"limfjord": "the demo on Limfjorden at Aalborg"}


@dataclass(frozen=True)
class Mission:
    """A geodetic mission, ready to plan.

    Attributes
    ----------
    origin : GeoOrigin
        Origin of the local ENU frame.
    waypoints_xy_m : ndarray, shape (N, 2)
        Waypoints in the local frame, m.
    limits : VehicleLimits
    spacing_m : float
        Sub-waypoint spacing, m.
    closed : bool
    geofence : shapely Polygon or MultiPolygon in the local frame, or None
    name : str
    source : str or None
        File the mission came from.
    geofence_source : str or None
    """

    origin: GeoOrigin
    waypoints_xy_m: np.ndarray
    limits: VehicleLimits = VehicleLimits()
    spacing_m: float = 1.0
    closed: bool = False
    geofence: Polygon | MultiPolygon | None = None
    name: str = ""
    source: str | None = None
    geofence_source: str | None = None


def plan_mission(
    mission: Mission, turn_model: str = "exact", check_fence: bool = True
) -> PlannedPath:
    """Plan a mission: local path, lat/lon of every sub-waypoint, geofence check.

    Raises
    ------
    PlannerError
        Any planner error; GeofenceViolationError if the path leaves ``mission.geofence``.
    """
    path = plan_path(
        mission.waypoints_xy_m,
        limits=mission.limits,
        spacing_m=mission.spacing_m,
        closed=mission.closed,
        turn_model=turn_model,
    ).with_geodetic(mission.origin)
    if check_fence and mission.geofence is not None:
        from planner.geofence import check_geofence

        check_geofence(path, mission.geofence)
    return path


def bundled_missions_text() -> str:
    """The bundled missions as ``name (description)``, comma-separated, for error messages."""
    return ", ".join(
        f"{name} ({BUNDLED_DESCRIPTIONS.get(name, BUNDLED_MISSIONS[name])})"
        for name in sorted(BUNDLED_MISSIONS)
    )


def bundled_mission_path(name: str = "limfjord") -> Path:
    """File of a mission shipped with the package (``"limfjord"``: the demo at Aalborg)."""
    if name not in BUNDLED_MISSIONS:
        raise MissionFileError(
            f"no bundled mission {name!r}; bundled missions: {bundled_missions_text()}"
        )
    return bundled_path(BUNDLED_MISSIONS[name])


def resolve_mission(source: str | Path) -> Path:
    """The file a MISSION argument names: an existing file, else a bundled mission's name.

    Raises
    ------
    MissionFileError
        When ``source`` is neither, listing the bundled missions: a user who typed a place
        name (``aalborg``) learns what there is, not only that no such file exists.
    """
    try:
        return TRUSTED.locate(source, "mission", BUNDLED_MISSIONS)[0]
    except FileRefusedError:
        raise MissionFileError(
            f"{source}: no such mission file, and not a bundled mission; "
            f"bundled missions: {bundled_missions_text()}"
        ) from None


def load_mission(source: str | Path, files: FileAccess = TRUSTED) -> Mission:
    """Read a TOML (``.toml``) or GeoJSON (``.geojson``/``.json``) mission: a file or bundled name.

    ``files`` reads it and the geofence it names (:mod:`planner.files`): the trusted reader by
    default; a folder-bound one for an operator's name.

    Raises
    ------
    MissionFileError
        Naming the file (as ``files`` labels it) and the key or line that is wrong;
        :class:`planner.errors.FileRefusedError` when ``files`` does not read it.
    """
    f = files.read(source, "mission", BUNDLED_MISSIONS)
    where = f.label
    suffix = f.path.suffix.lower()
    if suffix == ".toml":
        try:
            doc = tomllib.loads(f.text)
        except tomllib.TOMLDecodeError as exc:
            raise MissionFileError(f"{where}: {exc}") from exc
        return _mission_from_toml(doc, f, files)
    if suffix in (".geojson", ".json"):
        try:
            doc = json.loads(f.text)
        except json.JSONDecodeError as exc:
            raise MissionFileError(
                f"{where}: line {exc.lineno} column {exc.colno}: {exc.msg}"
            ) from exc
        return _mission_from_geojson(doc, f, files)
    raise MissionFileError(
        f"{where}: unknown mission format {suffix!r}; use .toml, .geojson or .json"
    )


def _number(
    table: dict[str, Any], key: str, where: str, required: bool = True, default: float = 0.0
) -> float:
    if key not in table:
        if required:
            raise MissionFileError(f"{where}: missing key {key!r}")
        return default
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise MissionFileError(f"{where}.{key} = {value!r} must be a finite number")
    return float(value)


def _origin(table: Any, where: str) -> GeoOrigin:
    if not isinstance(table, dict):
        raise MissionFileError(f"{where}: must be a table with lat_deg, lon_deg (alt_m)")
    try:
        return GeoOrigin(
            _number(table, "lat_deg", where),
            _number(table, "lon_deg", where),
            _number(table, "alt_m", where, required=False),
        )
    except PlannerError as exc:
        if isinstance(exc, MissionFileError):
            raise
        raise MissionFileError(f"{where}: {exc}") from exc


def _limits(table: Any, where: str) -> VehicleLimits:
    if table is None:
        return VehicleLimits()
    if not isinstance(table, dict):
        raise MissionFileError(f"{where}: must be a table")
    unknown = sorted(set(table) - set(_LIMIT_FIELDS))
    if unknown:
        raise MissionFileError(f"{where}: unknown key(s) {unknown}; allowed: {list(_LIMIT_FIELDS)}")
    values = {k: _number(table, k, where) for k in table}
    try:
        return VehicleLimits(**values)
    except PlannerError as exc:
        raise MissionFileError(f"{where}: {exc}") from exc


def _points(items: Any, origin: GeoOrigin, where: str) -> np.ndarray:
    if not isinstance(items, list):
        raise MissionFileError(f"{where}: must be an array of tables")
    out = np.empty((len(items), 2))
    for i, item in enumerate(items):
        w = f"{where}[{i}]"
        if not isinstance(item, dict):
            raise MissionFileError(f"{w}: must be a table")
        if "lat_deg" in item or "lon_deg" in item:
            lat, lon = _number(item, "lat_deg", w), _number(item, "lon_deg", w)
            if not (-90 <= lat <= 90 and -180 <= lon <= 180):
                raise MissionFileError(f"{w}: lat_deg = {lat}, lon_deg = {lon} out of range")
            x, y = to_local(np.array([lat]), np.array([lon]), origin)
            out[i] = x[0], y[0]
        elif "x_m" in item or "y_m" in item:
            out[i] = _number(item, "x_m", w), _number(item, "y_m", w)
        else:
            raise MissionFileError(f"{w}: needs lat_deg/lon_deg or x_m/y_m")
    return out


def _common(doc: dict[str, Any], where: str) -> dict[str, Any]:
    spacing = _number(doc, "spacing_m", where, required=False, default=1.0)
    if spacing <= 0:
        raise MissionFileError(f"{where}.spacing_m = {spacing} must be > 0")
    closed = doc.get("closed", False)
    if not isinstance(closed, bool):
        raise MissionFileError(f"{where}.closed = {closed!r} must be true or false")
    name = doc.get("name", "")
    if not isinstance(name, str):
        raise MissionFileError(f"{where}.name = {name!r} must be a string")
    fence = doc.get("geofence")
    if fence is not None and not isinstance(fence, str):
        raise MissionFileError(f"{where}.geofence = {fence!r} must be a file name")
    return {"spacing_m": spacing, "closed": closed, "name": name, "geofence": fence}


def _finish(
    origin: GeoOrigin,
    waypoints: np.ndarray,
    limits: VehicleLimits,
    common: dict[str, Any],
    f: OpenedFile,
    files: FileAccess,
) -> Mission:
    fence, fence_source = None, None
    if common["geofence"] is not None:
        from planner.geofence import geofence_from_text

        g = files.read(
            common["geofence"], "geofence", base=f.path.parent
        )  # relative to the mission
        fence, fence_source = geofence_from_text(g.text, origin, g.label), str(g.path)
    return Mission(
        origin=origin,
        waypoints_xy_m=waypoints,
        limits=limits,
        spacing_m=common["spacing_m"],
        closed=common["closed"],
        geofence=fence,
        name=common["name"],
        source=str(f.path),
        geofence_source=fence_source,
    )


def _mission_from_toml(doc: dict[str, Any], f: OpenedFile, files: FileAccess) -> Mission:
    where = f.label
    known = {"name", "closed", "spacing_m", "geofence", "origin", "limits", "waypoint", "survey"}
    unknown = sorted(set(doc) - known)
    if unknown:
        raise MissionFileError(f"{where}: unknown key(s) {unknown}; allowed: {sorted(known)}")
    if "origin" not in doc:
        raise MissionFileError(f"{where}: missing table [origin] (lat_deg, lon_deg)")
    origin = _origin(doc["origin"], f"{where}: [origin]")
    limits = _limits(doc.get("limits"), f"{where}: [limits]")
    common = _common(doc, where)
    wps = _points(doc.get("waypoint", []), origin, f"{where}: waypoint")
    if "survey" in doc:
        wps = np.vstack([wps, _survey(doc["survey"], origin, f"{where}: [survey]")])
    if wps.shape[0] < 2:
        raise MissionFileError(
            f"{where}: needs at least 2 [[waypoint]] entries or a [survey], "
            f"got {wps.shape[0]} waypoint(s)"
        )
    return _finish(origin, wps, limits, common, f, files)


def _survey(table: Any, origin: GeoOrigin, where: str) -> np.ndarray:
    from planner.survey import survey_lines, survey_waypoints

    if not isinstance(table, dict):
        raise MissionFileError(f"{where}: must be a table")
    spacing = _number(table, "line_spacing_m", where)
    angle = math.radians(_number(table, "angle_deg", where, required=False))
    run_out = _number(table, "run_out_m", where, required=False)
    verts = _points(table.get("vertex", []), origin, f"{where} vertex")
    if verts.shape[0] < 3:
        raise MissionFileError(
            f"{where}: needs >= 3 [[survey.vertex]] entries, got {verts.shape[0]}"
        )
    try:
        return survey_waypoints(survey_lines(verts, spacing, angle), run_out)
    except PlannerError as exc:
        raise MissionFileError(f"{where}: {exc}") from exc


def _mission_from_geojson(doc: Any, f: OpenedFile, files: FileAccess) -> Mission:
    where = f.label
    props: dict[str, Any] = {}
    geom = doc
    if isinstance(doc, dict) and doc.get("type") == "FeatureCollection":
        feats = [
            f
            for f in doc.get("features", [])
            if isinstance(f, dict)
            and isinstance(f.get("geometry"), dict)
            and f["geometry"].get("type") == "LineString"
        ]
        if not feats:
            raise MissionFileError(f"{where}: FeatureCollection has no LineString feature")
        doc = feats[0]
    if isinstance(doc, dict) and doc.get("type") == "Feature":
        props = doc.get("properties") or {}
        geom = doc.get("geometry")
    if not isinstance(geom, dict) or geom.get("type") != "LineString":
        raise MissionFileError(f"{where}: geometry must be a LineString of [lon, lat] positions")
    if not isinstance(props, dict):
        raise MissionFileError(f"{where}: properties must be an object")
    try:
        coords = np.asarray(geom.get("coordinates"), dtype=float)
    except (TypeError, ValueError) as exc:
        raise MissionFileError(f"{where}: coordinates must be [lon, lat] numbers: {exc}") from exc
    if (
        coords.ndim != 2
        or coords.shape[1] < 2
        or coords.shape[0] < 2
        or not np.isfinite(coords).all()
    ):
        raise MissionFileError(
            f"{where}: coordinates must be >= 2 finite [lon, lat] positions, "
            f"got shape {coords.shape}"
        )
    if "origin" in props:
        origin = _origin(props["origin"], f"{where}: properties.origin")
    else:
        origin = _origin(
            {"lat_deg": float(coords[0, 1]), "lon_deg": float(coords[0, 0])},
            f"{where}: coordinates[0]",
        )
    limits = _limits(props.get("limits"), f"{where}: properties.limits")
    common = _common(props, f"{where}: properties")
    x, y = to_local(coords[:, 1], coords[:, 0], origin)
    return _finish(origin, np.column_stack([x, y]), limits, common, f, files)
