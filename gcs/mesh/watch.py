"""The mesh's news carried out on the service's loop: a takeover, a fence, a conflict, a standby's
paths.

:class:`MeshWatch` is what :class:`gcs.service.GcsService` calls once a tick when it runs
among other GCS processes: it drains what the :class:`~gcs.mesh.shell.MeshShell` heard and its role
decided, installs the primary's paths while this GCS stands by (:func:`gcs.mesh.adopt.adopt_path`),
and on a takeover replans every network (:func:`~gcs.mesh.adopt.take_over`), declares the
vessels alive and publishes their latest values, since this GCS now speaks for the fleet.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping
from typing import Any

from ..core import Action, GcsCore, Publish
from ..errors import AdoptError
from ..link.transports import Link, UdpLink
from .adopt import adopt_path, take_over
from .role import ClaimConflict, Fenced, TookOver
from .shell import MeshShell

log = logging.getLogger("oceano.gcs")
#: The service's news logger (:data:`gcs.service.words`): a takeover is said without ``-v``.
words = logging.getLogger("oceano.gcs.events")
LISTEN_PERIOD_S = 1.0  # GCS seconds between the empty datagrams that say where this radio listens


class MeshWatch:
    """Carry out ``mesh``'s events on ``core``; ``execute`` and ``publish`` are the service's."""

    def __init__(
        self,
        mesh: MeshShell,
        core: GcsCore,
        links: Mapping[str, Link],
        bus: Any,
        execute: Callable[[list[Action]], None],
        publish: Callable[[Publish], None],
        wall: Callable[[], float],
    ) -> None:
        self.mesh = mesh
        self.core = core
        self.links = links
        self.bus = bus
        self.execute = execute
        self.publish = publish
        self.wall = wall
        self._next_listen_s = -1.0

    @property
    def listening(self) -> bool:
        """A standby, or a GCS fenced off all its networks: it says nothing of vessels on the
        bus."""
        return self.mesh.role.listening

    def step(self, now_s: float) -> None:
        """The others' news on the mesh since the last step (``now_s``: GCS s)."""
        if now_s >= self._next_listen_s:
            # "this radio listens here": a relay (gcs.sitl.relay) learns the GCS sides it forwards
            # the boats' frames to from what they send, and a standby sends nothing else
            self._next_listen_s = now_s + LISTEN_PERIOD_S
            for link in self.links.values():
                if isinstance(link, UdpLink) and link.url.scheme == "udpout":
                    link.send(b"")
        role = self.mesh.role
        if (
            role.took_over_wall_s is not None
            and role.first_beacon_wall_s is None
            and self.core.stats["beacons"] > role.beacons_at_takeover
        ):
            role.first_beacon_wall_s = self.wall()  # the takeover is on the air

        for payload in self.mesh.adopted_paths():
            try:
                self.execute(adopt_path(self.core, payload))
            except AdoptError as exc:  # counted; a path change is rare enough to be said each time
                role.stats["paths_refused"] += 1
                log.warning("standby: %s", exc)
        for ev in self.mesh.poll():
            if isinstance(ev, TookOver):
                words.warning(
                    "took over from GCS %r (its token went): term %d, network(s) %s",
                    ev.primary,
                    ev.term,
                    ", ".join(map(str, ev.networks)),
                )
                role.took_over_wall_s, role.beacons_at_takeover = (
                    self.wall(),
                    self.core.stats["beacons"],
                )
                self.execute(take_over(self.core, now_s))
                if (
                    self.bus is not None
                ):  # now this GCS speaks for the fleet: tokens and latest values
                    for vid in self.core.vessels:
                        if not self.core.is_lost(vid):
                            self.bus.declare_alive(vid)
                    for p in self.core.latest():
                        self.publish(p)
            elif isinstance(ev, Fenced):
                log.error(
                    "GCS %r claims network %d in term %d (ours: %d): this GCS stops transmitting "
                    "there",
                    ev.claim.name,
                    ev.claim.network,
                    ev.claim.term,
                    role.term,
                )
            elif isinstance(ev, ClaimConflict):
                log.error(
                    "GCS %r also claims network %d (term %d); this GCS (term %d) keeps it",
                    ev.claim.name,
                    ev.claim.network,
                    ev.claim.term,
                    role.term,
                )


__all__ = ["MeshWatch"]
