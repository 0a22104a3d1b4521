"""Disk that is planned: the state DB's WAL stays bounded, a repeated condition is one log line a
minute."""

from __future__ import annotations

import logging
import os
from pathlib import Path

import numpy as np

from gcs.core.records import PathRecord, VesselRecord
from gcs.records.lograte import RateLimitedLog
from gcs.records.store import WAL_MAX_BYTES, Store
from gcs.records.tlog import TlogWriter

FRAME = bytes([0xFE, 0, 1, 1, 1, 0, 0x12, 0x34])  # a MAVLink 1 frame with an empty payload
POINTS = 5000  # 120 kB of points: each write of a new path is one 120 kB transaction


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _vessel(vid: int, pid: int) -> VesselRecord:
    pts = np.column_stack(
        (np.arange(POINTS, dtype=float), np.full(POINTS, float(pid)), np.zeros(POINTS))
    )
    return VesselRecord(
        vid,
        "oceano",
        pid + 1,
        {"x_m": float(pid)},
        PathRecord(pid, pts, 0, 40, 10, {"path_id": pid, "points": POINTS}),
    )


def test_the_state_dbs_wal_stays_under_a_bound_over_many_writes(tmp_path: Path) -> None:
    db = tmp_path / "gcs.db"
    store = Store(db)
    wal = []
    for pid in range(1, 81):  # 80 new paths for 3 vessels: 9.6 MB written over the run
        store.save([_vessel(1 + pid % 3, pid)])
        wal.append(os.stat(f"{db}-wal").st_size if os.path.exists(f"{db}-wal") else 0)
    # Past 1 MiB the WAL is folded into the file and truncated: at most the bound plus one
    # transaction (a path replaced writes its new pages and the freed ones: twice its points),
    # where SQLite alone lets it reach 1000 pages, 4 MiB, before a checkpoint.
    transaction = 2 * 8 * 3 * POINTS + 64 * 1024
    assert max(wal) <= WAL_MAX_BYTES + transaction, f"WAL reached {max(wal)} bytes"
    peak = store.stats()["wal_bytes_max"]  # seen after each write, before its checkpoint
    assert max(wal) <= peak <= WAL_MAX_BYTES + transaction, f"WAL reached {peak} bytes"
    assert store.stats()["checkpoints"] >= 5 and store.stats()["checkpoint_errors"] == 0
    # The file holds one path a vessel, not the history: its pages are reused.
    assert db.stat().st_size < 8 * transaction
    assert store.delete([1, 2]) == 2
    store.close()
    assert [r.vid for r in Store(db).load()] == [3]


def test_a_repeated_warning_is_said_once_per_window_with_its_count(caplog) -> None:
    clock = _Clock()
    said = RateLimitedLog(logging.getLogger("oceano.test.lograte"), window_s=60.0, clock=clock)
    with caplog.at_level(logging.WARNING, "oceano.test.lograte"):
        for k in range(150):  # once a second for 150 s
            clock.t = float(k)
            said.warning("ENOSPC", "state DB %s: disk full", "gcs.db")
            if k == 30:
                said.warning(
                    "EIO", "state DB %s: I/O error", "gcs.db"
                )  # another kind: said at once
    assert [r.getMessage() for r in caplog.records] == [
        "state DB gcs.db: disk full",
        "state DB gcs.db: I/O error",
        "state DB gcs.db: disk full (59 more like this in the last 60 s)",
        "state DB gcs.db: disk full (59 more like this in the last 60 s)",
    ]
    assert said.counts() == {"ENOSPC": 150, "EIO": 1}


def test_a_tlog_on_a_full_device_says_so_once_a_minute_with_the_count(caplog) -> None:
    clock = _Clock()
    w = TlogWriter("/dev/full", clock=clock)
    with caplog.at_level(logging.ERROR, "oceano.gcs.tlog"):
        while clock.t < 130.0:  # a frame every 0.25 s for 130 s; a retry every 5 s at most
            w.write(clock.t, FRAME)
            clock.t += 0.25
    lines = [r.getMessage() for r in caplog.records if "No space left on device" in r.getMessage()]
    retries = w.errors["ENOSPC"]
    assert len(lines) == 3 and retries >= 25  # at 0 s, then once a minute: not once a retry
    held = [int(line.rsplit("(", 1)[1].split()[0]) for line in lines[1:]]
    # Each later line counts the failures held back since the one before (a retry every 5 s).
    assert all(10 <= h <= 14 for h in held) and len(lines) + sum(held) <= retries, (held, retries)
    w.close()


def test_a_reader_holding_the_wal_delays_the_checkpoint_without_blocking_writes(
    tmp_path: Path,
) -> None:
    import sqlite3

    db = tmp_path / "gcs.db"
    store = Store(db, wal_max_bytes=200_000)
    store.save([_vessel(1, 1)])
    reader = sqlite3.connect(db, isolation_level=None)
    reader.execute("BEGIN")
    assert reader.execute("SELECT count(*) FROM vessel").fetchone() == (1,)  # holds its snapshot
    for pid in range(2, 6):
        store.save([_vessel(1, pid)])  # past the bound: the checkpoint is busy, the write is not
    held = store.stats()["checkpoint_errors"]
    assert held >= 3 and store.stats()["save_errors"] == 0
    reader.execute("COMMIT")
    reader.close()
    store.save([_vessel(1, 6)])
    assert store.stats()["checkpoint_errors"] == held and store.stats()["checkpoints"] >= 1
    assert os.stat(f"{db}-wal").st_size == 0  # folded and truncated once the reader let go
    assert store._db.execute("PRAGMA busy_timeout").fetchone() == (5000,)
    store.close()
