"""Regenerate the figures README.md and benchmarks/README.md take from the demo, so they cannot go
stale: ``python benchmarks/refresh.py`` (about 2 min of wall time and under 4 min of CPU).

It runs one short demo (``oceano demo --boats 3 --speed 5``, the default mission, seed 1, no
consoles or web), plans the Limfjord mission's plot, then rewrites every block between markers

    <!-- refresh:NAME -->
    ...
    <!-- /refresh -->

in both files with what the run measured, and copies ``tracks.png`` and ``plan.png`` into
``benchmarks/figures/``. A block names its figures' source in its own words, so a reader sees
which command made them. ``--from DIR`` takes the figures of a demo already run into DIR
(``summary.json``) instead of running one, ``--out DIR`` keeps the run's files in DIR;
``--check`` rewrites nothing and exits 1 when a block would change (a CI job can run it after a
demo). The blocks:

- ``demo-run``: the command and the machine's clock (simulated s, wall s);
- ``demo-rmse``: per boat the fused position RMSE, against the raw GNSS and the cross-track RMS;
- ``demo-loss``: the radio's loss taken apart (:func:`gcs.demo.story.loss_figures`): lost at
  random, collided, refused, and the loss the GCS sees per boat;
- ``link-budget``: what ``oceano link-budget --json`` (and ``--signed``) computes: how many boats
  the encoding in use fits at 5 Hz in a 1 s cycle, and the encoding before it (no run needed: it
  is refreshed with ``--from`` too).

The rewriting (:func:`rewrite`) is pure text: tested in ``tests/gcs/test_refresh.py``.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
if str(REPO) not in sys.path[:1]:  # the repository's gcs package, not benchmarks/gcs.py
    sys.path.insert(0, str(REPO))
DOCS = (REPO / "README.md", REPO / "benchmarks" / "README.md")
FIGURES = REPO / "benchmarks" / "figures"
DEMO_ARGS = ["--boats", "3", "--speed", "5", "--duration", "900", "--seed", "1"]
DEMO_COMMAND = "oceano demo " + " ".join(DEMO_ARGS) + " --consoles 0 --web-port 0 --no-table"

_BLOCK = re.compile(
    r"(?P<open><!-- refresh:(?P<name>[a-z0-9-]+) -->\n)(?P<body>.*?)(?P<close><!-- /refresh -->)",
    re.S,
)


class RefreshError(ValueError):
    """A document's markers do not match the blocks asked for (names the document and block)."""


def blocks_in(text: str) -> list[str]:
    """The names of the refresh blocks of ``text``, in order."""
    return [m["name"] for m in _BLOCK.finditer(text)]


def rewrite(text: str, blocks: dict[str, str], where: str = "text") -> tuple[str, list[str]]:
    """``text`` with the body of every ``<!-- refresh:NAME -->`` block whose NAME is in ``blocks``
    replaced by that text (ending with a newline), and the names of the blocks that changed.
    Blocks of other names are left as they are.

    Raises
    ------
    RefreshError
        An opening marker without its close, or a marker's name twice in ``text`` (``where``
        names the document).
    """
    opened = re.findall(r"<!-- refresh:([a-z0-9-]+) -->", text)
    found = blocks_in(text)
    if opened != found:
        missing = sorted(set(opened) - set(found)) or opened
        raise RefreshError(
            f"{where}: refresh block {missing[0]!r} has no <!-- /refresh --> after it"
        )
    twice = sorted({n for n in found if found.count(n) > 1})
    if twice:
        raise RefreshError(
            f"{where}: refresh block {twice[0]!r} appears {found.count(twice[0])} times"
        )
    changed: list[str] = []

    def one(m: re.Match) -> str:
        name = m["name"]
        if name not in blocks:
            return m[0]
        body = blocks[name].rstrip("\n") + "\n"
        if body != m["body"]:
            changed.append(name)
        return m["open"] + body + m["close"]

    return _BLOCK.sub(one, text), changed


def _span(values: list[float], fmt: str = ".2f", unit: str = " m") -> str:
    vals = [v for v in values if v is not None and math.isfinite(v)]
    if not vals:
        return "n/a"
    lo, hi = format(min(vals), fmt), format(max(vals), fmt)
    return f"{lo}{unit}" if lo == hi else f"{lo}–{hi}{unit}"


def demo_blocks(summary: dict, command: str = DEMO_COMMAND) -> dict[str, str]:
    """The blocks' text from a demo's ``summary.json`` (see the module docstring)."""
    from gcs.demo.story import loss_figures

    boats = [b for b in summary["boats"].values() if b.get("kind") == "oceano"]
    finished = sum(bool(b.get("finished")) for b in boats)
    run = (
        f"`{command}` (refreshed by `python benchmarks/refresh.py`): {len(boats)} boats, "
        f"{finished} finished, {summary.get('simulated_s', 0):.0f} simulated s in "
        f"{summary.get('wall_s', 0):.0f} wall s, ended `{summary.get('ended')}`."
    )
    rmse = (
        f"Fused position RMSE {_span([b.get('fused_rmse_m') for b in boats])} against raw GNSS "
        f"{_span([b.get('gnss_rmse_m') for b in boats])}; cross-track RMS "
        f"{_span([b.get('cross_track_rms_m') for b in boats])}, max "
        f"{_span([b.get('cross_track_max_m') for b in boats])} (per boat, over the mission)."
    )
    f = loss_figures(summary)
    if f is None:
        loss = "No radio figures (the relay wrote none)."
    else:
        seen = list(f["gcs_loss_pct"].values())
        loss = (
            f"Radio, boats to GCS: {f['sent']} frames sent, {f['lost_random_pct']:.1f} % lost at "
            f"random on the air (`--loss {100 * f['loss_set']:g} %`), {f['collided_pct']:.1f} % "
            f"collided ({f['collided']} collisions), {f['refused']} refused by the GCS; the GCS "
            f"missed {_span(seen, '.1f', ' %')} of each boat's frames from the first it heard "
            f"(the console's `loss_%`: random and collided together). The collisions on a "
            f"time-slotted channel are the sped-up "
            f"processes' scheduling jitter: at x{f['speed']:g} a 4 ms hiccup of the machine is "
            f"{1000 * f['guard_s']:g} ms of simulated airtime, the slots' guard."
        )
    return {"demo-run": run, "demo-rmse": rmse, "demo-loss": loss}


def budget_block(plain: dict, signed: dict) -> str:
    """The ``link-budget`` block's text from ``oceano link-budget --json`` and ``--signed``."""
    use = plain["in_use"]
    boats, sboats = plain["encodings"][use]["max_boats"], signed["encodings"][use]["max_boats"]
    batch = plain["encodings"]["oceano_batch"]["max_boats"]
    reserve, cycle = plain["link"]["uplink_reserve"], plain["link"]["cycle_s"]
    return (
        f"The encoding in use, `{use}` (OCEANO_TELEMETRY), is counted by the GCS's own link plan, "
        f"slots and guards included: {boats} boats at 5 Hz in a {cycle:g} s cycle with the "
        f"{100 * reserve:g} % uplink reserve ({sboats} signed); the other rows are streams priced "
        f"without slots (OCEANO_SAMPLE_BATCH, the encoding before it: {batch}). Refreshed by "
        f"`python benchmarks/refresh.py`."
    )


def _budget() -> str:
    def run(*extra: str) -> dict:
        out = subprocess.run(
            [sys.executable, "-m", "gcs.cli", "link-budget", "--json", *extra],
            cwd=REPO,
            check=True,
            capture_output=True,
            text=True,
        )
        return json.loads(out.stdout)

    return budget_block(run(), run("--signed"))


def _run_demo(out: Path) -> dict:
    subprocess.run(
        [sys.executable, "-m", "gcs.cli", "demo", *DEMO_ARGS, "--out", str(out)]
        + ["--consoles", "0", "--web-port", "0", "--no-table", "--zenoh-port", str(_free_port())],
        cwd=REPO,
        check=False,
        stdout=subprocess.DEVNULL,
    )
    return json.loads((out / "summary.json").read_text())


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--from", dest="src", metavar="DIR", help="a demo already run into DIR")
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 if stale")
    parser.add_argument("--out", metavar="DIR", help="run the demo into DIR (kept; default a temp)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.src or args.out or Path(tmp) / "demo")
        summary = json.loads((out / "summary.json").read_text()) if args.src else _run_demo(out)
        blocks = demo_blocks(summary) | {"link-budget": _budget()}
        stale = []
        for doc in DOCS:
            text, changed = rewrite(doc.read_text(), blocks, str(doc.relative_to(REPO)))
            stale += [f"{doc.relative_to(REPO)}:{n}" for n in changed]
            if changed and not args.check:
                doc.write_text(text)
        if not args.check:
            if (out / "tracks.png").exists():
                shutil.copy(out / "tracks.png", FIGURES / "tracks.png")
            subprocess.run(
                [sys.executable, "-m", "gcs.cli", "plan", "limfjord", "--plot"]
                + [str(FIGURES / "plan.png")],
                cwd=REPO,
                check=True,
                stdout=subprocess.DEVNULL,
            )
    for name, text in blocks.items():
        print(f"{name}: {text}")
    print(("stale: " if args.check else "rewrote: ") + (", ".join(stale) or "nothing"))
    return 1 if args.check and stale else 0


if __name__ == "__main__":
    sys.exit(main())
