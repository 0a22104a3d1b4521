"""Survey areas the in-process survey tests draw: a box in the Limfjord demo's local frame, on its
water."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from planner import GeoOrigin, to_geodetic
from planner.survey_io import resolve_area

ORIGIN = GeoOrigin(57.0525, 9.927)  # the Limfjord demo's origin


def box_area_file(tmp_path: Path, x0: float, y0: float, x1: float, y1: float) -> Path:
    """A GeoJSON area, the box ``x0..x1`` × ``y0..y1`` (local ENU m about :data:`ORIGIN`), on the
    bundled Limfjord water, written in ``tmp_path``."""
    lat, lon = to_geodetic(np.array([x0, x1, x1, x0, x0]), np.array([y0, y0, y1, y1, y0]), ORIGIN)
    water = resolve_area("limfjord").parent / "limfjord_water.geojson"
    doc = {
        "type": "FeatureCollection",
        "water_file": str(water),
        "features": [
            {
                "type": "Feature",
                "properties": {"role": "area"},
                "geometry": {
                    "type": "Polygon",
                    "coordinates": [np.column_stack([lon, lat]).tolist()],
                },
            }
        ],
    }
    f = tmp_path / "area.geojson"
    f.write_text(json.dumps(doc))
    return f
