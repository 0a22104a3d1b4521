"""What the GCS must not forget across a crash: vessels, missions, uplink progress, estimates.

A local SQLite database (WAL journal), written in one transaction per flush, so a GCS killed
with ``kill -9`` restarts where it was: every mission resumes at the point the vessel had
acknowledged, and nothing acknowledged is sent again.
"""

from __future__ import annotations

import json
import sqlite3
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import GcsError

# Column ``sysid`` holds the vessel id (gcs.vessel_id): the system id itself on network 0, which
# is what files written before networks existed hold.
SCHEMA = """
CREATE TABLE IF NOT EXISTS vessel (
    sysid INTEGER PRIMARY KEY,
    kind TEXT NOT NULL,
    next_path_id INTEGER NOT NULL,
    estimate TEXT
);
CREATE TABLE IF NOT EXISTS path (
    sysid INTEGER PRIMARY KEY REFERENCES vessel(sysid),
    path_id INTEGER NOT NULL,
    points BLOB NOT NULL,
    held_first INTEGER NOT NULL,
    held_end INTEGER NOT NULL,
    current_index INTEGER NOT NULL,
    payload TEXT NOT NULL
);
"""


class StoreError(GcsError, RuntimeError):
    """The state database cannot be opened or read; names the file."""


@dataclass(frozen=True)
class PathRecord:
    path_id: int
    points: np.ndarray  # (M, 3)
    held_first: int
    held_end: int
    current_index: int
    payload: dict


@dataclass(frozen=True)
class VesselRecord:
    vid: int  # vessel id
    kind: str
    next_path_id: int
    estimate: dict | None
    path: PathRecord | None


class Store:
    """The GCS's SQLite state file."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        try:
            self._db = sqlite3.connect(self.path, isolation_level=None)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")  # a killed process loses no commit
            self._db.executescript(SCHEMA)
        except sqlite3.Error as exc:
            raise StoreError(f"{self.path}: {exc}") from exc
        self.writes = 0

    def save(self, vessels: list[VesselRecord]) -> None:
        """Write these vessels (and their paths) in one transaction."""
        if not vessels:
            return
        self._db.execute("BEGIN")
        try:
            for v in vessels:
                self._db.execute(
                    "INSERT INTO vessel(sysid, kind, next_path_id, estimate) VALUES (?, ?, ?, ?) "
                    "ON CONFLICT(sysid) DO UPDATE SET kind=excluded.kind, next_path_id=excluded.next_path_id, "
                    "estimate=COALESCE(excluded.estimate, vessel.estimate)",
                    (v.vid, v.kind, v.next_path_id, json.dumps(v.estimate) if v.estimate else None))
                if v.path is not None:
                    p = v.path
                    self._db.execute(
                        "INSERT INTO path(sysid, path_id, points, held_first, held_end, current_index, payload) "
                        "VALUES (?, ?, ?, ?, ?, ?, ?) ON CONFLICT(sysid) DO UPDATE SET path_id=excluded.path_id, "
                        "points=excluded.points, held_first=excluded.held_first, held_end=excluded.held_end, "
                        "current_index=excluded.current_index, payload=excluded.payload",
                        (v.vid, p.path_id, np.ascontiguousarray(p.points, dtype="<f8").tobytes(), p.held_first,
                         p.held_end, p.current_index, json.dumps(p.payload)))
        except BaseException:
            self._db.execute("ROLLBACK")
            raise
        self._db.execute("COMMIT")
        self.writes += 1

    def load(self) -> list[VesselRecord]:
        try:
            rows = self._db.execute(
                "SELECT v.sysid, v.kind, v.next_path_id, v.estimate, p.path_id, p.points, p.held_first, "
                "p.held_end, p.current_index, p.payload FROM vessel v LEFT JOIN path p USING (sysid) "
                "ORDER BY v.sysid").fetchall()
        except sqlite3.Error as exc:
            raise StoreError(f"{self.path}: {exc}") from exc
        out = []
        for sysid, kind, next_pid, est, pid, pts, first, end, cur, payload in rows:
            path = None
            if pid is not None:
                path = PathRecord(pid, np.frombuffer(pts, dtype="<f8").reshape(-1, 3).copy(), first, end, cur,
                                  json.loads(payload))
            out.append(VesselRecord(sysid, kind, next_pid, json.loads(est) if est else None, path))
        return out

    def close(self) -> None:
        self._db.close()
