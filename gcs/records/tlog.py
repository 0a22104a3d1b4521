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
at most once a minute (with the count held back), and reopens the file after a backoff (1 s,
doubling to 5 s) until a write succeeds again.

Rotation (``rotate_bytes``, ``rotate_s``; ``[tlog] rotate_mb, rotate_s``) keeps each file a size
an operator can copy, read and delete, as MAVProxy starts a log per flight: the base name
``run.tlog`` becomes files ``run-YYYYmmddTHHMMSSZ.tlog`` named by the UTC time of their start,
beside an index ``run.tlog.index`` of JSON lines (``file``, ``first_s``/``last_s`` Unix seconds
of the first and last record, ``frames``, ``bytes``, ``closed``), one line as each file opens and
one as it closes. :func:`tlog_files` finds the files of a log (the index, the base name, a
folder, or one file) in the order they were written, and :func:`read_tlogs` reads them as one.
Without rotation the base name is the file, as before.
"""

from __future__ import annotations

import errno
import json
import logging
import os
import re
import struct
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from dialect.stream import HEADER_V1, HEADER_V2, INCOMPAT_SIGNED, MAGIC_V1, MAGIC_V2, SIGNATURE_LEN

from ..errors import TlogError, TlogOpenError
from .lograte import RateLimitedLog

__all__ = [
    "TlogError",
    "TlogOpenError",
    "TlogWriter",
    "index_path",
    "read_tlog",
    "read_tlogs",
    "rotated_prefix",
    "tlog_files",
]

log = logging.getLogger("oceano.gcs.tlog")

_STAMP = struct.Struct(">Q")
RETRY_FIRST_S = 1.0
RETRY_MAX_S = 5.0
INDEX_SUFFIX = ".index"
READ_CHUNK = 1 << 20  # bytes read at once by read_tlog
_STAMP_NAME = "%Y%m%dT%H%M%SZ"


def _errno_name(exc: OSError) -> str:
    return (
        errno.errorcode.get(exc.errno, str(exc.errno))
        if exc.errno is not None
        else type(exc).__name__
    )


class TlogWriter:
    """Append-only tlog writer; one ``os.write`` per record, nothing buffered in the process.

    One writer per file: a record cut short by a failing write is truncated away (the writer
    knows the file's length), so the file stays readable by :func:`read_tlog`.

    Parameters
    ----------
    path : path-like
        The tlog; created (with its folder) if missing, appended to otherwise. With rotation,
        the base name of the files and of the index (see the module docstring).
    clock : callable
        Monotonic seconds, for the reopen backoff and the log's rate limit.
    retry_first_s, retry_max_s : float
        The first delay before reopening after a failure, and its cap (the delay doubles).
    rotate_bytes : int
        Start a new file before a record would take the current one past this many bytes
        (0: no limit). A record is never split: a file holds at least one.
    rotate_s : float
        Start a new file with the first record this many seconds (record time) after the
        current file's start (0: no limit).
    wall : callable
        Unix seconds: the name of the first rotated file (later files: their first record's time).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        clock: Callable[[], float] = time.monotonic,
        retry_first_s: float = RETRY_FIRST_S,
        retry_max_s: float = RETRY_MAX_S,
        rotate_bytes: int = 0,
        rotate_s: float = 0.0,
        wall: Callable[[], float] = time.time,
    ) -> None:
        if rotate_bytes < 0 or not rotate_s >= 0:
            raise TlogOpenError(
                f"tlog {path}: rotate_bytes = {rotate_bytes!r}, rotate_s = {rotate_s!r}: "
                "expected 0 (no rotation) or more"
            )
        self.base = Path(path)
        self.path = self.base  # the file being written
        self.rotate_bytes = int(rotate_bytes)
        self.rotate_s = float(rotate_s)
        self._clock = clock
        self._retry_first_s = retry_first_s
        self._retry_max_s = retry_max_s
        self.records = 0
        self.bytes = 0
        self.frames_dropped = 0  # frames handled but not in the file
        self.errors: dict[str, int] = {}  # errno name -> failed writes or reopens
        self.reopens = 0
        self.files = 0  # files started (rotation)
        self.index_errors = 0  # index lines not written (the files are still found by name)
        self._said = RateLimitedLog(log, clock=clock)
        self._delay_s = retry_first_s
        self._retry_at = 0.0
        self._dropped_in_outage = 0
        self._closed = False
        self._fd: int | None = None
        self._file_open = False
        try:
            self.base.parent.mkdir(parents=True, exist_ok=True)
            if self.rotating:
                self._start_file(wall())
            else:
                self._fd = self._open()
        except OSError as exc:
            raise TlogOpenError(
                f"tlog {self.path}: cannot open for appending: {exc.strerror or exc}"
            ) from exc

    @property
    def rotating(self) -> bool:
        """Whether the log is rotated into files named by their start time."""
        return bool(self.rotate_bytes or self.rotate_s)

    def _open(self, new: bool = False) -> int:
        flags = os.O_WRONLY | os.O_CREAT | os.O_APPEND | (os.O_EXCL if new else 0)
        fd = os.open(self.path, flags, 0o644)
        try:
            self._size = os.fstat(fd).st_size
        except OSError:
            os.close(fd)
            raise
        return fd

    # ------------------------------------------------------------------ rotation
    def _start_file(self, t_unix_s: float) -> None:
        """Open a new file named by ``t_unix_s`` (UTC), ``-1``, ``-2``... if that name is taken."""
        stem = rotated_prefix(self.base) + time.strftime(_STAMP_NAME, time.gmtime(t_unix_s))
        for seq in range(1000):
            self.path = self.base.with_name(f"{stem}{f'-{seq}' if seq else ''}{self.base.suffix}")
            try:
                self._fd = self._open(new=True)
                break
            except FileExistsError:
                continue
        else:
            raise OSError(errno.EEXIST, f"a thousand files named {stem}* already")
        self.files += 1
        self._file_start_s = t_unix_s
        self._file_frames, self._file_first_s, self._file_last_s = 0, None, None
        self._index(closed=False)
        self._file_open = True

    def _finish_file(self) -> None:
        """The index line of the file just left (once)."""
        if self._file_open:
            self._file_open = False
            self._index(closed=True)

    def _index(self, closed: bool) -> None:
        entry = {
            "file": self.path.name,
            "first_s": self._file_first_s,
            "last_s": self._file_last_s,
            "frames": self._file_frames,
            "bytes": self._size,
            "closed": closed,
        }
        line = json.dumps(entry, separators=(",", ":")) + "\n"
        # One append of one line: a killed writer leaves whole lines (a torn last one is skipped).
        try:
            fd = os.open(index_path(self.base), os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
            try:
                os.write(fd, line.encode())
            finally:
                os.close(fd)
        except OSError as exc:
            self.index_errors += 1
            self._said.error(
                ("index", _errno_name(exc)),
                "tlog index %s: %s; the files are still found by name",
                index_path(self.base),
                exc.strerror or exc,
            )

    def _rotate_before(self, t_unix_s: float, n: int) -> None:
        """Close the file and start the next if a record of ``n`` bytes at ``t_unix_s`` is past a
        limit."""
        if not self._file_frames:
            return
        if not (
            (self.rotate_bytes and self._size + n > self.rotate_bytes)
            or (self.rotate_s and t_unix_s - self._file_start_s >= self.rotate_s)
        ):
            return
        self._close_fd()
        self._finish_file()
        self._start_file(t_unix_s)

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
                if self.rotating and not self._file_open:  # the next file could not be made: now
                    self._start_file(t_unix_s)
                else:  # the same file again (a full disk retried for hours makes no files)
                    self._fd = self._open()
                self.reopens += 1
            except OSError as exc:
                self._fail(exc, now)
                self._drop()
                return False
        record = _STAMP.pack(int(round(t_unix_s * 1e6))) + frame
        if self.rotating:
            try:
                self._rotate_before(t_unix_s, len(record))
            except OSError as exc:  # the next file cannot be made: as a failed write, retried
                self._close_fd()
                self._fail(exc, self._clock())
                self._drop()
                return False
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
        if self.rotating:
            if not self._file_frames:
                self._file_first_s = t_unix_s
            self._file_frames += 1
            self._file_last_s = t_unix_s
        if self._dropped_in_outage:
            log.warning(
                "tlog %s: writing again; %d frames were processed but not logged",
                self.path,
                self._dropped_in_outage,
            )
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
            written += bool(self.write(t_unix_s, data[at : at + n]))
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
        # Once a minute per kind, with a count: a full disk must not also flood the log.
        self._said.error(
            kind,
            "tlog %s: %s (%s); frames are still processed but not logged, retrying every %g-%g s",
            self.path,
            exc.strerror or exc,
            kind,
            self._retry_first_s,
            self._retry_max_s,
        )
        self._retry_at = now_s + self._delay_s
        self._delay_s = min(2 * self._delay_s, self._retry_max_s)

    def stats(self) -> dict:
        """Counters for a status report (JSON-ready)."""
        out = {
            "path": str(self.path),
            "writing": self.writing,
            "records": self.records,
            "bytes": self.bytes,
            "frames_dropped": self.frames_dropped,
            "errors": dict(self.errors),
            "reopens": self.reopens,
        }
        if self.rotating:
            out |= {
                "index": str(index_path(self.base)),
                "files": self.files,
                "index_errors": self.index_errors,
            }
        return out

    def close(self) -> None:
        if self._closed:
            return
        self._close_fd()
        self._closed = True
        self._finish_file()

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


def read_tlog(
    path: str | os.PathLike[str], *, strict: bool = False
) -> Iterator[tuple[float, bytes]]:
    """Yield ``(t_unix_s, frame)`` for every record.

    A record cut short at the end of the file (a writer killed mid-write) ends the iteration, or
    raises :class:`TlogError` with ``strict``. A record that does not start with a MAVLink marker
    raises :class:`TlogError` naming the offset. The file is read in chunks of ``READ_CHUNK``
    bytes: a tlog of a long run costs a chunk of memory, not its size (and, unlike a mapping, a
    file the writer truncates meanwhile cannot crash the reader).
    """
    p = Path(path)
    with open(p, "rb") as f:
        buf, base = b"", 0  # base: the file offset of buf[0]
        while True:
            chunk = f.read(READ_CHUNK)
            buf += chunk
            at, end = 0, len(buf)
            while at + _STAMP.size < end:
                n = _frame_length(buf, at + _STAMP.size)
                if n == -1:
                    raise TlogError(
                        f"{p}: byte {base + at + _STAMP.size} is not a MAVLink start marker"
                    )
                if n is None or at + _STAMP.size + n > end:
                    break  # the rest of this record is in the next chunk (or cut short)
                (stamp,) = _STAMP.unpack_from(buf, at)
                yield stamp * 1e-6, buf[at + _STAMP.size : at + _STAMP.size + n]
                at += _STAMP.size + n
            if not chunk:
                if at < end and strict:
                    raise TlogError(f"{p}: record at byte {base + at} is cut short")
                return
            buf, base = buf[at:], base + at


# ---------------------------------------------------------------------- a log of several files
def index_path(base: str | os.PathLike[str]) -> Path:
    """The index of a rotated log: ``run.tlog`` -> ``run.tlog.index``."""
    b = Path(base)
    return b.with_name(b.name + INDEX_SUFFIX)


def rotated_prefix(base: str | os.PathLike[str]) -> str:
    """What every rotated file of ``base`` starts with: ``run.tlog`` -> ``run-``."""
    return Path(base).stem + "-"


def _rotated_name(base: Path) -> re.Pattern[str]:
    return re.compile(
        re.escape(rotated_prefix(base)) + r"\d{8}T\d{6}Z(?:-\d+)?" + re.escape(base.suffix) + "$"
    )


def _read_index(index: Path) -> list[Path]:
    """The files an index lists, in the order they were started (a torn last line is skipped)."""
    try:
        text = index.read_text(errors="replace")
    except OSError as exc:
        raise TlogError(f"tlog index {index}: cannot read: {exc.strerror or exc}") from exc
    names: dict[str, None] = {}
    lines = text.splitlines()
    for n, line in enumerate(lines, 1):
        try:
            entry = json.loads(line)
            name = entry["file"]
            if not isinstance(name, str) or Path(name).name != name or name in ("", ".."):
                raise ValueError(f"file = {name!r}: expected a file name beside the index")
        except (ValueError, KeyError, TypeError) as exc:
            if n == len(lines) and not text.endswith("\n"):
                break  # the writer was killed mid-line
            raise TlogError(f"tlog index {index}: line {n}: not an index entry ({exc})") from None
        names.setdefault(name, None)
    files = [index.with_name(name) for name in names]
    for f in files:
        if not f.is_file():
            raise TlogError(
                f"tlog index {index}: lists {f.name}, which is missing (give the folder to read "
                "the files that are left)"
            )
    return files


def _first_stamp(path: Path) -> int:
    """The first record's timestamp (µs), for ordering files without an index; -1 if none."""
    try:
        with open(path, "rb") as f:
            head = f.read(_STAMP.size)
    except OSError as exc:
        raise TlogError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    return _STAMP.unpack(head)[0] if len(head) == _STAMP.size else -1


def tlog_files(path: str | os.PathLike[str]) -> list[Path]:
    """The files of a log, in the order they were written.

    ``path`` is one of: a tlog file (itself); an index ``run.tlog.index`` (its files, in its
    order); the base name ``run.tlog`` of a rotated log that has no such file (its index, or
    without one its files ``run-*.tlog``); a folder (every ``*.tlog`` in it). Files found by name
    are ordered by their first record's time. Raises :class:`TlogError` when nothing is found.
    """
    p = Path(path)
    if p.is_dir():
        files = [f for f in p.iterdir() if f.suffix == ".tlog" and f.is_file()]
        if not files:
            raise TlogError(f"{p}: a folder with no .tlog files")
        return sorted(files, key=lambda f: (_first_stamp(f), f.name))
    if p.is_file():
        return _read_index(p) if p.name.endswith(INDEX_SUFFIX) else [p]
    if index_path(p).is_file():
        return _read_index(index_path(p))
    pattern = _rotated_name(p)
    parent = p.parent if p.parent.is_dir() else None
    files = [f for f in parent.iterdir() if pattern.match(f.name) and f.is_file()] if parent else []
    if not files:
        raise TlogError(
            f"{p}: no such tlog, index ({index_path(p).name}) or rotated files "
            f"({rotated_prefix(p)}*{p.suffix})"
        )
    return sorted(files, key=lambda f: (_first_stamp(f), f.name))


def read_tlogs(
    path: str | os.PathLike[str], *, strict: bool = False
) -> Iterator[tuple[float, bytes]]:
    """:func:`read_tlog` of every file of a log (:func:`tlog_files`), in order, as one.

    A file cut short (a run killed mid-record, then restarted into a new file) ends at its last
    whole record and the next file follows; ``strict`` raises instead.
    """
    for f in tlog_files(path):
        yield from read_tlog(f, strict=strict)
