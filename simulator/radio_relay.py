"""The radio relay without sockets: the core that ``oceano link`` runs between its two sides.

:class:`RelayCore` is sans-IO: datagrams (or a serial device's reads) in, with the time they
arrived, on which side, from which address, and datagrams (writes) out, to which address, when.
Each datagram is one radio burst, handed to the radio model (any profile of
:mod:`simulator.radio`: the transparent channel, SiK, XBee). A delivery meant for one station
(a SiK radio's RADIO_STATUS to its own host, an XBee unicast) goes to that station's address
alone. A boat is identified by its source address, which is also its radio station, so
boats collide with each other and with the GCS but never with themselves; frames for the
boats side go to every boat address heard so far, frames for the GCS side to every GCS address
heard (a standby GCS beside the primary registers its radio with an empty datagram) (a radio is
a broadcast medium; MAVLink's target ids sort out the rest). The sockets, the URLs and the wall
clock are the shell's
(:mod:`gcs.sitl.relay`).
"""

from __future__ import annotations

import math

from simulator.radio import BOATS, RadioModel

#: A UDP peer ``(host, port)``, or a serial device's path.
Address = tuple[str, int] | str


class RelayCore:
    """Radio relay logic without sockets.

    Parameters
    ----------
    channel : RadioModel
        The radio (:func:`simulator.radio.make_radio`).
    gcs_peer : (host, port), optional
        Fixed GCS address (``udpout``); otherwise learnt from what the GCS sends.
    boats_peer : (host, port), optional
        Fixed boat address (``udpout`` on the boats side).
    """

    def __init__(
        self,
        channel: RadioModel,
        gcs_peer: Address | None = None,
        boats_peer: Address | None = None,
    ) -> None:
        self.channel = channel
        self.gcs_peers: list[Address] = [gcs_peer] if gcs_peer else []
        self.boat_peers: list[Address] = [boats_peer] if boats_peer else []
        self.pty_dropped = 0  # bytes a pty side could not take (the shell counts them)
        self.pty_replugs = 0  # pty sides unplugged and plugged in again

    def datagram_received(self, t_s: float, side: str, addr: Address, data: bytes) -> None:
        """A datagram arrived from ``addr`` on ``side`` at ``t_s``."""
        peers = self.boat_peers if side == BOATS else self.gcs_peers
        if addr not in peers:
            peers.append(addr)
        if not data:
            # An empty datagram only says "I listen here" (a standby GCS's radio): nothing on the
            # air.
            return
        self.channel.transmit(t_s, side, data, station=(side, addr))

    def poll(self, t_s: float) -> list[tuple[str, Address, bytes]]:
        """Datagrams to send now: ``(side, address, data)``."""
        out: list[tuple[str, Address, bytes]] = []
        for d in self.channel.deliveries(t_s):
            peers = self.boat_peers if d.side == BOATS else self.gcs_peers
            if d.to is not None:
                # A station is (side, address): the one host this delivery is for.
                to = d.to[1] if isinstance(d.to, tuple) and len(d.to) == 2 else d.to
                peers = [a for a in peers if a == to]
            out.extend((d.side, addr, d.data) for addr in peers)
        return out

    def next_event_s(self) -> float | None:
        """When :meth:`poll` should next be called (None: when something arrives)."""
        return self.channel.next_event_s()


def stats_report(core: RelayCore, elapsed_s: float, speed: float = 1.0) -> dict:
    """Statistics of a relay run as a JSON-ready dictionary.

    ``speed``: the relay emulated the radio ``speed`` times faster than the wall clock (its baud
    times ``speed``); ``elapsed_s`` is wall seconds. Times, rates and capacity are reported in
    simulated seconds (wall times ``speed``), so they read as the real radio's.
    """
    d = core.channel.stats.as_dict(
        elapsed_s if elapsed_s > 0 and math.isfinite(elapsed_s) else None
    )
    for key in ("airtime_s", "busy_s", "elapsed_s"):
        if key in d:
            d[key] = d[key] * speed
    if "throughput_bytes_per_s" in d:
        d["throughput_bytes_per_s"] = d["throughput_bytes_per_s"] / speed
    d["capacity_bytes_per_s"] = core.channel.capacity_bytes_per_s / speed
    d["pty_dropped"] = core.pty_dropped
    d["pty_replugs"] = core.pty_replugs
    d["speed"] = speed
    d["clock"] = "simulated"
    d["boat_peers"] = [_peer(a) for a in core.boat_peers]
    d["gcs_peers"] = [_peer(a) for a in core.gcs_peers]
    return d


def _peer(addr: Address) -> str:
    return addr if isinstance(addr, str) else f"{addr[0]}:{addr[1]}"


__all__ = ["Address", "RelayCore", "stats_report"]
