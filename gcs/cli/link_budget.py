"""``oceano link-budget``: what each encoding costs on the shared radio channel."""

from __future__ import annotations

import argparse

COMMAND = "link-budget"
HELP = "bytes on the air per sample and boats per channel, for each telemetry encoding"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--baud", type=int, default=9600, help="channel rate, bits/s (8N1: baud/10 bytes/s)"
    )
    parser.add_argument(
        "--rate", type=float, default=5.0, metavar="HZ", help="samples per second per boat"
    )
    parser.add_argument(
        "--batch", type=int, default=5, metavar="N", help="samples per OCEANO_SAMPLE_BATCH"
    )
    parser.add_argument(
        "--uplink-reserve",
        type=float,
        default=0.15,
        metavar="FRACTION",
        help="share of the channel kept free for the uplink",
    )
    parser.add_argument(
        "--signed", action="store_true", help="MAVLink 2 signed frames (13 bytes more each)"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    import json
    import sys

    from dialect.budget import LinkParams, format_table, measure, standard_boats, to_json
    from dialect.errors import DialectRangeError

    try:
        params = LinkParams(
            baud=args.baud,
            rate_hz=args.rate,
            batch_len=args.batch,
            uplink_reserve=args.uplink_reserve,
            signed=args.signed,
        )
    except DialectRangeError as exc:
        print(f"oceano link-budget: {exc}", file=sys.stderr)
        return 2
    budgets = measure(params)
    boats = standard_boats(params)
    if args.json:
        # Whole stock boats are a separate table: their rates are the streams', not --rate.
        out = to_json(params, budgets)
        out["standard_boats"] = to_json(params, boats)["encodings"]
        print(json.dumps(out, indent=2))
    else:
        print(format_table(params, budgets + boats))
    return 0
