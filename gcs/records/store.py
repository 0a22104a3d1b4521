"""What the GCS must not forget across a crash: vessels, missions, uplink progress, estimates.

A local SQLite database (WAL journal), written in one transaction per flush, so a GCS killed
with ``kill -9`` restarts where it was: every mission resumes at the point the vessel had
acknowledged, and nothing acknowledged is sent again.

The file is read as untrusted input, since the service resumes driving boats from it. It is
checked when the :class:`Store` is opened, before anything runs:

- the file must be ours: an SQLite database with our ``application_id`` and a schema version
  this code reads (``user_version``, and the same in table ``meta``). A file written before the
  header existed (exactly our two tables) is adopted and given the header;
- every row must be valid: vessel ids (:func:`gcs.vessel_id.check`), path ids (1..65535), the
  points (finite, shape (M, 3)), the indices within the path (``0 <= held_first <= held_end <= M``,
  ``0 <= current_index < M``), JSON objects where JSON is stored. A row that is not is an error
  naming the table, the row id and the vessel: a skipped row would be a mission silently
  forgotten.

A file that is empty (0 bytes), not SQLite, SQLite without our schema, or holds an invalid row
is a :class:`~gcs.errors.StoreError`, unless ``fresh=True`` (``--fresh-state``): then the file (and
its ``-wal``/``-shm``) is moved aside to ``<name>.unusable-<UTC time>`` (nothing is destroyed,
not even a 0-byte file: its WAL may hold pages) and a new database is started. A missing file
is a first run and simply created.

Path ids are never reused across restarts: ``meta.path_id_mark`` is at least every
``next_path_id`` ever saved, kept when a vessel is deleted (:meth:`Store.delete`), so a vessel the
GCS no longer remembers (forgotten, or on a fresh database) is not given an id its boat may
still hold (:meth:`Store.next_path_id_floor`). When the previous state was lost (a file set aside
or empty), the mark starts from the wall clock instead of 1, the id every fresh start would give.

Writes are what changed: a path's points and payload once per path id (table ``path``), then its
progress (``held_first``, ``held_end``, ``current_index``: table ``progress``, a row of its own
since SQLite rewrites a whole row, megabytes of points, to change one column) and the estimate
as small updates. A record that
would not pass the load check is not written (counted in ``rejected``): the file always loads.

Each network's link plan and what each of its boats acknowledged (table ``channel``, one JSON
record per network, :class:`gcs.core.records.ChannelRecord`) let a restarted GCS run the plan its
boats still keep to (:mod:`gcs.core.durability`); its rows are checked like the others (a plan
whose slots do not fit its cycle, an id out of range, is an error naming the row).

The disk it takes is bounded: a vessel's rows are replaced, not appended (one path and one
progress row per vessel), a vessel silent for ``[admission] retention_s`` is deleted
(:meth:`Store.delete`), and the WAL is checkpointed with ``TRUNCATE`` whenever a write leaves it
past ``wal_max_bytes`` (1 MiB), so it stays near that size plus one transaction instead of
SQLite's own 1000 pages (4 MiB) plus ``journal_size_limit``. The checkpoint never waits: a
reader holding an older snapshot makes it busy (counted), and the next write tries again.

What the file holds and what a valid row is (the header, the tables of each schema version, the
row checks and codecs) is :mod:`gcs.records.store_schema`, which does no I/O; this module is the
connection: opening, adopting or setting aside a file, the transactions, the checkpoints.
"""

from __future__ import annotations

import json
import logging
import os
import sqlite3
import time
from collections.abc import Callable, Iterable
from pathlib import Path

from dialect.wrap import next_id

from ..core.records import ChannelRecord, PathRecord, VesselRecord
from ..errors import StoreError
from .lograte import RateLimitedLog
from .store_schema import (
    APPLICATION_ID,
    CHANNEL_TABLE,
    MAX_CHANNEL_DOC,
    MAX_PATH_ID,
    MAX_SURVEY_DOC,
    SCHEMA,
    SCHEMA_VERSION,
    SURVEY_TABLE,
    TABLES,
    TABLES_1,
    InvalidRow,
    channel_doc,
    channel_row,
    check_path_row,
    check_record,
    check_vessel_row,
    int_field,
    json_object,
    points_blob,
    points_from_blob,
    survey_row,
)

__all__ = ["APPLICATION_ID", "SCHEMA_VERSION", "Store", "StoreError"]

log = logging.getLogger("oceano.gcs.store")

WAL_MAX_BYTES = 1 << 20  # checkpoint (TRUNCATE) once the WAL is past this after a write
BUSY_TIMEOUT_MS = 5000  # sqlite3.connect's default, restored after a checkpoint
CLOSE_BUSY_MS = 500  # how long close waits for a reader before it leaves the file in WAL mode
_SQLITE_MAGIC = b"SQLite format 3\x00"


class Store:
    """The GCS's SQLite state file, checked when opened (see the module docstring).

    Parameters
    ----------
    path : path-like
        The database file.
    fresh : bool
        Start a new database when the file is empty, not ours or holds an invalid row (the
        file is moved aside), instead of raising :class:`StoreError`.
    wall : callable
        Unix seconds: names a file set aside, seeds the path id mark after lost state.
    wal_max_bytes : int
        Checkpoint the WAL into the file (and truncate it) once a write leaves it past this.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        fresh: bool = False,
        wall: Callable[[], float] = time.time,
        wal_max_bytes: int = WAL_MAX_BYTES,
    ) -> None:
        self.path = Path(path)
        self._wall = wall
        self.wal_max_bytes = wal_max_bytes
        self.checkpoints = 0  # WAL checkpoints run (TRUNCATE)
        self.checkpoint_errors = 0
        self.wal_bytes_max = 0  # the largest WAL seen after a write (bytes)
        self._said = RateLimitedLog(log)  # a checkpoint failing after every write: once a minute
        self.set_aside: Path | None = None  # where an unusable file was moved (fresh=True)
        self.writes = 0  # transactions
        self.path_writes = 0  # path rows written whole (points, payload)
        self.progress_writes = 0  # progress rows written (the points left alone)
        self.rejected = 0  # records not written: they would not load
        self.save_errors = 0
        self.last_error: str | None = None
        self._saved_path: dict[
            int, tuple[int, int]
        ] = {}  # vessel id -> (path id, points) in the file
        self._rejected_logged: dict[int, str] = {}
        self._db: sqlite3.Connection | None = None
        self._surveys: dict[str, dict] = {}
        self._channels: list[ChannelRecord] = []
        try:
            self._records = self._open_checked()
        except StoreError as exc:
            self._close_db()
            if not fresh:
                raise
            self._set_aside(exc)
            self._records = self._open_checked(new_mark=self._seed_mark())
        self._saved_path = {
            r.vid: (r.path.path_id, len(r.path.points)) for r in self._records if r.path
        }

    # ------------------------------------------------------------------ opening
    def _fail(self, what: str) -> StoreError:
        return StoreError(f"state DB {self.path}: {what}")

    def _open_checked(self, new_mark: int = 1) -> list[VesselRecord]:
        if self.path.is_dir():
            raise self._fail("is a directory")
        existed = self.path.exists()
        if existed:
            try:
                with open(self.path, "rb") as f:
                    head = f.read(len(_SQLITE_MAGIC))
            except OSError as exc:
                raise self._fail(f"cannot read: {exc.strerror or exc}") from exc
            if not head:
                raise self._fail(
                    "is empty (0 bytes): the previous state is lost (--fresh-state starts anew)"
                )
            if head != _SQLITE_MAGIC:
                raise self._fail(
                    "is not an SQLite database, so not an oceano state DB "
                    "(--fresh-state moves it aside and starts anew)"
                )
        try:
            self._db = sqlite3.connect(self.path, isolation_level=None)
            app_id = self._db.execute("PRAGMA application_id").fetchone()[0]
            version = self._db.execute("PRAGMA user_version").fetchone()[0]
            tables = {
                r[0]
                for r in self._db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")
            }
            if not existed:
                self._create(new_mark)
            elif app_id == APPLICATION_ID:
                if version > SCHEMA_VERSION:
                    raise self._fail(
                        f"schema version {version} is newer than this GCS reads ({SCHEMA_VERSION})"
                    )
                if version < SCHEMA_VERSION or not tables >= set(TABLES):
                    raise self._fail(
                        f"oceano state DB with schema version {version} and tables "
                        f"{sorted(tables)}: expected version {SCHEMA_VERSION} with "
                        f"{sorted(TABLES)}"
                    )
                self._check_columns(TABLES)
            elif app_id == 0 and version == 0 and tables == set(TABLES_1):
                self._check_columns(TABLES_1)  # schema 1, before the header: ours, adopted below
                mark = self._db.execute("SELECT MAX(next_path_id) FROM vessel").fetchone()[0]
                self._create(max(1, mark or 1))
                log.info(
                    "state DB %s: schema 1 given an oceano header (schema %d)",
                    self.path,
                    SCHEMA_VERSION,
                )
            elif not tables:
                raise self._fail(
                    "is an SQLite database with no tables: the previous state is lost "
                    "(--fresh-state starts anew)"
                )
            else:
                raise self._fail(
                    f"is an SQLite database that is not an oceano state DB (application_id "
                    f"{app_id:#x}, tables {sorted(tables)}); --fresh-state moves it aside"
                )
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")  # a killed process loses no commit
            self._db.execute("PRAGMA journal_size_limit=4194304")  # a checkpointed WAL shrinks back
            self._db.execute(SURVEY_TABLE)
            self._check_columns({"survey": ("id", "doc")})
            self._surveys = self._read_surveys()
            self._db.execute(CHANNEL_TABLE)
            self._check_columns({"channel": ("network", "doc")})
            self._channels = self._read_channels()
            return self._read_rows()
        except sqlite3.Error as exc:
            raise self._fail(str(exc)) from exc

    def _create(self, mark: int) -> None:
        assert self._db is not None
        self._db.execute("BEGIN")
        for stmt in SCHEMA.split(";"):
            if stmt.strip():
                self._db.execute(stmt)
        self._db.execute(f"PRAGMA application_id={APPLICATION_ID}")
        self._db.execute(f"PRAGMA user_version={SCHEMA_VERSION}")
        self._db.executemany(
            "INSERT OR REPLACE INTO meta(key, value) VALUES (?, ?)",
            [("schema", "oceano.gcs.state"), ("version", SCHEMA_VERSION), ("path_id_mark", mark)],
        )
        self._db.execute("COMMIT")

    def _check_columns(self, tables: dict[str, tuple[str, ...]]) -> None:
        assert self._db is not None
        for table, want in tables.items():
            have = tuple(r[1] for r in self._db.execute(f"PRAGMA table_info({table})"))
            if have != want:
                raise self._fail(f"table {table} has columns {have}, expected {want}")

    def _read_rows(self) -> list[VesselRecord]:
        assert self._db is not None
        meta = dict(self._db.execute("SELECT key, value FROM meta").fetchall())
        try:
            self._mark = int_field("path_id_mark", meta.get("path_id_mark"), 1, MAX_PATH_ID)
        except InvalidRow as exc:
            raise self._fail(f"table meta, key path_id_mark: {exc}") from None
        vessels: dict[int, tuple] = {}
        for rowid, vid, kind, next_pid, est in self._db.execute(
            "SELECT rowid, sysid, kind, next_path_id, estimate FROM vessel ORDER BY sysid"
        ):
            try:
                check_vessel_row(vid, kind, next_pid)
                estimate = None if est is None else json_object("estimate", est)
            except InvalidRow as exc:
                raise self._fail(f"table vessel, row {rowid} (vessel {vid!r}): {exc}") from None
            vessels[vid] = (kind, next_pid, estimate)
        progress = {
            r[1]: r
            for r in self._db.execute(
                "SELECT rowid, sysid, path_id, held_first, held_end, current_index FROM progress"
            )
        }
        paths: dict[int, PathRecord] = {}
        for rowid, vid, pid, blob, first, end, cur, payload in self._db.execute(
            "SELECT rowid, sysid, path_id, points, held_first, held_end, current_index, payload "
            "FROM path"
        ):
            where = f"table path, row {rowid} (vessel {vid!r})"
            try:
                if vid not in vessels:
                    raise InvalidRow("no row of this vessel in table vessel")
                pts = points_from_blob(blob)
                body = json_object("payload", payload)
                check_path_row(pid, len(pts), first, end, cur, body)
                if vid in progress:
                    prow, _, ppid, first, end, cur = progress.pop(vid)
                    where = f"table progress, row {prow} (vessel {vid!r})"
                    if ppid != pid:
                        raise InvalidRow(
                            f"path_id = {ppid!r} but table path holds path {pid} of this vessel"
                        )
                    check_path_row(pid, len(pts), first, end, cur, body)
            except InvalidRow as exc:
                raise self._fail(f"{where}: {exc}") from None
            paths[vid] = PathRecord(pid, pts, first, end, cur, body)
        for prow, vid, *_ in progress.values():
            raise self._fail(
                f"table progress, row {prow} (vessel {vid!r}): no row of this vessel in table path"
            )
        return [
            VesselRecord(vid, kind, next_pid, est, paths.get(vid))
            for vid, (kind, next_pid, est) in vessels.items()
        ]

    def _read_surveys(self) -> dict[str, dict]:
        assert self._db is not None
        out = {}
        for rowid, sid, doc in self._db.execute("SELECT rowid, id, doc FROM survey ORDER BY id"):
            try:
                survey_row(
                    sid, doc if isinstance(doc, str) and len(doc) <= MAX_SURVEY_DOC else None
                )
                out[sid] = json.loads(doc)
            except InvalidRow as exc:
                raise self._fail(f"table survey, row {rowid} (survey {sid!r}): {exc}") from None
        return out

    def _read_channels(self) -> list[ChannelRecord]:
        assert self._db is not None
        out = []
        for rowid, net, doc in self._db.execute(
            "SELECT rowid, network, doc FROM channel ORDER BY network"
        ):
            try:
                out.append(
                    channel_row(
                        net, doc if isinstance(doc, str) and len(doc) <= MAX_CHANNEL_DOC else None
                    )
                )
            except InvalidRow as exc:
                raise self._fail(f"table channel, row {rowid} (network {net!r}): {exc}") from None
        return out

    def _seed_mark(self) -> int:
        # What the boats hold is unknown: any id but the 1 every fresh start gives is likelier new.
        return 1 + int(self._wall()) % MAX_PATH_ID

    def _set_aside(self, why: StoreError) -> None:
        """Move an unusable file (and its WAL) aside, or raise ``why`` if there is none to move."""
        if not self.path.exists() or self.path.is_dir():
            raise why  # nothing to set aside; the error stands (a directory is not ours to move)
        stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime(self._wall()))
        aside = self.path.with_name(f"{self.path.name}.unusable-{stamp}")
        n = 1
        while aside.exists():
            n += 1
            aside = self.path.with_name(f"{self.path.name}.unusable-{stamp}-{n}")
        for suffix in ("-wal", "-shm"):
            side = self.path.with_name(self.path.name + suffix)
            if side.exists():
                side.rename(aside.with_name(aside.name + suffix))
        self.path.rename(aside)
        self.set_aside = aside
        log.warning("%s; moved to %s, starting anew (--fresh-state)", why, aside)

    def _close_db(self) -> None:
        if self._db is not None:
            self._db.close()
            self._db = None

    # ------------------------------------------------------------------ reading
    def load(self) -> list[VesselRecord]:
        """The vessels stored, as checked when the store was opened."""
        return list(self._records)

    def surveys(self) -> dict[str, dict]:
        """The survey records stored (id → record), as checked when the store was opened."""
        return dict(self._surveys)

    def channels(self) -> list[ChannelRecord]:
        """Each network's link plan stored, as checked when the store was opened."""
        return list(self._channels)

    def save_channels(self, records: Iterable[ChannelRecord]) -> None:
        """Write these networks' plans in one transaction (a record that would not load is not
        written, counted in ``rejected``). Raises :class:`StoreError` when the file cannot be
        written."""
        rows = []
        for r in records:
            text = json.dumps(channel_doc(r), separators=(",", ":"))
            try:
                channel_row(r.network, text)
            except InvalidRow as exc:
                self.rejected += 1
                self.last_error = f"network {r.network} plan not saved: {exc}"
                log.error("state DB %s: %s", self.path, self.last_error)
                continue
            rows.append((r.network, text))
        self._replace_rows("INSERT OR REPLACE INTO channel(network, doc) VALUES (?, ?)", rows)

    def save_surveys(self, docs: dict[str, dict]) -> None:
        """Write these survey records in one transaction; a record that would not load is not
        written (counted in ``rejected``). Raises :class:`StoreError` when the file cannot be
        written."""
        rows = []
        for sid, doc in docs.items():
            try:
                text = json.dumps(doc, separators=(",", ":"))
                survey_row(sid, text if len(text) <= MAX_SURVEY_DOC else None)
            except (InvalidRow, TypeError, ValueError) as exc:
                self.rejected += 1
                self.last_error = f"survey {sid!r} not saved: {exc}"
                log.error(
                    "state DB %s: survey %r not saved (it would not load): %s", self.path, sid, exc
                )
                continue
            rows.append((sid, text))
        self._replace_rows("INSERT OR REPLACE INTO survey(id, doc) VALUES (?, ?)", rows)

    def _replace_rows(self, sql: str, rows: list[tuple]) -> None:
        """Run ``sql`` for ``rows`` in one transaction (nothing when there are none); raises
        StoreError."""
        if not rows:
            return
        db = self._connection()
        try:
            db.execute("BEGIN")
            db.executemany(sql, rows)
            db.execute("COMMIT")
        except sqlite3.Error as exc:
            self._rollback()
            raise self._save_failed(exc) from exc
        self.writes += 1
        self._checkpoint_if_due()

    def next_path_id_floor(self) -> int:
        """A path id no boat the store has known may still hold as its next: at least every
        ``next_path_id`` ever saved, including vessels since deleted. Give it to a vessel the
        store has no record of (new, or forgotten and back); a restored vessel's own
        ``next_path_id`` is exact. Ids wrap at 65535 as on the wire; past that the mark stays
        at 65535."""
        return self._mark

    def stats(self) -> dict:
        """Counters for a status report (JSON-ready)."""
        return {
            "path": str(self.path),
            "writes": self.writes,
            "path_writes": self.path_writes,
            "progress_writes": self.progress_writes,
            "rejected": self.rejected,
            "save_errors": self.save_errors,
            "last_error": self.last_error,
            "set_aside": str(self.set_aside) if self.set_aside else None,
            "path_id_floor": self._mark,
            "checkpoints": self.checkpoints,
            "checkpoint_errors": self.checkpoint_errors,
            "wal_bytes_max": self.wal_bytes_max,
        }

    # ------------------------------------------------------------------ writing
    def _valid(self, v: VesselRecord) -> bool:
        try:
            check_record(v)
        except InvalidRow as exc:
            self.rejected += 1
            self.last_error = f"vessel {v.vid!r} not saved: {exc}"
            if self._rejected_logged.get(v.vid) != str(
                exc
            ):  # once per vessel and fault, not every second
                self._rejected_logged[v.vid] = str(exc)
                log.error(
                    "state DB %s: vessel %r not saved (it would not load), the last good record "
                    "stays: %s",
                    self.path,
                    v.vid,
                    exc,
                )
            return False
        return True

    def save(self, vessels: Iterable[VesselRecord]) -> None:
        """Write what changed of these vessels in one transaction; raises :class:`StoreError`."""
        vessels = [v for v in vessels if self._valid(v)]
        if not vessels:
            return
        db = self._connection()
        wrote: dict[int, tuple[int, int]] = {}
        whole = progress = 0
        mark = self._mark
        try:
            db.execute("BEGIN")
            for v in vessels:
                db.execute(
                    "INSERT INTO vessel(sysid, kind, next_path_id, estimate) VALUES (?, ?, ?, ?) "
                    "ON CONFLICT(sysid) DO UPDATE SET kind=excluded.kind, "
                    "next_path_id=excluded.next_path_id, "
                    "estimate=COALESCE(excluded.estimate, vessel.estimate)",
                    (v.vid, v.kind, v.next_path_id, json.dumps(v.estimate) if v.estimate else None),
                )
                mark = max(mark, v.next_path_id)
                p = v.path
                if p is None:
                    continue
                mark = max(mark, next_id(p.path_id))
                key = (p.path_id, len(p.points))
                if (
                    self._saved_path.get(v.vid) == key
                ):  # a path id names its points: only progress moved
                    db.execute(
                        "INSERT OR REPLACE INTO progress(sysid, path_id, held_first, held_end, "
                        "current_index) VALUES (?, ?, ?, ?, ?)",
                        (v.vid, p.path_id, p.held_first, p.held_end, p.current_index),
                    )
                    progress += 1
                else:
                    db.execute(
                        "INSERT OR REPLACE INTO path(sysid, path_id, points, held_first, held_end, "
                        "current_index, payload) VALUES (?, ?, ?, ?, ?, ?, ?)",
                        (
                            v.vid,
                            p.path_id,
                            points_blob(p.points),
                            p.held_first,
                            p.held_end,
                            p.current_index,
                            json.dumps(p.payload),
                        ),
                    )
                    db.execute("DELETE FROM progress WHERE sysid=?", (v.vid,))
                    wrote[v.vid] = key
                    whole += 1
            if mark != self._mark:
                db.execute("UPDATE meta SET value=? WHERE key='path_id_mark'", (mark,))
            db.execute("COMMIT")
        except (
            sqlite3.Error,
            ValueError,
            TypeError,
        ) as exc:  # a full disk, a payload json cannot write
            self._rollback()
            raise self._save_failed(exc) from exc
        self._saved_path.update(wrote)
        self._mark = mark
        self.writes += 1
        self._checkpoint_if_due()
        self.path_writes += whole
        self.progress_writes += progress

    def delete(self, vids: Iterable[int]) -> int:
        """Forget these vessels (retention); their path ids stay in the mark. Returns rows
        deleted."""
        vids = [v for v in vids if isinstance(v, int) and not isinstance(v, bool)]
        if not vids:
            return 0
        db = self._connection()
        try:
            db.execute("BEGIN")
            db.executemany("DELETE FROM progress WHERE sysid=?", [(v,) for v in vids])
            db.executemany("DELETE FROM path WHERE sysid=?", [(v,) for v in vids])
            n = sum(db.execute("DELETE FROM vessel WHERE sysid=?", (v,)).rowcount for v in vids)
            db.execute("COMMIT")
        except sqlite3.Error as exc:
            self._rollback()
            raise self._save_failed(exc) from exc
        for v in vids:
            self._saved_path.pop(v, None)
        self.writes += 1
        self._checkpoint_if_due()
        return n

    def _checkpoint_if_due(self) -> None:
        """Fold the WAL into the file and truncate it once it is past ``wal_max_bytes``."""
        try:
            size = os.stat(f"{self.path}-wal").st_size
        except OSError:
            return  # no WAL (yet): nothing to fold
        self.wal_bytes_max = max(self.wal_bytes_max, size)
        if size <= self.wal_max_bytes or self._db is None:
            return
        # Never wait on a reader (an operator's sqlite3 shell): if busy, retry at the next write.
        try:
            self._db.execute("PRAGMA busy_timeout=0")
            busy = self._db.execute("PRAGMA wal_checkpoint(TRUNCATE)").fetchone()[0]
        except sqlite3.Error as exc:  # the writes are safe in the WAL; the next write tries again
            busy, reason = 1, str(exc)
        else:
            reason = "a reader holds an older snapshot"
        finally:
            try:
                self._db.execute(f"PRAGMA busy_timeout={BUSY_TIMEOUT_MS}")
            except sqlite3.Error:
                pass
        if busy:
            self.checkpoint_errors += 1
            self._said.warning(
                reason,
                "state DB %s: WAL checkpoint failed (%s); retried after each write",
                self.path,
                reason,
            )
        else:
            self.checkpoints += 1

    def _connection(self) -> sqlite3.Connection:
        if self._db is None:
            raise self._fail("store is closed")
        return self._db

    def _rollback(self) -> None:
        try:
            if self._db is not None and self._db.in_transaction:
                self._db.execute("ROLLBACK")
        except sqlite3.Error:
            pass

    def _save_failed(self, exc: Exception) -> StoreError:
        self.save_errors += 1
        self.last_error = str(exc)
        return self._fail(f"cannot write: {exc}")

    def close(self) -> None:
        """Close the DB whole: the WAL folded into the file and the journal mode back to DELETE,
        so that after a clean exit the file alone is the state (no ``-wal``/``-shm`` beside it)
        and a read-only reader (``oceano replay --db``, the demo), which would make those files
        for a WAL file and cannot remove them, makes none. The next open turns WAL on again. A
        reader holding the file now keeps it in WAL: its files go with the last writer's close."""
        if self._db is not None:
            try:
                self._db.execute(f"PRAGMA busy_timeout={CLOSE_BUSY_MS}")
                self._db.execute("PRAGMA journal_mode=DELETE")
            except sqlite3.Error as exc:  # a reader holds it: left in WAL, said, not raised
                log.info("state DB %s: left in WAL mode at close (%s)", self.path, exc)
        self._close_db()
