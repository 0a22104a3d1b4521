"""``oceano survey`` on an L-shaped bay with a round island that is the water itself (issue 28):
every case the issue tried (2-4 boats x 15, 20 and 25 m swaths) plans, each boat's path written
stays inside the water, and ``--start`` puts the boats where they are; a start on land names
``--start``. Real processes (``python -m gcs.cli survey``)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import shapely
from shapely.geometry import Point, Polygon

from planner.geodesy import GeoOrigin, to_geodetic, to_local
from tests.procs import oceano_process

pytestmark = pytest.mark.e2e

ORIGIN = GeoOrigin(57.05, 9.93)
#: 600 x 450 m: an arm 600 x 200 m along the south, one 250 m wide up the west; an island 45 m
#: in radius where the arms meet. The area is the water itself.
BAY = Polygon([(0, 0), (600, 0), (600, 200), (250, 200), (250, 450), (0, 450)]).difference(
    Point(125.0, 150.0).buffer(45.0, quad_segs=16)
)


def _ring(coords) -> list[list[float]]:
    xy = np.asarray(coords, float)
    lat, lon = to_geodetic(xy[:, 0], xy[:, 1], ORIGIN)
    return np.column_stack([lon, lat]).round(9).tolist()


@pytest.fixture
def bay(tmp_path):
    doc = {
        "type": "FeatureCollection",
        "origin": {"lat_deg": ORIGIN.lat_deg, "lon_deg": ORIGIN.lon_deg},
        "features": [
            {
                "type": "Feature",
                "properties": {"name": "L bay"},
                "geometry": {
                    "type": "Polygon",
                    "coordinates": [_ring(BAY.exterior.coords)]
                    + [_ring(r.coords) for r in BAY.interiors],
                },
            }
        ],
    }
    path = tmp_path / "lbay.geojson"
    path.write_text(json.dumps(doc))
    return path


def _survey(*args: str, timeout_s: float = 120.0) -> tuple[int, str, str]:
    with oceano_process("survey", *args) as proc:
        out, err = proc.communicate(timeout=timeout_s)
    return proc.returncode, out, err


def _paths_local(folder) -> dict[int, np.ndarray]:
    out = {}
    for f in sorted(folder.glob("boat_*.geojson")):
        doc = json.loads(f.read_text())
        path = next(g for g in doc["features"] if g["properties"]["kind"] == "path")
        lonlat = np.asarray(path["geometry"]["coordinates"], float)
        x, y = to_local(lonlat[:, 1], lonlat[:, 0], ORIGIN)
        out[int(f.stem.split("_")[1])] = np.column_stack([x, y])
    return out


@pytest.mark.parametrize("boats", [2, 3, 4])
def test_the_l_bay_with_an_island_plans_for_every_case_of_the_issue(bay, tmp_path, boats):
    fence = BAY.buffer(0.01)  # the written paths are rounded to 1e-7 degrees (cm)
    for swath in ("15", "20", "25"):
        out = tmp_path / f"plan_{boats}_{swath}"
        rc, text, err = _survey(
            str(bay), "--boats", str(boats), "--swath", swath, "--out", str(out)
        )
        assert rc == 0, (boats, swath, err)
        assert "makespan" in text and "no transit" not in err
        paths = _paths_local(out)
        assert sorted(paths) == list(range(1, boats + 1))
        for vid, xy in paths.items():
            assert fence.covers(shapely.LineString(xy)), (boats, swath, vid)


def test_start_puts_the_boats_where_they_are_and_a_start_on_land_names_the_flag(bay, tmp_path):
    here = [(500.0, 100.0), (100.0, 400.0)]
    lat, lon = to_geodetic(np.array([p[0] for p in here]), np.array([p[1] for p in here]), ORIGIN)
    start = ";".join(f"{a:.8f},{b:.8f}" for a, b in zip(lat, lon))
    out = tmp_path / "plan"
    rc, _, err = _survey(str(bay), "--start", start, "--swath", "25", "--out", str(out))
    assert rc == 0, err
    paths = _paths_local(out)
    assert sorted(paths) == [1, 2]  # two positions: two boats
    for vid, p in zip((1, 2), here):
        assert np.hypot(*(paths[vid][0] - p)) < 0.05  # each path starts where its boat is
    land_lat, land_lon = to_geodetic(np.array([400.0]), np.array([350.0]), ORIGIN)  # north-east
    rc, _, err = _survey(
        str(bay), "--start", f"{land_lat[0]:.8f},{land_lon[0]:.8f}", "--swath", "25"
    )
    assert rc == 1
    assert "outside the water" in err and "--start" in err and "(400.0, 350.0) m" in err
    rc, _, err = _survey(str(bay), "--boats", "3", "--start", start)
    assert rc == 2 and "2 positions for 3 boats" in err
