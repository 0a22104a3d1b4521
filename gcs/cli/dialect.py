"""``oceano dialect install``: the oceano dialect where pymavlink's tools find it.

After it, ``mavlogdump.py --dialect oceano run.tlog``, mavgraph and MAVExplorer decode our
messages unchanged; ``--uninstall`` removes exactly what it wrote. ``--target DIR`` names
another pymavlink ``dialects`` folder (a copy, another environment's). See
:mod:`gcs.records.dialect_install`.
"""

from __future__ import annotations

import argparse

COMMAND = "dialect"
HELP = (
    "install the oceano dialect into pymavlink (mavlogdump.py --dialect oceano, mavgraph, "
    "MAVExplorer)"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("action", choices=("install",), help="install (with --uninstall: remove)")
    parser.add_argument(
        "--uninstall", action="store_true", help="remove what an install wrote (and nothing else)"
    )
    parser.add_argument(
        "--target",
        metavar="DIR",
        help="a pymavlink dialects folder (with v10 and v20 in it); default: the installed "
        "pymavlink's",
    )


def run(args: argparse.Namespace) -> int:
    import sys

    from gcs.records.dialect_install import install, uninstall

    try:
        changes = (uninstall if args.uninstall else install)(args.target)
    except OSError as exc:  # DialectInstallError, or a folder we may not write (a system pymavlink)
        print(f"oceano dialect: {exc}", file=sys.stderr)
        return 2
    for c in changes:
        print(f"{c.action:8s} {c.path}" + (f"  ({c.why})" if c.why else ""))
    if args.uninstall:
        print("nothing was installed there" if not changes else "uninstalled")
        return 1 if any(c.action == "left" for c in changes) else 0
    print(
        "installed: MAVLINK20=1 mavlogdump.py --dialect oceano FILE.tlog now decodes the oceano "
        "messages"
    )
    return 0
