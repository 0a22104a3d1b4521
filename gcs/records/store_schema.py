"""The state DB's schema and row codecs: what a row of :mod:`gcs.records.store` may hold.

The file's identity (``APPLICATION_ID`` in the SQLite header, ``SCHEMA_VERSION`` in
``user_version`` and table ``meta``), the tables of each schema version (``TABLES_1``: the two of
schema 1, adopted when met; ``TABLES``: today's) with the ``CREATE`` statements, and the tables a
schema-2 file gains when opened (``survey``, ``channel``), each with its record schema and size
cap. Then one check a kind of row, on the values as SQLite returns them: vessel ids
(:func:`gcs.vessel_id.check`), path ids (1..``MAX_PATH_ID``), the points blob (finite
``(x, y, speed)`` float64 triples, :func:`points_from_blob` / :func:`points_blob`), the indices
within the path, JSON objects where JSON is stored, a network's plan and acknowledgements
(:func:`channel_row`, :func:`channel_doc` the other way). A row that fails raises
:class:`InvalidRow` naming the field and the value; the caller names the table and the row.

The seam with :mod:`gcs.records.store`: this module says what the file holds and what a valid
row is, and does no I/O (no connection, no file): the same checks run on rows read back when the
store opens and on records before they are written (:func:`check_record`), so a record that would
not load is never written. The store keeps the connection: opening and adopting a file, setting
an unusable one aside, the transactions, the WAL checkpoints and the counters.
"""

from __future__ import annotations

import json
import math

import numpy as np

from ..core.linkplan import plan_from_record, plan_record
from ..core.records import ChannelRecord, VesselRecord
from ..errors import LinkPlanError
from ..vessel_id import VesselIdError, check, check_network

__all__ = [
    "APPLICATION_ID",
    "CHANNEL_RECORD_SCHEMA",
    "CHANNEL_TABLE",
    "MAX_CHANNEL_DOC",
    "MAX_PATH_ID",
    "MAX_SURVEY_DOC",
    "SCHEMA",
    "SCHEMA_VERSION",
    "SURVEY_RECORD_SCHEMA",
    "SURVEY_TABLE",
    "TABLES",
    "TABLES_1",
    "InvalidRow",
    "channel_doc",
    "channel_row",
    "check_path_row",
    "check_record",
    "check_vessel_row",
    "int_field",
    "json_object",
    "points_blob",
    "points_from_blob",
    "survey_row",
]

APPLICATION_ID = 0x4F43_4E4F  # "OCNO" in the SQLite header: this file is an Oceano GCS state DB
SCHEMA_VERSION = 2  # 1: vessel and path tables only (no header); 2: + meta, application_id
MAX_PATH_ID = 65535  # the wire's uint16, 0 excluded
# The columns of each table, in order: schema 1's two tables (a file of exactly these is adopted),
# then today's four; the survey and channel tables are checked apart (a file may lack them).
TABLES_1 = {
    "vessel": ("sysid", "kind", "next_path_id", "estimate"),
    "path": ("sysid", "path_id", "points", "held_first", "held_end", "current_index", "payload"),
}
TABLES = TABLES_1 | {
    "progress": ("sysid", "path_id", "held_first", "held_end", "current_index"),
    "meta": ("key", "value"),
}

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
-- Progress apart from the points: SQLite rewrites a whole row (its overflow pages: megabytes
-- for a long path) to update one column of it. Overrides the path row's indices when present.
CREATE TABLE IF NOT EXISTS progress (
    sysid INTEGER PRIMARY KEY REFERENCES path(sysid),
    path_id INTEGER NOT NULL,
    held_first INTEGER NOT NULL,
    held_end INTEGER NOT NULL,
    current_index INTEGER NOT NULL
);
CREATE TABLE IF NOT EXISTS meta (
    key TEXT PRIMARY KEY,
    value NOT NULL
);
"""
# Fleet surveys (gcs.survey): one JSON record per survey id. Added to a schema-2 file when it is
# opened (a file without it simply has no survey), so it needs no new schema version.
SURVEY_TABLE = "CREATE TABLE IF NOT EXISTS survey (id TEXT PRIMARY KEY, doc TEXT NOT NULL)"
SURVEY_RECORD_SCHEMA = "oceano.survey-state/1"
MAX_SURVEY_DOC = 64 * 1024 * 1024
# Each network's link plan and which plan each of its boats acknowledged (gcs.core.durability): a
# restarted GCS runs the plan its boats still keep to. Added like the survey table (a file
# without it restarts with no plan, as before it existed).
CHANNEL_TABLE = (
    "CREATE TABLE IF NOT EXISTS channel (network INTEGER PRIMARY KEY, doc TEXT NOT NULL)"
)
CHANNEL_RECORD_SCHEMA = "oceano.channel-state/1"
MAX_CHANNEL_DOC = 1024 * 1024


class InvalidRow(ValueError):
    """One field of one row is not valid (the caller names the table and row)."""


def int_field(name: str, value: object, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise InvalidRow(f"{name} = {value!r}: expected an integer in {lo}..{hi}")
    return value


def json_object(name: str, text: object) -> dict:
    if not isinstance(text, str):
        raise InvalidRow(f"{name}: expected JSON text, got {type(text).__name__}")
    try:
        value = json.loads(text)
    except ValueError as exc:
        raise InvalidRow(f"{name}: not JSON ({exc})") from None
    if not isinstance(value, dict):
        raise InvalidRow(f"{name}: expected a JSON object, got {type(value).__name__}")
    return value


def points_from_blob(blob: object) -> np.ndarray:
    if not isinstance(blob, bytes) or not blob or len(blob) % 24:
        n = len(blob) if isinstance(blob, bytes) else type(blob).__name__
        raise InvalidRow(
            f"points: expected a non-empty blob of (x, y, speed) float64 triples, got {n} bytes"
        )
    pts = np.frombuffer(blob, dtype="<f8").reshape(-1, 3)
    if not np.isfinite(pts).all():
        raise InvalidRow(
            f"points: {int((~np.isfinite(pts)).any(axis=1).sum())} of {len(pts)} are not finite"
        )
    return pts.copy()


def check_vessel_row(vid: object, kind: object, next_pid: object) -> None:
    try:
        check(vid)
    except VesselIdError as exc:
        raise InvalidRow(str(exc)) from None
    if not isinstance(kind, str) or not 0 < len(kind) <= 32:
        raise InvalidRow(f"kind = {kind!r}: expected a name of 1..32 characters")
    int_field("next_path_id", next_pid, 1, MAX_PATH_ID)


def check_path_row(
    path_id: object, n: int, first: object, end: object, cur: object, payload: dict
) -> None:
    int_field("path_id", path_id, 1, MAX_PATH_ID)
    held_first = int_field("held_first", first, 0, n)
    int_field("held_end", end, held_first, n)
    int_field("current_index", cur, 0, n - 1)
    if payload.get("path_id", path_id) != path_id:
        raise InvalidRow(
            f"payload.path_id = {payload['path_id']!r} but the row's path_id is {path_id}"
        )


def points_blob(points: np.ndarray) -> bytes:
    """The blob a path's ``(M, 3)`` points are stored as (little-endian float64 triples)."""
    return np.ascontiguousarray(points, dtype="<f8").tobytes()


def check_record(v: VesselRecord) -> None:
    """Raise :class:`InvalidRow` unless ``v`` would load as written (checked before a write)."""
    check_vessel_row(v.vid, v.kind, v.next_path_id)
    if v.estimate is not None and not isinstance(v.estimate, dict):
        raise InvalidRow(f"estimate: expected a dict, got {type(v.estimate).__name__}")
    if v.path is not None:
        p = v.path
        if not isinstance(p.payload, dict):
            raise InvalidRow(f"payload: expected a dict, got {type(p.payload).__name__}")
        if np.shape(p.points)[1:] != (3,) or len(p.points) < 1:
            raise InvalidRow(f"points: expected shape (M, 3), got {np.shape(p.points)}")
        check_path_row(
            p.path_id, len(p.points), p.held_first, p.held_end, p.current_index, p.payload
        )


def survey_row(sid: object, doc: object) -> dict:
    if not isinstance(sid, str) or not 0 < len(sid) <= 64 or any(c in sid for c in "/*$?#"):
        raise InvalidRow(f"id = {sid!r}: expected 1..64 characters, none of '/*$?#'")
    body = json_object("doc", doc)
    if body.get("schema") != SURVEY_RECORD_SCHEMA or body.get("id") != sid:
        raise InvalidRow(f"doc: expected schema {SURVEY_RECORD_SCHEMA!r} and id {sid!r}")
    return body


def channel_row(network: object, doc: object) -> ChannelRecord:
    body = json_object("doc", doc)
    if body.get("schema") != CHANNEL_RECORD_SCHEMA or body.get("network") != network:
        raise InvalidRow(f"doc: expected schema {CHANNEL_RECORD_SCHEMA!r} and network {network!r}")
    try:
        net = check_network(network)
        plan = plan_from_record(body.get("plan"))
    except (VesselIdError, LinkPlanError) as exc:
        raise InvalidRow(str(exc)) from None
    acked = body.get("acked")
    if not isinstance(acked, dict) or len(acked) > 254:
        raise InvalidRow("acked: expected an object of at most 254 system id -> plan id")
    out = {}
    for k, v in acked.items():
        if not (k.isdigit() and 1 <= int(k) <= 254):
            raise InvalidRow(f"acked: system id {k!r}: expected 1..254")
        out[int(k)] = int_field(f"acked[{k}]", v, 1, MAX_PATH_ID)
    held, origin = body.get("origin_held", []), body.get("origin")
    if not (isinstance(held, list) and len(held) <= 254):
        raise InvalidRow("origin_held: expected a list of at most 254 system ids")
    held = tuple(int_field("origin_held", s, 1, 254) for s in held)
    if origin is not None and not (
        isinstance(origin, list)
        and len(origin) == 2
        and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
            for x in origin
        )
        and abs(origin[0]) <= 90
        and abs(origin[1]) <= 180
    ):
        raise InvalidRow(f"origin = {origin!r}: expected [latitude, longitude] in degrees")
    return ChannelRecord(
        net, plan, out, held, None if origin is None else (float(origin[0]), float(origin[1]))
    )


def channel_doc(record: ChannelRecord) -> dict:
    """The JSON object a :class:`ChannelRecord` is stored as."""
    return {
        "schema": CHANNEL_RECORD_SCHEMA,
        "network": record.network,
        "plan": plan_record(record.plan),
        "acked": {str(s): p for s, p in sorted(record.acked.items())},
        "origin_held": list(record.origin_held),
        "origin": None if record.origin is None else list(record.origin),
    }
