"""``oceano sim``'s transport: the SITL fleet (:class:`simulator.fleet.SimFleet`) over real links.

:func:`serve` opens one link per boat with :func:`gcs.link.transports.open_link`
(``udpout:HOST:PORT``: every boat its own socket and source port, all sending to the GCS;
``udpin:HOST:PORT``: boat ``k`` listens on ``PORT + k``; ``serial:DEV:BAUD``: all boats
share the port, as boats share a radio modem), hands what arrives to the boats' cores and
lets :func:`simulator.fleet.drive` pace the fleet on a :class:`~simulator.clock.PacedClock`.

With ``link_stamps`` (``oceano sim --link-stamps``, for a relay run with ``oceano link --stamps``)
every datagram a boat sends is stamped with the time its transmitter meant it to start
(:func:`simulator.radio_relay.stamp_datagram`: its simulated time on the PacedClock mapped to
CLOCK_MONOTONIC), and a stamped datagram that arrives is handed to the boat's core at the time it
says the radio delivered it, believed up to ``stamp_bound_wall_s`` before now (the relay holds
what it delivers, and this loop may read it late, behind a physics step): the boat's slot phase
comes from when the beacon reached its radio, not from when this process got round to reading it.
Plain datagrams are timed at arrival. A serial link carries a byte stream: no stamps on it.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable

from gcs.link.transports import Link, SerialLink, open_link
from gcs.link.urls import parse_url
from simulator.clock import PacedClock
from simulator.errors import RelayError, SimulatorParameterError
from simulator.fleet import SimFleet, drive
from simulator.radio_relay import read_stamp, stamp_datagram
from simulator.vehicle import VehicleCore

log = logging.getLogger("oceano.sim")


def _link_urls(gcs_url: str, n: int) -> list[str]:
    u = parse_url(gcs_url)
    if u.scheme == "udpin":
        return [f"udpin:{u.host}:{u.port + k if u.port else 0}" for k in range(n)]
    if u.scheme == "udpout":
        return [f"udpout:{u.host}:{u.port}"] * n
    return [str(u)]


class _Stamps:
    """Simulated time on the PacedClock to and from CLOCK_MONOTONIC, for the stamps."""

    def __init__(self, clock: PacedClock, bound_wall_s: float) -> None:
        self.clock = clock
        self.bound_wall_s = bound_wall_s
        self.refused = 0

    def wall_of(self, t_s: float) -> float:
        return time.monotonic() - (self.clock.now() - t_s) / self.clock.speed

    def received(self, data: bytes) -> tuple[float, bytes] | None:
        """``(simulated time, burst)`` of what arrived; None for a malformed stamp (counted)."""
        now = self.clock.now()
        try:
            at, burst = read_stamp(data)
        except RelayError as exc:
            self.refused += 1
            if self.refused == 1:  # once; the total when the run ends
                log.warning("a received datagram refused: %s", exc)
            return None
        if at is None:
            return now, burst
        ago_wall_s = min(max(time.monotonic() - at, 0.0), self.bound_wall_s)
        return now - ago_wall_s * self.clock.speed, burst


class _BoatLink:
    """An open link as the fleet sees it (:class:`simulator.fleet.BoatLink`)."""

    def __init__(self, link: Link, stamps: _Stamps | None = None) -> None:
        self.link = link
        self.stamps = stamps

    @property
    def ready(self) -> bool:
        # A listening link answers whoever sent last: until somebody has, there is nobody.
        return not (self.link.url.scheme == "udpin" and self.link.last_peer is None)

    def send(self, data: bytes, at_s: float) -> bool:
        if self.stamps is not None:
            data = stamp_datagram(data, self.stamps.wall_of(at_s))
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
    link_stamps: bool = False,
    stamp_bound_wall_s: float = 0.25,
    catch_up_wall_s: float = 0.015,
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
    link_stamps : bool
        Stamp what the boats send and read the stamps of what they receive (UDP links only; see
        the module docstring).
    stamp_bound_wall_s : float
        How far before now a received stamp is believed (wall s): the relay's hold
        (``oceano link --stamp-bound``) and this loop's own lateness.
    catch_up_wall_s : float
        With ``link_stamps``: how far back a late turn polls the boats from, for the stamps (wall
        s, :func:`simulator.fleet.drive`): inside the relay's default bound (20 ms: it believes no
        older stamp), with room for the datagram's way there. Further back, a frame would be
        clamped to the bound, off its slot, into another station's.

    Raises
    ------
    gcs.link.transports.TransportError, gcs.link.urls.LinkUrlError
        When a link cannot be opened.
    """
    urls = _link_urls(gcs_url, len(sim.cores))
    stamps = _Stamps(clock, stamp_bound_wall_s) if link_stamps else None

    def arrived(data: bytes) -> tuple[float, bytes] | None:
        """``(simulated time, burst)`` of a datagram (its stamp's, or now); None if refused."""
        return (clock.now(), data) if stamps is None else stamps.received(data)

    if stamps is not None and parse_url(gcs_url).scheme not in ("udpin", "udpout"):
        raise SimulatorParameterError(
            f"link stamps on {gcs_url!r}: only a UDP link carries datagrams to stamp"
        )
    links: list[Link] = []
    try:
        if len(urls) == 1 and len(sim.cores) > 1:

            def on_shared(data: bytes, addr: object) -> None:
                got = arrived(data)
                if got is not None:
                    for core in sim.cores:
                        core.receive(got[1], got[0])

            link = await open_link(urls[0], on_shared)
            links = [link] * len(sim.cores)
        else:
            for core, url in zip(sim.cores, urls):

                def on_data(data: bytes, addr: object, core: VehicleCore = core) -> None:
                    got = arrived(data)
                    if got is not None:
                        core.receive(got[1], got[0])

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
            [_BoatLink(link, stamps) for link in links],
            clock,
            stop,
            duration_s=duration_s,
            max_wait_wall_s=max_wait_wall_s,
            catch_up_wall_s=catch_up_wall_s if stamps is not None else 0.0,
        )
    finally:
        if stamps is not None and stamps.refused:
            log.warning("%d received datagrams refused (malformed stamps)", stamps.refused)
        for link in dict.fromkeys(links):
            link.close()


__all__ = ["serve"]
