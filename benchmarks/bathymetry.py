"""The live grid's merge rate against a naive peer; a boat's cells through its depth budget.

    python benchmarks/bathymetry.py [--summaries 300000] [--per-report 6] [--seed 1]
    python benchmarks/bathymetry.py --budget [--lines 6] [--slot-bytes 96] [--slot-every-s 12]

Seeded reports of ``--per-report`` cell summaries each (what a boat closes between two
OCEANO_DEPTH_CELLS frames: a 120° swath over 10 m of water spans about seven 5 m cells), two
boats over the same 1 km² so cells overlap, are merged three ways in the same run:

- ``LiveGrid``: :meth:`gcs.survey.grid.LiveGrid.add` per report, one :meth:`flush` a 2 s update
  period's worth (what the desk does), the S-44 layers of every touched tile recomputed;
- ``LiveGrid, one flush``: every report queued, one flush at the end;
- the peer, a naive per-cell Python dict merge: ``(i, j) -> [W, S1, S2, n, hits, min, max]``
  updated summary by summary in a Python loop (no S-44 layers).

It prints summaries per second of each and the ratio to the peer. The issue's target is
≥ 100 000 summaries/s on one core.

``--budget`` (sans-IO, simulated time): one boat sails ``--lines`` east–west lines 25 m apart
(their swaths overlap) at 2 m/s over the bundled Limfjord seabed, turning 20 s between them,
pinging a 64-beam 120° multibeam at 10 Hz; its :class:`~simulator.vehicle.soundings.OnboardGrid`
closes cells into the boat's depth queue (:class:`simulator.vehicle.telemetry.DepthFrames`), and
every ``--slot-every-s`` the boat's turn in the depth slot takes one frame of at most
``--slot-bytes`` (96 B a 12 s: the 8 B/s a boat of 12 in a 1 s cycle gets). The survey's end
is followed by idle slots until the queue is empty. It prints the boat's cells, how many reach
the GCS's grid (the frames decoded and merged into a :class:`LiveGrid`), dropped, combined, the
link's bytes per second while surveying, and how long the backlog took to drain.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

# This folder holds a gcs.py of its own: import the package from the repository root.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
from shapely.geometry import box

from dialect.soundings import CellSummary, DepthReport
from gcs.survey.grid import LiveGrid


def reports(n: int, per: int, seed: int) -> list[tuple[CellSummary, ...]]:
    rng = np.random.default_rng(seed)
    k = n // per
    i0 = rng.integers(0, 200 - per, k)
    j = rng.integers(0, 200, k)
    d = 10.0 + 0.05 * rng.normal(size=(k, per))
    s = rng.uniform(0.01, 0.05, (k, per))
    h = rng.integers(5, 40, (k, per))
    return [
        tuple(
            CellSummary(
                int(i0[r] + c),
                int(j[r]),
                float(d[r, c]),
                float(s[r, c]),
                int(h[r, c]),
                float(d[r, c]) - 0.05,
                float(d[r, c]) + 0.05,
            )
            for c in range(per)
        )
        for r in range(k)
    ]


def naive(batch: list[tuple[CellSummary, ...]]) -> dict:
    cells: dict[tuple[int, int], list] = {}
    for rep in batch:
        for c in rep:
            w = 1.0 / (c.sigma_m * c.sigma_m)
            acc = cells.get((c.i, c.j))
            if acc is None:
                cells[(c.i, c.j)] = [
                    w,
                    w * c.depth_m,
                    w * c.depth_m**2,
                    1,
                    c.hits,
                    c.min_m,
                    c.max_m,
                ]
            else:
                acc[0] += w
                acc[1] += w * c.depth_m
                acc[2] += w * c.depth_m**2
                acc[3] += 1
                acc[4] += c.hits
                acc[5] = min(acc[5], c.min_m)
                acc[6] = max(acc[6], c.max_m)
    return cells


def budget(lines: int, slot_bytes: int, slot_every_s: float, seed: int) -> None:
    import dialect as mav
    from dialect.messages import DepthCells
    from simulator.seabed import limfjord_seabed
    from simulator.sonar import Sonar, SonarSpec
    from simulator.vehicle.config import VehicleConfig
    from simulator.vehicle.soundings import OnboardGrid, ping_records
    from simulator.vehicle.telemetry import DepthFrames

    spec, seabed = SonarSpec(), limfjord_seabed()
    sonar, rng = Sonar(spec), np.random.default_rng(seed)
    onboard = OnboardGrid(5.0, spec=spec)
    queue = DepthFrames(VehicleConfig(), mav.MAVLink(None, 1, 1))
    gcs = LiveGrid(5.0, "1a", box(600.0, -200.0, 1100.0, 300.0))
    gridded: set[tuple[int, int]] = set()
    sent_bytes, frames, t_s, next_slot = 0, 0, 0.0, slot_every_s
    dt = 1.0 / spec.ping_rate_hz

    def take(now_s: float) -> None:
        nonlocal sent_bytes, frames
        if not queue.ready(now_s):
            return
        queue.fit(slot_bytes)
        if queue.measure():
            frame = queue.pack(mav.MAVLink(None, 1, 1))
            sent_bytes += len(frame)
            frames += 1
            report = DepthCells.from_mavlink(mav.MAVLink(None, 255, 0).decode(bytearray(frame)))
            gcs.add(report.report.cells, 0.2, 5.0)

    def tick(now_s: float, closed: list[CellSummary]) -> None:
        nonlocal next_slot
        if closed:
            gridded.update((c.i, c.j) for c in closed)
            queue.queue(DepthReport(int(now_s * 1000), 5.0, math.nan, 0, tuple(closed)), now_s)
        if now_s >= next_slot:
            next_slot += slot_every_s
            take(now_s)

    for n in range(lines):
        y, east = -100.0 + 25.0 * n, n % 2 == 0
        heading = 0.0 if east else math.pi
        for k in range(int(300.0 / 2.0 / dt)):
            x = 700.0 + 2.0 * k * dt if east else 1000.0 - 2.0 * k * dt
            ping = sonar.ping(t_s, x, y, heading, 0.0, seabed, rng)
            onboard.add(ping_records(int(t_s * 1000), ping, x, y, heading, spec.draft_m))
            tick(t_s, onboard.poll(int(t_s * 1000)))
            t_s += dt
        for _ in range(int(20.0 / dt)):  # the turn: no pings, the link goes on
            tick(t_s, onboard.poll(int(t_s * 1000)))
            t_s += dt
    tick(t_s, onboard.flush())
    survey_s, survey_bytes = t_s, sent_bytes
    while queue.waiting and t_s < survey_s + 3600.0:
        t_s += dt
        tick(t_s, [])
    reached = gcs.with_data
    dropped = queue.stats["depth_cells_dropped"]
    print(f"one boat, {lines} lines of 300 m, {survey_s:.0f} simulated s surveying")
    print(f"  cells gridded on board  {len(gridded):6d} ({onboard.closed} summaries closed)")
    print(f"  reached the GCS's grid  {reached:6d} ({reached / max(len(gridded), 1):.1%})")
    print(
        f"  dropped from the queue  {dropped:6d}, combined in it "
        f"{queue.stats.get('depth_cells_combined', 0)}"
    )
    print(
        f"  link while surveying    {survey_bytes / survey_s:6.2f} B/s in {frames} frames of "
        f"at most {slot_bytes} B every {slot_every_s:g} s ({slot_bytes / slot_every_s:.1f} B/s)"
    )
    print(f"  backlog drained         {t_s - survey_s:6.0f} s after the survey's end")


def main(summaries: int, per: int, seed: int) -> None:
    batch = reports(summaries, per, seed)
    n = sum(len(r) for r in batch)
    area = box(0.0, 0.0, 1000.0, 1000.0)
    period = max(1, len(batch) // 20)  # 20 flushes: the desk's 2 s ticks

    g = LiveGrid(5.0, "1a", area)
    t0 = time.perf_counter()
    for k, rep in enumerate(batch):
        g.add(rep, 0.2, 5.0)
        if k % period == period - 1:
            g.flush()
    g.flush()
    t_grid = time.perf_counter() - t0

    g1 = LiveGrid(5.0, "1a", area)
    t0 = time.perf_counter()
    for rep in batch:
        g1.add(rep, 0.2, 5.0)
    g1.flush()
    t_one = time.perf_counter() - t0

    t0 = time.perf_counter()
    peer = naive(batch)
    t_peer = time.perf_counter() - t0
    print(f"{n} cell summaries in {len(batch)} reports of {per}, {len(peer)} cells")
    for name, t in (
        ("LiveGrid (20 flushes)", t_grid),
        ("LiveGrid (one flush)", t_one),
        ("naive dict merge (peer)", t_peer),
    ):
        print(f"  {name:26s} {n / t:12,.0f} summaries/s   x{t_peer / t:5.2f} the peer")
    print(f"  target >= 100,000 summaries/s: {'met' if n / t_grid >= 1e5 else 'NOT met'}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--summaries", type=int, default=300_000)
    ap.add_argument("--per-report", type=int, default=6)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--budget", action="store_true", help="a boat's cells through its depth slot")
    ap.add_argument("--lines", type=int, default=6)
    ap.add_argument("--slot-bytes", type=int, default=96)
    ap.add_argument("--slot-every-s", type=float, default=12.0)
    a = ap.parse_args()
    if a.budget:
        budget(a.lines, a.slot_bytes, a.slot_every_s, a.seed)
    else:
        main(a.summaries, a.per_report, a.seed)
