"""Link faults: missions, fused accuracy, window delivery and lost-boat detection per fault.

Runs the GCS core, the SITL boats and the radio model in one process on a simulated clock
(:mod:`gcs.sitl.harness`) over a sweep of link faults: random frame loss 0-30 %, time-based
Gilbert–Elliott bursts of mean 2 s and 10 s, bit error rates 1e-5 to 1e-3, duplicated and
reordered frames. Per case it reports the fused position RMSE against truth, the missions
completed, the sub-waypoint window delivery time (first send to acknowledgement) and the time
from one boat falling silent to the GCS declaring it lost, and the ratio of each case's RMSE
and completion time to the clean link's (the peer, measured in the same run).

    python benchmarks/faults.py [--boats 2] [--seed 1] [--limfjord] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gcs.core import Alive, CoreConfig, GcsCore
from gcs.sitl.harness import Harness, truth_at
from planner import GeoOrigin, bundled_mission_path, load_mission
from simulator.fleet import SimFleet
from simulator.radio import GilbertElliott, RadioChannel, RadioParams

ROUTE = [[0.0, 0.0], [120.0, 0.0], [120.0, 60.0]]
CASES = [
    ("clean", RadioParams()),
    ("loss 5 %", RadioParams(loss_p=0.05)),
    ("loss 10 %", RadioParams(loss_p=0.10)),
    ("loss 20 %", RadioParams(loss_p=0.20)),
    ("loss 30 %", RadioParams(loss_p=0.30)),
    ("bursts 2 s / 20 s", RadioParams(burst=GilbertElliott.bursts(2.0, 20.0))),
    ("bursts 10 s / 40 s", RadioParams(burst=GilbertElliott.bursts(10.0, 40.0))),
    ("BER 1e-5", RadioParams(ber=1e-5)),
    ("BER 1e-4", RadioParams(ber=1e-4)),
    ("BER 1e-3", RadioParams(ber=1e-3)),
    ("duplicates 10 %", RadioParams(dup_p=0.10)),
    ("reorder 10 % by <=0.5 s", RadioParams(reorder_p=0.10, reorder_delay_s=0.5)),
    ("loss 10 % + dup + reorder", RadioParams(loss_p=0.10, dup_p=0.10, reorder_p=0.10)),
]


def run_case(params: RadioParams, *, boats: int, seed: int, limfjord: bool, max_s: float) -> dict:
    mission = load_mission(bundled_mission_path()) if limfjord else None
    origin = mission.origin if mission else GeoOrigin(57.0525, 9.9270)
    core = GcsCore(CoreConfig(origin=origin))
    sim = SimFleet(boats, origin, seed=seed)
    h = Harness(core, sim, RadioChannel(params, seed=seed))
    wall0 = time.perf_counter()
    h.run(10.0)
    t_assign = h.t_s
    for s in range(1, boats + 1):
        if mission:
            core.command(
                {
                    "verb": "assign",
                    "sysid": s,
                    "mission": str(bundled_mission_path()),
                    "offset_m": [0, 8 * (s - 1)],
                    "start": True,
                },
                h.t_s,
            )
        else:
            core.command(
                {
                    "verb": "assign",
                    "sysid": s,
                    "waypoints": [[x, y - 10.0 * (s - 1)] for x, y in ROUTE],
                    "start": True,
                },
                h.t_s,
            )
    # Mid-mission the last boat falls silent for 8 s: when does the GCS declare it lost?
    silent = boats
    lost_at: list[float] = []
    h.run(30.0)
    t_mute = h.t_s
    # Only the declaration after the mute counts (a burst may have declared it lost before).
    h.on_action = lambda a, t: (
        lost_at.append(t) if isinstance(a, Alive) and a.vid == silent and not a.alive else None
    )
    h.muted_boats.add(silent)
    h.run(8.0)
    h.muted_boats.clear()
    h.on_action = None
    delays: list[float] = []
    finished_at: dict[int, float] = {}
    while h.t_s < t_assign + max_s and len(finished_at) < boats:
        h.run(1.0)
        for s, v in core.vessels.items():
            if s not in finished_at and v.path is not None and v.path.finished:
                finished_at[s] = h.t_s - t_assign
    rmse = []
    for s in range(1, boats + 1):
        st = [p for p in h.stats.published if p["sysid"] == s]
        t = np.array([p["t_s"] for p in st])
        tx, ty = truth_at(sim, s - 1, t)
        e2 = (np.array([p["x_m"] for p in st]) - tx) ** 2 + (
            np.array([p["y_m"] for p in st]) - ty
        ) ** 2
        rmse.append(float(np.sqrt(np.mean(e2))))
        v = core.vessels[s]
        if v.path is not None and v.path.last_ack_delay_s is not None:
            delays.append(v.path.last_ack_delay_s)
    acked = sum(v.path.windows_acked for v in core.vessels.values() if v.path is not None)
    sent = sum(v.path.windows_sent for v in core.vessels.values() if v.path is not None)
    r = h.radio.stats
    return {
        "rmse_m": float(np.mean(rmse)),
        "completed": len(finished_at),
        "boats": boats,
        "t_complete_s": max(finished_at.values()) if len(finished_at) == boats else float("nan"),
        "window_delay_s": float(np.mean(delays)) if delays else float("nan"),
        "windows_acked": acked,
        "windows_sent": sent,
        "lost_after_s": (lost_at[0] - t_mute) if lost_at else float("nan"),
        "frames_lost": r.dropped_random + r.dropped_burst + r.collisions,
        "frames_sent": r.frames_sent,
        "corrupted": r.corrupted,
        "duplicated": r.duplicated,
        "reordered": r.reordered,
        "wall_s": time.perf_counter() - wall0,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--boats", type=int, default=2)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument(
        "--limfjord", action="store_true", help="sail the bundled Limfjord survey (slow)"
    )
    ap.add_argument(
        "--max-s", type=float, default=None, help="simulated seconds allowed per mission"
    )
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    max_s = args.max_s or (1500.0 if args.limfjord else 400.0)
    rows = []
    for name, params in CASES:
        rows.append(
            {
                "case": name,
                **run_case(
                    params, boats=args.boats, seed=args.seed, limfjord=args.limfjord, max_s=max_s
                ),
            }
        )
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    peer = rows[0]
    print(
        f"link faults, {args.boats} boats, "
        f"{'Limfjord survey' if args.limfjord else 'route ' + str(ROUTE)}, "
        f"seed {args.seed}; peer = the clean link"
    )
    head = (
        f"{'case':<27} {'RMSE m':>7} {'×clean':>6} {'done':>5} {'t done s':>8} {'×clean':>6} "
        f"{'win s':>6} {'acked/sent':>10} {'lost s':>6} {'lost fr':>8} {'wall s':>6}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        print(
            f"{r['case']:<27} {r['rmse_m']:7.3f} {r['rmse_m'] / peer['rmse_m']:6.2f} "
            f"{r['completed']:>2}/{r['boats']:<2} {r['t_complete_s']:8.1f} "
            f"{r['t_complete_s'] / peer['t_complete_s']:6.2f} {r['window_delay_s']:6.2f} "
            f"{r['windows_acked']:>4}/{r['windows_sent']:<5} {r['lost_after_s']:6.2f} "
            f"{r['frames_lost']:>4}/{r['frames_sent']:<5} {r['wall_s']:6.1f}"
        )
    ok = all(r["completed"] == r["boats"] for r in rows if not r["case"].startswith("loss 30"))
    lost_ok = all(r["lost_after_s"] <= 3.0 + 0.01 for r in rows)
    print(
        f"targets: every mission completes up to 20 % loss: {'yes' if ok else 'NO'}; "
        f"silent boat declared lost within 3 s: {'yes' if lost_ok else 'NO'}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
