"""A survey's live depth grid in the consoles: tiles and the bathymetry summary from the bus,
checked, merged, bounded, and what the web console's feed and the terminal console make of them
(sans-IO).

The payloads are those of issue 26's contract (``oceano.survey.grid_tile/1`` on
``survey/<id>/grid/<ti>_<tj>``, ``oceano.survey.bathymetry/1`` on ``survey/<id>/bathymetry``),
built here from a seeded synthetic grid: 4 x 2 tiles of 32 x 32 cells of 5 m (8 192 cells, a
holiday of 48 cells without data), depths 2-15 m deepening to the east with a shoal.
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass

import numpy as np
import pytest

from gcs.bus.client import Received
from gcs.operator.console import FleetView
from gcs.operator.depth import (
    SCHEMA_BATHYMETRY,
    SCHEMA_GRID_TILE,
    DepthGrids,
    DepthPayloadError,
    check_bathymetry,
    check_tile,
    parse_grid_key,
)
from gcs.operator.web.feed import WebFeed
from gcs.operator.web.outbox import Outbox

ORIGIN = {"lat_deg": 57.0525, "lon_deg": 9.927}  # the bundled limfjord mission's origin
CELL_M = 5.0
TILES = [(ti, tj) for tj in (-1, 0) for ti in (-1, 0, 1, 2)]
#: The cells without data (a holiday): i in [40, 48), j in [0, 6).
HOLE = (range(40, 48), range(6))
#: The cell a test's delta changes, and the cell a stale delta would change (tile (0, 0), both S-44
#: compliant and unflagged, as are their neighbours).
PROBE = (10, 10)
OTHER = (14, 10)


@dataclass
class Survey:
    """A synthetic live grid: per cell ``(i, j)`` its columns, and the payloads of it."""

    sid: str
    cells: dict[tuple[int, int], dict]

    def tile_payload(self, ti: int, tj: int, seq: int = 1, full: bool = True, only=None) -> dict:
        ks, cols = [], {c: [] for c in ("depth_m", "u95_m", "hits", "min_m", "max_m", "ok", "flag")}
        for jl in range(32):
            for il in range(32):
                ij = (ti * 32 + il, tj * 32 + jl)
                if ij not in self.cells or (only is not None and ij not in only):
                    continue
                ks.append(jl * 32 + il)
                for c in cols:
                    cols[c].append(self.cells[ij][c])
        return {
            "schema": SCHEMA_GRID_TILE,
            "survey": self.sid,
            "tile": [ti, tj],
            "tile_cells": 32,
            "cell_m": CELL_M,
            "origin": dict(ORIGIN),
            "order": "1a",
            "seq": seq,
            "full": full,
            "cells": {"k": ks, **cols},
        }

    def bathymetry(self) -> dict:
        depths = [c["depth_m"] for c in self.cells.values()]
        compliant = sum(c["ok"] for c in self.cells.values())
        area = 32 * 32 * len(TILES)
        least = min(self.cells, key=lambda ij: self.cells[ij]["depth_m"])
        x0, y0 = HOLE[0].start * CELL_M, HOLE[1].start * CELL_M
        x1, y1 = HOLE[0].stop * CELL_M, HOLE[1].stop * CELL_M
        return {
            "schema": SCHEMA_BATHYMETRY,
            "survey": self.sid,
            "order": "1a",
            "cells": area,
            "with_data": len(self.cells),
            "compliant": compliant,
            "compliant_share": round(compliant / area, 4),
            "least_depth_m": self.cells[least]["depth_m"],
            "least_depth_xy_m": [(least[0] + 0.5) * CELL_M, (least[1] + 0.5) * CELL_M],
            "holidays": [{"xy_m": [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]}],
            "depth_range_m": [min(depths), max(depths)],
        }

    def key(self, ti: int, tj: int, fleet: str = "f") -> str:
        return f"oceano/{fleet}/survey/{self.sid}/grid/{ti}_{tj}"


def synthetic_survey(sid: str = "s1", seed: int = 26) -> Survey:
    """The seeded grid: depth 2 m at the west edge to 14 m at the east, a 3 m shoal around cell
    (60, -10); 8 % of cells not compliant, 10 fliers and 10 inconsistent cells, the holiday
    empty."""
    rng = np.random.default_rng(seed)
    i, j = (a.ravel() for a in np.meshgrid(np.arange(-32, 96), np.arange(-32, 32), indexing="ij"))
    keep = ~(np.isin(i, HOLE[0]) & np.isin(j, HOLE[1]))
    i, j = i[keep], j[keep]
    d = 2.0 + 12.0 * (i + 32) / 127 - 3.0 * np.exp(-((i - 60) ** 2 + (j + 10) ** 2) / 40.0)
    d = np.round(np.maximum(d, 1.2), 2)
    u95 = np.round(0.3 + 0.01 * d + rng.uniform(0, 0.05, d.size), 3)
    hits = rng.integers(1, 40, d.size)
    ok = (rng.uniform(size=d.size) > 0.08).astype(int)
    cells: dict[tuple[int, int], dict] = {
        (int(a), int(b)): {
            "depth_m": float(dd),
            "u95_m": float(u),
            "hits": int(h),
            "min_m": round(float(dd) - 0.12, 2),
            "max_m": round(float(dd) + 0.09, 2),
            "ok": int(o),
            "flag": 0,
        }
        for a, b, dd, u, h, o in zip(i, j, d, u95, hits, ok)
    }
    keys = sorted(cells)
    for n, at in enumerate(rng.choice(len(keys), 20, replace=False)):
        cells[keys[at]]["flag"] = 1 if n < 10 else 2
    for ci, cj in (PROBE, OTHER):  # the probed cells and their neighbours: compliant, unflagged
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                cells[(ci + di, cj + dj)].update(ok=1, flag=0)
    return Survey(sid, cells)


def _received(key: str, payload, stamp: int | None = None) -> Received:
    data = payload if isinstance(payload, bytes) else json.dumps(payload).encode()
    return Received("sub", key, data, stamp)


# ------------------------------------------------------------------ keys and checks
def test_grid_keys_parse_with_negative_tiles_and_nothing_else_does() -> None:
    assert parse_grid_key("oceano/f/survey/s1/grid/-1_0") == ("f", "s1", -1, 0)
    assert parse_grid_key("oceano/f/survey/s1/grid/1023_-1024") == ("f", "s1", 1023, -1024)
    for key in (
        "oceano/f/survey/s1/grid/1024_0",  # beyond the int16 lattice
        "oceano/f/survey/s1/grid/1_",
        "oceano/f/survey/s1/grid/a_b",
        "oceano/f/survey/s1/grid/1_2/x",
        "oceano/f/survey/s1/grid",
        "oceano/f/survey/s1/coverage",
        "other/f/survey/s1/grid/0_0",
    ):
        assert parse_grid_key(key) is None, key


def test_a_tile_is_checked_into_arrays_and_its_message_lists_the_same_cells() -> None:
    survey = synthetic_survey()
    payload = survey.tile_payload(1, -1)
    update = check_tile(payload, "s1", 1, -1)
    assert update.full and update.seq == 1 and update.cell_m == 5.0
    assert update.origin == (57.0525, 9.927) and update.k.size == 1024
    msg = update.message()
    assert msg["t"] == "grid" and msg["tile"] == [1, -1] and msg["cells"] == payload["cells"]
    hole_tile = check_tile(survey.tile_payload(1, 0), "s1", 1, 0)  # the holiday's 48 cells missing
    assert hole_tile.k.size == 1024 - 48
    unknown = survey.tile_payload(1, -1)  # an uncertainty or a range not known: null, kept as such
    unknown["cells"]["u95_m"][5] = unknown["cells"]["min_m"][6] = None
    cells = check_tile(unknown, "s1", 1, -1).message()["cells"]
    assert cells["u95_m"][5] is None and cells["min_m"][6] is None
    assert cells["depth_m"] == unknown["cells"]["depth_m"]


@pytest.mark.parametrize(
    ("change", "reason"),
    [
        (
            lambda p: p.update(schema="oceano.survey.grid_tile/2"),
            "schema:oceano.survey.grid_tile/2",
        ),
        (lambda p: p.update(tile=[0, 1]), "grid:key"),
        (lambda p: p.update(survey="s2"), "grid:key"),
        (lambda p: p.update(tile_cells=16), "grid:tile_cells"),
        (lambda p: p.update(cell_m=-5.0), "grid:cell_m"),
        (lambda p: p.update(order="3"), "grid:order"),
        (lambda p: p.update(seq=-1), "grid:seq"),
        (lambda p: p.update(full="yes"), "grid:seq"),
        (lambda p: p["origin"].update(lat_deg=91.0), "grid origin:lat_deg"),
        (lambda p: p["cells"]["k"].__setitem__(0, 1024), "grid:cells"),
        (lambda p: p["cells"]["k"].__setitem__(1, p["cells"]["k"][0]), "grid:cells"),
        (lambda p: p["cells"]["depth_m"].pop(), "grid:cells"),
        (lambda p: p["cells"]["depth_m"].__setitem__(3, "7.5"), "grid:cells"),
        (lambda p: p["cells"]["depth_m"].__setitem__(3, float("nan")), "grid:cells"),
        (lambda p: p["cells"]["hits"].__setitem__(3, True), "grid:cells"),
        (lambda p: p["cells"]["hits"].__setitem__(3, 0), "grid:cells"),
        (lambda p: p["cells"]["min_m"].__setitem__(3, 13_000.0), "grid:cells"),
        (lambda p: p["cells"]["u95_m"].__setitem__(3, -0.1), "grid:cells"),
        (lambda p: p["cells"]["depth_m"].__setitem__(3, None), "grid:cells"),
        (lambda p: p["cells"]["flag"].__setitem__(3, 3), "grid:cells"),
        (lambda p: p["cells"]["ok"].__setitem__(3, 2), "grid:cells"),
        (lambda p: p["cells"].update(k=list(range(1025))), "grid:cells"),
        (lambda p: p.pop("cells"), "grid:cells"),
    ],
)
def test_a_tile_of_the_wrong_shape_is_refused_with_the_reason_it_is_counted_under(
    change, reason
) -> None:
    payload = json.loads(json.dumps(synthetic_survey().tile_payload(0, 0)))
    change(payload)
    with pytest.raises(DepthPayloadError) as caught:
        check_tile(json.loads(json.dumps(payload)), "s1", 0, 0)
    assert caught.value.reason == reason
    assert isinstance(caught.value, ValueError)


def test_the_bathymetry_summary_is_checked_and_only_its_fields_are_kept() -> None:
    payload = synthetic_survey().bathymetry() | {"junk": "x" * 1000}
    got = check_bathymetry(payload, "s1")
    assert "junk" not in got and got["holidays"] == payload["holidays"]
    assert got["compliant_share"] == payload["compliant_share"] and got["order"] == "1a"
    empty = {**payload, "least_depth_m": None, "least_depth_xy_m": None, "depth_range_m": None}
    assert check_bathymetry(empty, "s1")["least_depth_m"] is None
    for bad, reason in (
        ({"compliant_share": 1.5}, "bathymetry:compliant_share"),
        ({"compliant": payload["with_data"] + 1}, "bathymetry:counts"),
        ({"holidays": [{"xy_m": [[0, 0], [1, 1]]}]}, "bathymetry:holidays"),
        ({"holidays": [{"xy_m": [[0, 0], [1, 1], [0, 1]]}] * 300}, "bathymetry:holidays"),
        ({"depth_range_m": [9.0, 2.0]}, "bathymetry:depth_range_m"),
        ({"least_depth_xy_m": [1.0]}, "bathymetry:least_depth_xy_m"),
        ({"survey": "s9"}, "bathymetry:key"),
    ):
        with pytest.raises(DepthPayloadError) as caught:
            check_bathymetry({**payload, **bad}, "s1")
        assert caught.value.reason == reason


# ------------------------------------------------------------------ merging
def test_a_delta_changes_only_its_cells_and_an_older_one_is_ignored() -> None:
    survey = synthetic_survey()
    grids = DepthGrids()
    assert grids.apply(check_tile(survey.tile_payload(0, 0), "s1", 0, 0), stamp=10)
    k = PROBE[1] * 32 + PROBE[0]
    before = grids.surveys["s1"].tiles[(0, 0)].columns["depth_m"].copy()
    survey.cells[PROBE] = {**survey.cells[PROBE], "depth_m": 14.5, "max_m": 14.6, "hits": 50}
    delta = survey.tile_payload(0, 0, seq=2, full=False, only={PROBE})
    assert len(delta["cells"]["k"]) == 1
    assert grids.apply(check_tile(delta, "s1", 0, 0), stamp=11)
    after = grids.surveys["s1"].tiles[(0, 0)].columns["depth_m"]
    assert after[k] == pytest.approx(14.5) and before[k] != pytest.approx(14.5)
    assert np.flatnonzero(after != before).tolist() == [k]
    stale = survey.tile_payload(0, 0, seq=2, full=False, only={OTHER})  # not newer than the tile
    stale["cells"]["depth_m"] = [9.99]
    stale["cells"]["max_m"] = [10.0]
    assert not grids.apply(check_tile(stale, "s1", 0, 0), stamp=12)
    late = survey.tile_payload(0, 0, seq=9)  # a late query reply: an older stamp than held
    assert not grids.apply(check_tile(late, "s1", 0, 0), stamp=5)
    assert grids.ignored == Counter({"grid:old_seq": 1, "stale": 1})
    assert grids.cells_with_data("s1") == 1024


def test_tiles_are_bounded_and_of_one_lattice_per_survey() -> None:
    survey = synthetic_survey()
    grids = DepthGrids(max_tiles=3)
    for ti, tj in TILES:
        grids.apply(check_tile(survey.tile_payload(ti, tj), "s1", ti, tj))
    assert grids.n_tiles == 3 and grids.ignored["grid:too_many_tiles"] == 5
    other = survey.tile_payload(-1, -1) | {"cell_m": 2.0}
    assert not grids.apply(check_tile(other, "s1", -1, -1))
    assert grids.ignored["grid:lattice"] == 1


def test_deltas_through_a_browser_s_outbox_leave_the_page_with_the_feed_s_grid() -> None:
    """Full 1, delta 2, full 3, delta 4 of one tile, queued for a slow browser: full 3 takes full
    1's place ahead of delta 2, which the page ignores as older; delta 4 applies."""
    survey = synthetic_survey()
    feed, box = WebFeed("f"), Outbox()
    steps = [(1, True, None), (2, False, {(0, 0)}), (3, True, None), (4, False, {(1, 1)})]
    for n, (seq, full, only) in enumerate(steps):
        for ij in only or ():
            survey.cells[ij] = {**survey.cells[ij], "depth_m": 3.0 + seq, "max_m": 9.0}
        out, _ = feed.handle(
            _received(survey.key(0, 0), survey.tile_payload(0, 0, seq, full, only), n), 0.0
        )
        for key, msg in out:
            box.put(key, msg)
    taken = box.take()
    assert [(m["seq"], m["full"]) for m in taken] == [(3, True), (2, False), (4, False)]
    page = DepthGrids()  # the page's rule: a full replaces, a delta applies above the tile's seq
    for m in taken:
        payload = {"schema": SCHEMA_GRID_TILE, "survey": m["id"], "tile_cells": 32, **m}
        page.apply(check_tile(payload, "s1", 0, 0))
    assert page.snapshot() == feed.grids.snapshot()
    depth = page.surveys["s1"].tiles[(0, 0)].columns["depth_m"]
    assert depth[33] == pytest.approx(7.0) and depth[0] == pytest.approx(5.0)


# ------------------------------------------------------------------ the consoles
def test_the_web_feed_sends_tiles_and_the_summary_counts_the_malformed_and_snapshots_it_all() -> (
    None
):
    survey = synthetic_survey()
    feed = WebFeed("f")
    out, _ = feed.handle(_received(survey.key(0, 0), survey.tile_payload(0, 0), 1), 0.0)
    assert [k for k, _ in out] == [("grid", "s1", 0, 0)]
    delta = survey.tile_payload(0, 0, seq=2, full=False, only={PROBE})
    out, _ = feed.handle(_received(survey.key(0, 0), delta, 2), 0.0)
    assert [k for k, _ in out] == [("grid", "s1", 0, 0, 2)] and out[0][1]["cells"]["k"] == [330]
    bad = survey.tile_payload(1, 0)
    bad["cells"]["depth_m"][0] = "deep"
    assert feed.handle(_received(survey.key(1, 0), bad, 3), 0.0)[0] == []
    assert feed.handle(_received(survey.key(1, 0), b"{not json", 4), 0.0)[0] == []
    assert feed.handle(_received(survey.key(1, 0, fleet="g"), bad, 5), 0.0)[0] == []
    out, _ = feed.handle(_received("oceano/f/survey/s1/bathymetry", survey.bathymetry(), 6), 0.0)
    assert [k for k, _ in out] == [("survey", "s1", "bathymetry")]
    assert out[0][1]["d"]["compliant_share"] == survey.bathymetry()["compliant_share"]
    assert feed.view.ignored == Counter({"grid:cells": 1, "bad_json": 1, "foreign_key": 1})
    snap = feed.snapshot()
    grids = [m for m in snap if m["t"] == "grid"]
    assert [(m["tile"], m["seq"], m["full"], len(m["cells"]["k"])) for m in grids] == [
        ([0, 0], 2, True, 1024)
    ]
    assert {"t": "survey", "id": "s1", "k": "bathymetry", "d": out[0][1]["d"]} in snap


def test_the_terminal_console_shows_the_data_coverage_and_skips_the_tiles() -> None:
    survey = synthetic_survey()
    view = FleetView("f")
    b = survey.bathymetry()
    assert view.apply("oceano/f/survey/s1/bathymetry", b, 0.0)
    assert not view.apply(survey.key(0, 0), survey.tile_payload(0, 0), 0.0)
    assert not view.apply("oceano/f/survey/s1/bathymetry", {**b, "compliant_share": -1}, 0.0)
    text = view.render(0.0)
    share = 100 * b["compliant_share"]
    assert (
        f"  data coverage {share:.1f} % (S-44 1a: {b['compliant']} of 8192 cells compliant" in text
    )
    assert f"{len(survey.cells)} with data); least depth {b['least_depth_m']:.2f} m at x " in text
    assert 85.0 < share < 95.0 and len(survey.cells) == 8192 - 48
    assert view.grid_tiles_seen == 1 and view.ignored == Counter({"bathymetry:compliant_share": 1})
