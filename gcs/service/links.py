"""The service's radio links: datagrams and serial reads in, the core's frames out, every frame in
the tlog.

:class:`RadioLinks` opens each configured link of the oceano kind (:func:`gcs.link.open_link`),
registers it with the core, and is the path of every byte: a datagram is parsed, its verified
frames are written to the tlog before the core processes them (garbage and failed checksums are
counted, not logged: a tlog holds frames), and the core's :class:`~gcs.core.Send` actions go out
on their link and into the tlog too, both directions as MAVProxy's tlogs. A tlog that cannot be
opened is a :class:`~gcs.errors.TlogOpenError` before any link opens; a write that fails is
counted, never raised.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable
from typing import Any

from ..config import GcsConfig, LinkConfig
from ..core import Action, GcsCore, Send
from ..link.transports import Link, UdpLink, is_datagram, open_link
from ..records.tlog import TlogWriter
from .stats import ServiceStats

log = logging.getLogger("oceano.gcs")


class FusePump:
    """Fuse after every input that is ready now: one vectorised pass of the core for a burst.

    Each datagram (or stock boat's samples) calls :meth:`ready`; the core's :meth:`~GcsCore.flush`
    runs once the loop has read what had arrived, not once per datagram.
    """

    def __init__(
        self,
        core: GcsCore,
        execute: Callable[[list[Action]], None],
        fault: Callable[[str, BaseException], None],
    ) -> None:
        self.core = core
        self.execute = execute
        self.fault = fault
        self._loop: asyncio.AbstractEventLoop | None = None
        self._scheduled = False

    def bind(self, loop: asyncio.AbstractEventLoop) -> None:
        self._loop = loop

    def ready(self) -> None:
        if not self._scheduled and self._loop is not None:
            self._scheduled = True
            self._loop.call_soon(self._flush)

    def _flush(self) -> None:
        self._scheduled = False
        try:
            actions = self.core.flush()
        except Exception as exc:
            self.fault("flush", exc)
            return
        self.execute(actions)


class RadioLinks:
    """The oceano links of one service (``link0``, ``link1``, ... by their place in the
    configuration)."""

    def __init__(
        self,
        core: GcsCore,
        config: GcsConfig,
        wall: Callable[[], float],
        clock: Callable[[], float],
        stats: ServiceStats,
        execute: Callable[[list[Action]], None],
        fused: Callable[[], None],
    ) -> None:
        self.core = core
        self.wall = wall
        self.clock = clock
        self.stats = stats
        self.execute = execute
        self.fused = fused  # the frames handled: fuse what is ready (one vectorised pass per burst)
        self.links: dict[str, Link] = {}
        tc = config.tlog_config
        self.tlog = (
            TlogWriter(tc.path, rotate_bytes=tc.rotate_bytes, rotate_s=tc.rotate_s, wall=wall)
            if tc
            else None
        )

    async def open(self, name: str, lc: LinkConfig) -> None:
        link = await open_link(lc.url, lambda data, addr, name=name: self.on_data(name, data, addr))
        self.links[name] = link
        self.core.add_link(
            name, datagram=is_datagram(link), network=lc.network, accept_unsigned=lc.accept_unsigned
        )
        log.info("link %s: %s (%s, network %d)", name, lc.url, lc.kind, lc.network)

    def on_data(self, name: str, data: bytes, addr: Any) -> None:
        """A datagram (or a serial read) of link ``name`` from ``addr``: parsed, logged, handled."""
        self.stats.datagrams += 1
        now_s = self.clock()
        try:
            frames = self.core.parse(name, data, addr, now_s)
        except Exception as exc:  # the service keeps running
            self.stats.fault("parse", exc)
            return
        if self.tlog is not None and frames:
            t = self.wall()
            for f in (
                frames
            ):  # logged before they are processed; a failing write is counted, never raised
                self.tlog.write(t, f.raw)
        try:
            actions = self.core.handle(name, addr, frames, now_s)
        except (
            Exception
        ) as exc:  # the service keeps running; the tlog holds the input for a post-mortem
            self.stats.fault("handle", exc)
            return
        self.execute(actions)
        self.fused()

    def send(self, a: Send) -> None:
        link = self.links.get(a.link)
        if link is not None:
            link.send(a.data, a.addr)
            if self.tlog is not None:  # both directions, as MAVProxy's tlogs
                self.tlog.write_frames(self.wall(), a.data)

    def local_address(self, name: str) -> tuple[str, int]:
        link = self.links[name]
        assert isinstance(link, UdpLink)
        return link.local_address

    def tlog_status(self) -> dict | None:
        return self.tlog.stats() if self.tlog is not None else None

    def close(self) -> None:
        for link in self.links.values():
            link.close()
        self.links.clear()
        if self.tlog is not None:
            self.tlog.close()


__all__ = ["RadioLinks"]
