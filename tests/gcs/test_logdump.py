"""A tlog of ours read by pymavlink's own mavlogdump (``oceano logdump``), and both directions in
it."""

from __future__ import annotations

import os
import subprocess
import sys

import dialect as mav
from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder
from gcs.records.tlog import TlogWriter, read_tlog
from tests.procs import REPO


def _tlog(path) -> None:
    boat, gcs = Encoder(3, 1), Encoder(dm.GCS_SYSTEM_ID, dm.GCS_COMPONENT_ID)
    with TlogWriter(path) as w:
        w.write(1_800_000_000.0, boat.encode(dm.SampleBatch(tuple(realistic_samples(5)))))
        # What the GCS sent, as one datagram of two frames: logged as two records.
        beacon = gcs.encode(
            mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
        )
        cmd = gcs.encode(
            mav.MAVLink_command_long_message(3, 1, mav.MAV_CMD_DO_SET_MODE, 0, 1, 4, 0, 0, 0, 0, 0)
        )
        assert w.write_frames(1_800_000_000.5, beacon + cmd + b"\x00junk") == 2


def test_a_sent_datagram_is_one_record_per_frame(tmp_path) -> None:
    _tlog(tmp_path / "t.tlog")
    records = list(read_tlog(tmp_path / "t.tlog", strict=True))
    assert len(records) == 3 and [t for t, _ in records] == [
        1_800_000_000.0,
        1_800_000_000.5,
        1_800_000_000.5,
    ]


def test_mavlogdump_prints_our_messages_by_the_logdump_command(tmp_path) -> None:
    _tlog(tmp_path / "t.tlog")
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = subprocess.run(
        [sys.executable, "-m", "gcs.cli", "logdump", str(tmp_path / "t.tlog")],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
    )
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert [line.split()[2] for line in lines] == [
        "OCEANO_SAMPLE_BATCH",
        "HEARTBEAT",
        "COMMAND_LONG",
    ]
    assert "count : 5" in lines[0] and "UNKNOWN" not in out.stdout
    only = subprocess.run(
        [
            sys.executable,
            "-m",
            "gcs.cli",
            "logdump",
            str(tmp_path / "t.tlog"),
            "--types",
            "OCEANO_SAMPLE_BATCH",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
    )
    assert len(only.stdout.splitlines()) == 1 and "OCEANO_SAMPLE_BATCH" in only.stdout
