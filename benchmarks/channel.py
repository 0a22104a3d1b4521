"""The shared radio channel: how many boats, how fresh their samples, how fast they join.

    python benchmarks/channel.py [--seconds 24] [--max-boats 16] [--seed 1] [--join-seeds 20]

Four parts, all seeded and in process (GCS core, SITL boats and the radio model on one
simulated clock, :class:`gcs.sitl.harness.Harness`):

1. The levers of the denser frame, one after the other: bytes per boat-cycle and boats at 5 Hz
   in a 1 s cycle from :func:`gcs.core.linkplan.plan_channel` (9600 8N1, 15 % uplink reserve), next
   to the ideal budget (the entropy floor) and the standard MAVLink streams at ArduPilot's
   default rates; and the residual section of a frame coded four ways (fixed per-batch widths
   on deltas, Rice on deltas, Rice on predicted residuals), bits per sample next to the entropy
   of the quantised residuals; then the depth summaries: their bytes per boat per second, the
   shared depth slot they go in, the boats that fit at 5 Hz with and without them, where a 1 s
   cycle of 12 boats goes, and the depth bytes each boat put on the air in a harness run.
2. For N = 1..``--max-boats`` boats switched on together at 5 % loss: the plan chosen, the
   delivered sample rate per boat, the sample age at the GCS p50/p99, collisions, the join time
   (switch-on to slot), the channel's utilisation, for today's encoding (OCEANO_TELEMETRY, the
   join windows) and the one before it (OCEANO_SAMPLE_BATCH + HEARTBEAT + PATH_ACK, the peer).
3. The join target: 12 boats switched on within a second (``--join-spread``) at 5 % loss,
   ``--join-seeds`` seeded runs: the time from the first switch-on to the last boat's slot in
   seconds and cycles, and any loss declared or retries run out.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(
    0, str(Path(__file__).resolve().parents[1])
)  # the repository, before benchmarks/gcs.py

from dialect import telemetry_codec as tc
from dialect.budget import (
    ARDUPILOT_STREAM_HZ,
    LinkParams,
    depth_budget,
    realistic_depth_cells,
    realistic_samples,
    standard_boat,
)
from dialect.codec import SAMPLE_FIELDS
from dialect.messages import SampleBatch, Telemetry
from dialect.soundings import DepthReport
from dialect.stream import Frame, FrameParser
from dialect.units import BYTES_PER_S
from gcs.core import CoreConfig, GcsCore
from gcs.core.linkplan import (
    DEFAULT_STEPS,
    HEARTBEAT_BYTES,
    SURVEY_DEPTH_BYTES_PER_S,
    LinkPlanError,
    VesselTraffic,
    batch_frame_bytes,
    plan_channel,
    telemetry_frame_bytes,
)
from gcs.sitl.harness import Harness
from planner import bundled_mission_path, load_mission
from simulator.fleet import SimFleet
from simulator.radio import RadioChannel, RadioParams
from simulator.vehicle.config import VehicleConfig

BPS = BYTES_PER_S  # 9600 baud 8N1
USABLE = 0.85 * BPS


def _boats_fit(cycle_s: float, reserve: float, depth: float) -> int:
    """Boats planned at 5 Hz in a ``cycle_s`` cycle (the most that keep both)."""
    n = 0
    while n < 64:
        try:
            plan = plan_channel(
                [VesselTraffic(i) for i in range(1, n + 2)],
                cycle_s=cycle_s,
                max_cycle_s=cycle_s,
                min_rate_hz=5.0,
                uplink_reserve=reserve,
                depth_bytes_per_s=depth,
            )
        except LinkPlanError:
            break
        n = len(plan.slots)
    return n


def _depth_on_the_air(n: int, reserve: float, seconds: float = 60.0, seed: int = 3) -> dict:
    """``n`` boats at 5 Hz with the survey's depth, no loss: each boat's gridder closes a row of 7
    cells every 2.5 s (2.8 cells/s); the depth bytes each boat put on the air, per second, over
    the second half of the run, and what reached the GCS."""
    mission = load_mission(bundled_mission_path())
    core = GcsCore(
        CoreConfig(
            origin=mission.origin,
            uplink_reserve=reserve,
            depth_bytes_per_s=SURVEY_DEPTH_BYTES_PER_S,
        )
    )
    sim = SimFleet(n, mission.origin, seed=seed)
    radio = RadioChannel(RadioParams(loss_p=0.0), seed=seed)
    h = Harness(core, sim, radio, keep_states=False)
    parser = FrameParser(datagram=True)
    transmit = radio.transmit
    depth_bytes = [0]

    def spy(t_s, side, data, station=None):
        if t_s >= seconds / 2:
            for f in parser.feed(data):
                if isinstance(f, Frame) and f.msgid == 54010:
                    depth_bytes[0] += len(f.raw)
        return transmit(t_s, side, data, station)

    radio.transmit = spy
    cells = realistic_depth_cells(rows=int(seconds / 2.5) + 2)
    row, next_row = 0, 2.5
    while h.t_s < seconds - 1e-9:
        h.run(0.5)
        if h.t_s >= next_row - 1e-9:
            next_row += 2.5
            for c in sim.cores:
                closed = tuple(cell for _, cell in cells[7 * row : 7 * row + 7])
                c.queue_depth(DepthReport(c.time_boot_ms(h.t_s), 5.0, 10.0, 40, closed), h.t_s)
            row += 1
    plan = core.plan
    got = sum(v.depth["cells"] for v in core.vessels.values())
    return {
        "plan": plan,
        "bytes_per_boat_s": depth_bytes[0] / n / (seconds / 2),
        "cells_share": got / (n * 7 * row),
        "collisions": radio.stats.collisions,
    }


def _depth_summaries() -> None:
    """The survey's depth summaries (OCEANO_DEPTH_CELLS): bytes per boat per second at 5 m cells,
    2 m/s, a 120° swath over 10 m, the depth slot they go in, and the boats that still fit one
    radio at 5 Hz navigation, with and without them."""
    print("  depth summaries (OCEANO_DEPTH_CELLS; 5 m cells, 2 m/s, 120 deg swath, 10 m water)")
    for every in (10.0, 12.0):
        b, s = depth_budget(every), depth_budget(every, signed=True)
        print(
            f"  a frame every {every:g} s: {b.cells_per_frame:.0f} cells, "
            f"{b.bytes_per_frame:.0f} B, "
            f"{b.bytes_per_cell:.2f} B/cell packed; {b.bytes_per_boat_s:.2f} B/boat-s "
            f"({s.bytes_per_boat_s:.2f} signed), {b.cells_per_s:.1f} cells/s"
        )
    depth = SURVEY_DEPTH_BYTES_PER_S
    print(
        f"  boats at 5 Hz (one shared depth slot a cycle, turns round the boats; {depth:g} B/s "
        "asked a boat):"
    )
    print(f"  {'cycle':>7} {'reserve':>8} {'without depth':>14} {'with depth':>11}")
    for cycle in (1.0, 2.0):
        for reserve in (0.15, 0.10, 0.05):
            print(
                f"  {cycle:>6g}s {reserve:>8.0%} {_boats_fit(cycle, reserve, 0.0):>14d} "
                f"{_boats_fit(cycle, reserve, depth):>11d}"
            )
    frame = telemetry_frame_bytes(5)
    p = plan_channel(
        [VesselTraffic(i) for i in range(1, 13)],
        max_cycle_s=1.0,
        min_rate_hz=5.0,
        uplink_reserve=0.05,
        depth_bytes_per_s=depth,
    )
    per = (p.slots[0].len_s + p.guard_s) * 1000
    beacon = HEARTBEAT_BYTES / BPS * 1000
    rows = [
        ("beacon (HEARTBEAT)", beacon),
        ("GCS uplink, 5 % reserve (guard in)", 50.0 - beacon),
        (f"depth slot ({p.depth_slot_bytes} B) + guard", (p.depth_slot_len_s + p.guard_s) * 1000),
        (f"12 x telemetry frame ({frame} B)", 12 * frame / BPS * 1000),
        ("12 x 5 % margin on it", 12 * 0.05 * frame / BPS * 1000),
        ("12 x guard", 12 * p.guard_s * 1000),
        ("12 x rounding to whole ms", 12 * (per - frame * 1.05 / BPS * 1000 - p.guard_s * 1000)),
    ]
    print("  a 1 s cycle of 12 boats at 5 Hz with depth (ms; the only reserve that fits, 5 %):")
    for name, ms in rows:
        print(f"    {name:<40} {ms:6.1f}")
    print(
        f"    {'total':<40} {sum(ms for _, ms in rows):6.1f}  "
        f"(uplink {p.uplink_bytes_per_cycle} B a cycle; a 20-point path window is 128 B)"
    )
    for n, reserve in ((11, 0.10), (12, 0.15)):
        r = _depth_on_the_air(n, reserve)
        plan = r["plan"]
        print(
            f"  on the air, {n} boats, {reserve:.0%} reserve: plan {plan.rate_hz:g} Hz / "
            f"{plan.cycle_s:g} s, depth slot {plan.depth_slot_bytes} B "
            f"({plan.depth_share_bytes_per_s:.1f} B/boat-s); measured "
            f"{r['bytes_per_boat_s']:.1f} B/boat-s of depth, {r['cells_share']:.0%} of the cells "
            f"closed at the GCS by the end, {r['collisions']} collisions (the join)"
        )
    print()


def _boats_1s(**kw) -> int:
    """Boats planned at 5 Hz in a 1 s cycle (the most that keep both)."""
    best = 0
    for n in range(1, 40):
        p = plan_channel([VesselTraffic(i) for i in range(1, n + 1)], **kw)
        if p.rate_hz == 5.0 and p.cycle_s == 1.0:
            best = n
        else:
            break
    return best


def _per_boat_bytes(**kw) -> float:
    """Bytes (and guard, in bytes) a boat's slot takes per 1 s cycle at 5 Hz."""
    p = plan_channel([VesselTraffic(1)], **kw)
    return (p.slots[0].len_s + kw.get("guard_s", 0.005)) * BPS


def levers() -> None:
    print("1. the levers (5 Hz, 1 s cycle, 9600 8N1, 15 % uplink reserve; plan_channel)")
    rows = [
        (
            "today's encoding: SAMPLE_BATCH + HEARTBEAT + PATH_ACK, 10 ms guard",
            {"encoding": "batch", "guard_s": 0.01},
        ),
        (
            "+ status folded, residuals, Rice codes (TELEMETRY, full resolution)",
            {"steps": tc.FULL_STEPS, "guard_s": 0.01},
        ),
        ("+ steps tied to the noise (sigma/4)", {"guard_s": 0.01}),
        ("+ guard from the radio's turnaround (5 ms)", {}),
        ("  the same, signed", {"signed": True}),
    ]
    print(f"  {'lever':<72} {'B/boat-cycle':>12} {'boats':>6}")
    for name, kw in rows:
        print(f"  {name:<72} {_per_boat_bytes(**kw):>12.1f} {_boats_1s(**kw):>6d}")
    frame = telemetry_frame_bytes(5, DEFAULT_STEPS)
    print(
        f"  (frame sizes: SAMPLE_BATCH of 5 {batch_frame_bytes(5)} B, "
        f"TELEMETRY of 5 full {telemetry_frame_bytes(5, tc.FULL_STEPS)} B, "
        f"at sigma/4 {frame} B; the largest of a realistic run, with a path in the status)"
    )
    samples = realistic_samples(n=400)
    times = [s.time_boot_ms for s in samples]
    counts = [tc.quantize(s.values, int(s.valid), DEFAULT_STEPS) for s in samples]
    floor = tc.residual_entropy_bits(times, counts, DEFAULT_STEPS)
    ideal = 12 + 4 + (floor * 4 + 100) / 8  # one absolute sample (~100 bit) and four at the floor
    std = standard_boat(LinkParams(), ARDUPILOT_STREAM_HZ, "ardupilot_default")
    print(
        "  ideal (entropy floor: one absolute sample, "
        f"four residual samples at {floor:.1f} bit, no status): "
        f"{ideal:.1f} B/boat-cycle, {int(USABLE // (ideal + 4.8))} boats"
    )
    print(
        f"  standard MAVLink streams at ArduPilot's default rates ({std.description}): "
        f"{std.bytes_per_boat_s:.0f} B/boat-s, {std.max_boats} boats"
    )
    print()
    print(
        "  the residual section of a 5-sample frame at sigma/4 "
        "(bits per sample; fields and time steps)"
    )
    for name, bits in _residual_codings(times, counts).items():
        print(f"  {name:<48} {bits:6.1f}")
    print(f"  {'entropy of the quantised residuals (the floor)':<48} {floor:6.1f}")
    print()
    _depth_summaries()


def _residual_codings(times: list[int], counts: list[tuple[int, ...]]) -> dict[str, float]:
    """Bits per further sample of 5-sample batches, coded four ways (same steps, same samples)."""
    out = {
        "fixed widths on deltas (SAMPLE_BATCH's)": 0.0,
        "Rice on deltas": 0.0,
        "Rice on predicted residuals (TELEMETRY's)": 0.0,
    }
    n = 0
    for i in range(0, len(counts) - 4, 5):
        cs, ts = counts[i : i + 5], times[i : i + 5]
        deltas, resid = [[] for _ in SAMPLE_FIELDS], [[] for _ in SAMPLE_FIELDS]
        dts = [ts[k] - ts[k - 1] for k in range(1, 5)]
        for k in range(1, 5):
            pred = tc.predict(cs[k - 1], dts[k - 1], DEFAULT_STEPS)
            for f in range(len(SAMPLE_FIELDS)):
                deltas[f].append(tc.residual(f, cs[k][f], cs[k - 1][f], DEFAULT_STEPS))
                resid[f].append(tc.residual(f, cs[k][f], pred[f], DEFAULT_STEPS))
        dt_bits = 5 + max(d.bit_length() for d in dts) * 4  # as SAMPLE_BATCH: a width, then fixed
        fixed = dt_bits + sum(
            5 + 4 * max(((abs(v) * 2).bit_length() for v in col), default=0) for col in deltas
        )
        zz = [[tc.zigzag(v) for v in col] for col in deltas]
        zr = [[tc.zigzag(v) for v in col] for col in resid]
        dt_rice = 9 + 3 + sum(tc.rice_bits(tc.zigzag(dts[j] - dts[j - 1]), 1) for j in range(1, 4))
        rice_d = dt_rice + sum(3 + sum(tc.rice_bits(u, tc.best_k(c)) for u in c) for c in zz)
        rice_r = dt_rice + sum(3 + sum(tc.rice_bits(u, tc.best_k(c)) for u in c) for c in zr)
        out["fixed widths on deltas (SAMPLE_BATCH's)"] += fixed
        out["Rice on deltas"] += rice_d
        out["Rice on predicted residuals (TELEMETRY's)"] += rice_r
        n += 4
    return {k: v / n for k, v in out.items()}


def run_fleet(n: int, seconds: float, seed: int, old: bool, mission) -> dict:
    """N boats switched on together at 5 % loss; figures over the last third of the run."""
    cfg = CoreConfig(
        origin=mission.origin,
        **({"encoding": "batch", "guard_s": 0.01, "step_fraction": 0.0} if old else {}),
    )
    core = GcsCore(cfg)
    sim = SimFleet(
        n, mission.origin, seed=seed, config=VehicleConfig(downlink="batch") if old else None
    )
    radio = RadioChannel(RadioParams(loss_p=0.05), seed=seed)
    h = Harness(core, sim, radio, keep_states=False)
    boot = {c.sysid: c.boot_s for c in sim.cores}
    measure_from = seconds * 2 / 3
    ages: list[float] = []
    got: dict[int, int] = {}
    parser = FrameParser(datagram=True)
    receive = core.receive

    def spy(link, addr, data, now_s):
        if now_s >= measure_from:
            for f in parser.feed(data):
                if isinstance(f, Frame) and f.msgid in (54001, 54008):
                    try:
                        msg = (
                            SampleBatch.from_mavlink(f.message)
                            if f.msgid == 54001
                            else Telemetry.from_mavlink(f.message, DEFAULT_STEPS)
                        )
                    except ValueError:
                        continue
                    for s in msg.samples:
                        ages.append(now_s - (boot[f.sysid] + s.t_s))
                    got[f.sysid] = got.get(f.sysid, 0) + len(msg.samples)
        return receive(link, addr, data, now_s)

    core.receive = spy
    joined: dict[int, float] = {}
    coll_at, busy_at = 0, 0.0
    while h.t_s < seconds - 1e-9:
        h.run(0.1)
        for c in sim.cores:
            if c.schedule.plan is not None and c.sysid not in joined:
                joined[c.sysid] = h.t_s
        if h.t_s < measure_from:
            coll_at = radio.stats.collisions
            busy_at = radio.stats.busy_s
    window = seconds - measure_from
    plan = core.plan
    a = np.array(ages) if ages else np.array([math.nan])
    return {
        "plan": f"{len(plan.slots)}x {plan.rate_hz:g} Hz / {plan.cycle_s:g} s" if plan else "-",
        "rate": sum(got.values()) / max(1, n) / window,
        "age50": float(np.percentile(a, 50)),
        "age99": float(np.percentile(a, 99)),
        "coll": radio.stats.collisions,
        "coll_steady": radio.stats.collisions - coll_at,
        "join": max(joined.values()) if len(joined) == n else math.inf,
        "util": (radio.stats.busy_s - busy_at) / window,
    }


def fleets(seconds: float, max_boats: int, seed: int) -> None:
    mission = load_mission(bundled_mission_path())
    print(
        f"2. N boats switched on together, 5 % loss, {seconds:g} simulated s each "
        "(figures over the last third; join: switch-on to the last boat's slot)"
    )
    head = (
        f"  {'N':>3} | {'plan':<18} {'Hz/boat':>7} {'age p50':>7} {'p99':>6} {'coll':>5} "
        f"{'steady':>6} {'join s':>6} {'util':>5} | "
        f"peer: {'plan':<18} {'Hz/boat':>7} {'p99':>6} {'coll':>5} {'join s':>6}"
    )
    print(head)
    t0 = time.perf_counter()
    for n in range(1, max_boats + 1):
        new = run_fleet(n, seconds, seed, False, mission)
        old = run_fleet(n, seconds, seed, True, mission)
        print(
            f"  {n:>3} | {new['plan']:<18} {new['rate']:>7.2f} {new['age50']:>7.2f} "
            f"{new['age99']:>6.2f} {new['coll']:>5d} {new['coll_steady']:>6d} "
            f"{new['join']:>6.1f} {new['util']:>5.0%} | "
            f"      {old['plan']:<18} {old['rate']:>7.2f} {old['age99']:>6.2f} "
            f"{old['coll']:>5d} {old['join']:>6.1f}",
            flush=True,
        )
    print(f"  ({time.perf_counter() - t0:.0f} s of wall time)")


def join_trace(n: int, seconds: float, seed: int, mission) -> None:
    """Where a fleet's join time goes: the GCS's plan and the boats holding it, at each change."""
    core = GcsCore(CoreConfig(origin=mission.origin))
    sim = SimFleet(n, mission.origin, seed=seed)
    radio = RadioChannel(RadioParams(loss_p=0.05), seed=seed)
    h = Harness(core, sim, radio, keep_states=False)
    print(f"\njoin trace: {n} boats switched on together, 5 % loss, seed {seed}")
    print(
        f"  {'t s':>5} {'slots':>5} {'plan':>4} {'cycle':>5} {'boats with a plan':>17} "
        f"{'collisions':>10}"
    )
    joined: dict[int, float] = {}
    last = None
    while h.t_s < seconds - 1e-9 and len(joined) < n:
        h.run(0.1)
        joined.update(
            {
                c.sysid: h.t_s
                for c in sim.cores
                if c.schedule.plan is not None and c.sysid not in joined
            }
        )
        plan = core.plan
        row = (
            len(plan.slots) if plan else 0,
            plan.plan_id if plan else 0,
            plan.cycle_s if plan else 0.0,
            len(joined),
        )
        if row != last:
            print(
                f"  {h.t_s:5.1f} {row[0]:5d} {row[1]:4d} {row[2]:5.1f} {row[3]:17d} "
                f"{radio.stats.collisions:10d}"
            )
            last = row
    print(f"  join: {max(joined.values()) if len(joined) == n else math.inf:.1f} s")


def join_runs(n: int, seeds: int, seconds: float, mission, spread_s: float = 0.0) -> None:
    """The join target: ``n`` boats switched on together (within ``spread_s``, at seeded random
    times) at 5 % loss, once per seed: the time from the first switch-on to the last boat's slot,
    in seconds and in cycles of the plan, and what was declared lost or ran out of retries
    meanwhile (the GCS's warnings), next to the collisions on the way."""
    from gcs.core import Notice

    within = f" within {spread_s:g} s" if spread_s else ""
    print(
        f"\n3. join: {n} boats switched on together{within}, 5 % loss, seeds 1-{seeds} "
        "(from the first switch-on to the last boat's slot)"
    )
    print(
        f"  {'seed':>4} {'join s':>6} {'cycles':>6} {'plans':>5} {'for many':>8} {'coll':>4} "
        f"{'lost':>4} {'out of retries':>14}"
    )
    times: list[float] = []
    for seed in range(1, seeds + 1):
        core = GcsCore(CoreConfig(origin=mission.origin))
        on = np.random.default_rng([seed, 0x50]).uniform(0.0, spread_s, n) if spread_s else None
        sim = SimFleet(
            n, mission.origin, seed=seed, switch_on_s=None if on is None else list(on - on.min())
        )
        radio = RadioChannel(RadioParams(loss_p=0.05), seed=seed)
        h = Harness(core, sim, radio, keep_states=False)
        warnings: list[str] = []
        h.on_action = lambda a, t, warnings=warnings: (
            warnings.append(a.text) if isinstance(a, Notice) and a.level != "info" else None
        )
        joined: dict[int, float] = {}
        while h.t_s < seconds - 1e-9 and len(joined) < n:
            h.run(0.1)
            joined.update(
                {
                    c.sysid: h.t_s
                    for c in sim.cores
                    if c.schedule.plan is not None and c.sysid not in joined
                }
            )
        t = max(joined.values()) if len(joined) == n else math.inf
        times.append(t)
        cycle = core.plan.cycle_s if core.plan else math.nan
        print(
            f"  {seed:>4} {t:>6.1f} {t / cycle:>6.1f} {core.plan.plan_id if core.plan else 0:>5} "
            f"{core.stats.get('plans_for_many', 0):>8} {radio.stats.collisions:>4} "
            f"{sum('lost' in w for w in warnings):>4} {sum('retries' in w for w in warnings):>14}"
        )
    a = np.array(times)
    print(
        f"  join p50 {np.median(a):.1f} s, max {a.max():.1f} s; "
        f"within 5 cycles in {int((a <= 5.0).sum())} of {seeds}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--seconds", type=float, default=24.0, help="simulated seconds per fleet run"
    )
    parser.add_argument("--max-boats", type=int, default=16)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument(
        "--join-trace",
        type=int,
        default=0,
        metavar="N",
        help="only trace the join of N boats (the plan and who holds it, as it changes)",
    )
    parser.add_argument(
        "--join-seeds",
        type=int,
        default=20,
        metavar="K",
        help="the join of 12 boats is run with seeds 1..K (0: not at all)",
    )
    parser.add_argument(
        "--join-spread",
        type=float,
        default=1.0,
        metavar="S",
        help="the 12 boats are switched on at random within S seconds (0: at once)",
    )
    args = parser.parse_args()
    if args.join_trace:
        join_trace(args.join_trace, args.seconds, args.seed, load_mission(bundled_mission_path()))
        return
    levers()
    fleets(args.seconds, args.max_boats, args.seed)
    if args.join_seeds:
        join_runs(
            12,
            args.join_seeds,
            args.seconds,
            load_mission(bundled_mission_path()),
            args.join_spread,
        )


if __name__ == "__main__":
    main()
