"""The ``oceano`` command line.

Each subcommand is a module in this package that defines ``COMMAND`` (its name), ``HELP``
(one line), ``add_arguments(parser)`` and ``run(args) -> int``. Modules are discovered, so
adding a subcommand is adding a file. Keep heavy imports inside ``run`` so that
``oceano --help`` stays fast; :func:`main` gives only the subcommand it runs its arguments (one
``add_arguments`` may import what its choices come from: ``command``'s verbs, the whole core).
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from collections.abc import Sequence


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The whole ``oceano`` parser; with ``only``, every other subcommand is listed by its name
    and help line alone (it cannot parse then: for :func:`main`, which runs ``only``)."""
    parser = argparse.ArgumentParser(
        prog="oceano",
        description="Ground control backend for fleets of autonomous surface vessels.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    modules = []
    for info in pkgutil.iter_modules(__path__):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        if hasattr(module, "COMMAND"):
            modules.append(module)
    for module in sorted(modules, key=lambda m: m.COMMAND):
        cmd = sub.add_parser(module.COMMAND, help=module.HELP, description=module.HELP)
        if only is None or only == module.COMMAND:
            module.add_arguments(cmd)
        cmd.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    first = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(only=first)
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
