"""Soundings end to end on one simulated clock: each SITL boat's multibeam over the seabed, its
on-board grid, OCEANO_DEPTH_CELLS in the plan's depth slot over the lossy radio, the GCS core's
Soundings actions, and the live grid they build (gcs.sitl.harness: no sockets, no wall clock)."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import box

from dialect.soundings import cell_centre
from gcs.core import CoreConfig, GcsCore, Soundings
from gcs.core.linkplan import SURVEY_DEPTH_BYTES_PER_S
from gcs.sitl.harness import Harness
from gcs.survey.grid import LiveGrid
from planner import bundled_mission_path, load_mission
from simulator.fleet import SimFleet
from simulator.radio import RadioChannel, RadioParams
from simulator.seabed import limfjord_seabed
from simulator.sonar import SonarSpec

MISSION = load_mission(bundled_mission_path())
SECONDS = 150.0


@pytest.fixture(scope="module")
def run() -> dict:
    seabed = limfjord_seabed(MISSION.origin)
    core = GcsCore(CoreConfig(origin=MISSION.origin, depth_bytes_per_s=SURVEY_DEPTH_BYTES_PER_S))
    sim = SimFleet(2, MISSION.origin, mission=MISSION, seed=5, seabed=seabed, sonar=SonarSpec())
    h = Harness(core, sim, RadioChannel(RadioParams(loss_p=0.05), seed=5), keep_states=False)
    grid = LiveGrid(5.0, "1a", box(-1500.0, -800.0, 1500.0, 800.0))
    got: list[tuple[float, Soundings]] = []

    def on_action(a, t_s: float) -> None:
        if isinstance(a, Soundings):
            got.append((t_s, a))
            grid.add(a.report.cells, a.horizontal_sigma_m, a.report.cell_m)

    h.on_action = on_action
    h.run(SECONDS)
    return {"sim": sim, "got": got, "grid": grid, "seabed": seabed}


def test_every_boat_s_cells_reach_the_gcs_on_its_clock(run) -> None:
    got, sim = run["got"], run["sim"]
    for k, sounder in enumerate(sim.sounders):
        mine = [(t, a) for t, a in got if a.vid == sim.cores[k].sysid]
        cells = sum(len(a.report.cells) for _, a in mine)
        # 5 % loss, the frames of the last turns still queued: most, not all, of what it closed.
        assert cells >= 0.6 * sounder.counts["cells"], (cells, sounder.counts)
        for t, a in mine:
            # The report's time (the boat's clock, aligned) is before its arrival, by the frame's
            # wait for enough cells or its turn in the depth slot (at most ~12 s + a cycle).
            assert t - 15.0 <= a.t_s <= t + 1e-6, (t, a.t_s)
            assert 0.0 < a.horizontal_sigma_m < 2.0


def test_the_live_grid_is_the_seabed(run) -> None:
    grid, seabed = run["grid"], run["seabed"]
    layers = grid.layers()
    has = layers.hits >= 20
    assert has.sum() > 200
    x, y = np.meshgrid(layers.x_m(), layers.y_m())
    err = layers.depth_m[has] - seabed.depth_m(x[has], y[has])
    assert np.percentile(np.abs(err), 95) < 0.1, np.percentile(np.abs(err), 95)
    i, j = np.nonzero(has)
    cx, cy = cell_centre(int(layers.i0 + j[0]), int(layers.j0 + i[0]))
    assert (cx, cy) == (x[i[0], j[0]], y[i[0], j[0]])
