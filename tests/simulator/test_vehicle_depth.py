"""The boat sends its queued depth cells in its own slot after its telemetry, never instead."""

from __future__ import annotations

import math

import pytest

import dialect as mav
from dialect.budget import realistic_depth_cells
from dialect.messages import DepthCells, LinkPlan
from dialect.soundings import DepthReport
from simulator.vehicle import VehicleConfig
from tests.simulator.test_vehicle_core import STANDALONE, Bench, _air, _of


def _bench(slot_len_s: float, **config) -> Bench:
    b = Bench(config=VehicleConfig(**(STANDALONE | config)))
    b.heartbeat()
    b.run(0.3)
    plan = LinkPlan(1, 42, 5.0, 5, cycle_s=1.0, slot_start_s=0.40, slot_len_s=slot_len_s)
    b.send(plan.to_mavlink())
    b.t = 1.0
    return b


def _queue_rows(b: Bench, rows: int) -> None:
    """The gridder's reports: a row of seven cells each 2.5 s of boat time, from the bench's now."""
    cells = realistic_depth_cells(rows=rows)
    for r in range(rows):
        row = tuple(c for _, c in cells[7 * r : 7 * r + 7])
        t_ms = b.core.time_boot_ms(b.t)
        b.core.queue_depth(DepthReport(t_ms, 5.0, 10.0 + 0.01 * r, 40, row), b.t)


def test_queued_cells_go_in_the_slot_after_the_telemetry_frame() -> None:
    b = _bench(0.20, depth_min_cells=21)
    _queue_rows(b, 3)  # 21 cells: enough to amortise a frame's header
    frames = b.run(4.0, dt_s=0.001, beacon_s=1.0)
    depth = _of(frames, "OCEANO_DEPTH_CELLS")
    telemetry = [t for t, f in frames if f.message.get_type() == "OCEANO_TELEMETRY"]
    assert len(depth) == 1 and b.core.stats["depth_cells_out"] == 21
    (t_depth, msg) = depth[0]
    # in a slot (phase 0.40..0.60), after that slot's telemetry frame, which went first
    phase = (t_depth - 1.0) % 1.0
    assert 0.40 - 1e-6 <= phase <= 0.60
    same_slot = [t for t in telemetry if abs(t - t_depth) < 0.2 and t < t_depth]
    assert same_slot, "the depth frame came before its slot's telemetry"
    report = DepthCells.from_mavlink(msg).report
    assert len(report.cells) == 21 and abs(report.nadir_m - 10.02) < 0.006
    # every cycle still had its telemetry frame
    cycles = {math.floor(t - 1.0) for t in telemetry}
    assert cycles == {0, 1, 2}


def test_a_slot_without_room_after_the_telemetry_holds_the_cells_back() -> None:
    b = _bench(0.075, depth_min_cells=7)  # a telemetry frame and no more
    _queue_rows(b, 2)
    frames = b.run(5.0, dt_s=0.001, beacon_s=1.0)
    assert not _of(frames, "OCEANO_DEPTH_CELLS") and b.core.depth.waiting == 14
    assert [round(t, 1) for t, _ in _of(frames, "OCEANO_TELEMETRY")] == [2.4, 3.4, 4.4]
    for t, f in frames:
        assert ((t - 1.0) % 1.0) + _air(f) <= 0.475 + 1e-6


def test_few_cells_wait_for_the_max_age_and_the_queue_drops_the_oldest() -> None:
    b = _bench(0.20, depth_min_cells=100, depth_max_age_s=2.5, depth_queue_cells=10)
    _queue_rows(b, 2)  # 14 cells into a queue of 10: the 4 oldest dropped
    assert b.core.stats["depth_cells_dropped"] == 4 and b.core.depth.waiting == 10
    early = b.run(3.4, dt_s=0.001, beacon_s=1.0)
    assert not _of(early, "OCEANO_DEPTH_CELLS")  # 2.4 s old at the t = 3.4 s slot
    late = b.run(4.7, dt_s=0.001, beacon_s=1.0)
    ((_, msg),) = _of(late, "OCEANO_DEPTH_CELLS")
    report = DepthCells.from_mavlink(msg).report
    first = realistic_depth_cells(rows=2)[4][1]
    assert len(report.cells) == 10 and (report.cells[0].i, report.cells[0].j) == (first.i, first.j)


def test_a_cell_closed_again_while_it_waits_is_combined_and_sent_once() -> None:
    """The boat came back over a row it had not sent yet: the queue keeps one entry a cell,
    the two summaries combined as the GCS would (inverse variance, hits added, min and max)."""
    b = _bench(0.20, depth_min_cells=100, depth_max_age_s=2.5)
    _queue_rows(b, 1)
    first = b.core.depth._cells[0][2]
    again = type(first)(first.i, first.j, first.depth_m + 0.02, first.sigma_m, 9, 1.0, 30.0)
    t_ms = b.core.time_boot_ms(b.t)
    b.core.queue_depth(DepthReport(t_ms, 5.0, math.nan, 0, (again,)), b.t)
    assert b.core.depth.waiting == 7 and b.core.stats["depth_cells_combined"] == 1
    late = b.run(4.7, dt_s=0.001, beacon_s=1.0)
    ((_, msg),) = _of(late, "OCEANO_DEPTH_CELLS")
    cells = DepthCells.from_mavlink(msg).report.cells
    (one,) = [c for c in cells if (c.i, c.j) == (first.i, first.j)]
    assert len(cells) == 7 and one.hits == first.hits + 9
    assert one.depth_m == pytest.approx(first.depth_m + 0.01, abs=0.006)  # equal σ: the mean
    assert one.sigma_m == pytest.approx(first.sigma_m / math.sqrt(2), abs=0.006)
    assert one.min_m == pytest.approx(1.0, abs=0.01) and one.max_m == pytest.approx(30.0, abs=0.1)
    assert b.core.depth.waiting == 0 and not b.core.depth._queued


def test_the_queue_holds_a_surveys_backlog_by_default() -> None:
    """At the default bound the queue keeps an hour's cells past what the slot took (3 cells/s
    above the budget): none dropped, drained in the slots after."""
    assert VehicleConfig().depth_queue_cells >= 3 * 3600


# -- the shared depth slot ------------------------------------------------------------------------
DEPTH_START_S, DEPTH_LEN_S = 0.128, 0.100  # the 12-boat plan's: after the GCS slot, 96 B


def _slotted_bench(**config) -> Bench:
    """A boat holding slot 0.40..0.465 of a 1 s plan with a depth slot at 0.128..0.228."""
    b = Bench(config=VehicleConfig(**(STANDALONE | config)))
    b.heartbeat()
    b.run(0.3)
    plan = LinkPlan(
        1,
        42,
        5.0,
        5,
        cycle_s=1.0,
        slot_start_s=0.40,
        slot_len_s=0.065,
        depth_slot_start_s=DEPTH_START_S,
        depth_slot_len_s=DEPTH_LEN_S,
    )
    b.send(plan.to_mavlink())
    b.t = 1.0
    return b


def _cycles(b: Bench, turns: list[int | None]) -> list[tuple[float, object]]:
    """One 1 s cycle per entry: a beacon naming that system id's depth turn (None: the beacon is
    lost), polled every ms; the frames sent, with the cycle's start time."""
    out = []
    for turn in turns:
        start = b.t
        if turn is not None:
            b.send(
                mav.MAVLink_heartbeat_message(
                    mav.MAV_TYPE_GCS,
                    mav.MAV_AUTOPILOT_INVALID,
                    0,
                    LinkPlan.beacon_mode(1.0, turn),
                    mav.MAV_STATE_ACTIVE,
                    3,
                )
            )
        out += [(start, t, f) for t, f in b.run(start + 1.0, dt_s=0.001)]
    return out


def test_the_beacon_carries_the_cycle_and_the_depth_turn() -> None:
    assert LinkPlan.beacon_mode(1.0) == 1000  # no depth slot: the cycle alone, as before
    assert LinkPlan.beacon_mode(1.0, 0) == 1000
    mode = LinkPlan.beacon_mode(2.5, 7)
    assert mode == 2500 + (7 << 16) and LinkPlan.beacon_fields(mode) == (2500, 7)
    back = LinkPlan.from_mavlink(
        LinkPlan(
            3, 1, 5.0, 5, 1.0, 0.4, 0.065, depth_slot_start_s=0.128, depth_slot_len_s=0.1
        ).to_mavlink()
    )
    assert (back.depth_slot_start_s, back.depth_slot_len_s) == (0.128, 0.1)


def test_depth_goes_in_the_depth_slot_only_in_the_boats_turn() -> None:
    b = _slotted_bench(depth_min_cells=7)
    _queue_rows(b, 12)  # 84 cells: more than two 96 B frames hold
    sent = _cycles(b, [2, 1, 2, None, 1, 1])
    depth = [(start, t, f) for start, t, f in sent if f.message.get_type() == "OCEANO_DEPTH_CELLS"]
    # one frame in each cycle whose beacon named boat 1 (the 2nd, 5th and 6th), none in the others
    assert [round(start) for start, _, _ in depth] == [2, 5, 6]
    for start, t, f in depth:
        # inside the depth slot of that beacon's cycle, and within its 96 B
        assert t - start >= DEPTH_START_S - 1e-6 and t - start + _air(f) <= DEPTH_START_S + 0.1
        assert len(f.raw) <= 96
    cells = [len(DepthCells.from_mavlink(f.message).report.cells) for _, _, f in depth]
    assert cells[0] >= 30 and sum(cells) == 84 and b.core.depth.waiting == 0, cells
    # telemetry still went in its own slot every cycle, beacon heard or not (the first cycle
    # after the plan gathers its batch)
    telemetry = [(start, t) for start, t, f in sent if f.message.get_type() == "OCEANO_TELEMETRY"]
    assert sorted({round(s) for s, _ in telemetry}) == [2, 3, 4, 5, 6]
    assert all(0.40 - 1e-6 <= t - s <= 0.465 for s, t in telemetry)


def test_a_boat_that_missed_the_beacon_keeps_quiet_in_the_depth_slot() -> None:
    b = _slotted_bench(depth_min_cells=7)
    _queue_rows(b, 8)  # 56 cells: more than one frame holds
    sent = _cycles(b, [1, None, None])  # its turn, then two cycles without a beacon heard
    depth = [round(s) for s, _, f in sent if f.message.get_type() == "OCEANO_DEPTH_CELLS"]
    assert depth == [1] and b.core.depth.waiting > 0  # cells left, yet the next cycles quiet
    assert b.core.schedule.depth_turn == 1  # (the last beacon heard named it: not counted on)


def test_the_boat_reads_the_plans_cell_size() -> None:
    b = Bench(config=VehicleConfig(**STANDALONE))
    assert b.core.cell_m == 5.0  # no plan: the default lattice
    b.heartbeat()
    b.send(LinkPlan(1, 7, 5.0, 5, 1.0, 0.4, 0.065, cell_m=2.5).to_mavlink())
    assert b.core.cell_m == 2.5
