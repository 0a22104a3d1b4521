"""The service's stock autopilots: each ``standard`` link a MAVSDK instance, run as tasks of the
loop.

:class:`StandardLinks` opens a :class:`gcs.standard.StandardLink` per configured link of kind
``standard`` (it listens on the link's URL and drives the stock autopilots it finds): their
samples and heartbeats go to :meth:`GcsCore.ingest_samples`, the core's :class:`~gcs.core.Drive`
actions to each boat's queue of operations, its notices back to the service. MAVSDK owns that
socket, so the tlog holds no frames of standard boats; with ``--states-out`` their samples (and
their receivers' fixes) are written there instead, for the comparison against truth.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable
from typing import Any

from ..config import GcsConfig
from ..core import Action, Drive, GcsCore, Notice
from ..vessel_id import split, vessel_id
from .states import StatesWriter

log = logging.getLogger("oceano.gcs")


class StandardLinks:
    """The MAVSDK links of one service: ``execute`` carries out actions, ``fused`` asks for a
    flush."""

    def __init__(
        self,
        core: GcsCore,
        config: GcsConfig,
        clock: Callable[[], float],
        time_scale: float,
        states: StatesWriter,
        execute: Callable[[list[Action]], None],
        fused: Callable[[], None],
        fault: Callable[[str, BaseException], None],
    ) -> None:
        self.core = core
        self.config = config
        self.clock = clock
        self.time_scale = (
            time_scale  # GCS seconds per wall second (MAVSDK's timeouts are wall time)
        )
        self.states = states
        self.execute = execute
        self.fused = fused
        self.fault = fault
        self.links: dict[str, Any] = {}
        self._tasks: list[asyncio.Task] = []
        self._ops: dict[int, dict[int, asyncio.Queue]] = {}  # network -> system id -> operations

    def open(self, name: str, url: str, network: int) -> None:
        """Start MAVSDK on ``url`` as link ``name`` of ``network`` (a task of the running loop)."""
        from ..standard.mavsdk import StandardLink, VesselIO, transfer_timeout_s

        def vid(sysid: int) -> int:
            return vessel_id(network, sysid)

        io = VesselIO(
            samples=lambda sysid, samples, hb: self._on_samples(name, network, sysid, samples, hb),
            mission=lambda sysid: self.core.stock_mission(vid(sysid)),
            progress=lambda sysid: self.core.mark_dirty([vid(sysid)]),
            notice=lambda level, text, sysid: self.execute([Notice(level, text, vid(sysid))]),
            clock=self.clock,
            origin=self.config.origin.geo,
            rates_hz=self.core.replanner.standard_rates_hz,
            # MAVSDK waits in wall seconds; a sped-up link's airtime is shorter in wall time.
            bytes_per_s=self.config.radio.baud / 10 * self.time_scale,
            timeout_s=transfer_timeout_s(self.time_scale),
            ops=self._ops.setdefault(network, {}),
            raw_fix=lambda sysid, t_s, x_m, y_m: self.states.fix(vid(sysid), t_s, x_m, y_m),
        )
        link = StandardLink(name, url, io)
        self.links[name] = link
        self._tasks.append(asyncio.ensure_future(link.run()))
        log.info("link %s: %s (standard, MAVSDK)", name, url)

    def _on_samples(
        self, link: str, network: int, sysid: int, samples: list, heartbeat: dict
    ) -> None:
        try:
            actions = self.core.ingest_samples(
                sysid,
                samples,
                self.clock(),
                link=f"{link}:mavsdk",
                heartbeat=heartbeat,
                network=network,
            )
        except Exception as exc:
            self.fault("standard_samples", exc)
            return
        if samples:
            self.states.samples(network, sysid, samples)
        self.execute(actions)
        self.fused()

    def drive(self, a: Drive) -> None:
        """The core's operation for a stock boat, onto that boat's queue (its MAVSDK task carries it
        out)."""
        from ..standard.mavsdk import StandardOp

        network, sysid = split(a.vid)
        ops = self._ops.setdefault(network, {})
        ops.setdefault(sysid, asyncio.Queue()).put_nowait(StandardOp(a.op, a.arg))

    def close(self) -> None:
        for task in self._tasks:
            task.cancel()
        self._tasks.clear()
        for link in self.links.values():
            link.close()
        self.links.clear()


__all__ = ["StandardLinks"]
