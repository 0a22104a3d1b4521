"""Telemetry logs in the format pymavlink and MAVProxy read (``.tlog``).

Each record is an 8-byte big-endian timestamp in microseconds since the Unix epoch followed by
the raw MAVLink frame. The GCS writes every frame it receives before processing it, unbuffered,
so a process killed mid-run leaves every frame it had received in the file (the kernel keeps
what was written), and a replay sees exactly what the service saw.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Iterator
from pathlib import Path

from dialect.stream import HEADER_V1, HEADER_V2, INCOMPAT_SIGNED, MAGIC_V1, MAGIC_V2, SIGNATURE_LEN

from .errors import GcsError

_STAMP = struct.Struct(">Q")


class TlogError(GcsError, ValueError):
    """A tlog file is malformed; names the file and the byte offset."""


class TlogWriter:
    """Append-only tlog writer; one ``os.write`` per record, nothing buffered in the process."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fd: int | None = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        self.records = 0
        self.bytes = 0

    def write(self, t_unix_s: float, frame: bytes) -> None:
        if self._fd is None:
            raise TlogError(f"{self.path}: writer is closed")
        record = _STAMP.pack(int(round(t_unix_s * 1e6))) + frame
        os.write(self._fd, record)
        self.records += 1
        self.bytes += len(record)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> TlogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _frame_length(data: bytes, at: int) -> int | None:
    magic = data[at]
    if magic == MAGIC_V2:
        if at + HEADER_V2 > len(data):
            return None
        signed = data[at + 2] & INCOMPAT_SIGNED
        return HEADER_V2 + data[at + 1] + 2 + (SIGNATURE_LEN if signed else 0)
    if magic == MAGIC_V1:
        if at + HEADER_V1 > len(data):
            return None
        return HEADER_V1 + data[at + 1] + 2
    return -1


def read_tlog(path: str | os.PathLike[str], *, strict: bool = False) -> Iterator[tuple[float, bytes]]:
    """Yield ``(t_unix_s, frame)`` for every record.

    A record cut short at the end of the file (a writer killed mid-write) ends the iteration, or
    raises :class:`TlogError` with ``strict``. A record that does not start with a MAVLink marker
    raises :class:`TlogError` naming the offset.
    """
    p = Path(path)
    data = p.read_bytes()
    at = 0
    while at < len(data):
        if at + _STAMP.size >= len(data):
            if strict:
                raise TlogError(f"{p}: record at byte {at} is cut short")
            return
        (stamp,) = _STAMP.unpack_from(data, at)
        n = _frame_length(data, at + _STAMP.size)
        if n == -1:
            raise TlogError(f"{p}: byte {at + _STAMP.size} is not a MAVLink start marker")
        if n is None or at + _STAMP.size + n > len(data):
            if strict:
                raise TlogError(f"{p}: record at byte {at} is cut short")
            return
        yield stamp * 1e-6, data[at + _STAMP.size: at + _STAMP.size + n]
        at += _STAMP.size + n
