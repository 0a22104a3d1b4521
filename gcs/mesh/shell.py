"""The bus side of this GCS's :class:`~gcs.mesh.role.MeshRole`: its tokens, the others' events, a
standby's path feed.

:class:`MeshShell` is the thin I/O around the role: the :class:`~gcs.mesh.presence.Presence`
tokens, the standby's subscription to the primary's ``oceano.path/1`` payloads, and the events
drained on the service's loop (:meth:`MeshShell.poll`), each handed to the role to decide.
"""

from __future__ import annotations

import json
import queue
import time

from ..bus.claims import alive_names
from ..bus.keys import every_vessel
from .presence import Presence, wait_for_transport
from .role import Fenced, MeshRole, RoleEvent, TookOver


class MeshShell:
    """The bus side of a :class:`MeshRole`: tokens, the others' events, a standby's path feed."""

    def __init__(self, bus, role: MeshRole, timeout_s: float = 2.0) -> None:
        self.bus = bus
        self.role = role
        self.timeout_s = timeout_s
        self.presence = Presence(bus.session, bus.fleet, role.name)
        self.paths: queue.Queue[bytes] = queue.Queue(maxsize=10_000)
        self.paths_dropped = 0
        self._path_sub = None

    @property
    def name(self) -> str:
        return self.role.name

    def open(self) -> list[str]:
        """Join: refuse networks another GCS owns (:class:`NetworkClaimed`), claim them, or stand
        by.

        Returns what to tell the person running it (a standby whose primary is not on the bus yet).
        """
        role = self.role
        notes = []
        if role.standby:
            if self.bus.config.connect:
                wait_for_transport(self.bus.session, self.timeout_s)
            if role.standby_for not in alive_names(
                self.bus.session, self.bus.fleet, self.timeout_s
            ):
                notes.append(
                    f"GCS {role.standby_for!r} is not on the bus (yet): standing by until it "
                    "appears, and taking over only once it has gone"
                )
            self._path_sub = self.bus.session.declare_subscriber(
                every_vessel(self.bus.fleet, "path"), lambda s: self._on_path(s.payload.to_bytes())
            )
            for reply in self.bus.session.get(
                every_vessel(self.bus.fleet, "path"), timeout=self.timeout_s
            ):
                if reply.ok is not None:
                    self._on_path(reply.ok.payload.to_bytes())
        else:
            self.presence.settle(self.timeout_s, connects=bool(self.bus.config.connect))
            role.first_term(self.presence.check_free(role.networks, self.timeout_s))
            self.presence.claim(role.networks, role.term)
            role.claimed(time.monotonic())
        self.presence.start()
        return notes

    def _on_path(self, data: bytes) -> None:
        try:
            self.paths.put_nowait(data)
        except queue.Full:
            self.paths_dropped += 1

    def poll(self) -> list[RoleEvent]:
        """What the role decided on the events since the last poll (claims made for a takeover)."""
        out: list[RoleEvent] = []
        while True:
            try:
                ev = self.presence.events.get_nowait()
            except queue.Empty:
                return out
            for decided in self.role.on_event(ev, time.monotonic()):
                if isinstance(decided, TookOver):
                    self.presence.claim(decided.networks, decided.term)
                    self.role.claimed(time.monotonic())
                    if self._path_sub is not None:
                        self._path_sub.undeclare()
                        self._path_sub = None
                elif isinstance(decided, Fenced):
                    self.presence.release([decided.claim.network])
                out.append(decided)

    def adopted_paths(self) -> list[dict]:
        """The path payloads of the primary read since the last call (only while standing by)."""
        out: list[dict] = []
        while True:
            try:
                data = self.paths.get_nowait()
            except queue.Empty:
                return out
            if not self.role.standby:
                continue
            try:
                payload = json.loads(data)
            except ValueError:
                self.paths_dropped += 1
                continue
            if (
                isinstance(payload, dict)
                and isinstance(payload.get("network"), int)
                and payload["network"] in self.role.networks
            ):
                out.append(payload)

    def close(self) -> None:
        if self._path_sub is not None:
            try:
                self._path_sub.undeclare()
            except Exception:  # the session is closing
                pass
            self._path_sub = None
        self.presence.close()


__all__ = ["MeshShell"]
