"""``oceano sim``'s transport: the SITL fleet (:class:`simulator.fleet.SimFleet`) over real links.

:func:`serve` opens one link per boat with :func:`gcs.link.transports.open_link`
(``udpout:HOST:PORT``: every boat its own socket and source port, all sending to the GCS;
``udpin:HOST:PORT``: boat ``k`` listens on ``PORT + k``; ``serial:DEV:BAUD``: all boats
share the port, as boats share a radio modem), hands what arrives to the boats' cores and
lets :func:`simulator.fleet.drive` pace the fleet on a :class:`~simulator.clock.PacedClock`.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable

from gcs.link.transports import Link, SerialLink, open_link
from gcs.link.urls import parse_url
from simulator.clock import PacedClock
from simulator.fleet import SimFleet, drive
from simulator.vehicle import VehicleCore


def _link_urls(gcs_url: str, n: int) -> list[str]:
    u = parse_url(gcs_url)
    if u.scheme == "udpin":
        return [f"udpin:{u.host}:{u.port + k if u.port else 0}" for k in range(n)]
    if u.scheme == "udpout":
        return [f"udpout:{u.host}:{u.port}"] * n
    return [str(u)]


class _BoatLink:
    """An open link as the fleet sees it (:class:`simulator.fleet.BoatLink`)."""

    def __init__(self, link: Link) -> None:
        self.link = link

    @property
    def ready(self) -> bool:
        # A listening link answers whoever sent last: until somebody has, there is nobody.
        return not (self.link.url.scheme == "udpin" and self.link.last_peer is None)

    def send(self, data: bytes) -> bool:
        return self.link.send(data)


async def serve(
    sim: SimFleet,
    gcs_url: str,
    clock: PacedClock,
    stop: asyncio.Event,
    *,
    duration_s: float | None = None,
    on_ready: Callable[[list[tuple[str, object]]], None] | None = None,
    max_wait_wall_s: float = 0.01,
) -> None:
    """Run ``sim`` against a GCS until ``stop`` is set (or ``duration_s`` of simulated time).

    Parameters
    ----------
    sim : SimFleet
    gcs_url : str
        ``udpout:HOST:PORT``, ``udpin:HOST:PORT`` or ``serial:DEVICE:BAUD``.
    clock : PacedClock
        Simulated time; the physics is stepped to it.
    stop : asyncio.Event
    duration_s : float, optional
        Stop when the clock reaches ``sim.t_s + duration_s`` at the start.
    on_ready : callable, optional
        Called with ``[(url, local address), ...]`` once the links are open.
    max_wait_wall_s : float
        Longest wall-clock pause between two turns of the loop.

    Raises
    ------
    gcs.link.transports.TransportError, gcs.link.urls.LinkUrlError
        When a link cannot be opened.
    """
    urls = _link_urls(gcs_url, len(sim.cores))
    links: list[Link] = []
    try:
        if len(urls) == 1 and len(sim.cores) > 1:

            def on_shared(data: bytes, addr: object) -> None:
                now = clock.now()
                for core in sim.cores:
                    core.receive(data, now)

            link = await open_link(urls[0], on_shared)
            links = [link] * len(sim.cores)
        else:
            for core, url in zip(sim.cores, urls):

                def on_data(data: bytes, addr: object, core: VehicleCore = core) -> None:
                    core.receive(data, clock.now())

                links.append(await open_link(url, on_data))
        if on_ready is not None:
            ready = []
            for url, link in zip(urls * len(sim.cores) if len(urls) == 1 else urls, links):
                ready.append(
                    (url, link.url.device if isinstance(link, SerialLink) else link.local_address)
                )
            on_ready(ready)
        await drive(
            sim,
            [_BoatLink(link) for link in links],
            clock,
            stop,
            duration_s=duration_s,
            max_wait_wall_s=max_wait_wall_s,
        )
    finally:
        for link in dict.fromkeys(links):
            link.close()


__all__ = ["serve"]
