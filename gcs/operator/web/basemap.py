"""The page's base map from a mission file: water polygon (the geofence), waypoints, origin.

Everything is in the mission's local ENU frame (m, x east, y north), the frame the GCS's
state and path payloads carry when the GCS runs with that mission's origin. The water polygon
is drawn as the map and its boundary as the geofence; no tile or network is needed.
"""

from __future__ import annotations

from dataclasses import dataclass

from shapely.geometry import MultiPolygon, Polygon


@dataclass(frozen=True)
class BaseMap:
    """What the page draws under the vessels (local ENU, m) and the fence the alerts test."""

    name: str
    origin_lat_deg: float
    origin_lon_deg: float
    #: Polygons, each a list of rings (exterior first), each ring ``[[x_m, y_m], ...]``.
    water: list
    waypoints: list
    fence: Polygon | MultiPolygon | None

    def to_json(self) -> dict:
        return {
            "name": self.name,
            "origin": {"lat_deg": self.origin_lat_deg, "lon_deg": self.origin_lon_deg},
            "water": self.water,
            "waypoints": self.waypoints,
        }


def _rings(poly: Polygon) -> list:
    rings = [poly.exterior, *poly.interiors]
    return [[[round(x, 2), round(y, 2)] for x, y in ring.coords] for ring in rings]


def load_basemap(source: str) -> BaseMap:
    """The base map of a mission file or bundled mission name (resolved and read as every command
    does, :mod:`planner.files`: a regular file, capped); raises :class:`planner.PlannerError`."""
    from planner import load_mission

    mission = load_mission(source)
    fence = mission.geofence
    polys = (
        [] if fence is None else list(fence.geoms) if isinstance(fence, MultiPolygon) else [fence]
    )
    return BaseMap(
        name=mission.name or str(source),
        origin_lat_deg=mission.origin.lat_deg,
        origin_lon_deg=mission.origin.lon_deg,
        water=[_rings(p) for p in polys],
        waypoints=[[round(float(x), 2), round(float(y), 2)] for x, y in mission.waypoints_xy_m],
        fence=fence,
    )
