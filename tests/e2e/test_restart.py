"""kill -9 of the GCS mid-mission, then a restart: the mission resumes, nothing acknowledged is resent."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from tests.procs import PY, free_tcp_port, free_udp_port, leg_mission, read_states
from gcs.tlog import read_tlog

pytestmark = pytest.mark.e2e

MISSION = leg_mission((0.0, 0.0), (160.0, 0.0), (160.0, 60.0), name="restart test")
SPEED = 10.0




def _wait(pred, timeout_s: float, procs) -> None:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        for p in procs:
            assert p.poll() is None, f"{p.args[3]} exited with {p.returncode}"
        if pred():
            return
        time.sleep(0.2)
    raise AssertionError("timed out")


def test_kill_9_then_restart_resumes_the_mission(tmp_path: Path) -> None:
    mission = tmp_path / "mission.toml"
    mission.write_text(MISSION)
    port = free_udp_port()
    db, tlog = tmp_path / "gcs.db", tmp_path / "gcs.tlog"

    def gcs(states: Path, summary: Path | None = None) -> subprocess.Popen:
        args = PY + ["gcs", "--link", f"udpin:127.0.0.1:{port}", "--zenoh-listen", f"tcp/127.0.0.1:{free_tcp_port()}",
                     "--state-db", str(db), "--tlog", str(tlog), "--states-out", str(states), "--time-scale",
                     str(SPEED), "--mission", f"1:{mission}", "-v"]
        if summary is not None:
            args += ["--summary-out", str(summary)]
        return subprocess.Popen(args, stdout=open(tmp_path / f"{states.stem}.log", "w"), stderr=subprocess.STDOUT)

    first = gcs(tmp_path / "run1.jsonl")
    sim = subprocess.Popen(PY + ["sim", "--boats", "1", "--gcs", f"udpout:127.0.0.1:{port}", "--speed", str(SPEED),
                                 "--gcs-timeout", "30"], stdout=open(tmp_path / "sim.log", "w"), stderr=subprocess.STDOUT)
    second = None
    try:
        def progressed() -> bool:
            s = read_states(tmp_path / "run1.jsonl")
            return bool(s) and s[-1].get("mission", {}).get("progress", 0) > 0.3
        _wait(progressed, 120, [first, sim])
        held_before = read_states(tmp_path / "run1.jsonl")[-1]["mission"]["held_end"]
        os.kill(first.pid, signal.SIGKILL)
        first.wait()
        killed_at = time.time()
        n_run1 = len(read_states(tmp_path / "run1.jsonl"))
        # Every frame received up to the kill is in the tlog: replaying it gives at least the
        # states the killed process had published.
        from gcs.replay import replay_states

        assert len(list(replay_states(tlog))) >= n_run1
        assert list(read_tlog(tlog))[-1][0] <= killed_at + 0.5
        time.sleep(0.5)  # the boat sails on without its GCS
        second = gcs(tmp_path / "run2.jsonl", tmp_path / "summary2.json")

        def finished() -> bool:
            s = read_states(tmp_path / "run2.jsonl")
            return bool(s) and bool(s[-1].get("mission", {}).get("finished"))
        _wait(finished, 180, [second, sim])
        resumed = read_states(tmp_path / "run2.jsonl")
        assert resumed[0]["mission"]["held_end"] >= held_before  # restored, not replanned from 0
        assert {s["mission"]["path_id"] for s in resumed} == {1}  # the same path, not a new one
    finally:
        for p in (second, first, sim):
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.wait(15)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
    summary = json.loads((tmp_path / "summary2.json").read_text())
    (vessel,) = summary["vessels"]
    assert vessel["path"]["lowest_index_sent"] is None or vessel["path"]["lowest_index_sent"] >= held_before
