"""Geofence: the water polygon a plan must stay inside.

The fence is a GeoJSON Polygon or MultiPolygon (or a Feature / FeatureCollection of them,
united) in WGS-84 ``[lon, lat]`` order, converted to the local ENU frame of the mission as
a shapely geometry. :func:`check_geofence` tests the sampled path (the polyline through the
sub-waypoints) and raises :class:`~planner.errors.GeofenceViolationError` naming the leg or
turn where the path first leaves the water and the position there.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from shapely.geometry import LineString, MultiPolygon, Polygon
from shapely.ops import unary_union

from planner.errors import GeofenceViolationError, MissionFileError
from planner.files import TRUSTED, FileAccess
from planner.geodesy import GeoOrigin, to_geodetic, to_local
from planner.path import PlannedPath

#: Slack on the fence so a path running exactly along the shore is not a violation, m.
FENCE_TOLERANCE_M = 1e-6


def _ring_local(coords: Any, origin: GeoOrigin, where: str) -> np.ndarray:
    try:
        arr = np.asarray(coords, dtype=float)
    except (TypeError, ValueError) as exc:
        raise MissionFileError(
            f"{where}: ring coordinates must be [lon, lat] numbers: {exc}"
        ) from exc
    if arr.ndim != 2 or arr.shape[1] < 2 or arr.shape[0] < 4:
        raise MissionFileError(
            f"{where}: a ring needs >= 4 [lon, lat] positions, got shape {arr.shape}"
        )
    x, y = to_local(arr[:, 1], arr[:, 0], origin)
    return np.column_stack([x, y])


def _polygon(rings: Any, origin: GeoOrigin, where: str) -> Polygon:
    if not isinstance(rings, list) or not rings:
        raise MissionFileError(f"{where}: Polygon coordinates must be a non-empty list of rings")
    shell = _ring_local(rings[0], origin, f"{where} ring 0")
    holes = [_ring_local(r, origin, f"{where} ring {i}") for i, r in enumerate(rings[1:], 1)]
    poly = Polygon(shell, holes)
    if not poly.is_valid:
        raise MissionFileError(f"{where}: polygon is not valid ({shapely.is_valid_reason(poly)})")
    return poly


def geofence_from_geojson(
    obj: Any, origin: GeoOrigin, source: str = "<geojson>"
) -> Polygon | MultiPolygon:
    """Water polygon in the local frame from a parsed GeoJSON object.

    Parameters
    ----------
    obj : dict
        GeoJSON Polygon, MultiPolygon, Feature or FeatureCollection.
    origin : GeoOrigin
        Origin of the local frame.
    source : str
        Name used in error messages (the file name).
    """
    if not isinstance(obj, dict) or "type" not in obj:
        raise MissionFileError(f"{source}: not a GeoJSON object (no 'type')")
    kind = obj["type"]
    if kind == "FeatureCollection":
        feats = obj.get("features")
        if not isinstance(feats, list) or not feats:
            raise MissionFileError(f"{source}: FeatureCollection has no 'features'")
        parts = [
            geofence_from_geojson(f, origin, f"{source} features[{i}]") for i, f in enumerate(feats)
        ]
        return unary_union(parts)
    if kind == "Feature":
        return geofence_from_geojson(obj.get("geometry"), origin, f"{source} geometry")
    coords = obj.get("coordinates")
    if kind == "Polygon":
        return _polygon(coords, origin, source)
    if kind == "MultiPolygon":
        if not isinstance(coords, list) or not coords:
            raise MissionFileError(f"{source}: MultiPolygon coordinates must be a non-empty list")
        return unary_union(
            [_polygon(c, origin, f"{source} polygon {i}") for i, c in enumerate(coords)]
        )
    raise MissionFileError(f"{source}: geofence type {kind!r} must be Polygon or MultiPolygon")


def load_geofence(
    path: str | Path, origin: GeoOrigin, files: FileAccess = TRUSTED
) -> Polygon | MultiPolygon:
    """Read a GeoJSON water polygon (through ``files``, :mod:`planner.files`) in the local frame
    at ``origin``."""
    f = files.read(path, "geofence")
    return geofence_from_text(f.text, origin, f.label)


def geofence_from_text(text: str, origin: GeoOrigin, source: str) -> Polygon | MultiPolygon:
    """A GeoJSON water polygon's text in the local frame at ``origin`` (errors name ``source``)."""
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as exc:
        raise MissionFileError(
            f"{source}: line {exc.lineno} column {exc.colno}: {exc.msg}"
        ) from exc
    return geofence_from_geojson(obj, origin, source)


def check_geofence(path: PlannedPath, fence: Polygon | MultiPolygon) -> None:
    """Raise if the sampled path leaves ``fence`` (local frame, m).

    Raises
    ------
    GeofenceViolationError
        Naming the leg or turn, the arc length and position (and lat/lon when the path has
        them) where the path first leaves the water.
    """
    xy = np.column_stack([path.x_m, path.y_m])
    line = LineString(xy)
    grown = fence.buffer(FENCE_TOLERANCE_M)
    if grown.covers(line):
        return
    outside = line.difference(grown)
    parts = getattr(outside, "geoms", [outside])
    chord = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(xy[:, 0]), np.diff(xy[:, 1])))])
    first = min(
        (line.project(shapely.Point(g.coords[0])) for g in parts if not g.is_empty), default=0.0
    )
    s = float(np.interp(first, chord, path.s_m))
    x, y, _, _ = path.evaluate(np.array([s]))
    x0, y0 = float(x[0]), float(y[0])
    element = path.pieces.describe_element(s)
    where = f"x = {x0:.1f} m, y = {y0:.1f} m"
    if path.origin is not None:
        lat, lon = to_geodetic(np.array([x0]), np.array([y0]), path.origin)
        where += f" (lat {lat[0]:.6f}°, lon {lon[0]:.6f}°)"
    verb = "starts outside" if s <= 0.0 else "leaves"
    raise GeofenceViolationError(
        f"path {verb} the geofence on {element} at s = {s:.1f} m, {where}", element, s, x0, y0
    )
