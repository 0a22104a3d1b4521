"""Three SITL boats sail the Limfjord mission through the GCS core over the radio model, in process.

Deterministic and about 8 s of wall time for 600 simulated seconds: every mission completes
to its last sub-waypoint, the fused estimate beats raw GNSS, and once the link plan is in
force nothing collides.
"""

from __future__ import annotations

import numpy as np

from gcs.core import CoreConfig, GcsCore
from gcs.sitl.harness import Harness, truth_at
from planner import bundled_mission_path, load_mission
from simulator.fleet import SimFleet
from simulator.radio import RadioChannel, RadioParams


def test_three_boats_complete_the_limfjord_mission_over_a_lossy_link() -> None:
    mission = load_mission(bundled_mission_path())
    core = GcsCore(CoreConfig(origin=mission.origin))
    sim = SimFleet(3, mission.origin, seed=1)
    radio = RadioChannel(RadioParams(loss_p=0.05), seed=1)
    h = Harness(core, sim, radio)
    h.run(20.0)
    for s in (1, 2, 3):
        core.command(
            {
                "verb": "assign",
                "sysid": s,
                "mission": str(bundled_mission_path()),
                "offset_m": [0, 8 * (s - 1)],
                "start": True,
            },
            h.t_s,
        )
    h.run(100.0)
    collisions_after_setup = radio.stats.collisions
    h.run(500.0)
    for v in core.vessels.values():
        assert v.path.finished, (v.sysid, v.path.current_index, v.path.total)
    assert radio.stats.collisions == collisions_after_setup  # the slots hold
    for i in range(3):
        st = [p for p in h.stats.published if p["sysid"] == i + 1]
        t = np.array([p["t_s"] for p in st])
        tx, ty = truth_at(sim, i, t)
        err = np.hypot(np.array([p["x_m"] for p in st]) - tx, np.array([p["y_m"] for p in st]) - ty)
        assert np.sqrt(np.mean(err**2)) < 0.3  # raw GNSS: 0.5 m per axis, 0.7 m
