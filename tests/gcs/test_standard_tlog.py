"""``oceano replay --standard-tlog``: what the MAVLink endpoint would have served, read by stock
pymavlink.

Two boats' samples in a tlog (as the GCS writes it), the replay command as a process, and the
output read by pymavlink's own ``mavlogdump.py`` with its default dialect (no oceano anything):
each vessel's GLOBAL_POSITION_INT track is the fused states', message by message.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import dialect as mav
from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder, Frame, FrameParser
from gcs.records.replay import replay_states
from gcs.records.standard_tlog import write_standard_tlog
from gcs.records.tlog import TlogWriter, read_tlog
from tests.procs import REPO

N = 60  # samples per boat, 5 Hz: 11.8 s of boat time
MAVLOGDUMP = (
    Path(sys.executable).parent / "mavlogdump.py"
)  # installed with pymavlink, beside the interpreter
STANDARD = {"HEARTBEAT", "SYS_STATUS", "GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD"}


def _tlog(path: Path) -> Path:
    """Boats 1 and 2 (200 m apart), and a GCS beacon between their frames (not input to replay)."""
    boats = {
        1: realistic_samples(N, seed=1),
        2: [dataclasses.replace(s, x_m=s.x_m + 200.0) for s in realistic_samples(N, seed=2)],
    }
    encs, gcs = {s: Encoder(s, 1) for s in boats}, Encoder(dm.GCS_SYSTEM_ID, dm.GCS_COMPONENT_ID)
    with TlogWriter(path) as w:
        for k in range(N):
            for sysid, samples in boats.items():
                w.write(1_800_000_000.0 + 0.2 * k, encs[sysid].encode(samples[k]))
            w.write(
                1_800_000_000.1 + 0.2 * k,
                gcs.encode(
                    mav.MAVLink_heartbeat_message(
                        mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3
                    )
                ),
            )
    return path


def _env() -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("MAVLINK20", "MAVLINK_DIALECT")}
    env["PYTHONPATH"] = str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")
    return env


def _replay(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "gcs.cli", "replay", *args],
        cwd=REPO,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_stock_mavlogdump_reads_each_vessels_track_of_fused_states(tmp_path: Path) -> None:
    src, out = _tlog(tmp_path / "run.tlog"), tmp_path / "standard.tlog"
    done = _replay("--standard-tlog", str(out), str(src))
    assert done.returncode == 0, done.stderr
    assert "vessel 1: " in done.stdout and "vessel 2: " in done.stdout
    dump = subprocess.run(
        [sys.executable, str(MAVLOGDUMP), "--format", "json", "--show-source", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
        env=_env(),
    )
    assert dump.returncode == 0, dump.stderr
    msgs = [json.loads(line) for line in dump.stdout.splitlines()]
    by_sys: dict[int, list] = {}
    for m in msgs:
        by_sys.setdefault(m["meta"]["srcSystem"], []).append(m)
    assert sorted(by_sys) == [1, 2]  # the GCS's own frames are not replayed as a vessel
    states: dict[int, dict[int, dict]] = {1: {}, 2: {}}
    for p in replay_states(src):
        states[p["sysid"]][round(p["t_s"] * 1000)] = p
    assert all(len(s) == N for s in states.values())
    for sysid, got in by_sys.items():
        assert {m["meta"]["type"] for m in got} == STANDARD and {
            m["meta"]["srcComponent"] for m in got
        } == {1}
        track = [m["data"] for m in got if m["meta"]["type"] == "GLOBAL_POSITION_INT"]
        # The proxy's default 2 Hz: one per half second of the boat clock that has a fused state.
        assert len(track) == len({ms // 500 for ms in states[sysid]}) and 23 <= len(track) <= 25
        for gpi in track:
            p = states[sysid][gpi["time_boot_ms"]]  # every position names the fused state it shows
            assert (gpi["lat"], gpi["lon"]) == (
                round(p["lat_deg"] * 1e7),
                round(p["lon_deg"] * 1e7),
            )
        assert sum(m["meta"]["type"] == "HEARTBEAT" for m in got) == len(
            {ms // 1000 for ms in states[sysid]}
        )
    lon = {
        s: [m["data"]["lon"] for m in got if m["meta"]["type"] == "GLOBAL_POSITION_INT"]
        for s, got in by_sys.items()
    }
    assert min(lon[2]) > max(lon[1])  # boat 2 sails 200 m east of boat 1: two tracks, not one
    stamps = [m["meta"]["timestamp"] for m in msgs]
    assert (
        stamps == sorted(stamps) and stamps[0] >= 1_800_000_000.0 and stamps[-1] <= 1_800_000_012.0
    )


def test_every_state_writes_the_track_at_the_fusions_rate(tmp_path: Path) -> None:
    src, out = _tlog(tmp_path / "run.tlog"), tmp_path / "standard.tlog"
    summary = write_standard_tlog(src, out, every_state=True)
    assert summary.states == 2 * N
    parser, seen = FrameParser(), {1: 0, 2: 0}
    for _, frame in read_tlog(out, strict=True):
        for f in parser.feed(frame):
            if isinstance(f, Frame) and f.msgid == mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
                seen[f.sysid] += 1
    assert seen == {1: N, 2: N} and summary.messages[1]["GLOBAL_POSITION_INT"] == N
    assert summary.messages[1]["HEARTBEAT"] in (
        12,
        13,
    )  # the others keep their interval (1 Hz over 11.8 s)


def test_the_states_of_a_batch_are_stamped_apart_as_they_happened(tmp_path: Path) -> None:
    samples, enc = realistic_samples(25), Encoder(4, 1)
    src = tmp_path / "batches.tlog"
    with TlogWriter(
        src
    ) as w:  # five batches of five samples (0.8 s of boat time each), one a second
        for k in range(5):
            w.write(
                1_800_000_001.0 + k, enc.encode(dm.SampleBatch(tuple(samples[5 * k : 5 * k + 5])))
            )
    for scale in (1.0, 4.0):
        out = tmp_path / f"standard-{scale}.tlog"
        write_standard_tlog(src, out, every_state=True, time_scale=scale)
        parser, track = FrameParser(), []
        for stamp, frame in read_tlog(out, strict=True):
            for f in parser.feed(frame):
                if isinstance(f, Frame) and f.msgid == mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
                    track.append((stamp, f.message.time_boot_ms))
        assert len(track) == 25
        for k in range(5):
            batch = track[5 * k : 5 * k + 5]
            last_ms = samples[5 * k + 4].time_boot_ms
            assert [ms for _, ms in batch] == [s.time_boot_ms for s in samples[5 * k : 5 * k + 5]]
            for (
                stamp,
                ms,
            ) in batch:  # the newest at the record's time, each older one its age earlier
                assert abs(stamp - (1_800_000_001.0 + k - (last_ms - ms) / 1000 / scale)) < 2e-6


def test_the_source_is_never_replaced_and_a_bad_one_leaves_no_output(tmp_path: Path) -> None:
    src = _tlog(tmp_path / "run.tlog")
    before = src.read_bytes()
    same = _replay("--standard-tlog", str(src), str(src))
    assert same.returncode == 2 and "its own source" in same.stderr and src.read_bytes() == before
    bad, out = tmp_path / "bad.tlog", tmp_path / "out.tlog"
    bad.write_bytes(before[:400] + b"\x00" * 8 + b"not a frame" + before[400:])
    broken = _replay("--standard-tlog", str(out), str(bad))
    assert (
        broken.returncode == 2 and "bad.tlog" in broken.stderr and "Traceback" not in broken.stderr
    )
    assert not out.exists() and not (tmp_path / "out.tlog.part").exists()


def test_a_time_scale_that_is_not_positive_is_refused_by_name(tmp_path: Path) -> None:
    src, out = _tlog(tmp_path / "run.tlog"), tmp_path / "out.tlog"
    refused = _replay("--standard-tlog", str(out), "--time-scale", "0", str(src))
    assert refused.returncode == 2 and "--time-scale 0" in refused.stderr
    assert "Traceback" not in refused.stderr and not out.exists()
