"""The whole system in one process on one simulated clock: GCS core, SITL boats, the radio.

No sockets and no wall clock: the GCS's sans-IO core, the boats' vehicle cores and the radio
channel model exchange bytes on a :class:`~simulator.clock.SimClock`, so a mission over a lossy
half-duplex link runs many times faster than real time and is reproducible for a seed. Used by
tests and by the link-fault benchmark; the real-process runs (``oceano demo``) check the same
behaviour over sockets.

Fault injection: :attr:`Harness.gcs_muted` and :attr:`Harness.muted_boats` switch a
transmitter off (its frames never reach the channel) to model a lost GCS or a silent boat,
and :meth:`Harness.inject` puts a third station's frames on the air at a given time, an
attacker on the link (they reach the boats, and collide like any other frame).
:meth:`Harness.add_gcs` puts a second GCS core on the channel, a standby beside the first: it
hears what the boats send, and its frames go on the air from its own station.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass, field

import numpy as np

from gcs.core import Publish, Send
from simulator.fleet import SimFleet
from simulator.radio import RadioChannel, RadioParams


@dataclass
class HarnessStats:
    uplink_frames: int = 0
    downlink_frames: int = 0
    delivered_to_gcs: int = 0
    delivered_to_boats: int = 0
    states: int = 0
    published: list = field(default_factory=list)
    injected: int = 0
    muted_frames: int = 0


class Harness:
    """Run ``gcs_core`` (a :class:`gcs.core.GcsCore`) against ``sim`` through ``radio``.

    ``dt_s`` is the loop's step: every step the boats' physics advances, each core is polled,
    frames go on the channel, and what the channel delivers is handed to the other side.
    """

    def __init__(
        self,
        gcs_core,
        sim: SimFleet,
        radio: RadioChannel | None = None,
        dt_s: float = 0.005,
        keep_states: bool = True,
    ) -> None:
        self.gcs = gcs_core
        self.sim = sim
        self.radio = radio or RadioChannel(RadioParams())
        self.dt_s = dt_s
        self.t_s = sim.t_s
        self.stats = HarnessStats()
        self.keep_states = keep_states
        self.gcs.add_link("radio", datagram=True)
        self.on_action = None
        #: While True the GCS's frames are not sent (a GCS outage, as the boats see it).
        self.gcs_muted = False
        #: System ids of boats whose transmitters are off.
        self.muted_boats: set[int] = set()
        self._injections: list[tuple[float, int, bytes, bool]] = []
        self._n_injections = 0
        #: Further GCS cores on the channel (:meth:`add_gcs`), each its own radio station.
        self.others: list = []
        #: Frames each further GCS core sent, by its index in :attr:`others`.
        self.others_uplink: list[int] = []

    def inject(
        self,
        data: bytes,
        at_s: float | None = None,
        *,
        via_radio: bool = True,
        station: object = "attacker",
    ) -> None:
        """Have ``station`` transmit ``data`` to the boats at ``at_s`` (default: the next step).

        With ``via_radio`` the frame goes on the channel (airtime, loss, collisions); without,
        it is handed to every boat directly at that time.
        """
        t = self.t_s if at_s is None else float(at_s)
        heapq.heappush(self._injections, (t, self._n_injections, bytes(data), via_radio, station))
        self._n_injections += 1

    def _inject_due(self) -> None:
        while self._injections and self._injections[0][0] <= self.t_s + 1e-12:
            _, _, data, via_radio, station = heapq.heappop(self._injections)
            self.stats.injected += 1
            if via_radio:
                self.radio.transmit(self.t_s, "gcs", data, station=station)
            else:
                for core in self.sim.cores:
                    core.receive(data, self.t_s)

    def add_gcs(self, core) -> None:
        """Another GCS core on the same channel (station ``("gcs", k)``), e.g. a standby."""
        core.add_link("radio", datagram=True)
        self.others.append(core)
        self.others_uplink.append(0)

    def _run_others(self, deliveries: list) -> None:
        for k, core in enumerate(self.others):
            actions = core.tick(self.t_s)
            for d in deliveries:
                actions += core.receive("radio", "relay", d.data, d.t_s)
            for a in actions:
                if isinstance(a, Send):
                    self.radio.transmit(self.t_s, "gcs", a.data, station=("gcs", k + 1))
                    self.others_uplink[k] += 1

    def run(self, duration_s: float) -> HarnessStats:
        end = self.t_s + duration_s
        while self.t_s < end - 1e-9:
            self.t_s = round(self.t_s + self.dt_s, 9)
            self.sim.advance_to(self.t_s)
            for i, core in enumerate(self.sim.cores):
                if not self.sim.on(i, self.t_s):
                    continue  # not switched on yet
                for frame in core.poll(self.t_s):
                    if core.sysid in self.muted_boats:
                        self.stats.muted_frames += 1
                        continue
                    self.radio.transmit(self.t_s, "boats", frame, station=("boat", core.sysid))
                    self.stats.downlink_frames += 1
            self._inject_due()
            actions = self.gcs.tick(self.t_s)
            deliveries = self.radio.deliveries(self.t_s)
            if self.others:
                self._run_others([d for d in deliveries if d.side == "gcs"])
            for d in deliveries:
                if d.side == "gcs":
                    self.stats.delivered_to_gcs += 1
                    actions += self.gcs.receive("radio", "relay", d.data, d.t_s)
                else:
                    self.stats.delivered_to_boats += 1
                    for i, core in enumerate(self.sim.cores):  # radio is broadcast
                        if self.sim.on(i, d.t_s):
                            core.receive(d.data, d.t_s)
            for a in actions:
                if isinstance(a, Send):
                    if self.gcs_muted:
                        self.stats.muted_frames += 1
                    else:
                        self.radio.transmit(self.t_s, "gcs", a.data, station="gcs")
                        self.stats.uplink_frames += 1
                elif isinstance(a, Publish) and a.what == "state":
                    self.stats.states += 1
                    if self.keep_states:
                        self.stats.published.append(a.payload)
                if self.on_action is not None:
                    self.on_action(a, self.t_s)
        return self.stats


def truth_at(sim: SimFleet, i: int, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Boat ``i``'s true local position at its own times since boot ``t_s``."""
    log = sim.truth(i)
    core = sim.cores[i]
    tt = log.t_s - core.boot_s
    return np.interp(t_s, tt, log.x_m - core.frame.offset[0]), np.interp(
        t_s, tt, log.y_m - core.frame.offset[1]
    )
