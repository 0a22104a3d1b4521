"""``oceano logdump LOG [MAVLOGDUMP OPTIONS]``: pymavlink's mavlogdump with the oceano dialect.

The log comes first, then the tool's own options, all handed on (``oceano logdump gcs.tlog
--types OCEANO_SAMPLE_BATCH`` runs ``mavlogdump.py --dialect oceano --types
OCEANO_SAMPLE_BATCH gcs.tlog``); ``--tool mavgraph`` before the log runs mavgraph instead
(``oceano logdump --tool mavgraph gcs.tlog GLOBAL_POSITION_INT.lat``). See :mod:`gcs.logtools`.
"""

from __future__ import annotations

import argparse

COMMAND = "logdump"
HELP = "pymavlink's mavlogdump.py (or --tool mavgraph) on a tlog, decoding the oceano messages"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--tool", default="mavlogdump", choices=("mavlogdump", "mavgraph"),
                        help="the pymavlink tool to run (default mavlogdump)")
    parser.add_argument("log", help="a .tlog (oceano gcs --tlog, or any MAVLink tlog)")
    parser.add_argument("options", nargs=argparse.REMAINDER,
                        help="the tool's own options (mavlogdump: --types, --format, ...; mavgraph: fields)")


def run(args: argparse.Namespace) -> int:
    from gcs.logtools import run_tool

    if args.tool == "mavgraph":  # mavgraph: the logs, then the fields to draw
        return run_tool(args.tool, [args.log, *args.options])
    return run_tool(args.tool, [*args.options, args.log])
