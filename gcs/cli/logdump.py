"""``oceano logdump LOG [MAVLOGDUMP OPTIONS]``: pymavlink's mavlogdump with the oceano dialect.

The log comes first, then the tool's own options, all handed on (``oceano logdump gcs.tlog
--types OCEANO_SAMPLE_BATCH`` runs ``mavlogdump.py --dialect oceano --types
OCEANO_SAMPLE_BATCH gcs.tlog``); ``--tool mavgraph`` before the log runs mavgraph instead
(``oceano logdump --tool mavgraph gcs.tlog GLOBAL_POSITION_INT.lat``). See
:mod:`gcs.records.logtools`.

A rotated log (its index ``run.tlog.index``, its base name ``run.tlog`` or its folder) is read
across its files in the order they were written (:func:`gcs.records.tlog.tlog_files`): mavlogdump
runs on each file in turn with the same options (a ``--format csv`` header is printed per file), and
mavgraph is given every file.
"""

from __future__ import annotations

import argparse

COMMAND = "logdump"
HELP = "pymavlink's mavlogdump.py (or --tool mavgraph) on a tlog, decoding the oceano messages"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--tool",
        default="mavlogdump",
        choices=("mavlogdump", "mavgraph"),
        help="the pymavlink tool to run (default mavlogdump)",
    )
    parser.add_argument(
        "log",
        help="a .tlog (oceano gcs --tlog, or any MAVLink tlog); a rotated log's index, "
        "base name or folder",
    )
    parser.add_argument(
        "options",
        nargs=argparse.REMAINDER,
        help="the tool's own options (mavlogdump: --types, --format, ...; mavgraph: fields)",
    )


def run(args: argparse.Namespace) -> int:
    import sys

    from gcs.records.logtools import run_tool
    from gcs.records.tlog import TlogError, tlog_files

    try:
        files = [str(f) for f in tlog_files(args.log)]
    except TlogError as exc:
        print(f"oceano logdump: {exc}", file=sys.stderr)
        return 2
    if args.tool == "mavgraph":  # mavgraph: the logs, then the fields to draw
        return run_tool(args.tool, [*files, *args.options])
    for f in files:  # mavlogdump reads one log: each file in turn, as one output
        status = run_tool(args.tool, [*args.options, f])
        if status:
            return status
    return 0
