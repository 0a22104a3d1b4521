"""Guidance: window API, path following accuracy, failsafe and station keeping."""

import numpy as np
import pytest

from simulator.boat import Fleet
from simulator.dynamics import Environment
from simulator.errors import WindowError
from simulator.guidance import GuidanceParams, Mode, PathFollower, path_geometry
from simulator.paths import cross_track_error, demo_survey_path, filleted_path

PATH = demo_survey_path(speed_mps=2.0)


def _follow(fleet, path, window=None, t_max=900.0):
    fol = fleet.followers[0]
    if window is None:
        fol.load_window(1, **path.window(0, len(path)))
    else:
        fol.load_window(1, **path.window(0, window))
    while not fol.progress.finished and fleet.t_s < t_max:
        if window is not None:
            pr = fol.progress
            nxt = pr.last_index + 1
            if nxt < len(path) and pr.last_index - pr.current_index < window // 2:
                fol.load_window(1, **path.window(nxt, window))
        fleet.step()
    assert fol.progress.finished
    log = fleet.log.boat(0)
    m = log.mode == Mode.FOLLOW
    return cross_track_error(log.x_m[m], log.y_m[m], path.x_m, path.y_m), log


def test_path_following_with_sensor_noise_meets_the_issue_limits():
    fleet = Fleet(1, seed=3)  # default sensors: conventions' noise, GNSS dropouts
    e, log = _follow(fleet, PATH)
    rms, peak = float(np.sqrt(np.mean(e**2))), float(e.max())
    assert rms <= 0.5 and peak <= 2.0
    # Speed is held at the 2 m/s of the plan once up to speed.
    cruise = (log.t_s > 10) & (log.speed_ref_mps == 2.0)
    assert np.mean(log.speed_mps[cruise]) == pytest.approx(2.0, abs=0.05)


def test_following_window_by_window_with_current_and_gusts():
    env = Environment.with_gusts(
        current_enu_mps=(0.15, -0.1), wind_enu_mps=(4.0, 3.0), gust_std=0.25, seed=5
    )
    fleet = Fleet(1, seed=4, env=env)
    e, _ = _follow(fleet, PATH, window=40)
    assert np.sqrt(np.mean(e**2)) <= 0.5 and e.max() <= 2.0


def test_window_append_replace_and_progress():
    fol = PathFollower()
    pr = fol.load_window(9, **PATH.window(0, 30))
    assert (pr.path_id, pr.first_index, pr.last_index, pr.mode) == (9, 0, 29, Mode.FOLLOW)
    for k in range(20):  # walk the boat along the path
        fol.update(
            k * 0.5, np.array([PATH.x_m[k] + 0.5, PATH.y_m[k] + 0.01]), np.array([2.0, 0.0]), 0.0
        )
    pr = fol.progress
    assert pr.current_index == 20
    pr = fol.load_window(9, **PATH.window(25, 30))  # overlap: replace from 25 on
    assert pr.last_index == 54 and pr.current_index == 20 and pr.first_index <= 19
    with pytest.raises(WindowError, match="must start at <= 55"):
        fol.load_window(9, **PATH.window(60, 10))
    pr = fol.load_window(10, **PATH.window(100, 10))  # a new path replaces
    assert (pr.path_id, pr.first_index, pr.last_index, pr.current_index) == (10, 100, 109, 101)
    with pytest.raises(WindowError, match="y_m"):
        fol.load_window(1, 0, np.zeros(3), np.zeros(2), 1.0)


def test_geometry_of_a_circle_has_its_curvature():
    path = filleted_path(np.array([[0, 0], [100, 0], [100, 100]]), radius_m=10.0)
    s, _head, kappa = path_geometry(path.x_m, path.y_m)
    on_arc = path.curvature_1pm > 0
    assert np.median(kappa[on_arc]) == pytest.approx(0.1, rel=0.02)
    assert s[-1] == pytest.approx(200 - 20 + 10 * np.pi / 2, rel=1e-3)


def test_failsafe_finishes_held_subwaypoints_then_holds_then_resumes():
    fleet = Fleet(1, seed=8, guidance=GuidanceParams(gcs_timeout_s=3.0))
    fol = fleet.followers[0]
    fol.load_window(2, **PATH.window(0, 60))
    for _ in range(25):  # 5 s with the GCS alive
        fol.gcs_heartbeat(fleet.t_s)
        fleet.step()
    assert not fol.failsafe
    fleet.run(5.0)
    assert fol.failsafe and fol.progress.mode == Mode.FOLLOW  # still on the held window
    fleet.run(60.0)
    pr = fol.progress
    assert pr.finished and pr.mode == Mode.HOLD and pr.current_index == 59
    np.testing.assert_allclose(fol.hold_point, [PATH.x_m[59], PATH.y_m[59]])
    assert np.hypot(*(fleet.x[0, :2] - fol.hold_point)) < 4.0
    fol.gcs_heartbeat(fleet.t_s)
    assert not fol.failsafe and fol.progress.mode == Mode.HOLD  # nothing new to follow
    pr = fol.load_window(2, **PATH.window(60, 40))
    assert pr.mode == Mode.FOLLOW
    for _ in range(100):
        fol.gcs_heartbeat(fleet.t_s)
        fleet.step()
    assert fol.progress.current_index > 75


def test_station_keeping_in_a_current_stays_within_a_few_metres():
    env = Environment(current_enu_mps=np.array([0.15, 0.1]))
    fleet = Fleet(1, seed=9, env=env)
    fol = fleet.followers[0]
    fol.hold(5.0, 5.0)
    fleet.run(40.0)
    t0 = fleet.t_s
    fleet.run(240.0)
    log = fleet.log.boat(0)
    late = log.t_s >= t0
    d = np.hypot(log.x_m[late] - 5.0, log.y_m[late] - 5.0)
    assert d.max() < 5.0
    # It really drifts and re-approaches (thrust is off part of the time).
    assert np.mean(log.speed_ref_mps[late] == 0.0) > 0.2
    assert np.all(log.mode[late] == Mode.HOLD)
    fol.resume()
    assert fol.progress.mode == Mode.HOLD  # nothing held to resume: keep holding


def test_a_refused_window_leaves_the_held_path_untouched():
    """A window refused half-way (its first point repeats the last held one) changes nothing."""
    import numpy as np
    import pytest

    from simulator.errors import WindowError
    from simulator.guidance import GuidanceParams, PathFollower

    f = PathFollower(GuidanceParams())
    xs = np.arange(0.0, 20.0, 2.0)
    f.load_window(1, 0, xs, np.zeros_like(xs), np.full(xs.size, 2.0))
    before = f.progress
    with pytest.raises(WindowError):
        f.load_window(
            1, 10, np.array([18.0, 20.0]), np.zeros(2), np.full(2, 2.0)
        )  # 18 m repeats point 9
    assert f.progress == before
    out = f.update(0.0, np.array([1.0, 0.5]), np.array([2.0, 0.0]), 0.0)  # still follows (no crash)
    assert out.speed_mps > 0


@pytest.mark.parametrize("seed", [1, 2])
def test_a_boat_at_rest_pointing_away_turns_on_the_spot_before_it_sets_off(seed):
    """Heading 163° off its path (a hold that turned it towards home, say): it pivots first."""
    xs = np.arange(0.0, 61.0, 1.0)

    def worst(params):
        fleet = Fleet(
            1, seed=seed, guidance=params, x0=np.array([[0.0, 0.0, 0.0, np.pi - 0.3, 0.0]])
        )
        fol = fleet.followers[0]
        fol.load_window(1, 0, xs, np.zeros_like(xs), np.full(xs.size, 2.0))
        while not fol.progress.finished and fleet.t_s < 80.0:
            fleet.step()
        assert fol.progress.finished
        log = fleet.log.boat(0)
        return float(cross_track_error(log.x_m, log.y_m, xs, np.zeros_like(xs)).max())

    # Turning at speed, as before the pivot: 5.5 m off the path; pivoting: 0.3-0.5 m.
    assert worst(GuidanceParams(pivot_angle_rad=10.0, pivot_done_rad=0.2)) > 4.0
    assert worst(GuidanceParams()) < 0.8


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_boat_slows_to_stop_at_the_last_held_sub_waypoint_and_stays_pointing_on(seed):
    """The next window is late: the boat stops at the end of what it holds (it ran 1.1-1.3 m past
    at cruise speed before the cap), drifts there, and sets off along the path when it comes."""
    xs = np.arange(0.0, 200.0, 2.0)
    fleet = Fleet(1, seed=seed)
    fol = fleet.followers[0]
    fol.load_window(1, 0, xs[:40], np.zeros(40), np.full(40, 2.0))
    t_end, sent = None, False
    while fleet.t_s < 130.0:
        fleet.step()
        if t_end is None and fol.progress.finished:
            t_end = fleet.t_s
            assert fol.progress.mode == Mode.HOLD
        if t_end is not None and not sent and fleet.t_s > t_end + 6.0:
            fol.load_window(1, 40, xs[40:], np.zeros(60), np.full(60, 2.0))
            sent = True
    log = fleet.log.boat(0)
    assert t_end is not None
    held = (log.t_s >= t_end) & (log.t_s <= t_end + 6.0)
    assert log.x_m[held].max() - xs[39] < 0.5, log.x_m[held].max() - xs[39]
    assert np.all(np.cos(log.heading_rad[log.t_s > 5.0]) > 0.9)  # never turned round
    assert np.abs(log.y_m).max() < 0.6
    assert fol.progress.finished and fol.progress.current_index == 99  # and sailed on to the end
