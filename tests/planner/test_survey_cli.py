"""``oceano survey``: the plan written per boat and as a CSV of lines, the figures printed."""

from __future__ import annotations

import csv
import json

import pytest

from gcs.cli import main


def test_survey_writes_each_boat_and_the_lines(tmp_path, capsys):
    out = tmp_path / "plan"
    png = tmp_path / "plan.png"
    assert (
        main(
            [
                "survey",
                "limfjord",
                "--vessels",
                "3,5,7",
                "--swath",
                "50",
                "--overlap",
                "0.2",
                "--out",
                str(out),
                "--plot",
                str(png),
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "boat 3:" in text and "boat 7:" in text and "makespan" in text
    with open(out / "lines.csv", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert set(rows[0]) == {"line_id", "boat", "order", "length_m", "eta_s"}
    ids = [r["line_id"] for r in rows]
    assert len(ids) == len(set(ids)) > 5  # every line once
    assert {r["boat"] for r in rows} <= {"3", "5", "7"}
    for vid in (3, 5, 7):
        doc = json.loads((out / f"boat_{vid}.geojson").read_text())
        kinds = [f["properties"]["kind"] for f in doc["features"]]
        mine = [r for r in rows if r["boat"] == str(vid)]
        assert kinds.count("line") == len(mine)
        etas = [float(r["eta_s"]) for r in sorted(mine, key=lambda r: int(r["order"]))]
        assert etas == sorted(etas)
        lon, lat = doc["features"][0]["geometry"]["coordinates"][0]
        assert 9.9 < lon < 9.96 and 57.04 < lat < 57.06  # Limfjorden, in [lon, lat] order
    assert png.stat().st_size > 10_000


def test_survey_heading_and_depth_swath(capsys):
    assert (
        main(
            [
                "survey",
                "limfjord",
                "--boats",
                "2",
                "--depth",
                "8",
                "--swath-angle",
                "120",
                "--line-heading",
                "0",
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "swath 27.7 m" in text and "heading 0.0° from north" in text


@pytest.mark.parametrize(
    "argv, message",
    [
        (["survey", "no-such-area.geojson"], "no such area file"),
        (["survey", "limfjord", "--overlap", "0.95"], "overlap"),
    ],
)
def test_survey_refuses_bad_input(argv, message, capsys):
    assert main(argv) == 1
    assert message in capsys.readouterr().err


def test_survey_report_of_a_state_db(tmp_path, capsys):
    import numpy as np
    from shapely.geometry import box

    from gcs.records.store import Store
    from gcs.survey import SurveyBook, to_record
    from planner.survey_area import plan_lines

    area = box(0.0, 0.0, 300.0, 144.0)
    book = SurveyBook(
        "bay", area, area.buffer(60.0), plan_lines(area, 40.0, 0.1, water=area.buffer(60.0))
    )
    book.allocate({1: (-30.0, 0.0)})
    a, b = book.lines.xy_m[0]
    for f in np.linspace(-0.1, 1.1, 400):
        book.observe(1, *(a + f * (b - a)))
    book.update()
    store = Store(tmp_path / "gcs.db")
    store.save_surveys({"bay": to_record(book)})
    store.close()
    png = tmp_path / "report.png"
    assert (
        main(
            [
                "survey",
                "--report",
                str(tmp_path / "gcs.db"),
                "--plot",
                str(png),
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert f"survey bay: {100 * book.coverage():.2f} % covered, lines 1 done" in text
    assert "cross-track mean +0.00 m" in text
    assert png.stat().st_size > 10_000 and (tmp_path / "survey_bay.json").exists()
