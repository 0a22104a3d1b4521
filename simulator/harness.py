"""The whole system in one process on one simulated clock: GCS core, SITL boats, the radio.

No sockets and no wall clock: the GCS's sans-IO core, the boats' vehicle cores and the radio
channel model exchange bytes on a :class:`~simulator.clock.SimClock`, so a mission over a lossy
half-duplex link runs many times faster than real time and is reproducible for a seed. Used by
tests and by the link-fault benchmark; the real-process runs (``oceano demo``) check the same
behaviour over sockets.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from simulator.radio import RadioChannel, RadioParams
from simulator.vehicle_io import SimFleet


@dataclass
class HarnessStats:
    uplink_frames: int = 0
    downlink_frames: int = 0
    delivered_to_gcs: int = 0
    delivered_to_boats: int = 0
    states: int = 0
    published: list = field(default_factory=list)


class Harness:
    """Run ``gcs_core`` (a :class:`gcs.core.GcsCore`) against ``sim`` through ``radio``.

    ``dt_s`` is the loop's step: every step the boats' physics advances, each core is polled,
    frames go on the channel, and what the channel delivers is handed to the other side.
    """

    def __init__(self, gcs_core, sim: SimFleet, radio: RadioChannel | None = None, dt_s: float = 0.005,
                 keep_states: bool = True) -> None:
        self.gcs = gcs_core
        self.sim = sim
        self.radio = radio or RadioChannel(RadioParams())
        self.dt_s = dt_s
        self.t_s = sim.t_s
        self.stats = HarnessStats()
        self.keep_states = keep_states
        self.gcs.add_link("radio", datagram=True)
        self.on_action = None

    def run(self, duration_s: float) -> HarnessStats:
        from gcs.core import Publish, Send

        end = self.t_s + duration_s
        while self.t_s < end - 1e-9:
            self.t_s = round(self.t_s + self.dt_s, 9)
            self.sim.advance_to(self.t_s)
            for i, core in enumerate(self.sim.cores):
                for frame in core.poll(self.t_s):
                    self.radio.transmit(self.t_s, "boats", frame, station=("boat", core.sysid))
                    self.stats.downlink_frames += 1
            actions = self.gcs.tick(self.t_s)
            for d in self.radio.deliveries(self.t_s):
                if d.side == "gcs":
                    self.stats.delivered_to_gcs += 1
                    actions += self.gcs.receive("radio", "relay", d.data, d.t_s)
                else:
                    self.stats.delivered_to_boats += 1
                    for core in self.sim.cores:  # radio is broadcast
                        core.receive(d.data, d.t_s)
            for a in actions:
                if isinstance(a, Send):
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
    return np.interp(t_s, tt, log.x_m - core._offset[0]), np.interp(t_s, tt, log.y_m - core._offset[1])
