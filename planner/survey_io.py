"""Survey files: the area (GeoJSON), imported run-lines (GeoJSON or CSV), the plan written out.

Area file: a GeoJSON Polygon, MultiPolygon, Feature or FeatureCollection in WGS-84
``[lon, lat]``. A feature's ``properties.role`` says what it is: ``"area"`` (the default: to be
mapped; holes are islands or exclusion zones), ``"water"`` (where the boats may sail; default
the area) or ``"exclude"`` (taken out of both). A FeatureCollection may name a water file
relative to itself in a top-level ``"water_file"`` member, and an ``"origin"``
(``{"lat_deg", "lon_deg"}``) for the local frame; without one the frame is centred on the area.

Run-lines: GeoJSON LineString features whose ``properties.line_id`` names them (the first and
last positions are the line's start and end), or CSV with the header
``line_id,start_lat,start_lon,end_lat,end_lon`` (degrees). Ids are kept as given (at most 32
characters, unique). Errors name the file and the feature or row. Every file is read through a
:class:`planner.files.FileAccess` (trusted by default; the GCS passes its folder-bound reader).
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from shapely.ops import unary_union

from planner.errors import MissionFileError, PlannerError
from planner.files import TRUSTED, FileAccess, OpenedFile
from planner.geodesy import GeoOrigin, to_geodetic, to_local
from planner.geofence import geofence_from_geojson, geofence_from_text
from planner.survey_area import Region, SurveyLines, line_spacing_m

#: Areas shipped in ``planner/data`` (name → file).
BUNDLED_AREAS = {"limfjord": "limfjord_survey.geojson"}
MAX_LINE_ID = 32
MAX_LINES = 10_000
CSV_HEADER = ("line_id", "start_lat", "start_lon", "end_lat", "end_lon")


@dataclass(frozen=True)
class SurveyArea:
    """An area to map in the local frame at ``origin`` (m), the water around it, its source."""

    origin: GeoOrigin
    area: Region
    water: Region
    name: str = ""
    source: str | None = None


def resolve_area(source: str | Path) -> Path:
    """The file an AREA argument names: an existing file, else a bundled area's name."""
    return TRUSTED.locate(source, "area", BUNDLED_AREAS)[0]


def _read_json(f: OpenedFile) -> Any:
    try:
        return json.loads(f.text)
    except json.JSONDecodeError as exc:
        raise MissionFileError(
            f"{f.label}: line {exc.lineno} column {exc.colno}: {exc.msg}"
        ) from exc


def _lonlat_centre(doc: Any) -> GeoOrigin:
    coords: list[list[float]] = []

    def walk(x: Any) -> None:
        if isinstance(x, list) and len(x) >= 2 and all(isinstance(c, (int, float)) for c in x[:2]):
            coords.append(x[:2])
        elif isinstance(x, list):
            for y in x:
                walk(y)
        elif isinstance(x, dict):
            for key in ("features", "geometry", "coordinates"):
                if key in x:
                    walk(x[key])

    walk(doc)
    arr = np.asarray(coords, float)
    if not len(arr) or not np.isfinite(arr).all():
        raise MissionFileError("area: no finite [lon, lat] positions")
    lo, hi = arr.min(axis=0), arr.max(axis=0)
    return GeoOrigin(float(0.5 * (lo[1] + hi[1])), float(0.5 * (lo[0] + hi[0])))


def load_area(
    path: str | Path, origin: GeoOrigin | None = None, files: FileAccess = TRUSTED
) -> SurveyArea:
    """Read an area file or bundled area (module docstring) into the local frame at ``origin``."""
    opened = files.read(path, "area", BUNDLED_AREAS)
    p = opened.label
    doc = _read_json(opened)
    if not isinstance(doc, dict):
        raise MissionFileError(f"{p}: not a GeoJSON object")
    if origin is None:
        if isinstance(doc.get("origin"), dict):
            o = doc["origin"]
            try:
                origin = GeoOrigin(float(o["lat_deg"]), float(o["lon_deg"]))
            except (KeyError, TypeError, ValueError, PlannerError) as exc:
                raise MissionFileError(
                    f"{p}: origin must be {{'lat_deg': ..., 'lon_deg': ...}}: {exc}"
                ) from exc
        else:
            origin = _lonlat_centre(doc)
    feats = (
        doc["features"]
        if doc.get("type") == "FeatureCollection" and isinstance(doc.get("features"), list)
        else [doc]
    )
    parts: dict[str, list[Any]] = {"area": [], "water": [], "exclude": []}
    for i, f in enumerate(feats):
        role = (f.get("properties") or {}).get("role", "area") if isinstance(f, dict) else "area"
        if role not in parts:
            raise MissionFileError(
                f"{p}: features[{i}]: role {role!r} must be one of {sorted(parts)}"
            )
        parts[role].append(geofence_from_geojson(f, origin, f"{p} features[{i}]"))
    if not parts["area"]:
        raise MissionFileError(f"{p}: no area feature (role 'area', the default)")
    area = unary_union(parts["area"])
    water = unary_union(parts["water"]) if parts["water"] else None
    if isinstance(doc.get("water_file"), str):
        w = files.read(
            doc["water_file"], "area", base=opened.path.parent
        )  # relative to the area file
        fence = geofence_from_text(w.text, origin, w.label)
        water = fence if water is None else water.union(fence)
    if water is None:
        water = area
    if parts["exclude"]:
        cut = unary_union(parts["exclude"])
        area, water = area.difference(cut), water.difference(cut)
    area = area.intersection(water)
    if area.is_empty or area.area <= 0:
        raise MissionFileError(f"{p}: the area has no part inside the water")
    name = (
        str((feats[0].get("properties") or {}).get("name", ""))
        if isinstance(feats[0], dict)
        else ""
    )
    return SurveyArea(origin, area, water, name, str(opened.path))


def _line_id(value: Any, where: str, seen: set[str]) -> str:
    if isinstance(value, bool) or not isinstance(value, (str, int)):
        raise MissionFileError(f"{where}: line_id = {value!r} must be a string or an integer")
    lid = str(value).strip()
    if not lid or len(lid) > MAX_LINE_ID or any(c in lid for c in ",\n\r\0"):
        raise MissionFileError(
            f"{where}: line_id = {value!r} must be 1..{MAX_LINE_ID} characters, no comma"
        )
    if lid in seen:
        raise MissionFileError(f"{where}: line_id {lid!r} given twice")
    seen.add(lid)
    return lid


def _degrees(values: list[Any], where: str) -> np.ndarray:
    try:
        arr = np.asarray(values, float)
    except (TypeError, ValueError) as exc:
        raise MissionFileError(f"{where}: coordinates must be numbers: {exc}") from exc
    lat, lon = arr[..., 0], arr[..., 1]
    if not (np.isfinite(arr).all() and (np.abs(lat) <= 90).all() and (np.abs(lon) <= 180).all()):
        raise MissionFileError(f"{where}: latitude/longitude out of range or not finite")
    return arr


def import_run_lines(
    path: str | Path,
    origin: GeoOrigin,
    swath_m: float,
    overlap: float = 0.1,
    files: FileAccess = TRUSTED,
) -> SurveyLines:
    """Run-lines from a GeoJSON or CSV file (module docstring), in the local frame at ``origin``."""
    f = files.read(path, "lines")
    p = f.label
    seen: set[str] = set()
    ids: list[str] = []
    ends: list[np.ndarray] = []  # (2, 2) [lat, lon] each
    if f.path.suffix.lower() == ".csv":
        rows = list(csv.reader(f.text.splitlines()))
        if not rows or tuple(c.strip() for c in rows[0]) != CSV_HEADER:
            raise MissionFileError(f"{p}: the first row must be the header {','.join(CSV_HEADER)}")
        for n, row in enumerate(rows[1:], 2):
            if not any(c.strip() for c in row):
                continue
            where = f"{p} row {n}"
            if len(row) != len(CSV_HEADER):
                raise MissionFileError(
                    f"{where}: expected {len(CSV_HEADER)} fields, got {len(row)}"
                )
            ids.append(_line_id(row[0], where, seen))
            ends.append(_degrees([[row[1], row[2]], [row[3], row[4]]], where))
    else:
        doc = _read_json(f)
        feats = doc.get("features") if isinstance(doc, dict) else None
        if not isinstance(feats, list):
            raise MissionFileError(f"{p}: expected a FeatureCollection of LineString features")
        for i, feat in enumerate(feats):
            where = f"{p} features[{i}]"
            geom = feat.get("geometry") if isinstance(feat, dict) else None
            if not isinstance(geom, dict) or geom.get("type") != "LineString":
                continue
            props = feat.get("properties") or {}
            if "line_id" not in props:
                raise MissionFileError(f"{where}: a run-line needs properties.line_id")
            coords = geom.get("coordinates")
            if not isinstance(coords, list) or len(coords) < 2:
                raise MissionFileError(f"{where}: a run-line needs >= 2 positions")
            ids.append(_line_id(props["line_id"], where, seen))
            lonlat = _degrees([coords[0][:2], coords[-1][:2]], where)
            ends.append(lonlat[:, ::-1])
    if not ids:
        raise MissionFileError(f"{p}: no run-lines")
    if len(ids) > MAX_LINES:
        raise MissionFileError(f"{p}: {len(ids)} run-lines, at most {MAX_LINES}")
    deg = np.stack(ends)  # (K, 2, 2) [lat, lon]
    x, y = to_local(deg[..., 0].ravel(), deg[..., 1].ravel(), origin)
    xy = np.stack([x, y], axis=-1).reshape(-1, 2, 2)
    d = xy[:, 1] - xy[:, 0]
    if (np.hypot(d[:, 0], d[:, 1]) < 1e-3).any():
        k = int(np.argmin(np.hypot(d[:, 0], d[:, 1])))
        raise MissionFileError(f"{p}: run-line {ids[k]!r} has no length")
    heading = float(
        np.mod(math.atan2(*np.mean(np.where((d[:, :1] < 0), -d, d), axis=0)[::-1]), math.pi)
    )
    try:
        spacing = line_spacing_m(swath_m, overlap)
    except PlannerError as exc:
        raise MissionFileError(f"{p}: {exc}") from exc
    return SurveyLines(tuple(ids), xy, np.arange(len(ids)), float(swath_m), spacing, heading)


def lines_geodetic(lines: SurveyLines, origin: GeoOrigin) -> np.ndarray:
    """Line ends as ``[[lat, lon], [lat, lon]]`` degrees, shape (K, 2, 2)."""
    lat, lon = to_geodetic(lines.xy_m[..., 0].ravel(), lines.xy_m[..., 1].ravel(), origin)
    return np.stack([lat, lon], axis=-1).reshape(-1, 2, 2)


def write_plan(plan: Any, origin: GeoOrigin, out_dir: str | Path) -> list[Path]:
    """Write a :class:`~planner.survey_alloc.SurveyPlan`: ``boat_<vessel>.geojson`` (its path
    and its lines with ``line_id``, ``order``, ``eta_s``) per boat and ``lines.csv``
    (``line_id,boat,order,length_m,eta_s``: ``eta_s`` when the line is finished, s from the
    start)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    deg = lines_geodetic(plan.lines, origin)
    length = plan.lines.length_m
    rows = []
    files = []
    for b in plan.boats:
        feats = []
        if b.path is not None:
            lat, lon = to_geodetic(b.path.x_m, b.path.y_m, origin)
            feats.append(
                {
                    "type": "Feature",
                    "properties": {
                        "kind": "path",
                        "boat": b.vessel,
                        "length_m": round(b.length_m, 1),
                        "duration_s": round(b.duration_s, 1),
                    },
                    "geometry": {
                        "type": "LineString",
                        "coordinates": np.round(np.column_stack([lon, lat]), 7).tolist(),
                    },
                }
            )
        for k, v in enumerate(b.visits):
            a, z = (
                (deg[v.line, 0], deg[v.line, 1]) if v.forward else (deg[v.line, 1], deg[v.line, 0])
            )
            lid = plan.lines.ids[v.line]
            feats.append(
                {
                    "type": "Feature",
                    "properties": {
                        "kind": "line",
                        "line_id": lid,
                        "boat": b.vessel,
                        "order": k,
                        "eta_s": round(float(b.t_end_s[k]), 1),
                    },
                    "geometry": {
                        "type": "LineString",
                        "coordinates": [
                            [round(float(a[1]), 7), round(float(a[0]), 7)],
                            [round(float(z[1]), 7), round(float(z[0]), 7)],
                        ],
                    },
                }
            )
            rows.append(
                (lid, b.vessel, k, round(float(length[v.line]), 1), round(float(b.t_end_s[k]), 1))
            )
        f = out / f"boat_{b.vessel}.geojson"
        f.write_text(json.dumps({"type": "FeatureCollection", "features": feats}), encoding="utf-8")
        files.append(f)
    f = out / "lines.csv"
    with open(f, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(("line_id", "boat", "order", "length_m", "eta_s"))
        w.writerows(sorted(rows, key=lambda r: (r[1], r[2])))
    files.append(f)
    return files


__all__ = [
    "BUNDLED_AREAS",
    "CSV_HEADER",
    "SurveyArea",
    "import_run_lines",
    "lines_geodetic",
    "load_area",
    "resolve_area",
    "write_plan",
]
