"""README's pieces as three real processes at one pace: ``oceano gcs --time-scale X``,
``oceano link --speed X`` and ``oceano sim --speed X`` complete a short mission through the
emulated radio (5 % loss), and the relay reports its figures in simulated seconds."""

from __future__ import annotations

import json
import signal
from pathlib import Path

import pytest

from tests.procs import ProcessGroup, free_tcp_port, free_udp_port, leg_mission, wait_until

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
    log = {name: tmp_path / f"{name}.log" for name in ("gcs", "link", "sim")}
    with ProcessGroup() as group:
        gcs = group.start(
            "gcs",
            "--link",
            f"udpin:127.0.0.1:{gcs_port}",
            "--zenoh-listen",
            f"tcp/127.0.0.1:{free_tcp_port()}",
            "--states-out",
            str(states),
            "--time-scale",
            str(SPEED),
            "--mission",
            f"1:{mission}",
            "-v",
            log=log["gcs"],
        )
        link = group.start(
            "link",
            "--boats-side",
            f"udpin:127.0.0.1:{boats_port}",
            "--gcs-side",
            f"udpout:127.0.0.1:{gcs_port}",
            "--loss",
            "0.05",
            "--seed",
            "3",
            "--speed",
            str(SPEED),
            "--stats-json",
            str(link_json),
            log=log["link"],
        )
        # the relay binds before the boat talks
        wait_until(
            lambda: "oceano link: boats side" in log["link"].read_text(),
            "the relay bound",
            [gcs, link],
        )
        sim = group.start(
            "sim",
            "--boats",
            "1",
            "--gcs",
            f"udpout:127.0.0.1:{boats_port}",
            "--speed",
            str(SPEED),
            "--gcs-timeout",
            str(6 * SPEED),
            log=log["sim"],
        )

        def finished() -> bool:
            s = _last_state(states)
            return bool(s) and bool(s.get("mission", {}).get("finished"))

        wait_until(finished, "the mission finished", [gcs, link, sim], timeout_s=120.0)
        for p in (gcs, link, sim):
            p.send_signal(signal.SIGINT)  # the relay writes its report on the way out
        link.wait(15)
    report = json.loads(link_json.read_text())
    assert report["speed"] == SPEED and report["clock"] == "simulated"
    assert report["capacity_bytes_per_s"] == pytest.approx(960.0)
    # In simulated seconds the radio carried what a 960 B/s channel can, and it was really lossy.
    assert report["throughput_bytes_per_s"] <= report["capacity_bytes_per_s"]
    assert report["dropped_random"] > 0
    assert report["collisions"] <= 0.05 * report["frames_sent"]
