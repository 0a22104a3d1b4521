"""``oceano command``: send one operator command to the GCS over Zenoh and print the reply.

The command is a JSON object ``{"verb": VERB, "vessel": N, KEY: VALUE...}`` sent as a query
on ``oceano/<fleet>/command``; the GCS answers ``{"ok": true, "result": {...}}`` or
``{"ok": false, "error": {"type": ..., "message": ...}}``, printed as one JSON line.
``--arg KEY=VALUE`` values are read as JSON when they parse (``speed_mps=1.5``,
``points=[[0,0],[10,5]]``, ``force=true``) and as strings otherwise. Exit status: 0 on an
ok reply, 1 on an error reply, 2 on a timeout or when the GCS cannot be reached.
"""

from __future__ import annotations

import argparse

COMMAND = "command"
HELP = "send an operator command (hold, resume, ...) to the GCS over Zenoh and print the reply"

from gcs.cli._zenoh_client import add_client_arguments, client_config


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from gcs.core.commands import VERBS, describe_verbs

    # The verbs and their arguments come from the table the GCS validates against.
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = ("verbs (fields go as --vessel N or --arg KEY=VALUE):\n"
                     + describe_verbs().replace("%", "%%"))
    parser.add_argument("verb", choices=list(VERBS), metavar="VERB", help=f"one of: {', '.join(VERBS)}")
    parser.add_argument("--vessel", type=int, default=None,
                        help="target vessel id (network * 1000 + system id: the system id on network 0)")
    parser.add_argument("--sysid", type=int, default=None, help="target vessel by system id on network 0")
    parser.add_argument("--arg", action="append", default=[], metavar="KEY=VALUE",
                        help="extra command field; VALUE is JSON if it parses, else a string "
                             "(repeatable)")
    add_client_arguments(parser)
    parser.add_argument("--timeout", type=float, default=5.0, metavar="S",
                        help="seconds to wait for the router and then for the reply (default 5)")


def parse_args_kv(items: list[str]) -> dict:
    """``["a=1", "b=x"]`` → ``{"a": 1, "b": "x"}`` (JSON values where they parse)."""
    import json

    out: dict = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--arg {item!r}: expected KEY=VALUE")
        try:
            out[key] = json.loads(value)
        except ValueError:
            out[key] = value
    return out


def run(args: argparse.Namespace) -> int:
    import json
    import sys

    from gcs.bus import BusError, send_command

    try:
        payload = {"verb": args.verb, **parse_args_kv(args.arg)}
        if args.sysid is not None:
            payload["sysid"] = args.sysid
        if args.vessel is not None:
            payload["vessel"] = args.vessel
        config = client_config(args, connect_timeout_s=args.timeout)
        reply = send_command(config, None, payload, args.timeout)
    except (BusError, ValueError) as exc:  # timeout, unreachable GCS, bad --arg or --cfg
        print(f"oceano command: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(reply, separators=(",", ":")), flush=True)
    return 0 if reply.get("ok") else 1
