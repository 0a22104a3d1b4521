"""A key rotation with real processes: ``oceano gcs`` and ``oceano sim`` (one boat with a key of
its own, signing its telemetry) on loopback UDP; ``oceano keys rotate`` on the boat's key and
the fleet key, SIGHUP to the GCS, then the boat; later ``oceano keys retire`` and SIGHUP again.
Telemetry keeps coming the whole time, no frame is refused on either side, the GCS's uplink
follows the boat to the new key, and the old keys are gone at the end."""

from __future__ import annotations

import json
import signal
import subprocess
from pathlib import Path

import pytest

from dialect.signing import fingerprint, load_key
from tests.procs import PY, free_udp_port, oceano_process, wait_until

pytestmark = pytest.mark.e2e


def _states(path: Path) -> int:
    return path.read_text().count('"oceano.state/1"') if path.exists() else 0


def _status(zport: int) -> dict:
    from gcs.bus import BusConfig, send_command

    return send_command(
        BusConfig.client([f"tcp/127.0.0.1:{zport}"]), None, {"verb": "status"}, 10.0
    )["result"]


def _keys(*args: str) -> None:
    assert subprocess.run(PY + ["keys", *args], capture_output=True, timeout=60).returncode == 0


@pytest.mark.timeout(240)
def test_keys_rotate_and_retire_on_sighup_while_a_boat_streams(tmp_path: Path) -> None:
    from tests.procs import free_tcp_port

    fleet, boats = tmp_path / "fleet.key", tmp_path / "boats"
    boats.mkdir()
    _keys("create", str(fleet))
    _keys("create", str(boats / "1.key"))
    old_own = load_key(boats / "1.key")
    port, zport = free_udp_port(), free_tcp_port()
    states = tmp_path / "states.jsonl"
    keys = ["--signing-key", str(fleet), "--signing-key-dir", str(boats)]
    gcs_log, sim_log = tmp_path / "gcs.log", tmp_path / "sim.log"
    with (
        oceano_process(
            "gcs",
            "--link",
            f"udpin:127.0.0.1:{port}",
            "--zenoh-listen",
            f"tcp/127.0.0.1:{zport}",
            "--states-out",
            str(states),
            *keys,
            log=gcs_log,
        ) as gcs,
        oceano_process(
            "sim",
            "--boats",
            "1",
            "--gcs",
            f"udpout:127.0.0.1:{port}",
            *keys,
            "--sign-telemetry",
            "--json",
            log=sim_log,
        ) as sim,
    ):
        procs = [gcs, sim]
        wait_until(lambda: _states(states) >= 10, "the boat's first states", procs, 120)

        def reloaded(proc, log: Path, n: int) -> None:
            proc.send_signal(signal.SIGHUP)
            wait_until(
                lambda: (
                    log.read_text().count("keys reloaded" if proc is gcs else "keys loaded") >= n
                ),
                f"reload {n} of {log.name}",
                procs,
                30,
            )

        _keys("rotate", str(boats / "1.key"))
        _keys("rotate", str(fleet))
        new_own = load_key(boats / "1.key")
        reloaded(gcs, gcs_log, 1)
        before = _states(states)
        wait_until(
            lambda: _states(states) >= before + 5, "states after the GCS's reload", procs, 60
        )
        assert _status(zport)["keys"]["on_previous_key"] == [1]  # the boat has not reloaded yet
        reloaded(sim, sim_log, 2)  # the first line is the start-up's
        wait_until(
            lambda: _status(zport)["keys"]["on_previous_key"] == [],
            "the uplink on the new key",
            procs,
            60,
        )
        overlap_frames = _status(zport)["keys"][
            "previous_key_frames"
        ]  # the old key's, until the boat moved
        _keys("retire", str(fleet))
        _keys("retire", str(boats / "1.key"))
        reloaded(gcs, gcs_log, 2)
        reloaded(sim, sim_log, 3)
        before = _states(states)
        wait_until(lambda: _states(states) >= before + 10, "states after the retirement", procs, 60)
        status = _status(zport)
        sim.terminate()
        sim.wait(30)  # its exit summary goes to its log
    held = status["keys"]
    assert held["vessels"] == {"1": fingerprint(new_own)} and held["previous_vessels"] == {}
    assert held["previous_fleet"] is None and overlap_frames > 0
    assert status["refused"]["bad_signature"] == 0 and status["refused"]["replay"] == 0
    assert status["refused"]["future"] == 0 and [v["vessel"] for v in status["vessels"]] == [1]
    # its exit summary: the last JSON line (its stop line comes after it)
    summary = [ln for ln in sim_log.read_text().splitlines() if ln.startswith("{")][-1]
    (boat,) = json.loads(summary)["boats"]
    assert boat["frames_in"] > 10
    assert (
        boat["rejected_bad_signature"] == 0
        and boat["rejected_replay"] == 0
        and boat["rejected_future"] == 0
    )
    assert old_own != new_own
