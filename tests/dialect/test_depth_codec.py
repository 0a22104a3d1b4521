"""OCEANO_DEPTH_CELLS: round trips within the steps, predictions, bounds, corrupt frames, size."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import dialect as mav
from dialect import depth_codec as dc
from dialect.budget import depth_budget, realistic_depth_cells
from dialect.errors import DialectDecodeError, DialectRangeError
from dialect.messages import DepthCells, from_mavlink
from dialect.soundings import CellSummary, DepthReport
from dialect.stream import Encoder, Frame, FrameParser
from dialect.telemetry_codec import rice_bits


def _cell(i: int, j: int, depth: float, sigma: float = 0.01, hits: int = 20) -> CellSummary:
    return CellSummary(i, j, depth, sigma, hits, depth - 0.05, depth + 0.07)


@st.composite
def _cells(draw: st.DrawFn) -> tuple[CellSummary, ...]:
    n = draw(st.integers(1, 30))
    i, j = draw(st.integers(-32000, 32000)), draw(st.integers(-32000, 32000))
    out = []
    for _ in range(n):
        i = max(-32767, min(32767, i + draw(st.integers(-8, 8))))
        j = max(-32767, min(32767, j + draw(st.integers(-3, 3))))
        d = draw(st.floats(0.0, 300.0))
        lo, hi = draw(st.floats(0, 2.0)), draw(st.floats(0, 2.0))
        out.append(
            CellSummary(
                i,
                j,
                d,
                draw(st.floats(0.0005, 20.0)),
                draw(st.integers(1, 500)),
                max(0.0, d - lo),
                d + hi,
            )
        )
    return tuple(out)


@settings(max_examples=150, deadline=None)
@given(_cells(), st.sampled_from([0.001, 0.01, 0.02, 0.05]), st.booleans())
def test_random_cells_round_trip_within_their_steps(cells, step, nadir) -> None:
    report = DepthReport(123_456, 5.0, 7.5 if nadir else math.nan, 80, cells)
    data, n = dc.pack(report, step, 0.1)
    assert len(data) <= dc.DEPTH_DATA_BYTES
    back = dc.unpack(123_456, data.ljust(dc.DEPTH_DATA_BYTES, b"\0"))
    assert n >= 1 and len(back.cells) == n
    assert back.cell_m == 5.0 and back.time_boot_ms == 123_456
    if nadir:
        assert abs(back.nadir_m - 7.5) <= step / 2 + 1e-9 and back.nadir_age_ms == 80
    else:
        assert math.isnan(back.nadir_m)
    spread = max(1, round(0.1 / step)) * step
    for a, b in zip(cells, back.cells):
        assert (b.i, b.j, b.hits) == (a.i, a.j, min(a.hits, dc.HITS_MAX))
        assert abs(b.depth_m - a.depth_m) <= step / 2 + 1e-9
        sent = max(dc.SIGMA_MIN_M, math.hypot(a.sigma_m, step / math.sqrt(12)))
        assert abs(math.log2(b.sigma_m / sent)) <= 0.5 / dc.SIGMA_PER_OCTAVE + 1e-9
        assert b.min_m <= a.min_m + 1e-9 and b.min_m >= a.min_m - spread - step
        assert b.max_m >= a.max_m - 1e-9 and b.max_m <= a.max_m + spread + step


def test_a_swath_row_after_row_costs_no_position_bits_from_the_second_row() -> None:
    cells = tuple(c for _, c in realistic_depth_cells(rows=6))
    coded = dc._code_cells(cells, 0.01, 0.1)
    di, dj = coded.columns[0], coded.columns[1]
    # cell 1: (1, 0) against none; then the step before; the row's end: (-6, 1) against (1, 0)
    assert di[:7] == [2, 0, 0, 0, 0, 0, 13] and dj[:7] == [0] * 6 + [2]
    assert set(di[7:]) == {0} and set(dj[7:]) == {0}  # from the second row: the row before's walk


def test_k_is_the_cheapest_per_field() -> None:
    cells = tuple(_cell(10 + k, 5, 10.0 + 0.03 * k) for k in range(20))
    report = DepthReport(1, 5.0, math.nan, 0, cells)
    data, n = dc.pack(report, 0.01)
    assert n == 20
    coded = dc._code_cells(cells, 0.01, 0.1)
    # the depth residuals of a 3 cm/cell slope at 1 cm: zig-zag 6 after the first step
    assert coded.columns[2] == [6] * 19
    best = min(range(8), key=lambda k: sum(rice_bits(u, k) for u in coded.columns[2]))
    assert best == 2  # 6 >> 2 = 1: four bits a cell; k = 3 would be four too, k = 1 five
    r = dc.BitReader(data)
    dc.get_rice(r, dc.COUNT_K)
    r.get(1), dc.get_rice(r, dc.STEP_K), dc.get_rice(r, dc.MULT_K), r.get(1)
    ks = [r.get(3) for _ in range(7)]
    assert ks[2] == best and ks[0] == 0 and ks[1] == 0  # di: 2 once, then 0s; dj: all 0


def test_pack_fits_what_it_is_given_and_says_how_many() -> None:
    cells = tuple(c for _, c in realistic_depth_cells(rows=20))
    report = DepthReport(1, 5.0, 10.0, 100, cells)
    data, n = dc.pack(report, max_bytes=40)
    assert len(data) <= 40 and 5 <= n < len(cells)
    _, m = dc.pack(report, max_bytes=41)
    assert m >= n
    with pytest.raises(DialectRangeError, match="max_bytes"):
        dc.pack(report, max_bytes=3)
    with pytest.raises(Exception, match="cells"):
        DepthCells(DepthReport(1, 5.0, 10.0, 0, cells * 3)).to_mavlink()


@pytest.mark.parametrize(
    ("cell", "field"),
    [
        (CellSummary(40000, 0, 10.0, 0.01, 3, 9.9, 10.1), "cells[0].i"),
        (CellSummary(0, 0, -1.0, 0.01, 3, -1.1, -0.9), "cells[0].depth_m"),
        (CellSummary(0, 0, 10.0, 0.0, 3, 9.9, 10.1), "cells[0].sigma_m"),
        (CellSummary(0, 0, 10.0, 100.0, 3, 9.9, 10.1), "cells[0].sigma_m"),
        (CellSummary(0, 0, 10.0, 0.01, 0, 9.9, 10.1), "cells[0].hits"),
        (CellSummary(0, 0, 10.0, 0.01, 3, 10.7, 10.6), "cells[0].min_m"),  # min above max
        (CellSummary(0, 0, 10.0, 0.01, 3, float("nan"), 10.6), "cells[0].min_m"),
        (CellSummary(0, 0, 10.0, math.nan, 3, 9.9, 10.1), "cells[0].sigma_m"),
    ],
)
def test_out_of_range_values_are_range_errors_naming_the_field(cell, field) -> None:
    with pytest.raises(DialectRangeError) as err:
        dc.pack(DepthReport(1, 5.0, math.nan, 0, (cell,)))
    assert err.value.field == field


def test_steps_and_cell_sizes_out_of_range() -> None:
    report = DepthReport(1, 5.0, math.nan, 0, (_cell(0, 0, 10.0),))
    for kwargs, field in (
        ({"depth_step_m": 0.0125}, "depth_step_m"),
        ({"depth_step_m": 2.0}, "depth_step_m"),
        ({"spread_step_m": 0.0}, "spread_step_m"),
    ):
        with pytest.raises(DialectRangeError) as err:
            dc.pack(report, **kwargs)
        assert err.value.field == field
    with pytest.raises(DialectRangeError, match="cell_m"):
        dc.pack(DepthReport(1, 0.0, math.nan, 0, ()))
    with pytest.raises(DialectRangeError, match="nadir_age_ms"):
        dc.pack(DepthReport(1, 5.0, 3.0, -5, ()))
    assert dc.depth_step_for(0.02) == 0.01 and dc.depth_step_for(0.001) == 0.001
    big = dc.unpack(1, dc.pack(DepthReport(1, 2.5, math.nan, 0, ())).data)
    assert big.cell_m == 2.5 and big.cells == ()


def test_corrupt_frames_are_decode_errors_naming_what() -> None:
    with pytest.raises(DialectDecodeError, match=r"bit stream|count"):
        dc.unpack(1, b"\xff" * 8)
    good = dc.pack(DepthReport(1, 5.0, 10.0, 5, (_cell(3, 4, 10.0), _cell(4, 4, 10.1)))).data
    with pytest.raises(DialectDecodeError):
        dc.unpack(1, good[:3])
    # count 200 cells in a 10-byte frame
    w = dc.BitWriter()
    dc.put_rice(w, 200, dc.COUNT_K)
    w.put(1, 1)
    w.put(0, 8)
    with pytest.raises(DialectDecodeError, match="200 cells"):
        dc.unpack(1, w.to_bytes().ljust(10, b"\0"))
    # the first cell's hits field is read, then a further cell's residual walks it past 64
    w = dc.BitWriter()
    dc.put_rice(w, 2, dc.COUNT_K)
    w.put(1, 1), dc.put_rice(w, 9, dc.STEP_K), dc.put_rice(w, 9, dc.MULT_K), w.put(0, 1)
    for _ in range(7):
        w.put(0, 3)
    w.put(0, 16), w.put(0, 16), dc.put_rice(w, 1000, 10), w.put(10, 6), w.put(63, 6)
    w.put(0, 1), w.put(0, 1)  # below, above of cell 0
    for u in (2, 0, 0, 0, 2, 0, 0):  # di = +1, hits + 1
        dc.put_rice(w, u, 0)
    with pytest.raises(DialectDecodeError, match=r"cells\[1\] hits 65"):
        dc.unpack(1, w.to_bytes().ljust(20, b"\0"))


def test_the_typed_message_goes_through_mavlink_and_back() -> None:
    cells = tuple(c for _, c in realistic_depth_cells(rows=4))
    report = DepthReport(4_000_000_000, 5.0, 10.02, 140, cells)
    raw = Encoder(3, mav.MAV_COMP_ID_AUTOPILOT1).encode(DepthCells(report))
    (frame,) = [e for e in FrameParser().feed(raw) if isinstance(e, Frame)]
    back = from_mavlink(frame.message)
    assert isinstance(back, DepthCells)
    assert back.report.time_boot_ms == 4_000_000_000 and len(back.report.cells) == 28
    assert frame.msgid == mav.MAVLINK_MSG_ID_OCEANO_DEPTH_CELLS == 54010


def test_the_issue_survey_costs_about_two_bytes_a_cell_and_at_most_8_bytes_a_second() -> None:
    b = depth_budget(frame_every_s=12.0)
    assert 2.7 <= b.cells_per_s <= 2.9
    assert b.bytes_per_cell <= 2.0
    assert b.bytes_per_boat_s <= 8.0
    assert depth_budget(frame_every_s=10.0).bytes_per_boat_s <= 8.5


def test_a_centre_depth_outside_its_soundings_range_codes_the_range_outwards() -> None:
    """A plane fit's centre depth can lie outside the soundings' [min, max] (a convex bottom):
    the frame carries it, and the decoded min/max still bound the soundings, outwards."""
    cell = CellSummary(3, 4, 10.0, 0.01, 30, 10.05, 10.2)
    (back,) = dc.unpack(0, dc.pack(DepthReport(0, 5.0, float("nan"), 0, (cell,))).data).cells
    assert abs(back.depth_m - 10.0) <= 0.005
    assert back.min_m <= 10.05 and back.max_m >= 10.2 - 1e-9
