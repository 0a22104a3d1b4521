"""``oceano replay FILE.tlog``: run the fusion again from a tlog.

A rotated log is given by its index (``run.tlog.index``), its base name (``run.tlog``) or its
folder: every file is read in the order it was written (:func:`gcs.tlog.tlog_files`)."""

from __future__ import annotations

import argparse

COMMAND = "replay"
HELP = "run the fusion again from a .tlog and print the fused states (JSON lines) or a summary"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("tlog", help="a .tlog written by oceano gcs (or any MAVLink tlog); a rotated log's index, "
                                         "base name or folder")
    parser.add_argument("--config", help="gcs.toml used for the run (its origin and fleet name)")
    parser.add_argument("--states", action="store_true", help="print every fused state as a JSON line")


def run(args: argparse.Namespace) -> int:
    import json
    import sys

    from gcs.config import ConfigError, load_config
    from gcs.replay import replay_states
    from gcs.service import core_config
    from gcs.tlog import TlogError, tlog_files

    try:
        cfg = core_config(load_config(args.config)) if args.config else None
        files = tlog_files(args.tlog)
        per: dict[int, dict] = {}
        n = 0
        for payload in replay_states(args.tlog, *([cfg] if cfg else [])):
            n += 1
            per[payload["sysid"]] = payload
            if args.states:
                print(json.dumps(payload, separators=(",", ":")))
    except (ConfigError, TlogError, OSError) as exc:
        print(f"oceano replay: {exc}", file=sys.stderr)
        return 2
    if not args.states:
        print(f"{n} fused states from {args.tlog}" + (f" ({len(files)} files)" if len(files) > 1 else ""))
        for sysid, p in sorted(per.items()):
            print(f"  vessel {sysid}: last at t={p['t_s']:.1f} s  x={p['x_m']:.2f} y={p['y_m']:.2f} m  "
                  f"sigma={p['sigma_pos_m']:.2f} m")
    return 0
