"""Real processes with one fleet key: the GCS signs its uplink, the boat refuses anything else."""

from __future__ import annotations

import json
import signal
import subprocess
from pathlib import Path

import pytest

from tests.procs import (
    PY,
    free_tcp_port,
    free_udp_port,
    leg_mission,
    oceano_process,
    read_states,
    sim_process,
    wait_until,
)

pytestmark = pytest.mark.e2e
MISSION = leg_mission((0.0, 0.0), (80.0, 0.0))


def _last_state(path: Path) -> dict:
    last = {}
    if path.exists():
        for line in path.read_text().splitlines():
            if '"oceano.state/1"' in line:
                try:
                    last = json.loads(line)
                except json.JSONDecodeError:
                    pass
    return last


def _span_s(path: Path) -> float:
    """Simulated seconds between the first and the last fused state of ``path``."""
    ts = [p["t_s"] for p in read_states(path)]
    return ts[-1] - ts[0] if ts else 0.0


def _run(
    tmp: Path, gcs_key: Path | None, boat_key: Path, until, sign_telemetry: bool = True
) -> tuple[dict, dict]:
    """A GCS (with ``gcs_key``, or none) and a boat (``boat_key``) at 10x, run until ``until(states
    file)``; the last fused state and the boat's summary."""
    mission = tmp / "m.toml"
    mission.write_text(MISSION)
    port = free_udp_port()
    states = tmp / f"states-{gcs_key is not None}.jsonl"
    gcs_args = [
        "gcs",
        "--link",
        f"udpin:127.0.0.1:{port}",
        "--zenoh-listen",
        f"tcp/127.0.0.1:{free_tcp_port()}",
        "--states-out",
        str(states),
        "--time-scale",
        "10",
        "--mission",
        f"1:{mission}",
    ]
    if gcs_key is not None:
        gcs_args += ["--signing-key", str(gcs_key)]
    with (
        oceano_process(*gcs_args, log=tmp / f"gcs-{gcs_key is not None}.log") as gcs,
        sim_process(
            "--boats",
            "1",
            "--gcs",
            f"udpout:127.0.0.1:{port}",
            "--speed",
            "10",
            "--signing-key",
            str(boat_key),
            "--json",
            *["--sign-telemetry"] * sign_telemetry,
        ) as sim,
    ):
        wait_until(lambda: until(states), "the run's end", [gcs, sim], timeout_s=120)
        gcs.send_signal(signal.SIGINT)
        sim.send_signal(signal.SIGINT)
        out, _ = sim.communicate(timeout=30)
        gcs.wait(30)
    summary = json.loads(out.strip().splitlines()[-1])
    return _last_state(states), summary["boats"][0]


def test_signed_uplink_flies_the_mission_and_unsigned_is_refused(tmp_path: Path) -> None:
    key = tmp_path / "fleet.key"
    created = subprocess.run(
        PY + ["keys", "create", str(key)], capture_output=True, text=True, timeout=60
    )
    assert created.returncode == 0 and (key.stat().st_mode & 0o077) == 0
    state, boat = _run(
        tmp_path, key, key, lambda f: _last_state(f).get("mission", {}).get("finished")
    )
    assert state["mission"]["finished"] and boat["rejected_unsigned"] == 0
    took_s = _span_s(tmp_path / "states-True.jsonl")
    # The same GCS without the key, for as much of the boat's time as the signed one took to
    # finish (simulated seconds, not a wall-clock window): the boat hears it but takes none of its
    # commands.
    state, boat = _run(tmp_path, None, key, lambda f: _span_s(f) >= took_s)
    assert boat["rejected_unsigned"] > 0
    assert not state.get("armed") and state.get("mission", {}).get("current_index", 0) == 0
