"""The shared depth slot on a planned channel: GCS core, SITL boats and the radio on one clock.

Each boat's OCEANO_DEPTH_CELLS go in the depth slot of the cycles whose beacon names it, never
over another transmission, while every boat's telemetry still comes every cycle; and what the plan
holds for the issue's 12 boats at 5 Hz with their depth (printed: the budget of a cycle).
"""

from __future__ import annotations

import itertools
import math

import pytest

import dialect as mav
from dialect.budget import realistic_depth_cells
from dialect.messages import LinkPlan
from dialect.soundings import DepthReport
from dialect.stream import Frame, FrameParser
from gcs.core import CoreConfig, GcsCore
from gcs.core.linkplan import (
    HEARTBEAT_BYTES,
    SURVEY_DEPTH_BYTES_PER_S,
    LinkPlanError,
    VesselTraffic,
    plan_channel,
    plan_from_record,
    plan_record,
    telemetry_frame_bytes,
)
from gcs.sitl.harness import Harness
from planner import bundled_mission_path, load_mission
from simulator.fleet import SimFleet
from simulator.radio import RadioChannel, RadioParams

MISSION = load_mission(bundled_mission_path())
BOATS, RESERVE, SECONDS, STEADY_S = 11, 0.10, 40.0, 12.0
AIR_S_PER_BYTE = 10 / 9600


@pytest.fixture(scope="module")
def run() -> dict:
    """11 boats at 5 Hz in a 1 s cycle with the survey's depth (10 % uplink reserve), no loss:
    each boat's gridder closes a row of 7 cells every 2.5 s (2.8 cells/s, the issue's survey).
    Every transmission offered to the radio, with its start on the air."""
    core = GcsCore(
        CoreConfig(
            origin=MISSION.origin,
            uplink_reserve=RESERVE,
            depth_bytes_per_s=SURVEY_DEPTH_BYTES_PER_S,
        )
    )
    sim = SimFleet(BOATS, MISSION.origin, seed=3)
    radio = RadioChannel(RadioParams(loss_p=0.0), seed=3)
    h = Harness(core, sim, radio, keep_states=False)
    sent: list[tuple[float, float, object, Frame]] = []  # (start, end, station, frame)
    free: dict[object, float] = {}
    parser = FrameParser(datagram=True)
    transmit = radio.transmit

    def spy(t_s, side, data, station=None):
        start = max(t_s, free.get(station, -math.inf))  # a station's frames queue, as the radio's
        free[station] = end = start + len(data) * AIR_S_PER_BYTE
        for f in parser.feed(data):
            if isinstance(f, Frame):
                sent.append((start, end, station, f))
        return transmit(t_s, side, data, station)

    radio.transmit = spy
    cells = realistic_depth_cells(rows=int(SECONDS / 2.5) + 2)
    row, next_row = 0, 2.5
    while h.t_s < SECONDS - 1e-9:
        h.run(0.5)
        if h.t_s >= next_row - 1e-9:
            next_row += 2.5
            for c in sim.cores:
                closed = tuple(cell for _, cell in cells[7 * row : 7 * row + 7])
                c.queue_depth(DepthReport(c.time_boot_ms(h.t_s), 5.0, 10.0, 40, closed), h.t_s)
            row += 1
    return {"core": core, "sim": sim, "radio": radio, "sent": sent, "rows": row}


def _beacons(sent) -> list[tuple[float, int]]:
    """(end of the beacon on the air, the system id it gives the depth slot to)."""
    return [
        (end, LinkPlan.beacon_fields(f.message.custom_mode)[1])
        for _, end, station, f in sent
        if station == "gcs" and f.msgid == mav.MAVLINK_MSG_ID_HEARTBEAT
    ]


def test_the_plan_has_a_depth_slot_after_the_gcs_slot(run) -> None:
    plan = run["core"].plan
    assert (len(plan.slots), plan.rate_hz, plan.cycle_s) == (BOATS, 5.0, 1.0)
    # 96 B (one frame of the 12 s survey) after the 100 ms GCS slot, then the vessel slots
    assert (plan.depth_slot_start_s, plan.depth_slot_len_s, plan.depth_slot_bytes) == (
        0.078,
        0.1,
        96,
    )
    assert plan.slots[0].start_s == pytest.approx(0.078 + 0.1 + plan.guard_s)
    assert plan.depth_share_bytes_per_s == pytest.approx(96 / BOATS)
    assert plan_from_record(plan_record(plan)) == plan


def test_each_boats_depth_frames_go_in_its_turns_and_arrive(run) -> None:
    core, sent = run["core"], run["sent"]
    plan = core.plan
    beacons = _beacons(sent)
    depth = [
        (start, end, f)
        for start, end, station, f in sent
        if f.msgid == mav.MAVLINK_MSG_ID_OCEANO_DEPTH_CELLS
    ]
    assert len(depth) >= 2 * BOATS
    for start, end, f in depth:
        # the latest beacon before it named this boat, and it lies in that cycle's depth slot
        t_beacon, turn = max((b for b in beacons if b[0] <= start), key=lambda b: b[0])
        assert turn == f.sysid
        assert plan.depth_slot_start_s - 1e-6 <= start - t_beacon
        assert end - t_beacon <= plan.depth_slot_start_s + plan.depth_slot_len_s + 0.003
    # the turns go round the boats in slot order, one a cycle; every boat's frames arrived
    steady = [turn for t, turn in beacons if t >= STEADY_S]
    order = [s.sysid for s in plan.slots]
    k = order.index(steady[0])
    assert steady == [order[(k + i) % BOATS] for i in range(len(steady))]
    frames = {v.sysid: v.depth["frames"] for v in core.vessels.values()}
    sent_by = {f.sysid for _, _, f in depth}
    assert sent_by == set(order) and all(frames[s] >= 2 for s in order), frames
    assert sum(frames.values()) == len(depth)  # no loss, no collision: all arrived
    # and what the boats closed reached the GCS but for the last turn's worth
    cells = sum(v.depth["cells"] for v in core.vessels.values())
    queued = sum(c.depth.waiting for c in run["sim"].cores)
    assert cells + queued == BOATS * 7 * run["rows"] and queued <= BOATS * 40
    assert all(c.stats["depth_cells_dropped"] == 0 for c in run["sim"].cores)


def test_no_transmission_overlaps_another_once_the_boats_hold_the_plan(run) -> None:
    sent = sorted((s, e, st) for s, e, st, _ in run["sent"] if s >= STEADY_S)
    overlaps = [(a, b) for a, b in itertools.pairwise(sent) if b[0] < a[1] - 1e-9 and a[2] != b[2]]
    assert not overlaps
    assert run["radio"].stats.collisions <= 4  # (the join, while the boats ask in the windows)


def test_every_boat_still_sends_its_telemetry_every_cycle(run) -> None:
    plan = run["core"].plan
    slot = {sl.sysid: sl for sl in plan.slots}
    beacons = [t for t, _ in _beacons(run["sent"]) if STEADY_S <= t < SECONDS - 1.0]
    boats = [(s, e, f) for s, e, st, f in run["sent"] if st != "gcs"]
    telemetry = dict.fromkeys(slot, 0)
    for t0, t1 in itertools.pairwise(beacons):
        # each boat sends in its own slot every cycle, whoever holds the depth turn
        own = sorted(
            f.sysid
            for s, e, f in boats
            if t0 <= s < t1
            and f.msgid != mav.MAVLINK_MSG_ID_OCEANO_DEPTH_CELLS
            and slot[f.sysid].start_s - 1e-6 <= s - t0
            and e - t0 <= slot[f.sysid].start_s + slot[f.sysid].len_s + 0.003
        )
        assert sorted(set(own)) == sorted(slot), (t0, own)
        for s, _, f in boats:
            if t0 <= s < t1 and f.msgid == mav.MAVLINK_MSG_ID_OCEANO_TELEMETRY:
                telemetry[f.sysid] += 1
    # a telemetry frame every cycle but the one in ten s whose slot carries the origin report
    cycles = len(beacons) - 1
    assert all(cycles - 3 <= n <= cycles for n in telemetry.values()), (cycles, telemetry)


def _fits(n: int, **kw) -> bool:
    try:
        p = plan_channel(
            [VesselTraffic(i) for i in range(1, n + 1)], max_cycle_s=1.0, min_rate_hz=5.0, **kw
        )
    except LinkPlanError:
        return False
    return (p.rate_hz, p.cycle_s) == (5.0, 1.0)


def test_twelve_boats_at_5_hz_with_their_depth_the_budget_of_a_cycle() -> None:
    """The issue's 12 boats: where a 1 s cycle's airtime goes, and what fits (printed)."""
    bps = 960.0
    frame = telemetry_frame_bytes(5)
    plan = plan_channel(
        [VesselTraffic(i) for i in range(1, 13)],
        uplink_reserve=0.05,
        max_cycle_s=1.0,
        min_rate_hz=5.0,
        depth_bytes_per_s=SURVEY_DEPTH_BYTES_PER_S,
    )
    per_ms = round((plan.slots[0].len_s + plan.guard_s) * 1000)
    rows = {
        "beacon (HEARTBEAT, 21 B)": HEARTBEAT_BYTES / bps * 1000,
        "GCS uplink at 5 % reserve (its guard in)": 50 - HEARTBEAT_BYTES / bps * 1000,
        "depth slot (96 B) + guard": (plan.depth_slot_len_s + plan.guard_s) * 1000,
        f"12 x telemetry ({frame} B)": 12 * frame / bps * 1000,
        "12 x 5 % margin on the largest frame": 12 * frame * 0.05 / bps * 1000,
        "12 x guard (5 ms)": 12 * plan.guard_s * 1000,
        "12 x rounding to whole ms": 12 * per_ms - 12 * (frame * 1.05 / bps * 1000 + 5),
    }
    print("\n12 boats, 5 Hz, 1 s cycle, with depth (ms of the cycle):")
    for name, ms in rows.items():
        print(f"  {name:<44} {ms:6.1f}")
    print(f"  {'total':<44} {sum(rows.values()):6.1f}  (utilisation {plan.utilisation:.1%})")
    assert sum(rows.values()) == pytest.approx(plan.utilisation * 1000, abs=0.5)
    assert (frame, per_ms, plan.depth_slot_bytes) == (59, 70, 96)
    # a boat's turn comes every 12 s: 96 B of depth, 8 B/s, the 7.9 B/s frame of 12 s
    assert plan.depth_share_bytes_per_s == pytest.approx(8.0)
    # Without depth 12 boats fit at 15 % reserve; with it 10 (15 %), 11 (10 %), 12 only at 5 %,
    # whose 22 B of uplink a cycle cannot carry a 20-point path window (128 B)
    assert _fits(12) and not _fits(13)
    depth = {"depth_bytes_per_s": SURVEY_DEPTH_BYTES_PER_S}
    assert _fits(10, **depth) and not _fits(11, **depth)
    assert _fits(11, uplink_reserve=0.10, **depth) and not _fits(12, uplink_reserve=0.10, **depth)
    assert plan.uplink_bytes_per_cycle == 22
