"""What a user reads: the demo's progress and its end, Ctrl-C on the demo, the files ``sim --plot``
names."""

from __future__ import annotations

import json
import os
import queue
import signal
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from planner import bundled_mission_path
from simulator.fleet import SimFleet, mission_complete
from simulator.vehicle.state import Following
from tests.procs import PY, REPO, free_tcp_port, free_udp_port

pytestmark = pytest.mark.e2e


def _popen(args: list[str]) -> subprocess.Popen:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.Popen(
        PY + args,
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        stdin=subprocess.DEVNULL,
    )


class _Reader:
    """The stdout lines of a process, as they come (a thread), with bounded waits."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self.lines: list[str] = []
        self._q: queue.Queue[str | None] = queue.Queue()
        self._thread = threading.Thread(target=self._read, args=(proc.stdout,), daemon=True)
        self._thread.start()

    def _read(self, stream) -> None:
        for line in stream:
            self._q.put(line.rstrip("\n"))
        self._q.put(None)

    def wait_for(self, predicate, timeout_s: float) -> str | None:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            try:
                line = self._q.get(timeout=max(0.0, end - time.monotonic()))
            except queue.Empty:
                return None
            if line is None:
                return None
            self.lines.append(line)
            if predicate(line):
                return line
        return None

    def rest(self, timeout_s: float) -> list[str]:
        self.wait_for(lambda _: False, timeout_s)
        return self.lines


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.kill()
    proc.wait(timeout=30)
    for stream in (proc.stdout, proc.stderr):
        if stream is not None:
            stream.close()


def _progress_line(line: str) -> bool:
    return "simulated s; boat 1" in line


def _written(lines: list[str]) -> list[Path]:
    (wrote,) = [line for line in lines if line.startswith("wrote ")]
    return [Path(p) for p in wrote.removeprefix("wrote ").split(", ")]


def test_a_piped_demo_prints_progress_and_names_its_files(tmp_path: Path) -> None:
    out = tmp_path / "out"
    started = time.monotonic()
    # 200 simulated s: on a loaded machine the first states may come 90 s in (the boat joins on a
    # wall clock ten times faster), and the lines still come every 10 simulated s after that.
    proc = _popen(
        [
            "demo",
            "--boats",
            "1",
            "--speed",
            "10",
            "--duration",
            "200",
            "--consoles",
            "0",
            "--out",
            str(out),
            "--zenoh-port",
            str(free_tcp_port()),
        ]
    )
    try:
        lines = _Reader(proc).rest(180.0)
        proc.wait(timeout=30)
        wall_s = time.monotonic() - started
        assert proc.stderr is not None
        err = proc.stderr.read().splitlines()
    finally:
        _stop(proc)
    # the one line on stderr: why it stopped, and the files it wrote (the stdout list's)
    assert err[-1] == (
        "oceano demo: stopped at the end of --duration 200 simulated s; wrote "
        + ", ".join(map(str, _written(lines)))
    ), err
    progress = [line for line in lines if _progress_line(line)]
    assert len(progress) >= 3, lines  # about one per 10 simulated s of the 200
    assert proc.returncode == 1, lines  # the mission takes longer than 200 s: not finished
    files = _written(lines)
    assert out / "summary.json" in files and out / "tracks.png" in files
    assert all(f.exists() for f in files)
    assert any(line.startswith("boat 1 (oceano): mission not done") for line in lines), lines
    # the radio's loss taken apart: at random on the air, collided, refused (issue 28)
    (loss,) = [line for line in lines if line.startswith("oceano demo: radio, boats to GCS: ")]
    assert "lost at random on the air (--loss 5 %)" in loss and "refused by the GCS" in loss, loss
    summary = json.loads((out / "summary.json").read_text())
    # --duration is simulated seconds, and the summary says how many ran.
    assert summary["ended"] == "time" and 190.0 <= summary["simulated_s"] <= 215.0, summary[
        "simulated_s"
    ]
    link = summary["link"]  # in simulated seconds, next to the real radio
    assert link["capacity_bytes_per_s"] == 960.0 and link["baud"] == 9600
    assert 0 < link["throughput_bytes_per_s"] < 960.0
    # The relay runs from before the boat joins to the demo's end: at least the 200 simulated s
    # (less the first state's wait), never longer than the demo process lived at 10x. A loaded CI
    # read 260.004 simulated s (26 wall s), the boat joining late; a fixed 260 s bound failed.
    assert 180.0 <= link["elapsed_s"] <= 10.0 * wall_s, (link["elapsed_s"], wall_s)


def test_ctrl_c_on_the_demo_still_writes_the_summary(tmp_path: Path) -> None:
    out = tmp_path / "tmp"
    proc = _popen(
        [
            "demo",
            "--boats",
            "1",
            "--speed",
            "10",
            "--consoles",
            "0",
            "--out",
            str(out),
            "--zenoh-port",
            str(free_tcp_port()),
        ]
    )
    try:
        reader = _Reader(proc)
        assert reader.wait_for(_progress_line, 60.0), reader.lines
        proc.send_signal(signal.SIGINT)
        lines = reader.rest(60.0)
        proc.wait(timeout=30)
        assert proc.stderr is not None
        err = proc.stderr.read().splitlines()
    finally:
        _stop(proc)
    assert err[-1].startswith(
        f"oceano demo: stopped by Ctrl-C (SIGINT); wrote {out / 'summary.json'}"
    ), err
    assert proc.returncode == 130, lines
    assert any("interrupted" in line for line in lines), lines
    summary = json.loads((out / "summary.json").read_text())
    assert summary["ended"] == "interrupted" and summary["simulated_s"] > 0
    assert out / "summary.json" in _written(lines)
    assert "1" in summary["boats"] and "states" in summary["boats"]["1"]


def test_sim_plot_names_the_files_it_wrote(tmp_path: Path) -> None:
    plots = tmp_path / "plots"
    proc = _popen(
        [
            "sim",
            "--boats",
            "1",
            "--gcs",
            f"udpout:127.0.0.1:{free_udp_port()}",
            "--speed",
            "20",
            "--duration",
            "20",
            "--mission",
            str(bundled_mission_path()),
            "--plot",
            str(plots),
            "--summary-out",
            str(tmp_path / "sim.json"),
        ]
    )
    try:
        lines = _Reader(proc).rest(90.0)
        proc.wait(timeout=30)
    finally:
        _stop(proc)
    assert proc.returncode == 0, lines
    files = _written(lines)
    assert tmp_path / "sim.json" in files and any(f.suffix == ".png" for f in files)
    assert all(f.exists() for f in files) and all(
        f.parent.parent == plots for f in files if f.suffix == ".png"
    )
    assert any(line.startswith("  boat 1: mission not done, cross-track RMS") for line in lines), (
        lines
    )
    (boat,) = json.loads((tmp_path / "sim.json").read_text())["boats"]
    assert boat["mission_complete"] is False and boat["frames_out"] > 0


def test_a_boat_at_the_end_of_a_gcs_path_has_completed_its_mission() -> None:
    """The GCS's test (``PathUplink.finished``): the last window held, the boat on its final leg."""
    from planner import load_mission

    sim = SimFleet(1, load_mission(bundled_mission_path()).origin)
    core = sim.cores[0]
    core.helm.set_armed(True)
    x = np.arange(0.0, 60.0, 5.0)
    assert core.helm.follow_window(
        9, 0, x, np.zeros_like(x), np.full_like(x, 2.0), new=True, last=True
    )
    core.helm.set_mode(core.helm.mode.__class__.AUTO)
    assert core.active is Following.PATH and not mission_complete(core)
    sim.advance_to(sim.t_s + 80.0)
    prog = core.helm.follower.progress
    assert prog.current_index == prog.last_index and mission_complete(core)
    assert not core.mission_complete  # the MISSION_CURRENT flag is the standard mission's only


def test_a_zenoh_port_in_use_names_the_flag_that_changes_it() -> None:
    import socket

    from gcs.demo.run import DemoError, _check_port_free

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as held:
        held.bind(("127.0.0.1", 0))
        held.listen()
        port = held.getsockname()[1]
        with pytest.raises(DemoError, match="--zenoh-port"):
            _check_port_free(port)
    _check_port_free(port)  # free again: no error


def test_the_survey_demo_end_says_the_dropped_boat_dropped_and_complete_in_the_books_words():
    from gcs.cli.demo import describe
    from gcs.demo.story import story_lines

    drop = {"sysid": 4, "t_s": 712.4, "progress": 0.54, "reallocated": True}
    words = "13 of 15 lines done, holidays 0.42 % of the area, below the 1 % bound"
    summary = {
        "boats": {
            "3": {"kind": "oceano", "finished": False, "mission_progress": 0.637},
            "4": {"kind": "oceano", "finished": False, "mission_progress": 0.0, "paths": 2},
        },
        "config": {"speed": 10},
        "survey": {"complete": True, "completion": f"complete: {words}"},
        "survey_drop": drop,
        "ended": "finished",
        "simulated_s": 1500.0,
        "wall_s": 160.0,
    }
    lines = describe(summary)
    assert lines[0] == "boat 3 (oceano): route not done (64 %)"
    said = "dropped at t=712 s on purpose (route 54 % done, its lines reallocated)"
    assert lines[1] == f"boat 4 (oceano): {said}, 2 routes"
    assert lines[-1] == f"ran 1500 simulated s in 160 wall s (x10): survey complete: {words}"
    assert story_lines(summary)[:2] == [f"boat 4: {said}", f"survey complete: {words}"]
    # time ran out, or the survey settled above the bound: never "complete" but in those words
    summary["survey"]["completion"] = not_complete = (
        "not complete: 12 of 15 lines done, holidays 2.10 % of the area, above the 1 % bound; "
        "work left to sail"
    )
    summary["ended"] = "time"
    assert describe(summary)[-1].endswith(f": time ran out; survey {not_complete}")
    summary["ended"] = "settled"
    assert describe(summary)[-1].endswith(f"(x10): survey {not_complete}")
    summary["survey_drop"] = None  # no boat dropped: nobody is said to be
    assert not any("dropped" in line for line in describe(summary))
