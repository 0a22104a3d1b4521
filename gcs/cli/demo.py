"""``oceano demo``: README's main job.

Until the GCS service lands this shows the link budget of the compact dialect; it will run the
GCS with a simulated fleet behind the radio link and a console.
"""

from __future__ import annotations

import argparse

COMMAND = "demo"
HELP = "run the main job (for now: the link budget of the compact dialect)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    pass


def run(args: argparse.Namespace) -> int:
    from dialect.budget import LinkParams, format_table, measure

    params = LinkParams()
    print(format_table(params, measure(params), ratio_to="standard"))
    return 0
