"""Several GCS processes on one Zenoh mesh, real processes on loopback.

Two GCS processes serve two networks (two SITL boats each): commands for a vessel reach its
owner's boat, the fleet-wide ``status`` lists every vessel once with its GCS, and a third GCS
that claims a network already owned is refused.
"""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import pytest

from gcs.bus import BusConfig, FleetBus, send_command
from tests.procs import (
    PY,
    ProcessGroup,
    free_tcp_port,
    free_udp_port,
    leg_mission,
    mavlink_listener,
    read_states,
    wait_until,
)

pytestmark = pytest.mark.e2e

FLEET = "mesh"


def _start(group: ProcessGroup, args: list[str], log: Path) -> subprocess.Popen:
    return group.start(*args, log=log)


def _up(log: Path, procs: list[subprocess.Popen]) -> None:
    """Until the GCS writing ``log`` says it is up (its router listens, its links are open)."""
    _until(lambda: log.exists() and "GCS up" in log.read_text(), 120, procs, f"{log.name}: GCS up")


def _until(pred, timeout_s: float, procs: list[subprocess.Popen], what: str):
    return wait_until(pred, what, procs, timeout_s=timeout_s)


def test_two_gcs_two_networks_route_commands_merge_status_and_refuse_a_taken_network(
    tmp_path: Path,
) -> None:
    zport = free_tcp_port()
    router = f"tcp/127.0.0.1:{zport}"
    pa, pb, pc = free_udp_port(), free_udp_port(), free_udp_port()
    group = ProcessGroup()  # stopped in the finally below
    procs = [
        _start(
            group,
            [
                "gcs",
                "--name",
                "alpha",
                "--fleet",
                FLEET,
                "--link",
                f"udpin:127.0.0.1:{pa}",
                "--zenoh-listen",
                router,
                "--time-scale",
                "5",
            ],
            tmp_path / "alpha.log",
        ),
    ]
    try:
        _up(tmp_path / "alpha.log", procs)  # alpha's router is up before bravo joins it
        procs.append(
            _start(
                group,
                [
                    "gcs",
                    "--name",
                    "bravo",
                    "--fleet",
                    FLEET,
                    "--link",
                    f"udpin:127.0.0.1:{pb}?network=1",
                    "--zenoh-connect",
                    router,
                    "--time-scale",
                    "5",
                ],
                tmp_path / "bravo.log",
            )
        )
        for port in (pa, pb):  # five times faster on every clock: the boats and both GCS
            procs.append(
                _start(
                    group,
                    [
                        "sim",
                        "--boats",
                        "2",
                        "--gcs",
                        f"udpout:127.0.0.1:{port}",
                        "--speed",
                        "5",
                        "--gcs-timeout",
                        "30",
                    ],
                    tmp_path / f"sim_{port}.log",
                )
            )
        with FleetBus(
            BusConfig(fleet=FLEET, mode="client", connect=(router,), listen=())
        ) as client:

            def status() -> dict | None:
                reply = send_command(client, None, {"verb": "status"}, 5.0)
                return reply if reply["ok"] else None

            def four() -> dict | None:
                s = status()
                vessels = s["result"]["vessels"] if s else []
                plans = s["result"]["plans"] if s else {}
                if [v["vessel"] for v in vessels] == [1, 2, 1001, 1002] and set(plans) == {
                    "0",
                    "1",
                }:
                    return s
                return None

            merged = _until(four, 60, procs, "all four vessels in the merged status")["result"]
            # each vessel once, with its owner; both GCS answered
            assert [v["gcs"] for v in merged["vessels"]] == ["alpha", "alpha", "bravo", "bravo"]
            assert sorted(merged["gcs"]) == ["alpha", "bravo"]
            assert merged["gcs"]["alpha"]["mesh"]["networks"] == [0]
            assert merged["gcs"]["bravo"]["mesh"]["networks"] == [1]

            # a command for a vessel of each network reaches that network's boat, and only it
            for vid in (1001, 2):
                reply = send_command(client, None, {"verb": "start", "vessel": vid}, 5.0)
                assert reply["ok"], reply
                assert reply["result"]["vessel"] == vid

            def armed() -> dict | None:
                s = status()
                flags = {v["vessel"]: v["armed"] for v in s["result"]["vessels"]} if s else {}
                return flags if flags.get(1001) and flags.get(2) else None

            flags = _until(armed, 60, procs, "vessels 1001 and 2 armed")
            assert flags == {1: False, 2: True, 1001: True, 1002: False}

            # the owner refuses a command for a vessel it does not own, naming the owner
            wrong = send_command(client, None, {"verb": "hold", "vessel": 1002}, 5.0)
            assert wrong["ok"]  # routed to bravo
            from gcs.bus.keys import gcs_key
            from gcs.bus.payloads import decode_reply, encode_json

            key = gcs_key(FLEET, "alpha", "command")
            (r,) = list(
                client.session.get(
                    key, payload=encode_json({"verb": "hold", "vessel": 1002}), timeout=5.0
                )
            )
            refused = decode_reply(r.ok.payload.to_bytes(), key)
            assert refused["ok"] is False and refused["error"]["type"] == "NotOwner"
            assert "'bravo'" in refused["error"]["message"]

            # a third GCS claiming network 0 (alpha's) is refused before it opens a link
            charlie = subprocess.run(
                PY
                + [
                    "gcs",
                    "--name",
                    "charlie",
                    "--fleet",
                    FLEET,
                    "--link",
                    f"udpin:127.0.0.1:{pc}",
                    "--zenoh-connect",
                    router,
                    "--duration",
                    "20",
                ],
                capture_output=True,
                text=True,
                timeout=180,
            )
            assert charlie.returncode == 2, charlie.stderr
            assert "network 0: already owned by GCS 'alpha'" in charlie.stderr
            after = status()["result"]
            assert sorted(after["gcs"]) == ["alpha", "bravo"]
            assert [v["vessel"] for v in after["vessels"]] == [1, 2, 1001, 1002]
            assert after["gcs"]["alpha"]["mesh"]["commands_not_owned"] == 1
    finally:
        group.stop()


MISSION = leg_mission((0.0, 0.0), (160.0, 0.0), (160.0, 60.0), name="takeover test")
SPEED = 10.0
TAKEOVER_BOUND_S = 3.0  # wall seconds from the kill -9 of the primary to the standby's takeover


def _last_by_vessel(states: list[dict]) -> dict[int, dict]:
    return {s["vessel"]: s for s in states}


@pytest.mark.timeout(
    600
)  # a loaded machine starts six processes slowly; nothing here is judged by it
def test_kill_9_of_the_primary_the_standby_takes_over_and_every_mission_completes(
    tmp_path: Path,
) -> None:
    with mavlink_listener() as (qgc_a, seen_a), mavlink_listener() as (qgc_b, seen_b):
        _takeover(tmp_path, qgc_a, seen_a, qgc_b, seen_b)


def _takeover(tmp_path: Path, qgc_a: int, seen_a: dict, qgc_b: int, seen_b: dict) -> None:
    mission = tmp_path / "mission.toml"
    mission.write_text(MISSION)
    zport = free_tcp_port()
    router = f"tcp/127.0.0.1:{zport}"
    boats_port, gcs_port = free_udp_port(), free_udp_port()
    relay_stats = tmp_path / "relay.json"
    common = [
        "--fleet",
        FLEET,
        "--link",
        f"udpout:127.0.0.1:{gcs_port}",
        "--time-scale",
        str(SPEED),
        "--mission",
        f"1:{mission}",
        "--mission",
        f"2:{mission}",
        "-v",
    ]
    group = ProcessGroup()  # stopped in the finally below
    relay = _start(
        group,
        [
            "link",
            "--boats-side",
            f"udpin:127.0.0.1:{boats_port}",
            "--gcs-side",
            f"udpin:127.0.0.1:{gcs_port}",
            "--baud",
            str(9600 * SPEED),
            "--stats-json",
            str(relay_stats),
        ],
        tmp_path / "relay.log",
    )
    # the standby hosts the Zenoh router: the mesh outlives the primary
    standby = _start(
        group,
        [
            "gcs",
            "--name",
            "bravo",
            "--standby-for",
            "alpha",
            "--zenoh-listen",
            router,
            "--mavlink-out",
            f"udpout:127.0.0.1:{qgc_b}",
            "--states-out",
            str(tmp_path / "bravo.jsonl"),
            "--summary-out",
            str(tmp_path / "bravo.json"),
            *common,
        ],
        tmp_path / "bravo.log",
    )
    procs = [relay, standby]
    primary = again = None
    try:
        _up(tmp_path / "bravo.log", procs)
        primary = _start(
            group,
            [
                "gcs",
                "--name",
                "alpha",
                "--zenoh-connect",
                router,
                "--mavlink-out",
                f"udpout:127.0.0.1:{qgc_a}",
                "--states-out",
                str(tmp_path / "alpha.jsonl"),
                *common,
            ],
            tmp_path / "alpha.log",
        )
        procs.append(primary)
        _up(tmp_path / "alpha.log", procs)
        # The console first (a loaded machine takes seconds to start it), so that the kill comes
        # mid-mission: once a console was started after the quarter mark, and both missions had
        # finished before it was up.
        console_err = tmp_path / "console.err"
        console = group.start(
            "console",
            "--connect",
            router,
            "--fleet",
            FLEET,
            "--json",
            log=tmp_path / "console.jsonl",
            err=console_err,
        )
        procs.append(console)
        _until(
            lambda: "owned by GCS 'alpha'" in console_err.read_text(),
            120,
            procs,
            "the console sees alpha",
        )
        procs.append(
            _start(
                group,
                [
                    "sim",
                    "--boats",
                    "2",
                    "--gcs",
                    f"udpout:127.0.0.1:{boats_port}",
                    "--speed",
                    str(SPEED),
                    "--gcs-timeout",
                    "30",
                ],
                tmp_path / "sim.log",
            )
        )

        def progressed() -> dict | None:
            last = _last_by_vessel(read_states(tmp_path / "alpha.jsonl"))
            ok = len(last) == 2 and all(
                s.get("mission", {}).get("progress", 0) > 0.25 for s in last.values()
            )
            return last if ok else None

        _until(progressed, 120, procs, "both missions a quarter done under the primary")
        assert {1, 2} <= set(seen_a) and not seen_b  # MAVLink out: the primary's only
        primary.kill()  # SIGKILL: no goodbye on the bus, its Zenoh session just ends
        primary.wait()
        killed_at = time.time()
        procs.remove(primary)
        before = _last_by_vessel(read_states(tmp_path / "alpha.jsonl"))
        held = {vid: s["mission"]["held_end"] for vid, s in before.items()}
        assert not any(s["mission"].get("finished") for s in before.values()), (
            before
        )  # killed mid-mission
        path_ids = {vid: s["mission"]["path_id"] for vid, s in before.items()}
        assert all(h > 0 for h in held.values()), held

        def finished() -> bool:
            last = _last_by_vessel(read_states(tmp_path / "bravo.jsonl"))
            return len(last) == 2 and all(
                s.get("mission", {}).get("finished") for s in last.values()
            )

        _until(finished, 180, procs, "both missions finished under the standby")
        # the console said who took over, and kept showing the same vessel ids
        assert "network 0: GCS 'bravo' took over from 'alpha' (term 2)" in console_err.read_text()
        seen_after = {
            json.loads(line)["payload"]["vessel"]
            for line in (tmp_path / "console.jsonl").read_text().splitlines()
            if '"via":"sub"' in line
            and "/state" in line
            and json.loads(line)["recv_wall_s"] > killed_at + 1
        }
        assert seen_after == {1, 2}
        assert {1, 2} <= set(seen_b)  # a MAVLink client of the standby sees the same system ids

        # the old primary comes back: it finds its network owned and does not transmit
        again = subprocess.run(
            PY + ["gcs", "--name", "alpha", "--zenoh-connect", router, "--duration", "20", *common],
            capture_output=True,
            text=True,
            timeout=180,
        )
        assert again.returncode == 2, again.stderr
        assert "network 0: already owned by GCS 'bravo' (term 2)" in again.stderr
    finally:
        group.stop()
    summary = json.loads((tmp_path / "bravo.json").read_text())
    mesh = summary["mesh"]
    assert mesh["role"] == "primary" and mesh["term"] == 2 and mesh["takeovers"] == 1
    # The takeover follows the primary's Zenoh token, which goes with its TCP session when the
    # kernel closes the socket of the killed process; the first beacon comes at the standby's next
    # cycle (0.1 wall s at 10x). Measured at load 20 on 2 cores: +0.006 s and +0.108 s; the bound
    # leaves a loaded machine's stalls (a scheduling pause of seconds) and fails a takeover that
    # waits for a lease or a timeout instead of the token.
    took_over_s, beacon_s = (
        mesh["took_over_wall_s"] - killed_at,
        mesh["first_beacon_wall_s"] - killed_at,
    )
    assert (
        -0.1 <= took_over_s <= TAKEOVER_BOUND_S
        and took_over_s <= beacon_s <= TAKEOVER_BOUND_S + 1.0
    ), (took_over_s, beacon_s)
    vessels = {v["vessel"]: v for v in summary["vessels"]}
    assert sorted(vessels) == [1, 2]  # the same vessel ids as under the primary
    for vid, v in vessels.items():
        assert v["path"]["path_id"] == path_ids[vid]  # the primary's path, not a new one
        assert v["path"]["finished"]
        # nothing the boat had acknowledged holding before the kill was sent again
        assert (
            v["path"]["lowest_index_sent"] is None or v["path"]["lowest_index_sent"] >= held[vid]
        ), (vid, held)
    radio = json.loads(relay_stats.read_text())
    assert len(radio["gcs_peers"]) == 2  # both GCS radios were on the channel
    assert radio["gcs_overlaps"] == 0  # never did both transmit at once
    assert radio["per_side"]["gcs"]["sent"] > 0
