"""kill -9 of the GCS mid-mission, then a restart: the mission resumes, nothing acknowledged is
resent."""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import pytest

from gcs.records.tlog import read_tlog
from tests.procs import (
    free_tcp_port,
    free_udp_port,
    leg_mission,
    oceano_process,
    read_states,
    wait_until,
)

pytestmark = pytest.mark.e2e

MISSION = leg_mission((0.0, 0.0), (160.0, 0.0), (160.0, 60.0), name="restart test")
SPEED = 10.0


def test_kill_9_then_restart_resumes_the_mission(tmp_path: Path) -> None:
    mission = tmp_path / "mission.toml"
    mission.write_text(MISSION)
    port = free_udp_port()
    db, tlog = tmp_path / "gcs.db", tmp_path / "gcs.tlog"

    def gcs(states: Path, summary: Path | None = None):
        args = [
            "gcs",
            "--link",
            f"udpin:127.0.0.1:{port}",
            "--zenoh-listen",
            f"tcp/127.0.0.1:{free_tcp_port()}",
            "--state-db",
            str(db),
            "--tlog",
            str(tlog),
            "--states-out",
            str(states),
            "--time-scale",
            str(SPEED),
            "--mission",
            f"1:{mission}",
            "-v",
        ]
        if summary is not None:
            args += ["--summary-out", str(summary)]
        return oceano_process(*args, log=tmp_path / f"{states.stem}.log")

    with (
        gcs(tmp_path / "run1.jsonl") as first,
        oceano_process(
            "sim",
            "--boats",
            "1",
            "--gcs",
            f"udpout:127.0.0.1:{port}",
            "--speed",
            str(SPEED),
            "--gcs-timeout",
            "30",
            log=tmp_path / "sim.log",
        ) as sim,
    ):

        def progressed() -> bool:
            s = read_states(tmp_path / "run1.jsonl")
            return bool(s) and s[-1].get("mission", {}).get("progress", 0) > 0.3

        wait_until(progressed, "the mission 30 % done", [first, sim], timeout_s=120)
        held_before = read_states(tmp_path / "run1.jsonl")[-1]["mission"]["held_end"]
        os.kill(first.pid, signal.SIGKILL)
        first.wait()
        killed_at = time.time()
        n_run1 = len(read_states(tmp_path / "run1.jsonl"))
        # Every frame received up to the kill is in the tlog: replaying it gives at least the states
        # the killed process had published, and its last record is of the moments before the kill
        # (the boat sends several frames a wall second at 10x: a tlog that buffered its writes would
        # lose its last seconds to kill -9). The 2 s allow for a loaded machine's stalls.
        from gcs.records.replay import replay_states

        assert len(list(replay_states(tlog))) >= n_run1
        last_t = list(read_tlog(tlog))[-1][0]
        assert killed_at - 2.0 <= last_t <= killed_at + 0.5, (killed_at, last_t)
        with gcs(tmp_path / "run2.jsonl", tmp_path / "summary2.json") as second:

            def finished() -> bool:
                s = read_states(tmp_path / "run2.jsonl")
                return bool(s) and bool(s[-1].get("mission", {}).get("finished"))

            wait_until(
                finished, "the mission finished after the restart", [second, sim], timeout_s=180
            )
            resumed = read_states(tmp_path / "run2.jsonl")
            assert (
                resumed[0]["mission"]["held_end"] >= held_before
            )  # restored, not replanned from 0
            assert {s["mission"]["path_id"] for s in resumed} == {1}  # the same path, not a new one
            second.send_signal(signal.SIGINT)  # it writes its summary on the way out
            second.wait(15)
    summary = json.loads((tmp_path / "summary2.json").read_text())
    (vessel,) = summary["vessels"]
    assert (
        vessel["path"]["lowest_index_sent"] is None
        or vessel["path"]["lowest_index_sent"] >= held_before
    )
