"""Write a planned path as CSV or GeoJSON.

CSV columns, in order: ``s_m, x_m, y_m, heading_rad, curvature_1pm, speed_mps, lat_deg,
lon_deg`` (lat/lon empty as ``nan`` for a path without an origin). GeoJSON: a
FeatureCollection with the path as a LineString (``[lon, lat]``), one Point per waypoint
and one MultiPoint of key points per turn.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from planner.errors import PlannerInputError
from planner.geodesy import to_geodetic
from planner.path import PlannedPath

CSV_COLUMNS = (
    "s_m",
    "x_m",
    "y_m",
    "heading_rad",
    "curvature_1pm",
    "speed_mps",
    "lat_deg",
    "lon_deg",
)
_CSV_FORMATS = ("%.4f", "%.4f", "%.4f", "%.6f", "%.7f", "%.4f", "%.9f", "%.9f")


def write_csv(path: PlannedPath, file: str | Path) -> None:
    """Write the sub-waypoints to ``file`` as CSV with a header line."""
    cols = path.columns()
    table = np.column_stack([cols[c] for c in CSV_COLUMNS])
    np.savetxt(
        file,
        table,
        delimiter=",",
        header=",".join(CSV_COLUMNS),
        comments="",
        fmt=list(_CSV_FORMATS),
    )


def to_geojson(path: PlannedPath) -> dict[str, Any]:
    """GeoJSON FeatureCollection of the path (needs lat/lon: see ``with_geodetic``)."""
    if path.lat_deg is None or path.lon_deg is None or path.origin is None:
        raise PlannerInputError(
            "path has no lat/lon: call with_geodetic(origin) before GeoJSON export"
        )
    origin = path.origin
    wlat, wlon = to_geodetic(path.waypoints_xy_m[:, 0], path.waypoints_xy_m[:, 1], origin)
    feats: list[dict[str, Any]] = [
        {
            "type": "Feature",
            "geometry": {
                "type": "LineString",
                "coordinates": np.column_stack([path.lon_deg, path.lat_deg]).round(9).tolist(),
            },
            "properties": {
                "kind": "path",
                "length_m": round(path.length_m, 3),
                "spacing_m": path.spacing_m,
                "sub_waypoints": len(path),
                "turn_model": path.turn_model,
                "notes": list(path.notes),
            },
        }
    ]
    for i, (la, lo) in enumerate(zip(wlat.tolist(), wlon.tolist())):
        feats.append(
            {
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": [round(lo, 9), round(la, 9)]},
                "properties": {"kind": "waypoint", "index": i},
            }
        )
    for t in path.turns:
        if not t.key_points:
            continue
        names = list(t.key_points)
        xy = np.array([t.key_points[n] for n in names])
        la, lo = to_geodetic(xy[:, 0], xy[:, 1], origin)
        feats.append(
            {
                "type": "Feature",
                "geometry": {
                    "type": "MultiPoint",
                    "coordinates": np.column_stack([lo, la]).round(9).tolist(),
                },
                "properties": {
                    "kind": "turn",
                    "waypoint_index": t.waypoint_index,
                    "names": names,
                    "turn_kind": t.kind,
                    "deflection_rad": t.deflection_rad,
                    "speed_mps": t.speed_mps,
                    "speed_lowered": t.speed_lowered,
                },
            }
        )
    return {"type": "FeatureCollection", "features": feats}


def write_geojson(path: PlannedPath, file: str | Path) -> None:
    """Write :func:`to_geojson` to ``file``."""
    Path(file).write_text(json.dumps(to_geojson(path), indent=1), encoding="utf-8")
