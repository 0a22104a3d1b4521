"""The demo: the GCS, a simulated fleet behind the radio link, and consoles, as real processes.

``oceano demo`` starts ``oceano gcs`` (embedded Zenoh router, tlog, MAVLink out), ``oceano link``
(the 9.6 kbps half-duplex radio with loss), ``oceano sim`` (N SITL boats) and consoles, runs
the Limfjord mission on every boat until each finishes (or the time runs out), stops
everything, and writes ``summary.json`` (:mod:`gcs.demo.analysis`) and plots
(:mod:`gcs.demo.plots`) to the output folder.

With ``standard_boats = M`` the fleet is mixed: M more boats run as stock ArduPilot boats
(``oceano sim --standard-only``, system ids after the oceano boats) behind a second
``oceano link`` relay with the same baud and loss, and the GCS drives them through MAVSDK on a
second link of kind ``standard``. The second relay is a second radio channel: MAVSDK needs
its own UDP endpoint and the relay serves one GCS endpoint, so the standard boats' airtime
is measured on their own channel (``link_std.json``) while the link plan still reserves it
as contention on the shared one. That channel listens before talking (``--csma``, as SiK
radios' LBT does): a stock boat keeps to no slot, and on a pure-ALOHA channel its streams
collided with about half of the GCS's frames (154 of 331 in a trial), so that commands and
mission uploads through MAVSDK never got through.

Everything runs on one clock scale: with ``--speed X`` the boats, the GCS and the radio all run
X times faster than the wall clock (the radio's baud rate is scaled with them), so airtime,
slots and timeouts keep their meaning in simulated seconds; ``duration_s`` is simulated too:
the boats are given it (``oceano sim --duration``) and stop on their own clock, which ends the run.

While it runs, :func:`run_demo` hands a :class:`DemoProgress` to its caller every half wall second
(the CLI draws it); setting the ``stop`` event it is given (the CLI's Ctrl-C or SIGTERM: a
:class:`StopRequest`, which says which) ends the run as running out of time does: the fleet is
stopped, then the summary and the plots are written of what ran. A KeyboardInterrupt instead (the
same signal a second time) kills the processes and writes nothing.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from gcs.errors import DemoError
from gcs.schemas import SCHEMA_STATE
from planner import bundled_mission_path

from .analysis import summarise
from .config import DEMO_GUARD_WALL_S, DemoConfig
from .plots import plot_demo
from .procs import Processes
from .reassign import Reassigner

PY = [sys.executable, "-m", "gcs.cli"]


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def boat_offset(i: int) -> tuple[float, float]:
    """Boat i (0-based) sails the mission shifted north by 8 m per boat, so tracks stay apart."""
    return (0.0, 8.0 * i)


def mission_offset(cfg: DemoConfig, i: int) -> tuple[float, float]:
    """Boat i's (0-based) shift of the mission (m, east and north): the configuration's, else
    :func:`boat_offset`."""
    return cfg.offsets_m[i] if i < len(cfg.offsets_m) else boat_offset(i)


def _write_gcs_config(
    cfg: DemoConfig, gcs_port: int, mav_out_port: int | None, std_port: int | None = None
) -> Path:
    mission = bundled_mission_path()
    lines = ['fleet = "demo"', 'states_out = "states.jsonl"']
    lines += ['state_db = "gcs.db"'] if cfg.state_db else []
    lines += (
        ['tlog = "gcs.tlog"', ""]
        if not cfg.tlog_rotate_mb
        else ["", "[tlog]", 'path = "gcs.tlog"', f"rotate_mb = {cfg.tlog_rotate_mb:g}", ""]
    )
    lines += ["[[link]]", f'url = "udpin:127.0.0.1:{gcs_port}"', ""]
    if std_port is not None:
        lines += ["[[link]]", f'url = "udpin:127.0.0.1:{std_port}"', 'kind = "standard"', ""]
    lines += [
        "[zenoh]",
        'mode = "router"',
        f'listen = ["tcp/127.0.0.1:{cfg.zenoh_port}"]',
        "",
        "[planner]",
        f"spacing_m = {_path_spacing_m(cfg)}",
        "",
        # Processes sped up X times see their wall-clock jitter (ms) X times longer in
        # simulated time: the slots' guard grows with the speed (5 ms at real time).
        "[radio]",
        f"guard_s = {DEMO_GUARD_WALL_S * max(1.0, cfg.speed):.4f}",
        # (a survey without sonars sends no depth cells: no depth slot)
        *(["depth_bytes_per_s = 0"] if cfg.survey and not cfg.sonar else []),
        "",
    ]
    if mav_out_port is not None:
        lines += ["[mavlink_out]", f'url = "udpout:127.0.0.1:{mav_out_port}"', ""]
    if cfg.survey:
        from .survey import gcs_config_lines

        top, table = gcs_config_lines(cfg)
        lines = top + lines + table
    for i in range(0 if cfg.survey else cfg.boats + cfg.standard_boats):
        off = mission_offset(cfg, i)
        lines += [
            "[[mission]]",
            f"sysid = {i + 1}",
            f"file = {json.dumps(str(mission))}",
            f"offset_m = [{off[0]}, {off[1]}]",
            "start = true",
            "",
        ]
    path = cfg.out / "gcs.toml"
    path.write_text("\n".join(lines))
    return path


@dataclass(frozen=True)
class BoatProgress:
    """One boat's mission as the GCS last published it."""

    sysid: int
    fraction: float  # of the path's sub-waypoints passed, 0..1
    finished: bool


@dataclass(frozen=True)
class DemoProgress:
    """How far a demo run has got: the boats' clock, the limit, each boat's mission."""

    simulated_s: float  # the boats' time (the latest fused state's), simulated seconds
    duration_s: float  # the limit, simulated seconds
    boats: tuple[BoatProgress, ...]  # the boats heard of so far, by system id
    n_boats: int  # in the fleet
    table: str | None = None  # the live console's latest table, when there is one
    survey_coverage: float | None = None  # of the survey's area, 0..1 (oceano demo --survey)

    @property
    def finished(self) -> int:
        return sum(b.finished for b in self.boats)


class StopRequest(threading.Event):
    """Set to end a run early; :attr:`how` says why, as the summary's ``ended`` will
    (``"interrupted"``: Ctrl-C, SIGINT; ``"terminated"``: SIGTERM)."""

    def __init__(self) -> None:
        super().__init__()
        self.how = "interrupted"

    def request(self, how: str) -> None:
        self.how = how
        self.set()


class _TableReader:
    """The latest table of a console process whose stdout is a pipe (frames end with a blank
    line)."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self.latest: str | None = None
        self._thread = threading.Thread(target=self._read, args=(proc.stdout,), daemon=True)
        self._thread.start()

    def _read(self, stream) -> None:
        frame: list[str] = []
        for line in stream:
            if line.strip():
                frame.append(line.rstrip("\n"))
            elif frame:
                self.latest, frame = "\n".join(frame), []


def _last_states(path: Path, offset: int) -> tuple[dict[int, dict], int]:
    latest: dict[int, dict] = {}
    if not path.exists():
        return latest, offset
    with open(path) as f:
        f.seek(offset)
        for line in f:
            if not line.endswith("\n"):
                break
            offset += len(line)
            try:
                p = json.loads(line)
            except json.JSONDecodeError:
                continue
            if p.get("schema") == SCHEMA_STATE:
                latest[p["sysid"]] = p
    return latest, offset


def _progress(
    cfg: DemoConfig,
    latest: dict[int, dict],
    table: str | None,
    survey_coverage: float | None = None,
    work: dict[int, float] | None = None,
) -> DemoProgress:
    """``work``: a survey boat's progress over its lines (:meth:`SurveyBook.progress`), which a
    new route leaves where it was; else the share of its path's sub-waypoints passed."""
    work = work or {}
    boats = tuple(
        BoatProgress(
            s,
            work.get(s, float(p.get("mission", {}).get("progress") or 0.0)),
            bool(p.get("mission", {}).get("finished")),
        )
        for s, p in sorted(latest.items())
    )
    sim_s = max((float(p["t_s"]) for p in latest.values()), default=0.0)
    return DemoProgress(
        sim_s, cfg.duration_s, boats, cfg.boats + cfg.standard_boats, table, survey_coverage
    )


#: Wall seconds past the limit (at the speed-up) the run may take before it ends anyway, should
#: the boats not stop on their own (start-up time included).
_GRACE_WALL_S = 15.0


def run_demo(
    cfg: DemoConfig,
    log: Callable[[str], None] = print,
    on_progress: Callable[[DemoProgress], None] | None = None,
    stop: StopRequest | None = None,
) -> dict:
    """Run the whole demo; return the summary (also written to ``cfg.summary_path``).

    Parameters
    ----------
    cfg : DemoConfig
    log : callable
        Gets a line for each thing that happens (the end of the run, plots that failed).
    on_progress : callable, optional
        Gets a :class:`DemoProgress` every half wall second.
    stop : StopRequest, optional
        Set it to end the run early (the summary still comes, ``ended`` = its ``how``).

    Raises
    ------
    DemoError
        A process exited on its own with an error (the others are stopped first).
    KeyboardInterrupt
        Passed on after killing every process: an abort, nothing is written.
    """
    cfg.out.mkdir(parents=True, exist_ok=True)
    for stale in (
        "states.jsonl",
        "gcs.tlog",
        "gcs.db",
        "gcs.db-wal",
        "gcs.tlog.index",
        "truth_std.npz",
        "truth_drop.npz",
        "link_std.json",
        "sim_summary.json",
        "sim_std_summary.json",
    ):
        (cfg.out / stale).unlink(missing_ok=True)
    stop = stop or StopRequest()
    procs = Processes(cfg.out)
    t0 = time.monotonic()
    watch: list = []  # the survey's watch, once started (what its end says of the dropped boat)
    try:
        try:
            ended, latest = _run(cfg, procs, log, on_progress, stop, watch)
        except KeyboardInterrupt:
            raise
        except BaseException:
            _stop_fleet(procs)
            raise
        _stop_fleet(procs)
    except KeyboardInterrupt:
        procs.kill_all()
        raise
    wall_s = time.monotonic() - t0
    finished = {s: bool(p.get("mission", {}).get("finished")) for s, p in latest.items()}
    summary = summarise(cfg, finished, ended=ended, wall_s=wall_s)
    if cfg.survey:
        from .survey import write_report

        summary["survey_drop"] = watch[0].drop if watch else None
        summary["survey"] = write_report(cfg, log)
    from .story import story_lines

    summary["story"] = story_lines(summary)
    for line in summary["story"]:
        log(line)
    try:
        summary["plots"] = [str(p) for p in plot_demo(cfg, summary)]
    except Exception as exc:  # plots are a convenience; the summary stands without them
        summary["plots"] = []
        log(f"plots failed: {exc}")
    cfg.summary_path.parent.mkdir(parents=True, exist_ok=True)
    cfg.summary_path.write_text(json.dumps(summary, indent=2))
    return summary


def _path_spacing_m(cfg: DemoConfig) -> float:
    """The GCS's sub-waypoint spacing: the survey's own (:data:`gcs.demo.survey.PATH_SPACING_M`)
    with ``--survey``, else the demo's."""
    if cfg.survey and cfg.sonar:
        from .survey import PATH_SPACING_M

        return max(cfg.spacing_m, PATH_SPACING_M)
    return cfg.spacing_m


def _sonar_args(cfg: DemoConfig) -> list[str]:
    """A survey's boats carry a multibeam over the demo's seabed and log every sounding."""
    from .bathymetry import SOUNDINGS_DIR

    return [
        "--seabed",
        str(cfg.seabed or "limfjord"),
        "--sounding-logs",
        str(cfg.out / SOUNDINGS_DIR),
    ]


def _stop_fleet(procs: Processes) -> None:
    """The boats first (they write their truth), then the relays and consoles together, the GCS
    last (it hosts the consoles' Zenoh router, and no frame reaches it while it stops)."""
    procs.stop("sim")
    procs.stop("sim_drop")
    procs.stop("sim_std")
    procs.stop(but="gcs")
    procs.stop_all()


def _tcp_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def _check_port_free(port: int) -> None:
    """Refuse, before anything starts, a Zenoh port another router (Zenoh's default is 7447)
    holds."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError as exc:
            raise DemoError(
                f"tcp/127.0.0.1:{port} is in use ({exc.strerror}): another Zenoh router or demo? "
                f"choose another port with --zenoh-port N"
            ) from None


def _wait_for_router(procs: Processes, port: int, timeout_s: float = 120.0) -> None:
    """Wait until the GCS's embedded Zenoh router takes TCP connections on ``port`` (a loaded
    machine starts the GCS in seconds, longer than a console waits for its router), checking
    that no process has exited meanwhile; a :class:`DemoError` after ``timeout_s``. The radio
    relays bind their ports as quickly, well before this returns."""
    deadline = time.monotonic() + timeout_s
    while True:
        procs.check()
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            s.settimeout(1.0)
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        if time.monotonic() > deadline:
            raise DemoError(
                f"the GCS's Zenoh router took no connection on port {port} within {timeout_s:.0f} s"
            )
        time.sleep(0.1)


def _run(
    cfg: DemoConfig, procs: Processes, log, on_progress, stop: StopRequest, watching: list
) -> tuple[str, dict[int, dict]]:
    """Start the processes and watch the states until the end; returns how it ended and the last
    states (a survey's :class:`~gcs.demo.survey.SurveyWatch` goes into ``watching``)."""
    gcs_port, boats_port = free_udp_port(), free_udp_port()
    mav_out_port = (cfg.mavlink_out_port or free_udp_port()) if cfg.mavlink_out else None
    std_gcs_port, std_boats_port = (
        (free_udp_port(), free_udp_port()) if cfg.standard_boats else (None, None)
    )
    gcs_toml = _write_gcs_config(cfg, gcs_port, mav_out_port, std_gcs_port)
    zenoh_ep = f"tcp/127.0.0.1:{cfg.zenoh_port}"
    _check_port_free(cfg.zenoh_port)
    procs.start(
        "gcs",
        PY
        + [
            "gcs",
            "--config",
            str(gcs_toml),
            "--time-scale",
            str(cfg.speed),
            "--summary-out",
            str(cfg.out / "gcs_summary.json"),
            "-v",
        ],
    )
    procs.start(
        "link",
        PY
        + [
            "link",
            "--boats-side",
            f"udpin:127.0.0.1:{boats_port}",
            "--gcs-side",
            f"udpout:127.0.0.1:{gcs_port}",
            "--speed",
            str(cfg.speed),
            "--loss",
            str(cfg.loss),
            "--seed",
            str(cfg.seed),
            "--stats-json",
            str(cfg.out / "link.json"),
        ],
    )
    if cfg.standard_boats:
        procs.start(
            "link_std",
            PY
            + [
                "link",
                "--boats-side",
                f"udpin:127.0.0.1:{std_boats_port}",
                "--gcs-side",
                f"udpout:127.0.0.1:{std_gcs_port}",
                "--speed",
                str(cfg.speed),
                "--loss",
                str(cfg.loss),
                "--seed",
                str(cfg.seed + 1),
                "--stats-json",
                str(cfg.out / "link_std.json"),
                "--csma",
            ],
        )
    _wait_for_router(procs, cfg.zenoh_port)  # the consoles' router, before they connect
    for k in range(cfg.consoles):
        procs.start(
            f"console{k + 1}", PY + ["console", "--connect", zenoh_ep, "--fleet", "demo", "--json"]
        )
    if cfg.web_port is not None:  # the map console in a browser; another port if that one is taken
        from gcs.operator.web.guard import write_token_file

        web = f"127.0.0.1:{cfg.web_port if _tcp_free(cfg.web_port) else free_tcp_port()}"
        token = write_token_file(
            cfg.out / "web.token"
        )  # the console's login, readable by this user only
        procs.start(
            "web",
            PY
            + [
                "web",
                "--connect",
                zenoh_ep,
                "--fleet",
                "demo",
                "--listen",
                web,
                "--mission",
                str(bundled_mission_path()),
                "--token-file",
                str(cfg.out / "web.token"),
            ],
        )
        log(f"web console: http://{web}/?token={token} (open it in a browser)")
    table = None
    if cfg.table_console:
        # Its table comes through a pipe, so that the caller draws it beside the progress.
        table = _TableReader(
            procs.start(
                "console", PY + ["console", "--connect", zenoh_ep, "--fleet", "demo"], output="pipe"
            )
        )
    watch = None
    if cfg.survey:  # the last boat in a process of its own, stopped halfway (gcs.demo.survey)
        from .survey import SurveyWatch

        watch = SurveyWatch(cfg, procs, log)
        watching.append(watch)
        procs.start(
            "sim_drop",
            PY
            + [
                "sim",
                "--boats",
                "1",
                "--sysid-base",
                str(cfg.boats),
                "--gcs",
                f"udpout:127.0.0.1:{boats_port}",
                "--speed",
                str(cfg.speed),
                "--seed",
                str(cfg.seed + 7),
                "--duration",
                str(cfg.duration_s),
                # its true track up to the drop (it writes it when stopped)
                *(["--truth-out", str(cfg.out / "truth_drop.npz")] if cfg.truth else []),
                *(_sonar_args(cfg) if cfg.sonar else []),
            ],
        )
    procs.start(
        "sim",
        PY
        + [
            "sim",
            "--boats",
            str(cfg.boats - (1 if cfg.survey else 0)),
            "--gcs",
            f"udpout:127.0.0.1:{boats_port}",
            "--speed",
            str(cfg.speed),
            "--seed",
            str(cfg.seed),
            *(["--truth-out", str(cfg.out / "truth.npz")] if cfg.truth else ["--no-truth"]),
            "--summary-out",
            str(cfg.out / "sim_summary.json"),
            "--duration",
            str(cfg.duration_s),
            *(_sonar_args(cfg) if cfg.survey and cfg.sonar else []),
        ],
    )
    if cfg.standard_boats:
        # MAVSDK beats at 1 Hz of wall time: the boat's GCS failsafe must allow for the speed-up.
        procs.start(
            "sim_std",
            PY
            + [
                "sim",
                "--standard-only",
                "--boats",
                str(cfg.standard_boats),
                "--sysid-base",
                str(cfg.boats + 1),
                "--gcs",
                f"udpout:127.0.0.1:{std_boats_port}",
                "--speed",
                str(cfg.speed),
                "--seed",
                str(cfg.seed + 1),
                "--gcs-timeout",
                str(max(5.0, 6 * cfg.speed)),
                "--truth-out",
                str(cfg.out / "truth_std.npz"),
                "--summary-out",
                str(cfg.out / "sim_std_summary.json"),
                "--duration",
                str(cfg.duration_s),
            ],
        )
    t_sim0 = time.monotonic()
    reassign = (
        Reassigner(zenoh_ep, "demo", {s: mission_offset(cfg, s - 1) for s in cfg.sysids})
        if cfg.reassign
        else None
    )
    try:
        return _watch(cfg, procs, log, on_progress, stop, table, watch, reassign, t_sim0)
    finally:
        if reassign is not None:
            reassign.close()
            log(
                f"missions assigned again: {reassign.assigned}"
                + (f"; refused: {'; '.join(reassign.refused)}" if reassign.refused else "")
            )


def _watch(
    cfg: DemoConfig,
    procs: Processes,
    log,
    on_progress,
    stop: StopRequest,
    table,
    watch,
    reassign: Reassigner | None,
    t_sim0: float,
) -> tuple[str, dict[int, dict]]:
    """Follow the states until the run ends; returns how it ended and the last states."""
    n_all = cfg.boats + cfg.standard_boats
    zenoh_ep = f"tcp/127.0.0.1:{cfg.zenoh_port}"
    wall_limit_s = cfg.duration_s / cfg.speed + _GRACE_WALL_S
    offset = 0
    latest: dict[int, dict] = {}
    late_done = False
    while True:
        procs.check()
        new, offset = _last_states(cfg.out / "states.jsonl", offset)
        latest.update(new)
        progress = _progress(
            cfg,
            latest,
            table.latest if table else None,
            None if watch is None else watch.coverage,
            None if watch is None else watch.progress,
        )
        if on_progress is not None:
            on_progress(progress)
        sim_t = progress.simulated_s
        if cfg.late_console and not late_done and sim_t > 60 and len(latest) == n_all:
            late_done = True
            with open(cfg.out / "late_console.txt", "w") as f:
                subprocess.run(
                    PY + ["console", "--connect", zenoh_ep, "--fleet", "demo", "--once", "--json"],
                    stdout=f,
                    stderr=subprocess.STDOUT,
                    timeout=30,
                )
        if watch is not None and watch.poll(sim_t):
            log(
                f"survey {'complete' if watch.complete else 'settled, not complete'} after "
                f"{sim_t:.0f} simulated s"
            )
            # "settled": nothing a boat can reach is left, the holidays above the bound
            return ("finished" if watch.complete else "settled"), latest
        if reassign is not None:
            reassign.poll(latest, sim_t)
        elif watch is None and len(progress.boats) == n_all and progress.finished == n_all:
            log(
                f"{'the boat' if n_all == 1 else f'all {n_all} boats'} finished after {sim_t:.0f} "
                "simulated s"
            )
            return "finished", latest
        if stop.is_set():
            log(
                f"{stop.how} after {sim_t:.0f} simulated s: stopping the fleet, then writing the "
                f"summary ({'Ctrl-C' if stop.how == 'interrupted' else 'the same signal'} "
                "again aborts)"
            )
            return stop.how, latest
        if procs.exited("sim", "sim_std") or time.monotonic() - t_sim0 > wall_limit_s:
            log(
                f"time ran out ({cfg.duration_s:g} simulated s); "
                f"{progress.finished} of {n_all} boats finished"
            )
            return "time", latest
        stop.wait(0.5)
