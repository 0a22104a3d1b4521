"""Every ``oceano`` subcommand (and sub-subcommand) answers ``--help``: exit 0, a usage text."""

from __future__ import annotations

import argparse
import subprocess
import sys

import pytest

from gcs.cli import build_parser, main


def _commands(
    parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()
) -> list[tuple[str, ...]]:
    out = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out.append(prefix + (name,))
                out += _commands(sub, prefix + (name,))
    return out


COMMANDS = _commands(build_parser())


def test_the_walk_finds_the_subcommands() -> None:
    names = {c[0] for c in COMMANDS}
    assert {"gcs", "paper", "sim", "plan"} <= names and ("paper", "fig4") in COMMANDS


@pytest.mark.parametrize("argv", COMMANDS, ids=" ".join)
def test_help_of_every_subcommand(
    argv: tuple[str, ...], capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_:
        main([*argv, "--help"])
    assert exit_.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith("usage: oceano " + " ".join(argv)) and len(text.splitlines()) >= 3


def test_top_level_help_as_a_process() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "gcs.cli", "--help"], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0 and "COMMAND" in done.stdout and done.stderr == ""
