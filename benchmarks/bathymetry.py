"""The live grid's merge rate: cell summaries a second on one core, against a naive peer.

    python benchmarks/bathymetry.py [--summaries 300000] [--per-report 6] [--seed 1]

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
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

# This folder holds a gcs.py of its own: import the package from the repository root.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
from shapely.geometry import box

from dialect.soundings import CellSummary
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
    a = ap.parse_args()
    main(a.summaries, a.per_report, a.seed)
