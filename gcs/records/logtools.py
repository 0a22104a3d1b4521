"""pymavlink's log tools (``mavlogdump``, ``mavgraph``) with the oceano dialect, by a documented
route.

pymavlink's tools take ``--dialect NAME`` and import ``pymavlink.dialects.v20.NAME`` (v10
without ``MAVLINK20`` in the environment), or generate it from an XML file inside the pymavlink
package, which is where ``mavlogdump.py --dialect oceano`` fails. :func:`run_tool` registers our
generated dialect (``dialect.pymavlink_module()``, made by pymavlink's own mavgen) under those
module names in this process only, sets ``MAVLINK20`` for the tool, and runs the tool as its
script with ``--dialect oceano`` put before the caller's arguments: nothing is installed into
pymavlink. This is what ``oceano logdump`` does; the tools' global state (mavutil's current
dialect) lives and dies with that one command. To run the stock tools themselves (``mavlogdump.py
--dialect oceano``, MAVExplorer), ``oceano dialect install`` writes the same module into
pymavlink instead (:mod:`gcs.records.dialect_install`).
"""

from __future__ import annotations

import os
import runpy
import sys
from collections.abc import Sequence

from ..errors import GcsError

#: The tools :func:`run_tool` runs, as modules of pymavlink.
TOOLS = {"mavlogdump": "pymavlink.tools.mavlogdump", "mavgraph": "pymavlink.tools.mavgraph"}


class LogToolError(GcsError, ValueError):
    """An unknown tool name."""


def register_dialect() -> None:
    """Make ``pymavlink.dialects.v20.oceano`` (and ``v10.oceano``) our generated dialect."""
    import pymavlink.dialects.v10
    import pymavlink.dialects.v20

    from dialect import pymavlink_module

    oceano = pymavlink_module()
    for pkg in (pymavlink.dialects.v20, pymavlink.dialects.v10):
        name = f"{pkg.__name__}.oceano"
        sys.modules[name] = oceano
        pkg.oceano = oceano


def run_tool(tool: str, argv: Sequence[str]) -> int:
    """Run ``tool`` (a key of :data:`TOOLS`) with ``--dialect oceano`` and ``argv``; its exit
    status."""
    module = TOOLS.get(tool)
    if module is None:
        raise LogToolError(f"tool {tool!r}: expected one of {', '.join(TOOLS)}")
    register_dialect()
    os.environ["MAVLINK20"] = "1"  # the tool reads it when it picks the dialect's module
    saved = sys.argv
    sys.argv = [tool, "--dialect", "oceano", *argv]
    try:
        runpy.run_module(module, run_name="__main__")
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    finally:
        sys.argv = saved
    return 0


__all__ = ["TOOLS", "LogToolError", "register_dialect", "run_tool"]
