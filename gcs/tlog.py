"""Telemetry logs in the format pymavlink and MAVProxy read (``.tlog``).

Each record is an 8-byte big-endian timestamp in microseconds since the Unix epoch followed by
the raw MAVLink frame. Both directions are logged, as MAVProxy's tlogs hold them: every frame the
GCS sends on its links (beacon, uplink; :meth:`TlogWriter.write_frames`) when it is sent, and
every frame it receives before processing it, unbuffered,
so a process killed mid-run leaves every frame it had received in the file (the kernel keeps
what was written), and a replay sees exactly what the service saw.

The tlog is a record of the input, never a gate on it. A tlog that cannot be opened at start-up
(a directory, no permission) is a :class:`~gcs.errors.TlogOpenError`: the operator asked for a
log and can fix the path before any boat is driven. Once running, a write that fails (a full disk,
an I/O error, the file's device gone) costs the record, not the frame: :meth:`TlogWriter.write`
returns ``False``, counts the error by its errno and the frame as dropped, logs each kind of error
once, and reopens the file after a backoff (1 s, doubling to 5 s) until a write succeeds again.
"""

from __future__ import annotations

import errno
import logging
import os
import struct
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from dialect.stream import HEADER_V1, HEADER_V2, INCOMPAT_SIGNED, MAGIC_V1, MAGIC_V2, SIGNATURE_LEN

from .errors import TlogError, TlogOpenError

__all__ = ["TlogError", "TlogOpenError", "TlogWriter", "read_tlog"]

log = logging.getLogger("oceano.gcs.tlog")

_STAMP = struct.Struct(">Q")
RETRY_FIRST_S = 1.0
RETRY_MAX_S = 5.0


def _errno_name(exc: OSError) -> str:
    return errno.errorcode.get(exc.errno, str(exc.errno)) if exc.errno is not None else type(exc).__name__


class TlogWriter:
    """Append-only tlog writer; one ``os.write`` per record, nothing buffered in the process.

    One writer per file: a record cut short by a failing write is truncated away (the writer
    knows the file's length), so the file stays readable by :func:`read_tlog`.

    Parameters
    ----------
    path : path-like
        The tlog; created (with its folder) if missing, appended to otherwise.
    clock : callable
        Monotonic seconds, for the reopen backoff.
    retry_first_s, retry_max_s : float
        The first delay before reopening after a failure, and its cap (the delay doubles).
    """

    def __init__(self, path: str | os.PathLike[str], *, clock: Callable[[], float] = time.monotonic,
                 retry_first_s: float = RETRY_FIRST_S, retry_max_s: float = RETRY_MAX_S) -> None:
        self.path = Path(path)
        self._clock = clock
        self._retry_first_s = retry_first_s
        self._retry_max_s = retry_max_s
        self.records = 0
        self.bytes = 0
        self.frames_dropped = 0  # frames handled but not in the file
        self.errors: dict[str, int] = {}  # errno name -> failed writes or reopens
        self.reopens = 0
        self._logged: set[str] = set()
        self._delay_s = retry_first_s
        self._retry_at = 0.0
        self._dropped_in_outage = 0
        self._closed = False
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._fd: int | None = self._open()
        except OSError as exc:
            raise TlogOpenError(f"tlog {self.path}: cannot open for appending: {exc.strerror or exc}") from exc

    def _open(self) -> int:
        fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        try:
            self._size = os.fstat(fd).st_size
        except OSError:
            os.close(fd)
            raise
        return fd

    @property
    def writing(self) -> bool:
        """Whether the last write (or the open) succeeded."""
        return self._fd is not None

    def write(self, t_unix_s: float, frame: bytes) -> bool:
        """Append one record; ``False`` if it could not be written (counted, never raised)."""
        if self._closed:
            raise TlogError(f"{self.path}: writer is closed")
        if self._fd is None:
            now = self._clock()
            if now < self._retry_at:
                self._drop()
                return False
            try:
                self._fd = self._open()
                self.reopens += 1
            except OSError as exc:
                self._fail(exc, now)
                self._drop()
                return False
        record = _STAMP.pack(int(round(t_unix_s * 1e6))) + frame
        done = 0
        try:
            while done < len(record):  # a short write (a nearly full disk) is continued, then fails
                done += os.write(self._fd, record[done:])
        except OSError as exc:
            if done:
                self._truncate()
            self._close_fd()
            self._fail(exc, self._clock())
            self._drop()
            return False
        self._size += len(record)
        self.records += 1
        self.bytes += len(record)
        if self._dropped_in_outage:
            log.warning("tlog %s: writing again; %d frames were processed but not logged",
                        self.path, self._dropped_in_outage)
            self._dropped_in_outage = 0
        self._delay_s = self._retry_first_s
        return True

    def write_frames(self, t_unix_s: float, data: bytes) -> int:
        """Write each whole MAVLink frame of ``data`` (a datagram the GCS sent) as a record;
        returns how many were written. Bytes that are not a frame are not logged."""
        at, written = 0, 0
        while at < len(data):
            n = _frame_length(data, at)
            if n is None or n < 0 or at + n > len(data):
                break
            written += bool(self.write(t_unix_s, data[at:at + n]))
            at += n
        return written

    def _drop(self) -> None:
        self.frames_dropped += 1
        self._dropped_in_outage += 1

    def _truncate(self) -> None:
        try:  # best effort: a torn record would make the rest of the file unreadable
            os.ftruncate(self._fd, self._size)
        except OSError:
            pass

    def _close_fd(self) -> None:
        if self._fd is not None:
            try:
                os.close(self._fd)
            except OSError:
                pass
            self._fd = None

    def _fail(self, exc: OSError, now_s: float) -> None:
        kind = _errno_name(exc)
        self.errors[kind] = self.errors.get(kind, 0) + 1
        if kind not in self._logged:  # once per kind: a full disk must not also flood the log
            self._logged.add(kind)
            log.error("tlog %s: %s (%s); frames are still processed but not logged, retrying every %g-%g s",
                      self.path, exc.strerror or exc, kind, self._retry_first_s, self._retry_max_s)
        self._retry_at = now_s + self._delay_s
        self._delay_s = min(2 * self._delay_s, self._retry_max_s)

    def stats(self) -> dict:
        """Counters for a status report (JSON-ready)."""
        return {"path": str(self.path), "writing": self.writing, "records": self.records, "bytes": self.bytes,
                "frames_dropped": self.frames_dropped, "errors": dict(self.errors), "reopens": self.reopens}

    def close(self) -> None:
        self._close_fd()
        self._closed = True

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
