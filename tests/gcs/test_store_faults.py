"""Faults in our own outputs: a state DB that is empty, foreign or corrupt; a tlog that cannot be
written."""

from __future__ import annotations

import errno
import json
import logging
import os
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from gcs.core.records import PathRecord, VesselRecord
from gcs.errors import GcsError, StoreError, TlogOpenError
from gcs.records.store import APPLICATION_ID, SCHEMA_VERSION, Store
from gcs.records.tlog import TlogWriter, read_tlog

FRAME = bytes([0xFE, 0, 1, 1, 1, 0, 0x12, 0x34])  # a MAVLink 1 frame with an empty payload


def _path(n: int = 100, pid: int = 1, held_end: int = 40, cur: int = 10) -> PathRecord:
    pts = np.column_stack((np.arange(n, dtype=float), np.zeros(n), np.full(n, 2.0)))
    return PathRecord(pid, pts, 0, held_end, cur, {"path_id": pid, "points": n})


def _vessel(vid: int = 1, next_pid: int = 2, path: PathRecord | None = None) -> VesselRecord:
    return VesselRecord(
        vid, "oceano", next_pid, {"x_m": 1.0}, path if path is not None else _path()
    )


def _saved(db: Path, *vessels: VesselRecord) -> Path:
    s = Store(db)
    s.save(list(vessels) or [_vessel()])
    s.close()
    return db


def _sql(db: Path, *statements: str) -> None:
    c = sqlite3.connect(db)
    for st in statements:
        c.execute(st)
    c.commit()
    c.close()


# ----------------------------------------------------------------- foreign files
def test_a_missing_file_is_a_first_run(tmp_path: Path) -> None:
    s = Store(tmp_path / "gcs.db")
    assert s.load() == [] and s.next_path_id_floor() == 1
    c = sqlite3.connect(tmp_path / "gcs.db")
    assert c.execute("PRAGMA application_id").fetchone()[0] == APPLICATION_ID
    assert c.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION


def test_an_empty_file_is_an_error_unless_fresh(tmp_path: Path) -> None:
    db = tmp_path / "gcs.db"
    db.write_bytes(b"")
    with pytest.raises(StoreError, match=r"gcs\.db: is empty \(0 bytes\)"):
        Store(db)
    s = Store(db, fresh=True, wall=lambda: 1_700_000_000.0)
    assert s.load() == [] and s.set_aside is not None and s.set_aside.read_bytes() == b""
    # State was lost: what the boats hold is unknown, so path ids do not start at the 1 every fresh
    # start gives.
    assert s.next_path_id_floor() == 1 + 1_700_000_000 % 65535 != 1


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda p: p.write_text("not a database\n"), "is not an SQLite database"),
        (
            lambda p: _sql(p, "CREATE TABLE users(name TEXT)", "INSERT INTO users VALUES ('ann')"),
            r"SQLite database that is not an oceano state DB "
            r"\(application_id 0x0, tables \['users'\]\)",
        ),
        (lambda p: _sql(p, "PRAGMA user_version=0"), "SQLite database with no tables"),
        (
            lambda p: _sql(
                p,
                f"PRAGMA application_id={APPLICATION_ID}",
                f"PRAGMA user_version={SCHEMA_VERSION + 1}",
                "CREATE TABLE meta(key, value)",
            ),
            f"schema version {SCHEMA_VERSION + 1} is newer",
        ),
    ],
)
def test_a_foreign_file_is_named_and_kept(tmp_path: Path, make, message: str) -> None:
    db = tmp_path / "gcs.db"
    make(db)
    if not db.exists():  # an SQLite file with nothing in it still has its header once written
        _sql(db, "CREATE TABLE t(a)", "DROP TABLE t")
    before = db.read_bytes()
    with pytest.raises(StoreError, match=message) as info:
        Store(db)
    assert str(db) in str(info.value) and isinstance(info.value, GcsError)
    assert db.read_bytes() == before  # an error never touches the file
    s = Store(db, fresh=True)
    assert s.load() == [] and s.set_aside.read_bytes() == before  # moved aside, not destroyed
    s.close()
    assert Store(db).load() == []  # the new file is ours


def test_a_directory_is_an_error_even_when_fresh(tmp_path: Path) -> None:
    with pytest.raises(StoreError, match="is a directory"):
        Store(tmp_path, fresh=True)


def test_a_file_of_schema_1_is_adopted(tmp_path: Path) -> None:
    db = tmp_path / "gcs.db"
    _sql(
        db,
        "CREATE TABLE vessel (sysid INTEGER PRIMARY KEY, kind TEXT NOT NULL, "
        "next_path_id INTEGER NOT NULL, estimate TEXT)",
        "CREATE TABLE path (sysid INTEGER PRIMARY KEY REFERENCES vessel(sysid), "
        "path_id INTEGER NOT NULL, points BLOB NOT NULL, held_first INTEGER NOT NULL, "
        "held_end INTEGER NOT NULL, current_index INTEGER NOT NULL, payload TEXT NOT NULL)",
        "INSERT INTO vessel VALUES (3, 'oceano', 7, NULL)",
    )
    s = Store(db)
    assert [(r.vid, r.next_path_id) for r in s.load()] == [(3, 7)] and s.next_path_id_floor() == 7
    s.close()
    assert sqlite3.connect(db).execute("PRAGMA application_id").fetchone()[0] == APPLICATION_ID


# ------------------------------------------------------------------ corrupt rows
@pytest.mark.parametrize(
    "statement, where, what",
    [
        (
            "UPDATE vessel SET estimate = '{\"x_m\": '",
            "table vessel, row 1 (vessel 1)",
            "estimate: not JSON",
        ),
        (
            "UPDATE vessel SET estimate = '[1, 2]'",
            "table vessel, row 1 (vessel 1)",
            "expected a JSON object",
        ),
        (
            "UPDATE path SET payload = 'nan nan'",
            "table path, row 1 (vessel 1)",
            "payload: not JSON",
        ),
        (
            "UPDATE path SET sysid = 99999999; UPDATE vessel SET sysid = 99999999",
            "table vessel, row 99999999",
            "vessel id 99999999",
        ),
        (
            "UPDATE path SET sysid = -5; UPDATE vessel SET sysid = -5",
            "table vessel, row -5",
            "vessel id -5",
        ),
        (
            "UPDATE path SET current_index = 280",
            "table path, row 1 (vessel 1)",
            r"current_index = 280: .* 0\.\.99",
        ),
        (
            "UPDATE path SET held_end = 101",
            "table path, row 1 (vessel 1)",
            r"held_end = 101: .* 0\.\.100",
        ),
        (
            "UPDATE path SET held_first = 50",
            "table path, row 1 (vessel 1)",
            r"held_end = 40: .* 50\.\.100",
        ),
        ("UPDATE path SET path_id = 0", "table path, row 1 (vessel 1)", "path_id = 0"),
        ("UPDATE path SET points = x'00'", "table path, row 1 (vessel 1)", "points: expected"),
        (
            "UPDATE vessel SET next_path_id = 'two'",
            "table vessel, row 1 (vessel 1)",
            "next_path_id = 'two'",
        ),
        ("DELETE FROM vessel", "table path, row 1 (vessel 1)", "no row of this vessel"),
        (
            "UPDATE meta SET value = 0 WHERE key = 'path_id_mark'",
            "table meta, key path_id_mark",
            "0",
        ),
    ],
)
def test_a_corrupt_row_fails_start_up_naming_table_and_row(
    tmp_path: Path, statement: str, where: str, what: str
) -> None:
    db = _saved(tmp_path / "gcs.db")
    _sql(db, *statement.split("; "))
    with pytest.raises(StoreError, match=what) as info:
        Store(db)
    assert where in str(info.value) and str(db) in str(info.value)
    s = Store(db, fresh=True)  # the way out, and the old file is still there to look at
    assert s.load() == [] and s.set_aside is not None and s.set_aside.exists()


@pytest.mark.parametrize(
    "statement, what",
    [
        (
            "UPDATE progress SET current_index = 280",
            r"table progress, row 1 \(vessel 1\): current_index = 280",
        ),
        (
            "UPDATE progress SET path_id = 7",
            r"table progress, row 1 \(vessel 1\): path_id = 7 but table path holds "
            r"path 1",
        ),
        (
            "DELETE FROM path",
            r"table progress, row 1 \(vessel 1\): no row of this vessel in table path",
        ),
    ],
)
def test_a_corrupt_progress_row_fails_start_up(tmp_path: Path, statement: str, what: str) -> None:
    db = _saved(tmp_path / "gcs.db", _vessel())
    s = Store(db)
    s.save([_vessel(path=_path(held_end=60, cur=30))])  # progress only: a row of table progress
    s.close()
    assert [(r.path.held_end, r.path.current_index) for r in Store(db).load()] == [(60, 30)]
    _sql(db, statement)
    with pytest.raises(StoreError, match=what):
        Store(db)


def test_non_finite_points_are_refused(tmp_path: Path) -> None:
    db = _saved(tmp_path / "gcs.db")
    pts = _path().points.copy()
    pts[5, 1] = np.nan
    _sql(db, f"UPDATE path SET points = x'{pts.astype('<f8').tobytes().hex()}'")
    with pytest.raises(StoreError, match=r"table path, row 1 .*1 of 100 are not finite"):
        Store(db)


def test_a_record_that_would_not_load_is_not_written(tmp_path: Path, caplog) -> None:
    db = _saved(tmp_path / "gcs.db")
    s = Store(db)
    with caplog.at_level(logging.ERROR, "oceano.gcs.store"):
        for _ in range(3):  # as _persist does every second
            s.save([_vessel(path=_path(cur=280)), _vessel(2)])
    assert s.rejected == 3 and "current_index = 280" in s.stats()["last_error"]
    assert caplog.text.count("vessel 1 not saved") == 1 and "current_index = 280" in caplog.text
    s.close()
    again = Store(db)
    assert {r.vid: r.path.current_index for r in again.load()} == {
        1: 10,
        2: 10,
    }  # the last good one


# -------------------------------------------------------------------- path ids
def test_path_ids_are_not_reused_after_a_restart_or_a_delete(tmp_path: Path) -> None:
    db = tmp_path / "gcs.db"
    s = Store(db)
    s.save([_vessel(1, next_pid=9, path=_path(pid=8)), _vessel(2, next_pid=3, path=_path(pid=2))])
    assert s.delete([1]) == 1
    s.close()
    again = Store(db)
    assert [r.vid for r in again.load()] == [2]
    # Vessel 1 is forgotten, but its boat may still hold path 8: a returning vessel starts at 9 or
    # more.
    assert again.next_path_id_floor() == 9
    again.delete([2, 5])
    again.close()
    assert Store(db).next_path_id_floor() == 9


def test_the_mark_covers_a_path_id_beyond_the_counter(tmp_path: Path) -> None:
    s = Store(tmp_path / "gcs.db")
    s.save([_vessel(1, next_pid=2, path=_path(pid=40))])
    assert s.next_path_id_floor() == 41


# --------------------------------------------------------------- what is written
def test_points_are_written_once_per_path_then_progress_only(tmp_path: Path) -> None:
    db = tmp_path / "gcs.db"
    s = Store(db)
    big = _path(100_000)
    for k in range(60):
        s.save([_vessel(path=PathRecord(1, big.points, 0, 40 + k, 10 + k, big.payload))])
    assert (s.path_writes, s.progress_writes) == (1, 59)
    size = sum(f.stat().st_size for f in tmp_path.iterdir())
    assert size < 2 * big.points.nbytes  # one copy of the points (2.4 MB), not sixty
    s.save([_vessel(next_pid=3, path=_path(50, pid=2))])  # a new path: written whole
    assert s.path_writes == 2
    s.close()
    (r,) = Store(db).load()
    assert (r.path.path_id, len(r.path.points), r.next_path_id) == (2, 50, 3)


def test_a_failed_save_is_an_error_and_the_store_still_works(tmp_path: Path) -> None:
    s = Store(tmp_path / "gcs.db")
    s.save([_vessel()])
    s._db.execute("PRAGMA max_page_count=1")  # a full disk, for SQLite: SQLITE_FULL
    with pytest.raises(StoreError, match="cannot write: database or disk is full"):
        s.save([_vessel(2, path=_path(10_000))])
    assert s.save_errors == 1 and s.writes == 1
    s._db.execute("PRAGMA max_page_count=1073741823")
    s.save([_vessel(2, path=_path(10_000))])  # not taken for written by the failed attempt
    s.close()
    assert [len(r.path.points) for r in Store(tmp_path / "gcs.db").load()] == [100, 10_000]


# ------------------------------------------------------------------------ tlog
class _Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_tlog_on_a_full_device_counts_and_retries_with_backoff(caplog) -> None:
    clock = _Clock()
    w = TlogWriter("/dev/full", clock=clock)
    with caplog.at_level(logging.ERROR, "oceano.gcs.tlog"):
        results = [w.write(0.0, FRAME) for _ in range(10)]
    assert results == [False] * 10 and w.frames_dropped == 10
    assert w.errors == {"ENOSPC": 1} and w.reopens == 0  # the others waited for the retry
    assert caplog.text.count("No space left on device") == 1
    delays = []
    for _ in range(5):
        start = clock.t
        while w.errors["ENOSPC"] == len(delays) + 1:
            clock.t += 0.25
            w.write(clock.t, FRAME)
        delays.append(clock.t - start)
    assert delays == [1.0, 2.0, 4.0, 5.0, 5.0] and w.reopens == 5
    assert caplog.text.count("No space left on device") == 1  # once per kind, not per failure
    assert w.stats()["writing"] is False and w.stats()["errors"] == {"ENOSPC": 6}


def test_tlog_a_torn_record_is_truncated_and_writing_resumes(
    tmp_path: Path, monkeypatch, caplog
) -> None:
    clock = _Clock()
    path = tmp_path / "gcs.tlog"
    w = TlogWriter(path, clock=clock)
    assert w.write(1.0, FRAME)
    real = os.write
    fail = {"on": True}

    def flaky(fd: int, data: bytes) -> int:
        if fd == w._fd and fail["on"]:
            if len(data) > 5:
                return real(fd, data[:5])  # part of the record reached the disk, then it was full
            raise OSError(errno.EIO, os.strerror(errno.EIO))
        return real(fd, data)

    monkeypatch.setattr(os, "write", flaky)
    assert not w.write(2.0, FRAME) and w.errors == {"EIO": 1}
    assert len(list(read_tlog(path, strict=True))) == 1  # no half record left behind
    fail["on"] = False
    assert not w.write(2.5, FRAME)  # still backing off
    clock.t = 1.0
    with caplog.at_level(logging.WARNING, "oceano.gcs.tlog"):
        assert w.write(3.0, FRAME)
    assert "writing again; 2 frames were processed but not logged" in caplog.text
    w.close()
    assert [t for t, _ in read_tlog(path, strict=True)] == [1.0, 3.0]


def test_tlog_that_is_a_directory_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(
        TlogOpenError, match=f"tlog {tmp_path}: cannot open for appending: Is a directory"
    ) as info:
        TlogWriter(tmp_path)
    assert isinstance(info.value, GcsError) and isinstance(info.value, OSError)


def test_tlog_replaced_by_a_directory_while_running_is_retried(tmp_path: Path) -> None:
    clock = _Clock()
    path = tmp_path / "gcs.tlog"
    w = TlogWriter(path, clock=clock)
    w._close_fd()  # as after a failed write
    path.unlink()
    path.mkdir()
    assert not w.write(0.0, FRAME) and w.errors == {"EISDIR": 1}
    path.rmdir()
    clock.t = 1.0
    assert w.write(1.0, FRAME) and w.records == 1
    assert json.loads(json.dumps(w.stats()))["frames_dropped"] == 1
