"""The service's MAVLink out: one vehicle proxy endpoint per ``[[mavlink_out]]``, for QGC, MAVProxy,
MAVSDK.

:class:`MavlinkOut` opens each configured endpoint (:class:`gcs.proxy.shell.ProxyEndpoint` over a
:class:`gcs.proxy.ProxyCore` that sees the fleet of one network through the core), ticks them
from the service's loop, and keeps them after close so that the exit summary shows their
counters. The operators' signing keys are checked when the service is made, before anything opens.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable, Sequence
from typing import Any

from ..config import GcsConfig, MavlinkOutConfig
from ..core import Action, GcsCore

log = logging.getLogger("oceano.gcs")


class MavlinkOut:
    """The endpoints of one service; ``clock`` in GCS s, ``time_scale`` GCS s per wall s."""

    def __init__(
        self,
        core: GcsCore,
        config: GcsConfig,
        signings: Sequence[Any],
        clock: Callable[[], float],
        time_scale: float,
        execute: Callable[[Iterable[Action]], None],
    ) -> None:
        self.core = core
        self.outs: Sequence[MavlinkOutConfig] = config.mavlink_outs
        self.signings = signings
        self.clock = clock
        self.time_scale = time_scale
        self.execute = execute
        self.endpoints: list = []  # gcs.proxy.ProxyEndpoint

    async def open(self) -> None:
        from ..proxy import CoreFleet, ProxyCore
        from ..proxy.shell import ProxyEndpoint

        for out, signing in zip(self.outs, self.signings):
            fleet = CoreFleet(self.core, self.execute, network=out.network)
            # Clients beat at 1 Hz of wall time: their silence is judged in wall-rate seconds.
            self.endpoints.append(
                await ProxyEndpoint(
                    out.url,
                    ProxyCore(fleet, signing=signing),
                    self.clock,
                    peer_clock=lambda: self.clock() / self.time_scale,
                ).open()
            )
            log.info("MAVLink out (vehicle proxy): %s, network %d", out.url, out.network)

    def tick(self, now_s: float) -> None:
        for endpoint in self.endpoints:
            endpoint.tick(now_s)

    def status(self) -> list[dict]:
        return [p.status() for p in self.endpoints]

    def close(self) -> None:
        for endpoint in self.endpoints:
            # Kept (closed, ticks do nothing): the exit summary shows their counters.
            endpoint.close()


__all__ = ["MavlinkOut"]
