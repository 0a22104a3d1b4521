"""A boat's full-rate sounding log: its file format, its writer and its reader (sans-IO writer).

Every sounding a boat's sonar returns is logged at full rate, with the boat's own pose, for the
final chart merged after recovery (:mod:`gcs.survey.merge`); the on-board gridder
(:mod:`simulator.vehicle.soundings`) takes the same records. A sounding's place is where the
**boat believes** it is (:func:`georeference`): ``across = r·sin θ``, east ``x + across·sin ψ``,
north ``y − across·cos ψ`` (starboard of ENU heading ψ), depth ``r·cos θ + draft`` (m, positive
down). The writer writes to a binary file object its owner opened; only the reader opens a file.

The sounding log
----------------
One file per boat, little-endian::

    offset 0   8 bytes   magic b"OCSNDLOG"
           8   u2        format version (1)
          10   u2        0 (reserved)
          12   u4        n, the length of the JSON metadata (bytes)
          16   n bytes   JSON metadata, UTF-8: {"sysid", "origin": {"lat_deg", "lon_deg",
                         "alt_m"}, "sonar": SonarSpec fields, "record_size", "fields", ...}
                         padded with spaces to a multiple of 8 bytes from the file's start
           h   records   SOUNDING_DTYPE, packed, 34 bytes each, to the end of the file

Fields of a record (:data:`SOUNDING_DTYPE`): ``t_ms`` u4 (the ping's time on the vessel's boot
clock, the telemetry's ``time_boot_ms``), ``beam`` u2, ``range_m`` f4 (slant range), ``angle_rad``
f4 (across-track, + starboard), ``x_m``, ``y_m`` f4 (the boat's own navigation position, local
ENU, m), ``heading_rad`` f4 (its ENU yaw), ``depth_m`` f4 (``range·cos(angle) + draft``),
``temp_c`` f4 (water at the transducer). Beams without a return are not logged. A log cut short
(power lost) reads up to its last whole record. The writer buffers ``chunk_records`` records
(34 bytes each: 278 kB at the default 8192) and writes them in one call; ``max_records`` caps
the file (a logger's disk), counting what it had to drop. At 64 beams, 10 Hz that is
21.8 kB/s, 78 MB an hour.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Mapping
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from simulator.errors import SimulatorParameterError, SoundingLogError
from simulator.sonar import Ping, SonarSpec

MAGIC = b"OCSNDLOG"
VERSION = 1
_HEAD = struct.Struct("<8sHHI")
#: One sounding of the log (see the module's docstring), 34 bytes, packed, little-endian.
SOUNDING_DTYPE = np.dtype(
    [
        ("t_ms", "<u4"),
        ("beam", "<u2"),
        ("range_m", "<f4"),
        ("angle_rad", "<f4"),
        ("x_m", "<f4"),
        ("y_m", "<f4"),
        ("heading_rad", "<f4"),
        ("depth_m", "<f4"),
        ("temp_c", "<f4"),
    ]
)


def georeference(
    range_m: np.ndarray,
    angle_rad: np.ndarray,
    x_m: np.ndarray | float,
    y_m: np.ndarray | float,
    heading_rad: np.ndarray | float,
    draft_m: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Soundings' local ENU position and depth from a pose (m, ENU yaw rad) and their beams.

    Returns ``(x_m, y_m, depth_m)``: ``across = range·sin(angle)`` to starboard of the heading,
    depth ``range·cos(angle) + draft`` (m, positive down). Broadcasts over its arguments.
    """
    r = np.asarray(range_m, dtype=float)
    a = np.asarray(angle_rad, dtype=float)
    h = np.asarray(heading_rad, dtype=float)
    across = r * np.sin(a)
    return x_m + across * np.sin(h), y_m - across * np.cos(h), r * np.cos(a) + draft_m


def ping_records(
    t_ms: int, ping: Ping, x_m: float, y_m: float, heading_rad: float, draft_m: float
) -> np.ndarray:
    """A ping's returns as log records (:data:`SOUNDING_DTYPE`), with the boat's own pose.

    ``t_ms`` is the ping's time on the vessel's boot clock; ``x_m``, ``y_m``, ``heading_rad`` the
    boat's navigation pose then (local ENU m, ENU yaw rad). Beams without a return are left out.
    """
    ok = ping.valid
    out = np.empty(int(ok.sum()), dtype=SOUNDING_DTYPE)
    r = ping.range_m[ok]
    a = ping.angle_rad[ok]
    out["t_ms"] = t_ms
    out["beam"] = ping.beam[ok]
    out["range_m"] = r
    out["angle_rad"] = a
    out["x_m"] = x_m
    out["y_m"] = y_m
    out["heading_rad"] = heading_rad
    out["depth_m"] = r * np.cos(a) + draft_m
    out["temp_c"] = ping.temp_c
    return out


class SoundingLog:
    """Writes a sounding log (format in the module's docstring) to an opened binary file.

    The header is written at once; records are buffered ``chunk_records`` at a time. The owner
    calls :meth:`flush` (or uses the log as a context manager) and closes the file itself.

    Parameters
    ----------
    file : binary file object
        Opened for writing, positioned at its start.
    sysid : int
    origin : mapping
        The mission origin: ``lat_deg``, ``lon_deg`` (and ``alt_m``), degrees / m.
    spec : SonarSpec
    chunk_records : int
    max_records : int, optional
        At most this many records in the file; later ones are counted in :attr:`dropped`.
    extra : mapping, optional
        More JSON-able metadata (a boot time, a vessel name).
    """

    def __init__(
        self,
        file: BinaryIO,
        *,
        sysid: int,
        origin: Mapping[str, float],
        spec: SonarSpec,
        chunk_records: int = 8192,
        max_records: int | None = None,
        extra: Mapping[str, object] | None = None,
    ) -> None:
        if chunk_records < 1:
            raise SimulatorParameterError(f"chunk_records = {chunk_records!r}: must be >= 1")
        if max_records is not None and max_records < 0:
            raise SimulatorParameterError(f"max_records = {max_records!r}: must be >= 0")
        self._file = file
        self._buf = np.empty(chunk_records, dtype=SOUNDING_DTYPE)
        self._used = 0
        self.max_records = max_records
        self.records = 0  # accepted into the log (written or buffered)
        self.dropped = 0
        meta: dict[str, object] = {
            "sysid": int(sysid),
            "origin": {k: float(v) for k, v in origin.items()},
            "sonar": spec.to_json(),
            "record_size": SOUNDING_DTYPE.itemsize,
            "fields": [[name, SOUNDING_DTYPE[name].str] for name in SOUNDING_DTYPE.names or ()],
        }
        if extra:
            meta.update(extra)
        body = json.dumps(meta, separators=(",", ":"), sort_keys=True).encode("utf-8")
        pad = -(_HEAD.size + len(body)) % 8
        body += b" " * pad
        head = _HEAD.pack(MAGIC, VERSION, 0, len(body)) + body
        file.write(head)
        self.bytes_written = len(head)

    def append(self, records: np.ndarray) -> None:
        """Log ``records`` (:data:`SOUNDING_DTYPE`), writing whole chunks as the buffer fills."""
        if records.dtype != SOUNDING_DTYPE:
            raise SoundingLogError(f"records have dtype {records.dtype}: need SOUNDING_DTYPE")
        if self.max_records is not None:
            room = max(self.max_records - self.records, 0)
            if records.size > room:
                self.dropped += records.size - room
                records = records[:room]
        self.records += records.size
        pos = 0
        while pos < records.size:
            take = min(records.size - pos, self._buf.size - self._used)
            self._buf[self._used : self._used + take] = records[pos : pos + take]
            self._used += take
            pos += take
            if self._used == self._buf.size:
                self._write()

    def _write(self) -> None:
        data = self._buf[: self._used].tobytes()
        self._file.write(data)
        self.bytes_written += len(data)
        self._used = 0

    @property
    def file(self) -> BinaryIO:
        """The file object the log writes to (its owner's to close)."""
        return self._file

    def flush(self) -> None:
        """Write what is buffered and flush the file object."""
        if self._used:
            self._write()
        self._file.flush()

    def __enter__(self) -> SoundingLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.flush()


def read_sounding_log(path: str | Path) -> tuple[dict[str, Any], np.ndarray]:
    """A sounding log's metadata and its records (memory-mapped, read-only, whole records only).

    Raises
    ------
    SoundingLogError
        Not a sounding log (magic), a version this reader does not know, a broken header.
    """
    p = Path(path)
    with p.open("rb") as fh:
        head = fh.read(_HEAD.size)
        if len(head) < _HEAD.size:
            raise SoundingLogError(f"sounding log {str(p)!r}: {len(head)} bytes, no header")
        magic, version, _, n = _HEAD.unpack(head)
        if magic != MAGIC:
            raise SoundingLogError(f"sounding log {str(p)!r}: magic {magic!r}, need {MAGIC!r}")
        if version != VERSION:
            raise SoundingLogError(f"sounding log {str(p)!r}: version {version}, know {VERSION}")
        body = fh.read(n)
    if len(body) < n:
        raise SoundingLogError(f"sounding log {str(p)!r}: header cut short ({len(body)} of {n})")
    try:
        meta = json.loads(body.decode("utf-8"))
    except ValueError as exc:
        raise SoundingLogError(f"sounding log {str(p)!r}: metadata is not JSON: {exc}") from exc
    if meta.get("record_size") != SOUNDING_DTYPE.itemsize:
        raise SoundingLogError(
            f"sounding log {str(p)!r}: record_size {meta.get('record_size')!r}, "
            f"need {SOUNDING_DTYPE.itemsize}"
        )
    offset = _HEAD.size + n
    count = (p.stat().st_size - offset) // SOUNDING_DTYPE.itemsize
    if count == 0:
        return meta, np.empty(0, dtype=SOUNDING_DTYPE)
    records = np.memmap(p, dtype=SOUNDING_DTYPE, mode="r", offset=offset, shape=(count,))
    return meta, records


__all__ = [
    "MAGIC",
    "SOUNDING_DTYPE",
    "VERSION",
    "SoundingLog",
    "georeference",
    "ping_records",
    "read_sounding_log",
]
