"""The files operators name over the bus, read ahead off the GCS's event loop.

``assign mission=NAME`` and ``survey area=NAME lines=NAME`` name files on the GCS host. Reading
one on the loop would let a slow or endless file (a FIFO with no writer, ``/dev/zero``, a stalled
network mount) freeze every vessel's fusion. :class:`OperatorFiles` therefore reads and parses
them first, in a worker thread bounded by a timeout, through the folder-bound
:class:`planner.files.FileAccess` (``[paths]`` in the config: regular files only, a size cap,
inside the allowed folders); the core then runs the command from what was read
(:class:`ReadAhead`), on the loop, without touching the disk. A refusal or a timeout is an
:class:`~gcs.errors.OperatorFileError` and is counted in :attr:`OperatorFiles.stats`.

At most ``max_reads`` reads run at once: a read that never returns (a hung mount) keeps its thread
and its slot, so such reads cannot pile up threads; further ones are refused as busy, and every
other command goes on.
"""

from __future__ import annotations

import asyncio
import threading
from dataclasses import dataclass, field
from pathlib import Path

from planner.errors import FileRefusedError, PlannerError
from planner.files import FileAccess, OpenedFile

from ..errors import OperatorFileError

#: How long one command's files may take to read and parse, s.
READ_TIMEOUT_S = 2.0
#: Reads at once (threads that a hung read may hold).
MAX_READS = 2

#: A ReadAhead's default source: no folder, so every read is refused.
_NO_FILES = FileAccess(folders=())


@dataclass(frozen=True)
class ReadAhead(FileAccess):
    """A :class:`FileAccess` that reads through ``source`` and keeps what it read and parsed, to
    serve it again from memory."""

    source: FileAccess = _NO_FILES
    texts: dict = field(default_factory=dict, compare=False)
    parsed: dict = field(default_factory=dict, compare=False)

    @property
    def trusted(self) -> bool:
        return self.source.trusted

    def locate(self, name, what, bundled=None, base=None) -> tuple[Path, str]:
        return self.source.locate(name, what, bundled, base)

    def read(self, name, what, bundled=None, base=None) -> OpenedFile:
        key = (str(name), what, base)
        if key not in self.texts:
            self.texts[key] = self.source.read(name, what, bundled, base)
        return self.texts[key]

    def loaded(self, what: str, name) -> object | None:
        return self.parsed.get((what, str(name)))


def named_files(request: object) -> list[tuple[str, str]]:
    """The files a command names, as ``(kind, name)``: ``assign mission=``,
    ``survey area= lines=``."""
    if not isinstance(request, dict):
        return []
    wanted = {"assign": ("mission",), "survey": ("area", "lines")}.get(request.get("verb"), ())
    return [(k, request[k]) for k in wanted if isinstance(request.get(k), str)]


class OperatorFiles:
    """See the module docstring. ``access``: the folder-bound reader; ``origin``: the fleet's
    frame."""

    def __init__(
        self,
        access: FileAccess,
        origin,
        timeout_s: float = READ_TIMEOUT_S,
        max_reads: int = MAX_READS,
    ) -> None:
        self.access = access
        self.origin = origin
        self.timeout_s = timeout_s
        self._slots = threading.BoundedSemaphore(max_reads)
        self.stats = {"read": 0, "refused": 0, "timeouts": 0, "busy": 0}

    async def read_ahead(self, request: object) -> ReadAhead | None:
        """Read and parse the files ``request`` names off the loop; None when it names none.

        Raises
        ------
        OperatorFileError
            A file refused (missing, outside the folders, not regular, too large), the reads
            busy, or the read not done within ``timeout_s``.
        """
        if not isinstance(request, dict) or not (wanted := named_files(request)):
            return None
        verb = request["verb"]
        if not self._slots.acquire(blocking=False):
            self.stats["busy"] += 1
            raise OperatorFileError(
                f"{verb}: the GCS is still reading other files; try again", verb, wanted[0][0]
            )
        loop = asyncio.get_running_loop()
        done: asyncio.Future = loop.create_future()
        ahead = ReadAhead(self.access.folders, self.access.max_bytes, source=self.access)

        def work() -> None:
            try:
                result: BaseException | None = None
                self._load(ahead, wanted)
            except BaseException as exc:  # handed to the loop, which decides
                result = exc
            finally:
                self._slots.release()
            try:
                loop.call_soon_threadsafe(_settle, done, result)
            except RuntimeError:  # the loop closed while a timed-out read hung: nobody waits
                pass

        threading.Thread(target=work, name=f"oceano-files-{verb}", daemon=True).start()
        try:
            error = await asyncio.wait_for(asyncio.shield(done), self.timeout_s)
        except TimeoutError:
            self.stats["timeouts"] += 1
            raise OperatorFileError(
                f"{verb}: reading {' and '.join(repr(n) for _, n in wanted)} took longer "
                f"than {self.timeout_s:g} s",
                verb,
                wanted[0][0],
            ) from None
        if isinstance(error, FileRefusedError):
            self.stats["refused"] += 1
            raise OperatorFileError(
                f"{verb}: {error}",
                verb,
                error.what if error.what in ("area", "lines") else "mission",
            ) from None
        if error is not None and not isinstance(error, PlannerError):
            raise error
        self.stats["read"] += len(wanted)
        return ahead  # a file that reads but does not parse: the core says why, from memory

    def _load(self, ahead: ReadAhead, wanted: list[tuple[str, str]]) -> None:
        from planner import load_mission
        from planner.survey_io import load_area

        for kind, name in wanted:
            if kind == "mission":
                ahead.parsed[(kind, name)] = load_mission(name, ahead)
            elif kind == "area":
                ahead.parsed[(kind, name)] = load_area(name, self.origin, ahead)
            else:  # run-lines are parsed with the survey's swath: read them only
                ahead.read(name, kind)


def _settle(done: asyncio.Future, result: BaseException | None) -> None:
    if not done.done():
        done.set_result(result)


def allowed_folders(folders: tuple[str, ...] | None, own_files: list[str]) -> tuple[str, ...]:
    """The folders operators' names may point into: ``folders`` when configured, else those of
    the GCS's own mission and survey files (none: bundled names only)."""
    if folders is not None:
        return tuple(folders)
    return tuple(dict.fromkeys(str(Path(f).resolve().parent) for f in own_files))


__all__ = [
    "MAX_READS",
    "READ_TIMEOUT_S",
    "OperatorFiles",
    "ReadAhead",
    "allowed_folders",
    "named_files",
]
