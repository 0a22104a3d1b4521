"""kill -9 of the GCS mid-mission with three boats behind a lossy radio, then a restart: a quiet
one.

Real processes on loopback: ``oceano sim`` (3 boats) -> ``oceano link --loss 0.05`` -> ``oceano gcs
--state-db``. The restarted GCS must run the plan the boats keep (same plan id, their slots, their
phase): it sends no plan and makes none, declares no vessel lost before every boat was found,
hears every boat in most of its first 40 cycles (the link's loss and a loaded machine's missed
slots, not collisions), and every mission finishes without an operator command, on the same path,
with nothing the boats held sent again.
"""

from __future__ import annotations

import json
import os
import re
import signal
from collections import defaultdict
from pathlib import Path

import pytest

import dialect as mav
from dialect.stream import Frame, FrameParser
from gcs.records.tlog import read_tlog
from tests.procs import free_udp_port, leg_mission, oceano_process, read_states, wait_until

pytestmark = [pytest.mark.e2e, pytest.mark.timeout(420)]

SPEED = (
    1.0  # in real time: at 5x a loaded machine (load 12-24 on 2 cores) misses slots of 3 boats even
)
#: before the kill, and at 2x it could not finish the missions in time
BOATS = (1, 2, 3)
CYCLE_S = 1.0  # the plan's cycle (GCS seconds) for 3 boats at 5 Hz
CHECKED_CYCLES = 40  # cycles of the restarted GCS whose frames are judged


def _latest(path: Path) -> dict[int, dict]:
    return {s["vessel"]: s for s in read_states(path)}


def _frames(tlog: Path) -> list[tuple[float, Frame]]:
    parser, out = FrameParser(datagram=True), []
    for t, raw in read_tlog(tlog):
        out += [(t, e) for e in parser.feed(raw) if isinstance(e, Frame)]
    return out


def test_kill_9_mid_mission_then_restart_keeps_plan_slots_and_missions(tmp_path: Path) -> None:
    boats_port, gcs_port = free_udp_port(), free_udp_port()
    db = tmp_path / "gcs.db"
    missions = []
    for s in BOATS:
        # From the boat's start, (0, -10 (s - 1)) m heading east, along its own lane 10 m from the
        # next and a turn: ~80 m each (the boats were given 103-176 m with an approach north: the
        # same run, 40 s of real time longer).
        y = -10.0 * (s - 1)
        f = tmp_path / f"m{s}.toml"
        f.write_text(
            leg_mission((20.0, y + 5.0), (60.0, y + 5.0), (75.0, y - 3.0), name=f"boat {s}")
        )
        missions += ["--mission", f"{s}:{f}"]

    def gcs_args(run: int) -> list[str]:
        return [
            "gcs",
            "--link",
            f"udpin:127.0.0.1:{gcs_port}",
            "--no-zenoh",
            "--state-db",
            str(db),
            "--tlog",
            str(tmp_path / f"run{run}.tlog"),
            "--states-out",
            str(tmp_path / f"run{run}.jsonl"),
            "--summary-out",
            str(tmp_path / f"summary{run}.json"),
            "--time-scale",
            str(SPEED),
            "-v",
            *missions,
        ]

    with (
        oceano_process(
            "link",
            "--boats-side",
            f"udpin:127.0.0.1:{boats_port}",
            "--gcs-side",
            f"udpout:127.0.0.1:{gcs_port}",
            "--loss",
            "0.05",
            "--speed",
            str(SPEED),
            "--seed",
            "7",
            "--stats-json",
            str(tmp_path / "link.json"),
            log=tmp_path / "link.log",
        ) as link,
        oceano_process(*gcs_args(1), log=tmp_path / "gcs1.log") as first,
        oceano_process(
            "sim",
            "--boats",
            str(len(BOATS)),
            "--gcs",
            f"udpout:127.0.0.1:{boats_port}",
            "--speed",
            str(SPEED),
            "--seed",
            "7",
            log=tmp_path / "sim.log",
        ) as sim,
    ):

        def under_way() -> bool:
            latest = _latest(tmp_path / "run1.jsonl")
            return len(latest) == len(BOATS) and all(
                0.25 < s.get("mission", {}).get("progress", 0) < 0.6 for s in latest.values()
            )

        wait_until(under_way, "every mission a quarter done", [link, first, sim], timeout_s=120)
        os.kill(first.pid, signal.SIGKILL)
        first.wait()
        before = _latest(tmp_path / "run1.jsonl")
        killed_at_s = max(s["t_s"] for s in before.values())  # the boats' clock, simulated s
        plans1 = re.findall(r"link plan (\d+): (\d+) vessels?", (tmp_path / "gcs1.log").read_text())
        assert plans1 and plans1[-1][1] == str(len(BOATS))
        with oceano_process(*gcs_args(2), log=tmp_path / "gcs2.log") as second:

            def finished() -> bool:
                # Every mission done, and the boats' clock CHECKED_CYCLES cycles (and two more)
                # past the first state the restarted GCS heard (the ones it restored from its DB
                # first are the states at the kill): the cycles judged below all in its tlog.
                states = read_states(tmp_path / "run2.jsonl")
                latest = {s["vessel"]: s for s in states}
                heard = [s["t_s"] for s in states if s["t_s"] > killed_at_s]
                return (
                    len(latest) == len(BOATS)
                    and len(heard) > 0
                    and all(s.get("mission", {}).get("finished") for s in latest.values())
                    and min(s["t_s"] for s in latest.values()) - heard[0]
                    >= (CHECKED_CYCLES + 2) * CYCLE_S
                )

            wait_until(
                finished,
                f"every mission finished and {CHECKED_CYCLES} cycles after the restart",
                [link, second, sim],
                timeout_s=150,
            )
            second.send_signal(signal.SIGINT)
            second.wait(30)
        link.send_signal(signal.SIGINT)
        link.wait(30)

    # The boats' frames the restarted GCS received, cycle by cycle from its first one, what is
    # missing by sequence number, and the lost declarations, next to the run before the kill.
    # Measured here (load 9-13 on 2 cores): each boat heard in 34-37 of the first 40 cycles, 3-13 %
    # missing, 0 lost (1 before the kill); on the 78 m missions (load 2-4, an in-process survey
    # beside it once) 37-40 of 40, 0-7.5 % missing, 0 lost. Before the plan was restored, 2 boats
    # were lost for 30 s and one was never heard in 150 s. The bounds leave room for a loaded
    # machine's missed slots (the simulated-clock test, tests/gcs/test_restart_restore.py, holds
    # them to 0). Cycles are the GCS's: 1 s of GCS time, 1 / SPEED s of the tlog's wall time.
    frames = [(t, f) for t, f in _frames(tmp_path / "run2.tlog") if f.sysid in BOATS]
    plan_acks = sum(
        f.msgid == mav.MAVLINK_MSG_ID_OCEANO_ACK
        and f.message.msgid == mav.MAVLINK_MSG_ID_OCEANO_LINK_PLAN
        for _, f in frames
    )
    t0 = frames[0][0]
    cycle_wall_s = CYCLE_S / SPEED
    heard: dict[int, set[int]] = defaultdict(set)
    seqs: dict[int, list[int]] = defaultdict(list)
    for t, f in frames:
        k = int((t - t0) / cycle_wall_s)
        if k < CHECKED_CYCLES:
            heard[f.sysid].add(k)
            seqs[f.sysid].append(f.seq)
    missing = {s: sum((b - a) % 256 - 1 for a, b in zip(seqs[s], seqs[s][1:])) for s in BOATS}
    loss = {s: missing[s] / (missing[s] + len(seqs[s])) for s in BOATS}
    link_stats = json.loads((tmp_path / "link.json").read_text())
    print(
        f"restart: loss per boat over {CHECKED_CYCLES} cycles {loss}, cycles heard "
        f"{ {s: len(heard[s]) for s in BOATS} }, link collisions "
        f"(whole run) {link_stats.get('collisions')}"
    )
    log2 = (tmp_path / "gcs2.log").read_text()
    lost, lost1 = (
        re.findall(r"vessel \d+ lost", (tmp_path / f"gcs{k}.log").read_text()) for k in (2, 1)
    )
    print(f"restart: lost declarations {len(lost)} (before the kill: {len(lost1)})")
    # The same plan, restored, its phase taken from the boats; no plan made anew or sent again (no
    # boat acknowledged one), and nobody lost before every boat was found.
    assert f"link plan {plans1[-1][0]} restored: {len(BOATS)} vessels" in log2, log2[-3000:]
    assert "cycles resumed at the boats' phase" in log2
    assert re.findall(r"link plan \d+: \d+ vessels?", log2) == []
    assert plan_acks == 0
    found = [log2.index(f"vessel {s} found\n") for s in BOATS]
    assert all(log2.index(x) > max(found) for x in lost), log2[:3000]
    assert len(lost) <= 2, lost
    for s in BOATS:
        assert len(heard[s]) >= 0.6 * CHECKED_CYCLES and loss[s] <= 0.3, (s, len(heard[s]), loss[s])
    summary = json.loads((tmp_path / "summary2.json").read_text())
    assert summary["link_plans"]["0"]["plan_id"] == int(plans1[-1][0])
    assert summary["core"].get("rejoins", 0) == 0
    for v in summary["vessels"]:
        # resumed where it was, on the same path, and nothing the boat held was sent again
        path, was = v["path"], before[v["vessel"]]["mission"]
        assert path["finished"] and path["path_id"] == was["path_id"]
        assert path["lowest_index_sent"] is None or path["lowest_index_sent"] >= was["held_end"]
