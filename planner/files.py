"""Reading the files a mission, an area or a run-line list names: the one resolver and reader.

Every loader of the planner (:func:`planner.load_mission`, :func:`planner.survey_io.load_area`,
:func:`planner.survey_io.import_run_lines`, the geofence a mission names) reads through a
:class:`FileAccess`, so a name means the same thing in every command: a bundled name
(``limfjord``) is the bundled file, whatever the current folder holds; anything else is a path.

A read opens the file with ``O_NONBLOCK | O_NOFOLLOW`` (a FIFO does not wait for a writer; a
symbolic link as the last component is refused, so a link swapped in after the check is not
followed), ``fstat``s the open descriptor and refuses anything but a regular file (a FIFO, a
device such as ``/dev/zero``, a directory), and reads at most ``max_bytes`` (a larger file is
refused, not truncated). ``folders``, when given, is where an untrusted name (an operator's, over
the bus) may point: the name's real path (every link resolved) must lie inside one of them; a
relative name is looked up in each folder in turn. The refusal then says the same thing whether
the file is missing, outside the folders or not a regular file, and never shows the real path:
an operator learns nothing of the host's file tree. ``folders=None`` is the trusted reader of the
person who starts a process (its command line and config files): no folder restriction, the
path in its messages.
"""

from __future__ import annotations

import os
import stat
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from planner.errors import FileRefusedError

#: Default cap of one file (bytes): a mission or an area of a few thousand vertices is ~100 kB.
DEFAULT_MAX_FILE_BYTES = 4 * 1024 * 1024


@dataclass(frozen=True)
class OpenedFile:
    """A file read whole: its text, its real path (every link resolved: the folder that relative
    names inside it are relative to) and its label.

    ``label`` is what messages call the file: the name as given for an untrusted name (never its
    real path), the path for a trusted one.
    """

    text: str
    path: Path
    label: str


def bundled_path(file_name: str) -> Path:
    """A file shipped in ``planner/data``."""
    return Path(str(resources.files("planner.data").joinpath(file_name)))


@dataclass(frozen=True)
class FileAccess:
    """Where names may point and how much is read (see the module docstring).

    Attributes
    ----------
    folders : tuple of str, or None
        Folders an untrusted name must resolve inside; None: trusted, unrestricted.
    max_bytes : int
        Largest file read, bytes.
    """

    folders: tuple[str, ...] | None = None
    max_bytes: int = DEFAULT_MAX_FILE_BYTES

    @property
    def trusted(self) -> bool:
        return self.folders is None

    def loaded(self, what: str, name: str | Path) -> object | None:
        """What a reader that reads ahead already parsed of ``name`` (a
        :class:`planner.Mission`...); None here: this reader reads when asked."""
        return None

    def locate(
        self,
        name: str | Path,
        what: str,
        bundled: Mapping[str, str] | None = None,
        base: Path | None = None,
    ) -> tuple[Path, str]:
        """The file ``name`` names and its label: a file of that name where this reader may look
        (the current folder, or ``base``, when trusted; the folders, when not), else the bundled
        file of that name (``bundled``: bundled name -> file in ``planner/data``).

        ``base`` is the folder a relative name written inside another file is relative to (a
        mission's geofence).

        Raises
        ------
        FileRefusedError
            When it names nothing (for a trusted reader: no such file, and the bundled names).
        """
        label = str(name)
        if self.trusted:
            path = Path(name) if base is None else base / name
            if os.path.lexists(path):
                return path, str(path)
            if bundled and label in bundled:
                return bundled_path(bundled[label]), label
            known = (
                f", and not a bundled {what} (bundled: {', '.join(sorted(bundled))})"
                if bundled
                else ""
            )
            raise FileRefusedError(f"{path}: no such {what} file{known}", what)
        for candidate in self._candidates(Path(name), base):
            real = Path(os.path.realpath(candidate))
            if self._inside(real) and real.exists():
                return real, label
        if bundled and label in bundled:
            return bundled_path(bundled[label]), label
        raise self._refused(label, what)

    def read(
        self,
        name: str | Path,
        what: str,
        bundled: Mapping[str, str] | None = None,
        base: Path | None = None,
    ) -> OpenedFile:
        """Read the ``what`` (``"mission"``, ``"area"``...) that ``name`` names (:meth:`locate`).

        Raises
        ------
        FileRefusedError
            Missing, outside the folders, not a regular file, too large, or not UTF-8 text.
        """
        path, label = self.locate(name, what, bundled, base)
        return self._read(path, label, what)

    def _candidates(self, p: Path, base: Path | None) -> list[Path]:
        if p.is_absolute():
            return [p]
        if base is not None:
            return [base / p]
        return [Path(folder) / p for folder in self.folders or ()]

    def _inside(self, real: Path) -> bool:
        roots = [Path(os.path.realpath(f)) for f in self.folders or ()]
        roots.append(Path(os.path.realpath(bundled_path(""))))
        return any(real == root or root in real.parents for root in roots)

    def _refused(self, label: str, what: str) -> FileRefusedError:
        if self.trusted:
            return FileRefusedError(f"{label}: cannot read {what}: not a regular file", what)
        return FileRefusedError(f"{what} {label!r}: not a file in the allowed {what} folders", what)

    def _read(self, path: Path, label: str, what: str) -> OpenedFile:
        # stat first so that a device is never opened (opening one may act: a tape rewinds,
        # a serial port raises DTR); fstat again after opening, in case it was swapped meanwhile.
        # The real path is opened: a link the checks followed is not followed again if swapped.
        real = os.path.realpath(path)
        try:
            if not stat.S_ISREG(os.stat(real).st_mode):
                raise self._refused(label, what)
            fd = os.open(real, os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW | os.O_CLOEXEC)
        except FileRefusedError:
            raise
        except OSError as exc:
            if self.trusted:
                raise FileRefusedError(
                    f"{label}: cannot read {what}: {exc.strerror}", what
                ) from None
            raise self._refused(label, what) from None
        try:
            st = os.fstat(fd)
            if not stat.S_ISREG(st.st_mode):
                raise self._refused(label, what)
            if st.st_size > self.max_bytes:
                raise FileRefusedError(
                    f"{what} {label!r}: {st.st_size} bytes, larger than the "
                    f"{self.max_bytes} bytes allowed (max_file_bytes)",
                    what,
                )
            chunks, size = [], 0
            while size <= self.max_bytes:  # a file that grows while read is still capped
                chunk = os.read(fd, min(1 << 20, self.max_bytes + 1 - size))
                if not chunk:
                    break
                chunks.append(chunk)
                size += len(chunk)
        except OSError as exc:
            raise FileRefusedError(f"{what} {label!r}: cannot read: {exc.strerror}", what) from None
        finally:
            os.close(fd)
        if size > self.max_bytes:
            raise FileRefusedError(
                f"{what} {label!r}: larger than the {self.max_bytes} bytes allowed "
                "(max_file_bytes)",
                what,
            )
        try:
            text = b"".join(chunks).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise FileRefusedError(
                f"{what} {label!r}: not UTF-8 text (byte {exc.start})", what
            ) from None
        return OpenedFile(text, Path(real), label)


#: The trusted reader: command lines and config files of the person who starts the process.
TRUSTED = FileAccess()

__all__ = ["DEFAULT_MAX_FILE_BYTES", "TRUSTED", "FileAccess", "OpenedFile", "bundled_path"]
