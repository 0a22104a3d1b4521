"""``oceano demo``: README's main job: the GCS, a simulated fleet behind the radio, consoles.

On a terminal the run shows the live console table with progress bars under it (simulated time,
each boat's mission; drawn with rich); otherwise (piped, in CI) one line every 10 simulated
seconds. Ctrl-C stops the fleet and still writes the summary and the plots of what ran; a second
Ctrl-C aborts. The run ends with a few lines per boat, the link and the consoles, and the files
it wrote; ``--json`` prints the whole summary as JSON instead.
"""

from __future__ import annotations

import argparse

COMMAND = "demo"
HELP = (
    "run the GCS with simulated boats behind a 9.6 kbps lossy radio and a console, on the Limfjord "
    "mission"
)

#: The default limits, simulated s: the Limfjord mission takes the demo's boats 9 min; the survey
#: (4 boats, one dropped at half coverage) about 25 (its plan: 14.9 min for 4 boats).
MISSION_DURATION_S = 900.0
SURVEY_DURATION_S = 3600.0

#: Without a terminal, a progress line every this many simulated seconds.
PROGRESS_EVERY_S = 10.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--boats", type=int, default=None, help="number of SITL boats (default 3; 4 with --survey)"
    )
    parser.add_argument(
        "--survey",
        action="store_true",
        help=(
            "a fleet survey of the Limfjord area instead of missions; the last boat drops out "
            "halfway"
        ),
    )
    parser.add_argument(
        "--area",
        metavar="NAME|FILE",
        default="limfjord",
        help="with --survey: the survey area, a bundled name or a GeoJSON file as oceano survey "
        "takes (its area polygon and the water it names; default the bundled limfjord area)",
    )
    parser.add_argument(
        "--seabed",
        metavar="FILE",
        help="with --survey: the sea floor the boats' multibeams map, a GeoTIFF, netCDF-CF or XYZ "
        "CSV (see oceano sim --seabed; default the bundled synthetic Limfjord seabed)",
    )
    parser.add_argument(
        "--standard-boats",
        type=int,
        default=0,
        metavar="M",
        help="M more boats as stock ArduPilot boats (no oceano dialect), driven through MAVSDK",
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="simulated seconds at most (default 900; 3600 with --survey; the demo ends when every "
        "boat finishes, or the survey is complete)",
    )
    parser.add_argument(
        "--loss", type=float, default=0.05, help="random packet loss on the radio (default 0.05)"
    )
    parser.add_argument(
        "--speed",
        type=float,
        default=5.0,
        metavar="X",
        help="simulated time runs X times faster than the wall clock (default 5)",
    )
    parser.add_argument(
        "--out",
        default="demo-out",
        metavar="DIR",
        help="summary.json, plots, logs (default demo-out)",
    )
    parser.add_argument(
        "--summary-out",
        default=None,
        metavar="FILE",
        help="where the summary (JSON) goes (default DIR/summary.json)",
    )
    parser.add_argument(
        "--json", action="store_true", help="print the summary as JSON instead of the text lines"
    )
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument(
        "--consoles", type=int, default=1, help="recording consoles (JSON lines in DIR)"
    )
    parser.add_argument(
        "--no-table", action="store_true", help="no live console table on this terminal"
    )
    parser.add_argument(
        "--zenoh-port",
        type=int,
        default=7447,
        help="embedded router port (default 7447; 0: a free one)",
    )
    parser.add_argument(
        "--web-port",
        type=int,
        default=8080,
        help="the web console on 127.0.0.1 (default 8080, a free one if taken; 0: none)",
    )


class _Lines:
    """Progress without a terminal: a line every :data:`PROGRESS_EVERY_S` simulated seconds."""

    def __init__(self) -> None:
        self._next_s = 0.0

    def __enter__(self) -> _Lines:
        return self

    def __exit__(self, *exc) -> None:
        pass

    def log(self, message: str) -> None:
        print(f"oceano demo: {message}", flush=True)

    def update(self, p) -> None:
        if not p.boats or p.simulated_s < self._next_s:
            return
        self._next_s = (p.simulated_s // PROGRESS_EVERY_S + 1) * PROGRESS_EVERY_S
        boats = ", ".join(
            f"boat {b.sysid} {'done' if b.finished else f'{b.fraction:.0%}'}" for b in p.boats
        )
        survey = "" if p.survey_coverage is None else f"; survey {p.survey_coverage:.0%} covered"
        print(
            f"oceano demo: {p.simulated_s:4.0f} of at most {p.duration_s:g} simulated s; "
            f"{boats}{survey}",
            flush=True,
        )


class _Bars:
    """Progress on a terminal: the console table (when there is one) over rich progress bars."""

    def __init__(self) -> None:
        from rich.console import Group
        from rich.live import Live
        from rich.progress import BarColumn, Progress, TaskProgressColumn, TextColumn
        from rich.text import Text

        self._group, self._text = Group, Text
        self.bars = Progress(
            TextColumn("{task.description:>14}"),
            BarColumn(),
            TaskProgressColumn(),
            TextColumn("{task.fields[note]}"),
        )
        self.live = Live(self.bars, refresh_per_second=4, transient=False)
        self.tasks: dict[object, int] = {}

    def __enter__(self) -> _Bars:
        self.live.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        self.live.__exit__(*exc)

    def log(self, message: str) -> None:
        self.live.console.print(f"oceano demo: {message}", markup=False, highlight=False)

    def _task(self, key: object, description: str, total: float) -> int:
        if key not in self.tasks:
            self.tasks[key] = self.bars.add_task(description, total=total, note="")
        return self.tasks[key]

    def update(self, p) -> None:
        t = self._task("time", "simulated s", p.duration_s)
        self.bars.update(
            t,
            completed=min(p.simulated_s, p.duration_s),
            note=f"{p.simulated_s:.0f} of at most {p.duration_s:g} s",
        )
        for sysid in range(1, p.n_boats + 1):  # in order, whichever is heard first
            self._task(sysid, f"boat {sysid}", 1.0)
        for b in p.boats:
            self.bars.update(
                self._task(b.sysid, f"boat {b.sysid}", 1.0),
                completed=b.fraction,
                note="done" if b.finished else "",
            )
        if p.survey_coverage is not None:
            self.bars.update(
                self._task("survey", "survey covered", 1.0), completed=p.survey_coverage
            )
        if p.table:
            self.live.update(self._group(self._text(p.table), self.bars))


def describe(summary: dict) -> list[str]:
    """The end of a run for a person: a line per boat, the link, the consoles, the time. A
    dropped boat and the survey's end are said as :mod:`gcs.demo.story` tells them: dropped on
    purpose, complete only in the book's words (:meth:`gcs.survey.book.SurveyBook.completion`)."""
    import math

    from gcs.demo.story import drop_words, dropped, survey_words

    lines = []
    task = "route" if "survey" in summary else "mission"
    for sysid, b in summary["boats"].items():
        if (drop := dropped(summary, sysid)) is not None:  # on purpose, as the story says
            words = [drop_words(drop)]
        elif b.get("finished"):
            words = [f"{task} done"]
        else:
            words = [f"{task} not done ({100 * (b.get('mission_progress') or 0):.0f} %)"]
        if b.get("paths", 1) > 1:  # a survey boat's route is replanned when lines move
            words[0] += f", {b['paths']} routes"
        if "cross_track_rms_m" in b:
            words.append(f"cross-track RMS {b['cross_track_rms_m']:.2f} m")
        if "fused_rmse_m" in b:
            words.append(
                f"position error (RMS) fused {b['fused_rmse_m']:.2f} m"
                + (f", raw GNSS {b['gnss_rmse_m']:.2f} m" if "gnss_rmse_m" in b else "")
            )
        if "frames_out" in b.get("boat", {}):
            words.append(f"{b['boat']['frames_out']} frames sent")
        lines.append(f"boat {sysid} ({b.get('kind')}): " + ", ".join(words))
    for name in ("link", "link_std"):
        link = summary.get(name)
        if link and "throughput_bytes_per_s" in link:
            lines.append(
                f"{'radio' if name == 'link' else 'standard boats radio'}: "
                f"{link['throughput_bytes_per_s']:.0f} of {link['capacity_bytes_per_s']:.0f} B/s "
                f"({link['baud']} baud), {link.get('utilisation', 0):.0%} busy; frames "
                f"{link['delivered']} delivered, {link['dropped_random']} lost at random, "
                f"{link['collisions']} collided"
            )
    published = summary.get("published_states", {})
    if summary.get("consoles") and published:
        shares = [
            min(
                (counts.get(f"oceano/demo/vessel/{s}/state", 0) / n)
                for s, n in published.items()
                if n
            )
            for counts in summary["consoles"].values()
        ]
        least = min(shares, default=0.0)  # > 1 when a console counted a state twice (get + put)
        lines.append(
            f"consoles: {len(shares)} recording, each received "
            + (
                "every state the GCS published"
                if least >= 1.0
                else f"at least {math.floor(100 * least)}% of the states the GCS published"
            )
        )
    ended = {
        "finished": "the survey ended" if "survey" in summary else "every boat finished",
        "settled": "the survey settled",
        "time": "time ran out",
        "interrupted": "interrupted",
        "terminated": "stopped by SIGTERM",
    }.get(summary.get("ended"), summary.get("ended"))
    if (said := survey_words(summary)) is not None:  # "complete" only in the book's words
        ended = said if summary.get("ended") in ("finished", "settled") else f"{ended}; {said}"
    speed = summary["config"]["speed"]
    lines.append(
        f"ran {summary.get('simulated_s', 0):.0f} simulated s in {summary.get('wall_s', 0):.0f} "
        f"wall s (x{speed:g}): {ended}"
    )
    return lines


def _why(summary: dict, cfg) -> str:
    """Why the demo stopped, for :func:`gcs.cli._stop.stop_words`: ``by SIGTERM``, ``at the end
    of --duration 900 simulated s``, ``once every boat had finished``."""
    return {
        "finished": "once the survey ended" if "survey" in summary else "once every boat finished",
        "time": f"at the end of --duration {cfg.duration_s:g} simulated s",
        "interrupted": "by Ctrl-C (SIGINT)",
        "terminated": "by SIGTERM",
    }.get(str(summary.get("ended")), f"({summary.get('ended')})")


def run(args: argparse.Namespace) -> int:
    import json
    import signal
    import sys
    from pathlib import Path

    from gcs.cli._stop import stop_words
    from gcs.cli.command import plural
    from gcs.demo import DemoConfig, DemoError, StopRequest, free_tcp_port, run_demo

    if args.standard_boats < 0:
        print("oceano demo: --standard-boats >= 0 please", file=sys.stderr)
        return 2
    if args.boats is None:
        args.boats = 4 if args.survey else 3
    if (
        args.duration is None
    ):  # the survey's plan takes 4 boats 15 min; 3 go on after one drops out halfway
        args.duration = SURVEY_DURATION_S if args.survey else MISSION_DURATION_S
    if args.survey and (args.boats < 2 or args.standard_boats):
        print(
            "oceano demo: --survey needs --boats >= 2 (one drops out) and no --standard-boats",
            file=sys.stderr,
        )
        return 2
    if args.seabed and not args.survey:
        print("oceano demo: --seabed is the survey's sea floor: give --survey too", file=sys.stderr)
        return 2
    if args.seabed and args.seabed != "limfjord" and not Path(args.seabed).is_file():
        print(f"oceano demo: --seabed {args.seabed}: no such file", file=sys.stderr)
        return 2
    if args.boats < 1 or args.speed <= 0 or not 0 <= args.loss < 1 or not args.duration > 0:
        print(
            "oceano demo: --boats >= 1, --speed > 0, --duration > 0 and --loss in [0, 1) please",
            file=sys.stderr,
        )
        return 2
    tty = sys.stdout.isatty()
    cfg = DemoConfig(
        boats=args.boats,
        survey=args.survey,
        seabed=args.seabed,
        area=str(Path(args.area).resolve()) if Path(args.area).is_file() else args.area,
        loss=args.loss,
        speed=args.speed,
        duration_s=args.duration,
        out=Path(args.out),
        summary_out=Path(args.summary_out) if args.summary_out else None,
        seed=args.seed,
        standard_boats=args.standard_boats,
        consoles=args.consoles,
        table_console=not args.no_table and tty,
        zenoh_port=args.zenoh_port or free_tcp_port(),
        web_port=args.web_port or None,
    )
    stop = StopRequest()

    def on_stop(signum, frame) -> None:
        # the first SIGINT or SIGTERM: stop the fleet and write what ran; the second: abort
        stop.request("terminated" if signum == signal.SIGTERM else "interrupted")
        signal.signal(signum, signal.default_int_handler)

    previous = {sig: signal.signal(sig, on_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    show = _Bars() if tty and not args.json else _Lines()
    try:
        with show:
            what = (
                "surveying the Limfjord area (one drops out halfway)"
                if cfg.survey
                else "on the Limfjord mission"
            )
            show.log(
                f"{plural(cfg.boats + cfg.standard_boats, 'boat')} {what}, x{cfg.speed:g} the wall "
                f"clock, at most {cfg.duration_s:g} simulated s; output in {cfg.out}/ (Ctrl-C: "
                "stop and write the summary)"
            )
            summary = run_demo(cfg, log=show.log, on_progress=show.update, stop=stop)
    except DemoError as exc:
        print(f"oceano demo: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("oceano demo: aborted; every process killed, nothing written", file=sys.stderr)
        return 130
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    wrote = [str(cfg.summary_path), *summary.get("plots", [])]
    if args.json:
        print(json.dumps(summary))
    else:
        print("\n".join(describe(summary)))
        print(f"wrote {', '.join(wrote)}")
    print(f"oceano demo: {stop_words(_why(summary, cfg), wrote)}", file=sys.stderr, flush=True)
    if summary.get("ended") in ("interrupted", "terminated"):
        return (
            130 if summary["ended"] == "interrupted" else 143
        )  # 128 + the signal, as a shell says
    if "survey" in summary:  # the dropped boat never finishes: the survey is the task
        return 0 if (summary["survey"] or {}).get("complete") else 1
    return 0 if all(b.get("finished") for b in summary["boats"].values()) else 1
