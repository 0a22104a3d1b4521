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
from gcs.demo.analysis import cross_track_by_path_m, mission_cross_track_m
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
        h.run(
            0.1
        )  # assigned at its first fused state, as `oceano gcs` assigns a configured mission
    _, actions = core.command(
        {
            "verb": "assign",
            "vessel": 1,
            "waypoints": [[-30.0, -36.0], [-30.0, -80.0]],
            "start": True,
        },
        h.t_s,
    )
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
    truth = {
        "t_s": log.t_s - boat.boot_s,
        "x_m": log.x_m - boat.frame.offset[0],
        "y_m": log.y_m - boat.frame.offset[1],
    }
    xte = mission_cross_track_m(truth, path, finished_at)
    # Planned from its position alone: max 4.96 m, RMS 1.30 m on this run;
    # from its pose 0.54 m, 0.19 m.
    assert xte.max() < 1.0, xte.max()
    assert float(np.sqrt(np.mean(xte**2))) < 0.3
    # The boat moved off along its path, metres of it (not a path that left it where it lay).
    assert np.hypot(log.x_m[-1] + 30.0, log.y_m[-1] + 80.0) < 3.0


def test_the_mission_cross_track_ends_where_the_mission_ends() -> None:
    path = {"x_m": np.array([0.0, 10.0]), "y_m": np.array([0.0, 0.0])}
    truth = {
        "t_s": np.array([0.0, 1.0, 2.0, 3.0]),
        "x_m": np.array([0.0, 5.0, 10.0, 10.0]),
        "y_m": np.array([0.1, -0.2, 0.0, 2.5]),
    }  # holding station after t = 2 s, drifted 2.5 m
    assert mission_cross_track_m(truth, path, 2.0).max() == 0.2
    assert (
        mission_cross_track_m(truth, path).max()
        == cross_track_error(truth["x_m"], truth["y_m"], path["x_m"], path["y_m"]).max()
        == 2.5
    )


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
    bearing = math.atan2(
        payload["y_m"][1] - payload["y_m"][0], payload["x_m"][1] - payload["x_m"][0]
    )
    assert abs(bearing - math.atan2(-36.0, -30.0)) < 0.1
    assert [a for a in actions if isinstance(a, Notice) and "not the vessel's heading" in a.text]


def test_a_replanned_boat_s_cross_track_is_taken_against_the_path_in_force() -> None:
    # A survey boat sails path 1 east along y = 0, its lines move at t = 2 s and path 2 takes
    # it north along x = 20; it finishes path 2 at t = 5 s and drifts off while holding station.
    paths = {
        1: {"x_m": np.array([0.0, 40.0]), "y_m": np.array([0.0, 0.0])},
        2: {"x_m": np.array([20.0, 20.0]), "y_m": np.array([0.0, 40.0])},
    }
    truth = {
        "t_s": np.arange(7.0),
        "x_m": np.array([0.0, 10.0, 20.0, 20.3, 19.8, 20.0, 26.0]),
        "y_m": np.array([0.2, -0.1, 0.0, 10.0, 20.0, 30.0, 30.0]),
    }
    states = {
        "t_s": np.array([0.5, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0]),
        "path_id": np.array([-1, 1, 2, 2, 2, 2, 2]),
        "finished": np.array([False, False, False, False, False, True, True]),
    }
    xte = cross_track_by_path_m(truth, paths, states)
    # t = 0 and 1 against path 1 (before any state named one: the first), 2..4 against path 2;
    # 5 and 6 are after the finish.
    assert xte.size == 5
    assert np.isclose(xte.max(), 0.3), xte
    assert (
        cross_track_error(
            truth["x_m"][:5], truth["y_m"][:5], paths[2]["x_m"], paths[2]["y_m"]
        ).max()
        > 9.0
    )


def test_around_a_change_of_path_the_boat_is_judged_against_the_paths_the_gcs_held() -> None:
    # A state names the path the GCS held when it fused the sample, some simulated seconds after
    # the sample's own time on a loaded machine: here path 2 (north along x = 20) shows from the
    # state of t = 1 on, while the boat still sails path 1 (east along y = 0) until t = 2.
    paths = {
        1: {"x_m": np.array([0.0, 40.0]), "y_m": np.array([0.0, 0.0])},
        2: {"x_m": np.array([20.0, 20.0]), "y_m": np.array([0.0, 40.0])},
    }
    truth = {
        "t_s": np.arange(6.0),
        "x_m": np.array([0.0, 10.0, 20.0, 20.2, 20.0, 30.0]),
        "y_m": np.array([0.1, 0.0, 0.0, 10.0, 20.0, 15.0]),
    }
    states = {
        "t_s": np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0]),
        "path_id": np.array([1, 2, 2, 2, 2, 2]),
        "finished": np.zeros(6, bool),
    }
    # Judged only against the path each state names, the boat at (10, 0) reads 10 m off.
    assert np.isclose(cross_track_by_path_m(truth, paths, states, switch_s=0.0)[1], 10.0)
    xte = cross_track_by_path_m(truth, paths, states, switch_s=2.0)
    assert np.allclose(xte[:5], [0.1, 0.0, 0.0, 0.2, 0.0]), xte
    # Off both paths, the boat reads off (10 m from path 2, 15 m from path 1).
    assert np.isclose(xte[5], 10.0), xte


def test_a_replanned_path_s_first_window_starts_where_the_moving_boat_already_is() -> None:
    from dialect.messages import WINDOW_NEW_PATH, PathAck, Result
    from gcs.uplink import PathUplink

    xs = np.arange(0.0, 200.0, 2.0)
    pts = np.column_stack([xs, np.zeros_like(xs), np.full(xs.size, 2.0)])
    up = PathUplink(1, 6, pts)
    assert up.start_near(0.4, 0.3) == 0  # at the start, where a path planned from its pose begins
    assert up.start_near(31.0, 12.0) == 0  # not on the path
    first, _ = up.next_frame(0.0, 1.0, 0.01)
    assert first.first_index == 0
    # 31 m on along it (the window was lost, or waited for the slot): the retry starts at 30 m.
    assert up.start_near(31.0, 0.4) == 15
    retry, _ = up.next_frame(10.0, 1.0, 0.01)
    assert (
        retry.first_index == 15
        and retry.flags & WINDOW_NEW_PATH
        and len(retry.points) == len(first.points)
    )
    assert retry.points[0, 0] == 30.0 and up.details()["points_skipped"] == 15
    up.on_ack(PathAck(6, 15, retry.end_index, 16, Result.ACCEPTED), 10.5)
    assert up.windows_acked == 1
    assert up.start_near(80.0, 0.0) == 0  # the boat holds the path: windows follow its progress
