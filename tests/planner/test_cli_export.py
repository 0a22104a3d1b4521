"""``oceano plan`` end to end (in process) and the CSV/GeoJSON/PNG outputs."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from gcs.cli import main
from planner.export import CSV_COLUMNS
from planner.mission import bundled_mission_path, load_mission, plan_mission


def test_plan_limfjord_to_csv_and_png(tmp_path, capsys):
    out, png = tmp_path / "path.csv", tmp_path / "path.png"
    assert main(["plan", "limfjord", "--out", str(out), "--plot", str(png)]) == 0
    rows = list(csv.reader(out.open()))
    assert tuple(rows[0]) == CSV_COLUMNS
    expected = plan_mission(load_mission(bundled_mission_path()))
    data = np.array(rows[1:], dtype=float)
    assert data.shape == (len(expected), 8)
    np.testing.assert_allclose(data[:, 1], expected.x_m, atol=1e-4)
    np.testing.assert_allclose(data[:, 6], expected.lat_deg, atol=1e-8)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "sub-waypoints" in capsys.readouterr().out


def test_plan_overrides_and_geojson(tmp_path, capsys):
    out = tmp_path / "path.geojson"
    assert (
        main(
            [
                "plan",
                str(bundled_mission_path()),
                "--speed",
                "3",
                "--spacing",
                "2",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    doc = json.loads(out.read_text())
    line = doc["features"][0]
    assert line["geometry"]["type"] == "LineString"
    assert line["properties"]["spacing_m"] == 2.0
    assert any("lowered" in n for n in line["properties"]["notes"])
    assert "speed lowered" in capsys.readouterr().out


def test_plan_reports_geofence_violation(tmp_path, capsys):
    fence = tmp_path / "pond.geojson"
    fence.write_text(
        json.dumps(
            {
                "type": "Polygon",
                "coordinates": [
                    [
                        [9.9250, 57.0510],
                        [9.9280, 57.0510],
                        [9.9280, 57.0530],
                        [9.9250, 57.0530],
                        [9.9250, 57.0510],
                    ]
                ],
            }
        )
    )
    assert main(["plan", "limfjord", "--geofence", str(fence)]) == 1
    err = capsys.readouterr().err
    assert "leaves the geofence" in err and "leg" in err


def test_plan_reports_bad_file(tmp_path, capsys):
    bad = tmp_path / "m.toml"
    bad.write_text("[origin]\nlat_deg = 57\n")
    assert main(["plan", str(bad)]) == 1
    err = capsys.readouterr().err
    assert "m.toml" in err and "lon_deg" in err


def test_bad_out_suffix(tmp_path, capsys):
    assert main(["plan", "limfjord", "--out", str(tmp_path / "x.txt")]) == 2
    assert "--out" in capsys.readouterr().err


def test_geojson_export_needs_geodetic():
    from planner import PlannerInputError, plan_path
    from planner.export import to_geojson

    with pytest.raises(PlannerInputError, match="with_geodetic"):
        to_geojson(plan_path(np.array([[0.0, 0.0], [10.0, 0.0]])))
