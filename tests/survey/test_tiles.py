"""Tiles for the bus: the first put full, a second put only the cells that changed, a full tile on
request; the desk turns Soundings actions into tiles and a bathymetry summary."""

from __future__ import annotations

from types import SimpleNamespace

import pytest
from shapely.geometry import box

from dialect.soundings import CellSummary, DepthReport
from gcs.core import Soundings
from gcs.survey import DeskConfig, SurveyBook, SurveyDesk
from gcs.survey.grid import LiveGrid
from gcs.survey.tiles import SCHEMA_BATHYMETRY, SCHEMA_GRID_TILE, TileFeed, tile_kind
from planner import GeoOrigin
from planner.survey_area import plan_lines

ORIGIN = GeoOrigin(57.0525, 9.927)
AREA = box(0.0, 0.0, 300.0, 144.0)


def _cells(i0, i1, j0, j1, depth=10.0):
    return [
        CellSummary(i, j, depth, 0.03, 20, depth - 0.05, depth + 0.05)
        for i in range(i0, i1)
        for j in range(j0, j1)
    ]


def test_a_second_put_carries_only_the_changed_cells():
    g = LiveGrid(5.0, "1a", AREA)
    feed = TileFeed()
    g.add(_cells(0, 40, 0, 5))  # tiles (0, 0) and (1, 0)
    first = dict(feed.take(g, "s1", ORIGIN))
    assert sorted(first) == [tile_kind(0, 0), tile_kind(1, 0)] == ["grid/0_0", "grid/1_0"]
    t = first["grid/0_0"]
    assert t["schema"] == SCHEMA_GRID_TILE and t["full"] is True and t["seq"] == 1
    assert t["tile"] == [0, 0] and t["tile_cells"] == 32 and t["cell_m"] == 5.0
    assert t["origin"] == {"lat_deg": 57.0525, "lon_deg": 9.927} and t["order"] == "1a"
    assert len(t["cells"]["k"]) == 32 * 5 and t["cells"]["ok"] == [1] * 160
    assert len(first["grid/1_0"]["cells"]["k"]) == 8 * 5
    assert feed.take(g, "s1", ORIGIN) == []  # nothing changed: nothing to put
    g.add(
        [CellSummary(3, 2, 10.2, 0.03, 20, 10.1, 10.3), CellSummary(4, 2, 10.0, 0.03, 5, 9.9, 10)]
    )
    ((kind, delta),) = feed.take(g, "s1", ORIGIN)
    assert kind == "grid/0_0" and delta["full"] is False and delta["seq"] == 2
    c = delta["cells"]
    assert c["k"] == [2 * 32 + 3, 2 * 32 + 4]
    assert c["depth_m"] == [10.1, 10.0] and c["hits"] == [40, 25]  # rounded to cm
    assert c["min_m"] == [9.95, 9.9] and c["max_m"] == [10.3, 10.05]
    feed.full_due = True  # asked for: every tile with data, full
    full = dict(feed.take(g, "s1", ORIGIN))
    assert full["grid/0_0"]["full"] and len(full["grid/0_0"]["cells"]["k"]) == 160
    assert full["grid/1_0"]["seq"] == 2


def test_the_desk_merges_soundings_and_puts_tiles_and_the_bathymetry_summary():
    core = SimpleNamespace(config=SimpleNamespace(origin=ORIGIN), vessels={})
    desk = SurveyDesk(core, DeskConfig(update_period_s=2.0))
    water = AREA.buffer(60.0)
    book = SurveyBook("s1", AREA, water, plan_lines(AREA, 40.0, 0.1, water=water))
    book.boats = {1}
    desk.surveys["s1"] = book
    report = DepthReport(1000, 5.0, 10.0, 0, tuple(_cells(0, 60, 0, 29)))
    desk.on_action(Soundings(1, report, 10.0, 0.2), 10.0)
    desk.on_action(Soundings(7, report, 10.0, 0.2), 10.0)  # not one of the survey's boats
    desk.tick(10.0)
    out = desk.take_published()
    kinds = [k for _, k, _ in out]
    assert {"grid/0_0", "grid/1_0", "bathymetry", "coverage", "lines"} <= set(kinds)
    (bathy,) = [p for _, k, p in out if k == "bathymetry"]
    assert bathy["schema"] == SCHEMA_BATHYMETRY and bathy["survey"] == "s1"
    assert bathy["cells"] == 60 * 29 and bathy["with_data"] == 60 * 29
    assert bathy["compliant_share"] == 1.0 and bathy["holidays"] == []
    assert bathy["least_depth_m"] == 10.0 and bathy["depth_range_m"] == [10.0, 10.0]
    assert book.complete and book.grid.stats["merged"] == 60 * 29
    assert "s1" in desk.dirty
    status = desk.status(book)
    assert status["coverage_pct"] == 100.0 and status["bathymetry"]["compliant_pct"] == 100.0
    desk.tick(11.0)  # before the update period: nothing
    desk.tick(12.5)  # due, but nothing changed: no tiles
    assert [k for _, k, _ in desk.take_published() if k.startswith("grid/")] == []
    desk.command({"action": "grid", "id": "s1"}, 13.0)
    desk.tick(15.0)
    assert sum(p["full"] for _, k, p in desk.take_published() if k.startswith("grid/")) == 2
    with pytest.raises(Exception, match="no holiday left"):
        desk.command({"action": "infill", "id": "s1"}, 16.0)
