"""README's pieces as three real processes at one pace: ``oceano gcs --time-scale X``,
``oceano link --speed X`` and ``oceano sim --speed X`` complete a short mission through the
emulated radio (5 % loss), and the relay reports its figures in simulated seconds."""

from __future__ import annotations

import json
import signal
import subprocess
import time
from pathlib import Path

import pytest

from tests.procs import PY, free_tcp_port, free_udp_port, leg_mission

pytestmark = pytest.mark.e2e

SPEED = 5.0
MISSION = leg_mission((0.0, 0.0), (60.0, 0.0), name="pieces")


def _last_state(path: Path) -> dict | None:
    last = None
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                p = json.loads(line)
            except json.JSONDecodeError:
                continue
            if p.get("schema") == "oceano.state/1":
                last = p
    return last


def test_gcs_link_and_sim_at_speed_5_complete_a_mission(tmp_path: Path) -> None:
    mission = tmp_path / "mission.toml"
    mission.write_text(MISSION)
    gcs_port, boats_port = free_udp_port(), free_udp_port()
    states, link_json = tmp_path / "states.jsonl", tmp_path / "link.json"
    logs = {name: open(tmp_path / f"{name}.log", "w") for name in ("gcs", "link", "sim")}
    procs = {
        "gcs": subprocess.Popen(PY + ["gcs", "--link", f"udpin:127.0.0.1:{gcs_port}", "--zenoh-listen",
                                      f"tcp/127.0.0.1:{free_tcp_port()}", "--states-out", str(states),
                                      "--time-scale", str(SPEED), "--mission", f"1:{mission}", "-v"],
                                stdout=logs["gcs"], stderr=subprocess.STDOUT),
        "link": subprocess.Popen(PY + ["link", "--boats-side", f"udpin:127.0.0.1:{boats_port}", "--gcs-side",
                                       f"udpout:127.0.0.1:{gcs_port}", "--loss", "0.05", "--seed", "3",
                                       "--speed", str(SPEED), "--stats-json", str(link_json)],
                                 stdout=logs["link"], stderr=subprocess.STDOUT),
    }
    time.sleep(0.5)  # the relay binds before the boat talks
    procs["sim"] = subprocess.Popen(PY + ["sim", "--boats", "1", "--gcs", f"udpout:127.0.0.1:{boats_port}",
                                          "--speed", str(SPEED), "--gcs-timeout", str(6 * SPEED)],
                                    stdout=logs["sim"], stderr=subprocess.STDOUT)
    try:
        end = time.monotonic() + 120.0
        finished = False
        while time.monotonic() < end and not finished:
            for name, p in procs.items():
                assert p.poll() is None, f"{name} exited with {p.returncode}: {(tmp_path / f'{name}.log').read_text()[-2000:]}"
            s = _last_state(states)
            finished = bool(s) and bool(s.get("mission", {}).get("finished"))
            time.sleep(0.2)
        assert finished, (tmp_path / "gcs.log").read_text()[-3000:]
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.wait(15)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
        for fh in logs.values():
            fh.close()
    report = json.loads(link_json.read_text())
    assert report["speed"] == SPEED and report["clock"] == "simulated"
    assert report["capacity_bytes_per_s"] == pytest.approx(960.0)
    # In simulated seconds the radio carried what a 960 B/s channel can, and it was really lossy.
    assert report["throughput_bytes_per_s"] <= report["capacity_bytes_per_s"]
    assert report["dropped_random"] > 0
    assert report["collisions"] <= 0.05 * report["frames_sent"]
