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
        "--grid",
        metavar="DIR",
        help="rebuild the survey's live bathymetry from the tlog's depth reports and write "
        "DIR/bathymetry_live.tif and DIR/bathymetry.nc (over the survey's area with --db)",
    )
    parser.add_argument(
        "--db", metavar="STATE_DB", help="with --grid: the GCS's state DB, for the survey's area"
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
    from gcs.errors import GcsError
    from gcs.records.replay import replay_states
    from gcs.records.tlog import TlogError, tlog_files
    from gcs.service.shell import core_config

    try:
        cfg = core_config(load_config(args.config)) if args.config else None
        if args.standard_tlog:
            return _standard_tlog(args, cfg)
        if args.grid:
            return _grid(args, cfg)
        files = tlog_files(args.tlog)
        per: dict[int, dict] = {}
        n = 0
        for payload in replay_states(args.tlog, *([cfg] if cfg else [])):
            n += 1
            per[payload["sysid"]] = payload
            if args.states:
                print(json.dumps(payload, separators=(",", ":")))
    except (ConfigError, TlogError, OSError, GcsError) as exc:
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


def _grid(args: argparse.Namespace, cfg) -> int:
    import json
    import sqlite3
    from pathlib import Path

    from gcs.errors import SurveyError
    from gcs.survey import from_record
    from gcs.survey.exports import write_geotiff, write_netcdf
    from gcs.survey.rebuild import rebuild_grid

    area, order, origin = None, "1a", (cfg.origin if cfg is not None else None)
    if args.db:
        try:
            con = sqlite3.connect(f"file:{args.db}?mode=ro", uri=True)
            try:
                rows = con.execute("SELECT doc FROM survey ORDER BY id").fetchall()
            finally:
                con.close()
        except sqlite3.Error as exc:
            raise SurveyError(f"state DB {args.db}: {exc}") from None
        if rows:
            book = from_record(json.loads(rows[0][0]))
            area, order = book.area, book.order
    if origin is None:
        from planner import bundled_mission_path, load_mission

        origin = load_mission(bundled_mission_path()).origin
    grid = rebuild_grid(args.tlog, cfg, area, order)
    out = Path(args.grid)
    out.mkdir(parents=True, exist_ok=True)
    wrote = [write_geotiff(grid, origin, out / "bathymetry_live.tif")]
    wrote.append(write_netcdf(grid, origin, out / "bathymetry.nc"))
    print(
        f"live grid from {args.tlog}: {grid.with_data} cells with data, "
        f"{100 * grid.compliant_share():.1f} % of the area S-44 {grid.order.name} compliant; "
        f"wrote {', '.join(map(str, wrote))}"
    )
    return 0
