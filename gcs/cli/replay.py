"""``oceano replay FILE.tlog``: run the fusion again from a tlog.

A rotated log is given by its index (``run.tlog.index``), its base name (``run.tlog``) or its
folder: every file is read in the order it was written (:func:`gcs.records.tlog.tlog_files`).
``--standard-tlog OUT`` writes, instead, the standard messages the MAVLink endpoint would have
served per vessel (:mod:`gcs.records.standard_tlog`), a tlog any MAVLink tool draws the tracks of.
"""

from __future__ import annotations

import argparse

COMMAND = "replay"
HELP = "run the fusion again from a .tlog and print the fused states (JSON lines) or a summary"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "tlog",
        help="a .tlog written by oceano gcs (or any MAVLink tlog); a rotated log's index, "
        "base name or folder",
    )
    parser.add_argument("--config", help="gcs.toml used for the run (its origin and fleet name)")
    parser.add_argument(
        "--states", action="store_true", help="print every fused state as a JSON line"
    )
    parser.add_argument(
        "--standard-tlog",
        metavar="OUT",
        help="write OUT (replaced): per vessel the standard messages the MAVLink endpoint would "
        "have served (HEARTBEAT, SYS_STATUS, GLOBAL_POSITION_INT, ATTITUDE, VFR_HUD)",
    )
    parser.add_argument(
        "--every-state",
        action="store_true",
        help="with --standard-tlog: the position messages with every fused state, not at 2 Hz",
    )
    parser.add_argument(
        "--time-scale",
        type=float,
        default=1.0,
        metavar="X",
        help="with --standard-tlog: the run's oceano gcs --time-scale (boat seconds per wall "
        "second), to stamp a batch's states apart (default 1)",
    )


def run(args: argparse.Namespace) -> int:
    import json
    import sys

    from gcs.config import ConfigError, load_config
    from gcs.records.replay import replay_states
    from gcs.records.tlog import TlogError, tlog_files
    from gcs.service.shell import core_config

    try:
        cfg = core_config(load_config(args.config)) if args.config else None
        if args.standard_tlog:
            return _standard_tlog(args, cfg)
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
        print(
            f"{n} fused states from {args.tlog}"
            + (f" ({len(files)} files)" if len(files) > 1 else "")
        )
        for sysid, p in sorted(per.items()):
            print(
                f"  vessel {sysid}: last at t={p['t_s']:.1f} s  x={p['x_m']:.2f} y={p['y_m']:.2f} "
                f"m  sigma={p['sigma_pos_m']:.2f} m"
            )
    return 0


def _standard_tlog(args: argparse.Namespace, cfg) -> int:
    from gcs.errors import ConfigError
    from gcs.records.standard_tlog import write_standard_tlog

    if not args.time_scale > 0:
        raise ConfigError(f"--time-scale {args.time_scale}: must be positive")
    summary = write_standard_tlog(
        args.tlog,
        args.standard_tlog,
        *([cfg] if cfg else []),
        every_state=args.every_state,
        time_scale=args.time_scale,
    )
    print(
        f"{summary.total} standard messages from {summary.states} fused states of {args.tlog} to "
        f"{args.standard_tlog}"
    )
    for vid, per in sorted(summary.messages.items()):
        print(f"  vessel {vid}: " + ", ".join(f"{n} {name}" for name, n in per.items()))
    return 0
