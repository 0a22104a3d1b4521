"""``oceano demo``: README's main job: the GCS, a simulated fleet behind the radio, consoles."""

from __future__ import annotations

import argparse

COMMAND = "demo"
HELP = "run the GCS with simulated boats behind a 9.6 kbps lossy radio and a console, on the Limfjord mission"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--boats", type=int, default=3, help="number of SITL boats (default 3)")
    parser.add_argument("--standard-boats", type=int, default=0, metavar="M",
                        help="M more boats as stock ArduPilot boats (no oceano dialect), driven through MAVSDK")
    parser.add_argument("--duration", type=float, default=900.0, metavar="S",
                        help="simulated seconds at most (default 900; the demo ends when every boat finishes)")
    parser.add_argument("--loss", type=float, default=0.05, help="random packet loss on the radio (default 0.05)")
    parser.add_argument("--speed", type=float, default=5.0, metavar="X",
                        help="simulated time runs X times faster than the wall clock (default 5)")
    parser.add_argument("--out", default="demo-out", metavar="DIR", help="summary.json, plots, logs (default demo-out)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--consoles", type=int, default=1, help="recording consoles (JSON lines in DIR)")
    parser.add_argument("--no-table", action="store_true", help="no live console table on this terminal")
    parser.add_argument("--zenoh-port", type=int, default=7447, help="embedded router port (default 7447)")


def run(args: argparse.Namespace) -> int:
    import json
    import sys
    from pathlib import Path

    from gcs.demo import DemoConfig, DemoError, run_demo

    if args.standard_boats < 0:
        print("oceano demo: --standard-boats >= 0 please", file=sys.stderr)
        return 2
    if args.boats < 1 or args.speed <= 0 or not 0 <= args.loss < 1:
        print("oceano demo: --boats >= 1, --speed > 0 and --loss in [0, 1) please", file=sys.stderr)
        return 2
    cfg = DemoConfig(boats=args.boats, loss=args.loss, speed=args.speed, duration_s=args.duration,
                     out=Path(args.out), seed=args.seed, standard_boats=args.standard_boats, consoles=args.consoles,
                     table_console=not args.no_table and sys.stdout.isatty(), zenoh_port=args.zenoh_port)
    try:
        summary = run_demo(cfg, log=lambda m: print(f"oceano demo: {m}", flush=True))
    except DemoError as exc:
        print(f"oceano demo: {exc}", file=sys.stderr)
        return 1
    for sysid, b in summary["boats"].items():
        print(f"boat {sysid} ({b.get('kind')}): finished={b.get('finished')} fused RMSE={b.get('fused_rmse_m', float('nan')):.2f} m "
              f"GNSS RMSE={b.get('gnss_rmse_m', float('nan')):.2f} m "
              f"cross-track RMS={b.get('cross_track_rms_m', float('nan')):.2f} m")
    print(f"summary: {Path(args.out) / 'summary.json'}")
    print(json.dumps({k: v for k, v in summary.items() if k in ("published_states", "consoles")}))
    return 0 if all(b.get("finished") for b in summary["boats"].values()) else 1
