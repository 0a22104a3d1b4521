"""Tracks that hold from the first metre (issue 15): a boat at rest heading away from its path's
first leg, assigned a mission, in process on the simulated clock (GCS core, SITL boat, radio).

Before the GCS planned from the boat's heading the path left on the bearing to the first
waypoint; the boat, lying east with its path leaving south-west (as the demo's boats do),
swung 4.6-5.2 m off it in the first 15 s. The measure is the demo's: the true track against
the planned path from the first true sample to the end of the mission.
"""

from __future__ import annotations

import math

import numpy as np

from gcs.core import CoreConfig, GcsCore, Notice, Publish
from gcs.demo.analysis import mission_cross_track_m
from gcs.sitl.harness import Harness
from planner import GeoOrigin
from simulator.fleet import SimFleet
from simulator.paths import cross_track_error
from simulator.radio import RadioChannel, RadioParams

ORIGIN = GeoOrigin(57.0525, 9.9270)


def test_a_boat_heading_away_from_its_path_tracks_it_from_the_first_metre() -> None:
    core = GcsCore(CoreConfig(origin=ORIGIN))
    sim = SimFleet(1, ORIGIN, seed=3)  # at rest at (0, 0) m, heading east, disarmed in HOLD
    h = Harness(core, sim, RadioChannel(RadioParams(loss_p=0.05), seed=3), keep_states=False)
    while h.t_s < 10.0 and (1 not in core.vessels or core.vessels[1].fused is None):
        h.run(0.1)  # assigned at its first fused state, as `oceano gcs` assigns a configured mission
    _, actions = core.command({"verb": "assign", "vessel": 1, "waypoints": [[-30.0, -36.0], [-30.0, -80.0]],
                               "start": True}, h.t_s)
    payload = next(a.payload for a in actions if isinstance(a, Publish) and a.what == "path")
    path = {k: np.asarray(payload[k]) for k in ("x_m", "y_m")}
    # The path leaves along the boat's heading (east), not on the 230° bearing to the waypoint.
    assert abs(math.atan2(path["y_m"][1] - path["y_m"][0], path["x_m"][1] - path["x_m"][0])) < 0.1
    finished_at = math.nan
    while h.t_s < 150.0 and not math.isfinite(finished_at):
        h.run(0.5)
        if sim.cores[0].guidance.progress.finished:
            finished_at = h.t_s - sim.cores[0].boot_s
    assert math.isfinite(finished_at), "the mission did not finish in 150 s"
    log, boat = sim.truth(0), sim.cores[0]
    truth = {"t_s": log.t_s - boat.boot_s, "x_m": log.x_m - boat._offset[0], "y_m": log.y_m - boat._offset[1]}
    xte = mission_cross_track_m(truth, path, finished_at)
    # Planned from its position alone: max 4.96 m, RMS 1.30 m on this run; from its pose 0.54 m, 0.19 m.
    assert xte.max() < 1.0, xte.max()
    assert float(np.sqrt(np.mean(xte ** 2))) < 0.3
    # The boat moved off along its path, metres of it (not a path that left it where it lay).
    assert np.hypot(log.x_m[-1] + 30.0, log.y_m[-1] + 80.0) < 3.0


def test_the_mission_cross_track_ends_where_the_mission_ends() -> None:
    path = {"x_m": np.array([0.0, 10.0]), "y_m": np.array([0.0, 0.0])}
    truth = {"t_s": np.array([0.0, 1.0, 2.0, 3.0]), "x_m": np.array([0.0, 5.0, 10.0, 10.0]),
             "y_m": np.array([0.1, -0.2, 0.0, 2.5])}  # holding station after t = 2 s, drifted 2.5 m
    assert mission_cross_track_m(truth, path, 2.0).max() == 0.2
    assert mission_cross_track_m(truth, path).max() == cross_track_error(truth["x_m"], truth["y_m"],
                                                                         path["x_m"], path["y_m"]).max() == 2.5


def test_a_start_turn_outside_the_geofence_falls_back_to_the_bearing_and_says_so() -> None:
    from shapely.geometry import box

    core = GcsCore(CoreConfig(origin=ORIGIN))
    sim = SimFleet(1, ORIGIN, seed=4)  # at rest at (0, 0) m, heading east
    h = Harness(core, sim, RadioChannel(RadioParams(loss_p=0.0), seed=4), keep_states=False)
    while h.t_s < 10.0 and (1 not in core.vessels or core.vessels[1].fused is None):
        h.run(0.1)
    wps = np.array([[-30.0, -36.0], [-30.0, -80.0]])
    posed = core.assign_path(1, wps)
    assert not [a for a in posed if isinstance(a, Notice) and "heading" in a.text]
    # The water ends 2 m east of the boat: a turn from its heading (east) would leave it.
    actions = core.assign_path(1, wps, geofence=box(-200.0, -200.0, 2.0, 200.0))
    payload = next(a.payload for a in actions if isinstance(a, Publish) and a.what == "path")
    assert max(payload["x_m"]) < 2.0
    bearing = math.atan2(payload["y_m"][1] - payload["y_m"][0], payload["x_m"][1] - payload["x_m"][0])
    assert abs(bearing - math.atan2(-36.0, -30.0)) < 0.1
    assert [a for a in actions if isinstance(a, Notice) and "not the vessel's heading" in a.text]
