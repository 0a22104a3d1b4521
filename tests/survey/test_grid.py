"""The live grid: inverse-variance merge of boats, consistency and fliers, S-44 compliance at the
order's limits, coverage and holidays from the data, infill planned over a hole, the record."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import box

from dialect.soundings import CellSummary
from gcs.errors import GridError, GridRecordError, SurveyError
from gcs.survey import SurveyBook, from_record, to_record
from gcs.survey.grid import FLAG_FLIER, FLAG_INCONSISTENT, FLAG_NONE, MIN_HITS, LiveGrid
from gcs.survey.s44 import thu_m, tvu_m
from planner.survey_area import plan_lines

AREA = box(0.0, 0.0, 200.0, 100.0)  # 40 x 20 cells of 5 m


def _cell(g: LiveGrid, i: int, j: int) -> dict:
    c = g.tile_cells(i // 32, j // 32)
    k = (j % 32) * 32 + i % 32
    (row,) = np.flatnonzero(c["k"] == k)
    return {key: v[row] for key, v in c.items()}


def _block(i0, i1, j0, j1, depth=10.0, sigma=0.03, hits=20, skip=()):
    def d(i, j):
        return depth(i, j) if callable(depth) else depth

    return [
        CellSummary(i, j, d(i, j), sigma, hits, d(i, j) - 0.05, d(i, j) + 0.05)
        for i in range(i0, i1)
        for j in range(j0, j1)
        if (i, j) not in skip
    ]


def test_two_boats_that_agree_shrink_sigma_by_sqrt_2_and_hits_add():
    g = LiveGrid(5.0, "1a", AREA)
    g.add([CellSummary(3, 4, 10.0, 0.05, 12, 9.9, 10.1)], 0.2, 5.0)
    one = _cell(g, 3, 4)
    g.add([CellSummary(3, 4, 10.0, 0.05, 8, 9.95, 10.2)], 0.2, 5.0)
    two = _cell(g, 3, 4)
    assert one["u95_m"] == pytest.approx(1.96 * 0.05, abs=1e-9)
    assert two["u95_m"] == pytest.approx(1.96 * 0.05 / math.sqrt(2), abs=1e-9)
    assert two["depth_m"] == pytest.approx(10.0)
    assert two["hits"] == 20 and two["min_m"] == pytest.approx(9.9) and two["max_m"] == 10.2
    assert two["flag"] == FLAG_NONE


def test_unequal_sigmas_weight_by_inverse_variance():
    g = LiveGrid(5.0, "1a", AREA)
    g.add(
        [CellSummary(1, 1, 10.0, 0.02, 10, 9.9, 10.1), CellSummary(1, 1, 10.1, 0.04, 10, 10, 10.2)]
    )
    c = _cell(g, 1, 1)
    w1, w2 = 1 / 0.02**2, 1 / 0.04**2
    assert c["depth_m"] == pytest.approx((w1 * 10.0 + w2 * 10.1) / (w1 + w2), abs=1e-9)  # 10.02
    # Q = 0.1^2 / (0.02^2 + 0.04^2) = 5 on one degree of freedom, the tile's only pair: the
    # DerSimonian-Laird tau^2 = (Q - 1) / (W - WW/W) = 4 / 1000 m^2, reaching the mean as
    # tau^2 WW / W^2: sigma 0.0551 m (the better boat alone said 0.02)
    W, WW = w1 + w2, w1 * w1 + w2 * w2
    tau2 = (5.0 - 1.0) / (W - WW / W)
    assert tau2 == pytest.approx(0.004)
    assert c["u95_m"] == pytest.approx(1.96 * math.sqrt(1 / W + tau2 * WW / W**2), abs=1e-9)
    assert c["flag"] == FLAG_NONE  # 2.2 sigma of the difference: not inconsistent


def _pairs(rng, bias_sigma_m: float, n: int = 600):
    """``n`` cells of one tile each sounded twice by honest summaries (sigma 0.02-0.06 m), each
    summary also off by a pass error of 1 sigma ``bias_sigma_m`` its sigma does not state."""
    truth = 10.0 + 0.5 * rng.random(n)
    out = []
    for k in range(n):
        i, j = k % 30, k // 30
        for _ in range(2):
            s = rng.uniform(0.02, 0.06)
            d = truth[k] + s * rng.normal() + bias_sigma_m * rng.normal()
            out.append(CellSummary(i, j, d, s, 20, d - 0.1, d + 0.1))
    return truth, out


def _honesty(g: LiveGrid, truth) -> tuple[float, float]:
    cells = g.tile_cells(0, 0)
    k = cells["k"]
    err = cells["depth_m"] - truth[(k // 32) * 30 + k % 32]
    sig = cells["u95_m"] / 1.96
    return float(np.sqrt(np.mean(err**2)) / np.sqrt(np.mean(sig**2))), float(np.mean(sig))


def test_a_tile_of_honest_agreeing_pairs_keeps_their_sigma_and_a_pass_error_is_measured():
    """tau^2 pooled over a tile's consistent cells: honest pairs pool to ~0 (the merged sigma is
    1/sqrt(W), no inflation), pairs whose passes disagree by 0.05 m pool to it; either way the
    RMS error over the RMS stated sigma is ~1 (the Birge ratio gave 0.77 on honest pairs)."""
    rng = np.random.default_rng(5)
    honest_truth, honest = _pairs(rng, 0.0)
    g = LiveGrid(5.0, "1a", AREA)
    g.add(honest)
    ratio, _ = _honesty(g, honest_truth)
    assert 0.9 <= ratio <= 1.1
    w = np.array([1 / c.sigma_m**2 for c in honest]).reshape(-1, 2).sum(axis=1)
    internal = float(np.mean(1 / np.sqrt(w)))
    _, mean_sigma = _honesty(g, honest_truth)
    assert mean_sigma == pytest.approx(internal, rel=0.05)  # tau^2 ~ 0
    biased_truth, biased = _pairs(rng, 0.05)
    g = LiveGrid(5.0, "1a", AREA)
    g.add(biased)
    ratio, mean_sigma = _honesty(g, biased_truth)
    assert 0.9 <= ratio <= 1.15
    assert mean_sigma > 1.5 * internal  # the pass error, measured and stated


def test_two_boats_5_sigma_apart_are_flagged_inconsistent_and_inflate_sigma():
    g = LiveGrid(5.0, "1a", AREA)
    # 0.25 m apart with sigma 0.05 each: 5 of their sigma, 3.5 sigma of the difference (> 3)
    g.add(
        [
            CellSummary(5, 5, 10.0, 0.05, 20, 9.9, 10.1),
            CellSummary(5, 5, 10.25, 0.05, 20, 10.1, 10.3),
        ]
    )
    c = _cell(g, 5, 5)
    assert c["flag"] == FLAG_INCONSISTENT and c["ok"] == 0
    assert c["depth_m"] == pytest.approx(10.125)
    assert c["u95_m"] == pytest.approx(1.96 * 0.125, abs=1e-9)  # sigma = the half difference
    # 2 sigma apart: neither flagged nor inflated beyond the one boat's sigma
    g.add(
        [CellSummary(7, 5, 10.0, 0.05, 20, 9.9, 10.1), CellSummary(7, 5, 10.1, 0.05, 20, 10, 10.2)]
    )
    c = _cell(g, 7, 5)
    assert c["flag"] == FLAG_NONE and c["u95_m"] == pytest.approx(1.96 * 0.05, abs=1e-9)


@pytest.mark.parametrize(
    ("u95", "thu95", "hits", "ok"),
    [
        (-0.001, -0.01, MIN_HITS, True),  # just inside every limit
        (+0.001, -0.01, MIN_HITS, False),  # TVU just outside
        (-0.001, +0.01, MIN_HITS, False),  # THU just outside
        (-0.001, -0.01, MIN_HITS - 1, False),  # one sounding short
    ],
)
def test_compliance_at_the_order_s_limits(u95, thu95, hits, ok):
    g = LiveGrid(5.0, "1a", AREA)
    d = 10.0
    sigma = (float(tvu_m(d, "1a")) + u95) / 1.96  # TVU(10 m) = 0.5166 m
    hs = (float(thu_m(d, "1a")) + thu95) / 2.448  # THU(10 m) = 5.5 m
    g.add([CellSummary(2, 2, d, sigma, hits, d - 0.1, d + 0.1)], hs, 5.0)
    assert bool(_cell(g, 2, 2)["ok"]) is ok
    assert g.compliant == int(ok) and g.with_data == 1


def test_a_spike_is_a_flier_and_a_slope_is_not():
    g = LiveGrid(5.0, "1a", AREA)
    g.add(_block(0, 10, 0, 10, depth=lambda i, j: 5.0 + 0.4 * i))  # 0.4 m a cell slope
    g.add([CellSummary(15, 5, 12.0, 0.03, 3, 11.9, 12.1)])  # 2 m off, on 3 soundings
    g.add(_block(14, 17, 4, 7, depth=10.0, skip={(15, 5)}))
    assert _cell(g, 15, 5)["flag"] == FLAG_FLIER and _cell(g, 15, 5)["ok"] == 0
    flags = [int(_cell(g, i, j)["flag"]) for i in range(10) for j in range(10)]
    assert flags == [0] * 100
    assert _cell(g, 14, 5)["flag"] == FLAG_NONE  # its neighbour is the spike, not itself


def test_a_shoal_crest_on_many_soundings_is_the_least_depth_not_a_flier():
    """The crest of a shoal is shallower than every neighbour: backed by the boat's accepted
    soundings it is data, the chart's least depth (shoal-biased), never rejected as a spike."""
    g = LiveGrid(5.0, "1a", AREA)
    g.add(_block(10, 15, 3, 8, depth=lambda i, j: 2.5 + 1.8 * max(abs(i - 12), abs(j - 5))))
    assert _cell(g, 12, 5)["flag"] == FLAG_NONE and _cell(g, 12, 5)["ok"] == 1
    assert g.least_depth()[0] == 2.5


def test_cells_outside_the_area_and_its_margin_and_bad_summaries_are_refused_and_counted():
    g = LiveGrid(5.0, "1a", AREA, margin_m=50.0)
    g.add(
        [
            CellSummary(-10, 0, 10.0, 0.05, 5, 9.9, 10.1),  # 50 m west: inside the margin
            CellSummary(-11, 0, 10.0, 0.05, 5, 9.9, 10.1),  # 55 m west: out
            CellSummary(0, 5000, 10.0, 0.05, 5, 9.9, 10.1),  # 25 km north: out
            CellSummary(0, 0, float("nan"), 0.05, 5, 9.9, 10.1),
            CellSummary(0, 0, 10.0, 0.0, 5, 9.9, 10.1),
        ]
    )
    g.add([CellSummary(1, 1, 10.0, 0.05, 5, 9.9, 10.1)], cell_m=2.0)  # another lattice
    g.flush()
    assert g.stats == {
        "merged": 1,
        "refused_outside": 2,
        "refused_invalid": 2,
        "refused_lattice": 1,
    }
    assert g.with_data == 0  # the one merged is outside the area (in its margin)
    with pytest.raises(GridError, match="cell_m"):
        LiveGrid(0.0, "1a", AREA)
    with pytest.raises(GridError, match="at most"):
        LiveGrid(1.0, "1a", box(0, 0, 5000.0, 5000.0))


def test_coverage_and_holidays_come_from_compliant_cells():
    g = LiveGrid(5.0, "1a", AREA)
    hole = {(i, j) for i in range(20, 24) for j in range(8, 11)}  # 4 x 3 cells
    g.add(_block(0, 40, 0, 20, skip=hole | {(30, 15)}))
    g.add([CellSummary(30, 15, 10.0, 1.0, 20, 9, 11)])  # one cell too uncertain: a holiday too
    assert g.area_cells == 800 and g.with_data == 788
    assert g.compliant == 787 and g.compliant_share() == pytest.approx(787 / 800)
    hol = g.holidays()
    assert [h.cells for h in hol] == [12, 1]
    assert hol[0].area_m2 == pytest.approx(300.0) and hol[0].polygon.area == pytest.approx(300.0)
    assert hol[0].polygon.bounds == pytest.approx((100.0, 40.0, 120.0, 55.0))
    assert hol[1].polygon.bounds == pytest.approx((150.0, 75.0, 155.0, 80.0))


def test_an_exclusion_zone_is_no_holiday():
    area = box(0.0, 0.0, 200.0, 100.0).difference(box(100.0, 40.0, 120.0, 55.0))
    g = LiveGrid(5.0, "1a", area)
    g.add(_block(0, 40, 0, 20, skip={(i, j) for i in range(20, 24) for j in range(8, 11)}))
    assert g.area_cells == 788 and g.compliant_share() == 1.0 and g.holidays() == []


def test_a_hole_in_the_data_becomes_an_infill_line_over_it():
    area = box(0.0, 0.0, 300.0, 144.0)
    water = area.buffer(60.0)
    book = SurveyBook("s1", area, water, plan_lines(area, 40.0, 0.1, water=water))
    assert abs(math.sin(book.lines.heading_rad)) < 1e-9  # lines run east-west
    from dialect.soundings import DepthReport

    hole = {(i, j) for i in range(20, 26) for j in range(12, 15)}  # x 100..130, y 60..75
    cells = tuple(_block(0, 60, 0, 29, skip=hole))
    book.add_soundings(DepthReport(0, 5.0, 10.0, 0, cells), 0.2)
    book.update()
    assert book.by_data
    assert book.coverage() == pytest.approx(1 - 18 / book.grid.area_cells)
    (poly,) = book.holidays()
    assert poly.bounds == pytest.approx((100.0, 60.0, 130.0, 75.0))
    states = {lid: ln.state for lid, ln in book.book.items()}
    holed = [lid for lid, s in states.items() if s != "done"]
    assert holed and all(states[lid] == "partial" for lid in holed)
    left = book.remaining()
    # one infill line, nadir down the hole's middle (y 67.5), along the survey's lines, over the
    # hole and 10 m beyond each end: not a re-run of the two lines whose cells it cuts
    assert left is not None and left.ids == ("h1",)
    assert left.xy_m[0] == pytest.approx(np.array([[90.0, 67.5], [140.0, 67.5]]))
    plan = book.allocate({1: (-30.0, 70.0), 2: (-30.0, 10.0)})
    assert [lid for a in plan for lid in a.line_ids] == ["i001"]
    assert book.infill["i001"].vessel == 1 and book.infill_stats["lines"] == 1
    assert not book.complete
    # the infill sailed and its cells in: the survey is complete
    book.add_soundings(DepthReport(0, 5.0, 10.0, 0, tuple(_block(20, 26, 12, 15))), 0.2)
    book.update()
    assert book.coverage() == 1.0 and book.complete and book.remaining() is None


def test_a_survey_of_an_order_without_full_coverage_keeps_its_track_coverage():
    area = box(0.0, 0.0, 300.0, 144.0)
    book = SurveyBook(
        "s2",
        area,
        area.buffer(60.0),
        plan_lines(area, 40.0, 0.1, water=area.buffer(60.0)),
        order="2",
    )
    from dialect.soundings import DepthReport

    book.add_soundings(DepthReport(0, 5.0, 10.0, 0, tuple(_block(0, 60, 0, 29))), 0.2)
    book.update()
    assert not book.by_data and book.grid.compliant_share() == 1.0
    assert book.coverage() == 0.0  # no track yet


def test_the_grid_record_round_trips_and_a_corrupt_one_is_refused():
    g = LiveGrid(5.0, "1a", AREA)
    g.add(_block(0, 40, 0, 20, depth=lambda i, j: 8.0 + 0.1 * i + 0.05 * j, skip={(3, 3)}), 0.3)
    g.add([CellSummary(5, 5, 10.25, 0.03, 20, 10.1, 10.3)], 0.3)
    rec = g.to_record()
    assert rec["cells"] == 799 and len(rec["data"]) <= 4 * math.ceil(76 * 799 / 3)  # 76 B a cell
    back = LiveGrid.from_record(rec, AREA)
    a, b = g.layers(), back.layers()
    for name in ("depth_m", "u95_m", "thu95_m", "min_m", "max_m"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    for name in ("hits", "ok", "flag"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    # it goes on merging exactly: the same summary into both
    for grid in (g, back):
        grid.add([CellSummary(3, 3, 9.0, 0.03, 20, 8.9, 9.1)], 0.3)
    np.testing.assert_array_equal(g.layers().depth_m, back.layers().depth_m)
    bad = [
        {**rec, "schema": "nope"},
        {**rec, "data": rec["data"][:-8]},
        {**rec, "data": "!" + rec["data"][1:]},
        {**rec, "cells": rec["cells"] + 1},
        {**rec, "order": "9"},
        {**rec, "cell_m": -1.0},
    ]
    raw = bytearray(__import__("base64").b64decode(rec["data"]))
    raw[8:16] = np.float64(np.nan).tobytes()  # the first cell's W
    bad.append({**rec, "data": __import__("base64").b64encode(bytes(raw)).decode()})
    raw = bytearray(__import__("base64").b64decode(rec["data"]))
    raw[0:4] = np.int32(10_000).tobytes()  # a cell far out of the area
    bad.append({**rec, "data": __import__("base64").b64encode(bytes(raw)).decode()})
    for doc in bad:
        with pytest.raises(GridRecordError, match="grid"):
            LiveGrid.from_record(doc, AREA)


def test_the_survey_record_carries_its_grid_and_refuses_a_corrupt_one():
    area = box(0.0, 0.0, 300.0, 144.0)
    water = area.buffer(60.0)
    book = SurveyBook("s1", area, water, plan_lines(area, 40.0, 0.1, water=water))
    from dialect.soundings import DepthReport

    book.add_soundings(DepthReport(0, 5.0, 10.0, 0, tuple(_block(0, 30, 0, 29))), 0.2)
    book.update()
    import json

    doc = json.loads(json.dumps(to_record(book)))
    back = from_record(doc)
    assert back.grid is not None and back.grid.with_data == book.grid.with_data == 30 * 29
    assert back.coverage() == pytest.approx(book.coverage()) and back.by_data
    assert back.counts() == book.counts()
    doc["grid"]["data"] = doc["grid"]["data"][:100]
    with pytest.raises(SurveyError, match="survey record 's1': grid"):
        from_record(doc)


def test_a_holiday_outline_is_the_union_of_its_cells_whatever_the_blocks() -> None:
    """Runs merged across rows and outlines cut from each group's bounding box: every outline
    covers exactly its group's cells (area, and the cell centres in and out)."""
    from gcs.survey.judge import holidays_of

    rng = np.random.default_rng(3)
    bad = rng.random((40, 60)) < 0.55
    bad[5:12, 10:50] = True  # a block: one box of 7 rows
    cell_m = 5.0
    hol = holidays_of(bad, -7, 11, cell_m, max_polygons=1000)
    assert sum(h.cells for h in hol) == int(bad.sum())
    assert [h.cells for h in hol] == sorted((h.cells for h in hol), reverse=True)
    inside = np.zeros_like(bad)
    jj, ii = np.mgrid[0:40, 0:60]
    xc, yc = (ii - 7 + 0.5) * cell_m, (jj + 11 + 0.5) * cell_m
    for h in hol:
        assert h.polygon is not None and abs(h.polygon.area - h.area_m2) < 1e-6
        inside |= shapely.contains_xy(h.polygon, xc, yc)
    assert np.array_equal(inside, bad)
