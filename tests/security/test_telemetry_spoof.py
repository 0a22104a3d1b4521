"""A spoofer on the GCS's link, with real processes: nothing it sends moves the fleet's picture.

A GCS with the fleet key (``oceano gcs --signing-key``), one signed SITL boat flying a short
mission (``oceano sim --signing-key --sign-telemetry``), and an attacker socket on loopback that
sends, all mission long, what the attack pass of the trust-boundary issue sent: unsigned and
wrongly signed samples claiming the boat's id 4.2 km away with a time lead, forged PATH_ACKs
claiming the end of the path, forged HOLD/disarmed HEARTBEATs, and samples from eight fake ids.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import socket
import subprocess
from pathlib import Path

import pytest

import dialect as mav
from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder
from tests.procs import PY, ProcessGroup, free_tcp_port, free_udp_port, leg_mission, wait_until

pytestmark = pytest.mark.e2e
OTHER_KEY = bytes(range(7, 39))
FAKE_X_M = 4200.0
MISSION = leg_mission((0.0, 0.0), (80.0, 0.0))


def _progress_follows_the_boat(got: list[dict]) -> None:
    """Mission progress only ever advanced by what the boat sailed (no jump to the forged index
    39): never backwards, and between two states by at most what twice the mission's cruise speed
    (2 m/s) sails of its 1 m sub-waypoints in the simulated time between them, plus 10. The
    states' spacing is the machine's (a loaded one publishes them further apart in simulated
    time: 14 sub-waypoints between two states once), so the bound is in the boat's time."""
    prog = [(s["t_s"], s["mission"]["current_index"]) for s in got if "mission" in s]
    assert prog, "no state named a mission"
    for (t0, i0), (t1, i1) in itertools.pairwise(prog):
        assert 0 <= i1 - i0 <= 2 * 2.0 * max(t1 - t0, 0.0) / 1.0 + 10, ((t0, i0), (t1, i1))


def _forgeries(keys=(None, OTHER_KEY), strangers: bool = True) -> list[bytes]:
    out = []
    for key in keys:
        enc = Encoder(1, 1, signing_key=key)
        lead = [
            dataclasses.replace(s, x_m=s.x_m + FAKE_X_M, time_boot_ms=s.time_boot_ms + 2_500_000)
            for s in realistic_samples(5)
        ]
        out.append(enc.encode(dm.split_batches(lead, 5)[0]))
        out.append(enc.encode(dm.PathAck(1, 0, 40, 39)))
        out.append(
            enc.encode(
                mav.MAVLink_heartbeat_message(
                    mav.MAV_TYPE_SURFACE_BOAT,
                    mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
                    mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                    4,
                    mav.MAV_STATE_ACTIVE,
                    3,
                )
            )
        )
    for sysid in range(10, 18) if strangers else ():  # eight ids nobody flies
        out.append(Encoder(sysid, 1).encode(dm.split_batches(realistic_samples(5), 5)[0]))
    return out


def _states(path: Path) -> list[dict]:
    out = []
    if path.exists():
        for line in path.read_text().splitlines():
            if '"oceano.state/1"' in line:
                try:
                    out.append(json.loads(line))
                except json.JSONDecodeError:
                    pass  # the line being written
    return out


def _fly_under_attack(
    tmp_path: Path, keys: list[str], forged: list[bytes]
) -> tuple[list[dict], int, int, dict]:
    """One signed SITL boat flies MISSION with a GCS (both given the key options ``keys``) while
    the attacker sends ``forged`` all mission long; returns the states, frames sent, bytes the
    attacker heard back, and the GCS's status at the end."""
    from gcs.bus import BusConfig, send_command

    mission = tmp_path / "m.toml"
    mission.write_text(MISSION)
    port, zport = free_udp_port(), free_tcp_port()
    states = tmp_path / "states.jsonl"
    attacker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    attacker.bind(("127.0.0.1", 0))
    attacker.setblocking(False)
    sent, heard = 0, 0
    with ProcessGroup() as group, attacker:
        gcs = group.start(
            "gcs",
            "--link",
            f"udpin:127.0.0.1:{port}",
            "--zenoh-listen",
            f"tcp/127.0.0.1:{zport}",
            "--states-out",
            str(states),
            "--time-scale",
            "10",
            *keys,
            "--mission",
            f"1:{mission}",
            log=tmp_path / "gcs.log",
        )
        sim = group.start(
            "sim",
            "--boats",
            "1",
            "--gcs",
            f"udpout:127.0.0.1:{port}",
            "--speed",
            "10",
            *keys,
            "--sign-telemetry",
            log=tmp_path / "sim.log",
        )

        def attacked_until_finished() -> bool:
            nonlocal sent, heard
            for f in forged:
                attacker.sendto(f, ("127.0.0.1", port))
                sent += 1
            try:
                while True:
                    heard += len(attacker.recv(65536))
            except BlockingIOError:
                pass
            got = _states(states)
            return bool(got) and bool(got[-1].get("mission", {}).get("finished"))

        wait_until(
            attacked_until_finished, "the mission finished under attack", [gcs, sim], timeout_s=240
        )
        reply = send_command(
            BusConfig.client([f"tcp/127.0.0.1:{zport}"]), None, {"verb": "status"}, 10.0
        )
        status = reply["result"]
    return _states(states), sent, heard, status


def _key(path: Path) -> Path:
    assert (
        subprocess.run(
            PY + ["keys", "create", str(path)], capture_output=True, timeout=60
        ).returncode
        == 0
    )
    return path


def test_forged_telemetry_acks_and_heartbeats_move_nothing_and_strangers_get_no_slot(
    tmp_path: Path,
) -> None:
    got, sent, heard, status = _fly_under_attack(
        tmp_path, ["--signing-key", str(_key(tmp_path / "fleet.key"))], _forgeries()
    )
    assert got and got[-1]["mission"]["finished"], (
        "the genuine mission did not complete under attack"
    )
    assert sent > 500
    # Not one forged sample reached the fused state, and only vessel 1 was ever published.
    assert {s["vessel"] for s in got} == {1}
    assert max(abs(s["x_m"]) for s in got) < 500
    # Mission progress only ever advanced by what the boat sailed (no jump to the forged index 39).
    _progress_follows_the_boat(got)
    # From the genuine start on, no forged HOLD or disarm ever showed.
    started = next(i for i, s in enumerate(got) if s["armed"] and s["mode"] == "AUTO")
    assert all(
        s["armed"] and s["mode"] == "AUTO" for s in got[started:] if not s["mission"]["finished"]
    )
    # The spoofer's address never got the boat's uplink, nor a beacon.
    assert heard == 0
    # The refusals are counted, by reason, and no stranger got a slot.
    assert [v["vessel"] for v in status["vessels"]] == [1] and status["plan"]["vessels"] == 1
    assert status["refused"]["unsigned"] > 100 and status["refused"]["bad_signature"] > 10


def test_with_per_boat_keys_the_fleet_key_forges_nothing_of_vessel_1(tmp_path: Path) -> None:
    """The issue: with the fleet key, samples signed for vessel 1 put it 3 km off and a forged
    PATH_ACK stopped its uplink. With boat keys, vessel 1's telemetry verifies with its key only."""
    from dialect.signing import load_key

    fleet = _key(tmp_path / "fleet.key")
    (tmp_path / "boats").mkdir()
    _key(tmp_path / "boats" / "1.key")
    keys = ["--signing-key", str(fleet), "--signing-key-dir", str(tmp_path / "boats")]
    got, sent, heard, status = _fly_under_attack(
        tmp_path, keys, _forgeries(keys=(load_key(fleet),), strangers=False)
    )
    assert got and got[-1]["mission"]["finished"], (
        "the genuine mission did not complete under attack"
    )
    assert sent > 150 and heard == 0
    assert {s["vessel"] for s in got} == {1} and max(abs(s["x_m"]) for s in got) < 500
    _progress_follows_the_boat(got)
    started = next(i for i, s in enumerate(got) if s["armed"] and s["mode"] == "AUTO")
    assert all(
        s["armed"] and s["mode"] == "AUTO" for s in got[started:] if not s["mission"]["finished"]
    )
    # The fleet-signed frames in vessel 1's name are refused and counted (not all that were sent
    # reach the verifier: 156 of 522 on one loaded run).
    assert status["refused"]["bad_signature"] > 100 and status["refused"]["replay"] == 0
