"""What commands the core from outside: the operators' verbs, and the missions the configuration
names.

:class:`OperatorCommands` runs an operator's command on the loop's thread (the files it names read
first off the loop, :mod:`gcs.operator.files`), refuses one about a vessel another GCS of the mesh
serves (:class:`~gcs.errors.NotOwner`), turns a bug inside the GCS into a typed
:class:`~gcs.errors.CommandFailed` for the operator while the service goes on, and adds the
service's own counters and the mesh's view to a status. It also assigns each configured mission
(``[[mission]]``) once its vessel's position is known, so it is planned from where the boat is.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

from planner.files import TRUSTED, FileAccess

from ..config import GcsConfig
from ..core import Action, CommandError, GcsCore
from ..errors import CommandFailed, NotOwner
from ..operator.files import OperatorFiles, allowed_folders
from .stats import ServiceStats

log = logging.getLogger("oceano.gcs")


def operator_files(core: GcsCore, config: GcsConfig) -> OperatorFiles:
    """The core's file reader for operators' commands: inside the configured folders (and the
    configuration's own files), read off the loop (:mod:`gcs.operator.files`)."""
    paths = config.paths
    own = [m.file for m in config.missions] + ([config.survey.area] if config.survey.area else [])
    core.files = FileAccess(
        allowed_folders(paths.missions, [f for f in own if Path(f).is_file()]), paths.max_file_bytes
    )
    return OperatorFiles(core.files, core.config.origin, paths.read_timeout_s)


class OperatorCommands:
    """Commands into ``core``; ``execute`` carries out their actions, ``status`` is the service's
    counters."""

    def __init__(
        self,
        core: GcsCore,
        config: GcsConfig,
        files: OperatorFiles,
        stats: ServiceStats,
        mesh: Any,
        clock: Callable[[], float],
        execute: Callable[[list[Action]], None],
        status: Callable[[], dict],
    ) -> None:
        self.core = core
        self.config = config
        self.files = files
        self.stats = stats
        self.mesh = mesh
        self.clock = clock
        self.execute = execute
        self.status = status
        self._assigned: set[int] = set()  # vessels whose configured mission was looked for

    async def run_async(self, request: dict) -> dict:
        """:meth:`run`, with the files it names read first off the loop
        (:mod:`gcs.operator.files`)."""
        try:
            ahead = await self.files.read_ahead(request)
        except CommandError:
            self.stats.commands += 1
            self.stats.command_errors += 1
            raise
        return self.run(request, ahead)

    def run(self, request: dict, files: Any = None) -> dict:
        """Run an operator command on the loop's thread; returns the result (raises CommandError).

        ``files``: what :meth:`run_async` read ahead (else the core reads, on this thread)."""
        self.stats.commands += 1
        if self.mesh is not None:
            try:
                self.mesh.role.check_command(request)
            except NotOwner:  # another GCS serves that vessel (counted by the role too)
                self.stats.command_errors += 1
                raise
        try:
            result, actions = self.core.command(request, self.clock(), files)
        except CommandError:
            self.stats.command_errors += 1
            raise
        except Exception as exc:  # a bug: the operator gets a typed error, the service goes on
            self.stats.command_errors += 1
            self.stats.fault("command", exc)
            raise CommandFailed(
                f"command {request.get('verb') if isinstance(request, dict) else request!r} "
                f"failed inside the GCS: {type(exc).__name__}: {exc}"
            ) from exc
        self.execute(actions)
        if result.get("stats") is not None and isinstance(result.get("vessels"), list):
            result["service"] = self.status()  # a status: the service's counters too
            if self.mesh is not None:
                result["mesh"] = self.mesh.role.describe()
                for v in result["vessels"]:
                    v["gcs"] = self.mesh.role.owner_of(v.get("network", 0))
        return result

    # ------------------------------------------------------- configured missions
    def restored(self, records: list) -> None:
        """Vessels restored with a path keep it: their configured mission is not assigned again."""
        self._assigned.update(r.vid for r in records if r.path is not None)

    def forget(self, vid: int) -> None:
        self._assigned.discard(vid)

    def assign_configured(self, vid: int) -> None:
        """Vessel ``vid``'s configured mission, once (call when its position is known: planned from
        there)."""
        if vid in self._assigned or self.core.has_mission(vid):
            return
        for m in self.config.missions:
            if m.vid == vid:
                self._assigned.add(vid)
                try:
                    _, actions = self.core.command(
                        {
                            "verb": "assign",
                            "vessel": vid,
                            "mission": m.file,
                            "offset_m": list(m.offset_m),
                            "start": m.start,
                        },
                        self.clock(),
                        files=TRUSTED,
                    )  # the config's own: trusted
                except CommandError as exc:
                    log.error("configured mission for vessel %d: %s", vid, exc)
                    return
                self.execute(actions)
        self._assigned.add(vid)  # nothing configured for it: do not look again


__all__ = ["OperatorCommands"]
