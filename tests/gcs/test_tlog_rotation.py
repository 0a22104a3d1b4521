"""A tlog rotated by size or by time: named files, an index, and one log read across them."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import dialect as mav
from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder
from gcs.config import ConfigError, TlogConfig, config_from_dict
from gcs.records.tlog import TlogError, TlogWriter, index_path, read_tlog, read_tlogs, tlog_files
from tests.procs import REPO

T0 = 1_800_000_000.0  # 2027-01-15T08:00:00Z
NAME = re.compile(r"^run-\d{8}T\d{6}Z(-\d+)?\.tlog$")


def _frames(n: int) -> list[bytes]:
    enc = Encoder(3, 1)
    samples = realistic_samples(n)
    return [enc.encode(dm.SampleBatch((s,))) for s in samples]


def _index(base: Path) -> list[dict]:
    return [json.loads(line) for line in index_path(base).read_text().splitlines()]


def test_rotation_by_size_makes_named_files_each_under_the_limit_and_an_index(
    tmp_path: Path,
) -> None:
    base, frames = tmp_path / "run.tlog", _frames(40)
    limit = 4 * (8 + len(frames[0]))  # four records a file
    with TlogWriter(base, rotate_bytes=limit, wall=lambda: T0) as w:
        for k, f in enumerate(frames):
            assert w.write(T0 + 0.1 * k, f)
    assert not base.exists()  # the base name is the index's, not a file's
    files = tlog_files(base)
    assert len(files) == 10 == w.files and all(NAME.match(f.name) for f in files)
    assert all(f.stat().st_size <= limit for f in files)
    assert files[0].name == "run-20270115T080000Z.tlog"
    entries = _index(base)
    closed = [e for e in entries if e["closed"]]
    assert [e["file"] for e in closed] == [f.name for f in files]
    assert [e["frames"] for e in closed] == [4] * 10 and sum(e["bytes"] for e in closed) == w.bytes
    assert closed[1]["first_s"] == pytest.approx(T0 + 0.4) and closed[1]["last_s"] == pytest.approx(
        T0 + 0.7
    )
    # The same records in the same order, from the index, the base name or the folder.
    for given in (base, index_path(base), tmp_path):
        assert [f for _, f in read_tlogs(given, strict=True)] == frames


def test_rotation_by_time_names_each_file_by_its_first_record(tmp_path: Path) -> None:
    base, frames = tmp_path / "run.tlog", _frames(25)
    with TlogWriter(base, rotate_s=10.0, wall=lambda: T0) as w:
        for k, f in enumerate(frames):
            w.write(T0 + k, f)  # one record a second
    names = [f.name for f in tlog_files(base)]
    assert names == [
        "run-20270115T080000Z.tlog",
        "run-20270115T080010Z.tlog",
        "run-20270115T080020Z.tlog",
    ]
    assert [len(list(read_tlog(tmp_path / n))) for n in names] == [10, 10, 5]
    assert [t for t, _ in read_tlogs(base)] == [T0 + k for k in range(25)]


def test_a_restart_in_the_same_second_takes_the_next_name_and_keeps_the_order(
    tmp_path: Path,
) -> None:
    base, frames = tmp_path / "run.tlog", _frames(6)
    for run in range(3):  # three runs started within one second of each other
        with TlogWriter(base, rotate_s=3600, wall=lambda: T0) as w:
            for f in frames[2 * run : 2 * run + 2]:
                w.write(T0 + run, f)
    assert [f.name for f in tlog_files(base)] == [
        "run-20270115T080000Z.tlog",
        "run-20270115T080000Z-1.tlog",
        "run-20270115T080000Z-2.tlog",
    ]
    assert [f for _, f in read_tlogs(base)] == frames
    index_path(base).unlink()  # without the index: by name, ordered by the first record's time
    assert [f for _, f in read_tlogs(base)] == frames


def test_a_run_killed_mid_record_is_read_up_to_it_and_the_next_file_follows(tmp_path: Path) -> None:
    base, frames = tmp_path / "run.tlog", _frames(6)
    w = TlogWriter(base, rotate_s=3600, wall=lambda: T0)
    for f in frames[:3]:
        w.write(T0, f)
    with open(
        w.path, "ab"
    ) as torn:  # killed mid-write: a stamp and half a frame, no index close line
        torn.write(b"\x00" * 8 + frames[3][:5])
    w._close_fd()  # as a killed process: the descriptor goes, no close line is written
    with TlogWriter(base, rotate_s=3600, wall=lambda: T0 + 1) as restarted:
        for f in frames[4:]:
            restarted.write(T0 + 1, f)
    assert [f for _, f in read_tlogs(base)] == frames[:3] + frames[4:]
    with pytest.raises(TlogError, match="cut short"):
        list(read_tlogs(base, strict=True))


def test_without_rotation_the_path_is_the_one_file_and_there_is_no_index(tmp_path: Path) -> None:
    base, frames = tmp_path / "run.tlog", _frames(5)
    with TlogWriter(base) as w:
        for f in frames:
            w.write(T0, f)
    assert tlog_files(base) == [base] and not index_path(base).exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.tlog"]
    assert "files" not in w.stats()


def test_an_index_that_lists_a_missing_file_or_garbage_is_an_error_naming_it(
    tmp_path: Path,
) -> None:
    base = tmp_path / "run.tlog"
    with TlogWriter(base, rotate_bytes=100, wall=lambda: T0) as w:
        for f in _frames(4):
            w.write(T0, f)
    first = tlog_files(base)[0]
    first.unlink()
    with pytest.raises(TlogError, match=f"lists {first.name}, which is missing"):
        tlog_files(base)
    assert len(tlog_files(tmp_path)) == w.files - 1  # the folder: the files that are left
    for line in ('{"file": "../../etc/passwd"}', '{"file": ".."}', '["run.tlog"]', "garbage"):
        index_path(base).write_text(line + "\n")  # an index is read as untrusted input
        with pytest.raises(TlogError, match="line 1: not an index entry"):
            tlog_files(base)
    with pytest.raises(TlogError, match="no such tlog"):
        tlog_files(tmp_path / "other.tlog")


def test_tlog_table_in_the_config_and_the_flag_keeps_its_rotation(tmp_path: Path) -> None:
    cfg = config_from_dict(
        {"tlog": {"path": "logs/run.tlog", "rotate_mb": 50, "rotate_s": 3600}},
        "t.toml",
        base=tmp_path,
    )
    assert cfg.tlog_config == TlogConfig(
        path=str(tmp_path / "logs/run.tlog"), rotate_mb=50, rotate_s=3600
    )
    assert cfg.tlog_config.rotate_bytes == 50_000_000
    assert config_from_dict({"tlog": "run.tlog"}).tlog_config == TlogConfig(path="run.tlog")
    with pytest.raises(ConfigError, match=r"tlog\.rotate_mb = -1"):
        config_from_dict({"tlog": {"path": "run.tlog", "rotate_mb": -1}}, "t.toml")
    with pytest.raises(ConfigError, match="unknown key 'rotate'"):
        config_from_dict({"tlog": {"path": "run.tlog", "rotate": 1}}, "t.toml")
    import argparse

    from gcs.cli import gcs as gcs_cli

    parser = argparse.ArgumentParser()
    gcs_cli.add_arguments(parser)
    toml = tmp_path / "gcs.toml"
    toml.write_text('[tlog]\npath = "a.tlog"\nrotate_s = 60\n')
    built = gcs_cli.build_config(
        parser.parse_args(["--config", str(toml), "--tlog", str(tmp_path / "b.tlog")])
    )
    assert built.tlog_config == TlogConfig(path=str(tmp_path / "b.tlog"), rotate_s=60)


def test_logdump_reads_a_rotated_log_across_its_files_in_order(tmp_path: Path) -> None:
    base, frames = tmp_path / "run.tlog", _frames(9)
    boat, gcs = Encoder(3, 1), Encoder(dm.GCS_SYSTEM_ID, dm.GCS_COMPONENT_ID)
    beat = gcs.encode(
        mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    )
    with TlogWriter(base, rotate_bytes=3 * (8 + len(frames[0])), wall=lambda: T0) as w:
        for k, f in enumerate(frames):
            w.write(T0 + k, f)
            if k % 4 == 3:  # what the GCS sent, in between
                w.write_frames(T0 + k, beat)
        w.write(T0 + 9, boat.encode(dm.SampleBatch(tuple(realistic_samples(5)))))
    assert w.files >= 4
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = subprocess.run(
        [sys.executable, "-m", "gcs.cli", "logdump", str(index_path(base))],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert out.returncode == 0, out.stderr
    types = [line.split()[2] for line in out.stdout.splitlines()]
    assert (
        types
        == ["OCEANO_SAMPLE_BATCH"] * 4
        + ["HEARTBEAT"]
        + ["OCEANO_SAMPLE_BATCH"] * 4
        + ["HEARTBEAT"]
        + ["OCEANO_SAMPLE_BATCH"] * 2
    )
    assert "count : 5" in out.stdout.splitlines()[-1]


@pytest.mark.parametrize("chunk", [7, 64, 1 << 20])
def test_a_tlog_is_read_in_chunks_with_records_across_their_edges(
    tmp_path: Path, monkeypatch, chunk: int
) -> None:
    import gcs.records.tlog

    path, frames = tmp_path / "t.tlog", _frames(30)
    with TlogWriter(path) as w:
        for k, f in enumerate(frames):
            w.write(T0 + k, f)
    with open(path, "ab") as torn:
        torn.write(b"\x00" * 8 + frames[0][:3])
    monkeypatch.setattr(gcs.records.tlog, "READ_CHUNK", chunk)
    assert list(read_tlog(path)) == [(T0 + k, f) for k, f in enumerate(frames)]
    with pytest.raises(TlogError, match=f"record at byte {w.bytes} is cut short"):
        list(read_tlog(path, strict=True))


def test_a_rotated_tlog_on_a_full_disk_retries_into_the_same_file(
    tmp_path: Path, monkeypatch
) -> None:
    import errno
    import os

    clock, base, frames = [0.0], tmp_path / "run.tlog", _frames(40)
    w = TlogWriter(
        base, rotate_bytes=10 * (8 + len(frames[0])), wall=lambda: T0, clock=lambda: clock[0]
    )
    real, full = os.write, {"on": False}

    def write(fd: int, data: bytes) -> int:
        if full["on"] and fd == w._fd:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd, data)

    monkeypatch.setattr(os, "write", write)
    for k, f in enumerate(frames):
        full["on"] = 5 <= k < 30  # the disk is full for 25 frames, retried as the clock runs
        clock[0] = float(k)
        w.write(T0 + k, f)
    w.close()
    lost = w.frames_dropped  # the 25 of the outage and those of its last backoff (<= 5 s)
    assert w.errors["ENOSPC"] >= 5 and 25 <= lost <= 30 and w.records == 40 - lost
    assert w.files == 2  # the outage made no files: its retries went to the same one
    assert [f for _, f in read_tlogs(base, strict=True)] == frames[:5] + frames[5 + lost :]
