"""Fleet stepping, determinism, clocks and the tracking plots."""

import asyncio

import numpy as np
import pytest

from simulator.boat import Fleet
from simulator.clock import PacedClock, SimClock
from simulator.errors import ClockError, SimulatorParameterError
from simulator.guidance import Mode
from simulator.paths import demo_survey_path
from simulator.plots import plot_tracking

PATH = demo_survey_path()


def _fleet_run(seed, n=3, duration=30.0):
    x0 = np.zeros((n, 5))
    x0[:, 1] = np.arange(n) * 3.0
    fl = Fleet(n, x0=x0, seed=seed)
    for i, fol in enumerate(fl.followers):
        w = PATH.window(0, 80)
        w["y_m"] = w["y_m"] + 3.0 * i
        fol.load_window(1, **w)
    readings = fl.run(duration)
    return fl, readings


def test_seeded_fleet_is_reproducible_and_seeds_differ():
    a, ra = _fleet_run(1)
    b, rb = _fleet_run(1)
    c, _ = _fleet_run(2)
    np.testing.assert_array_equal(a.x, b.x)
    assert np.array_equal(ra[-1].values, rb[-1].values, equal_nan=True)
    assert not np.array_equal(a.x, c.x)
    assert len(ra) == 150 and ra[1].t_s == pytest.approx(0.2)
    assert np.all(a.x[:, 0] > 40.0)  # every boat moved along its copy of the path


def test_idle_boat_stays_put_and_log_has_one_row_per_tick():
    fl = Fleet(2, seed=0)
    fl.followers[1].load_window(1, **PATH.window(0, 20))
    fl.run(10.0)
    log0, log1 = fl.log.boat(0), fl.log.boat(1)
    assert len(log0.t_s) == 50 and np.all(log0.mode == Mode.IDLE)
    assert np.all(log0.thrust_n == 0) and np.hypot(*fl.x[0, :2]) < 1e-9
    assert log1.x_m[-1] > 5.0


def test_bad_fleet_arguments():
    with pytest.raises(SimulatorParameterError, match="physics_dt_s"):
        Fleet(1, physics_dt_s=0.03)
    with pytest.raises(ValueError, match="x0"):
        Fleet(2, x0=np.zeros((3, 5)))


def test_clocks():
    c = SimClock(5.0)
    assert c.advance(1.5) == 6.5 and c.advance_to(7.0) == 7.0
    with pytest.raises(ClockError):
        c.advance_to(6.0)
    wall = [100.0]
    p = PacedClock(speed=10.0, wall=lambda: wall[0])
    wall[0] = 101.0
    assert p.now() == pytest.approx(10.0)
    assert p.wall_delay_s(15.0) == pytest.approx(0.5) and p.wall_delay_s(3.0) == 0.0
    asyncio.run(p.sleep_until(1.0))  # already past: returns without waiting
    with pytest.raises(SimulatorParameterError):
        PacedClock(speed=0.0)


def test_plot_tracking_writes_three_pngs(tmp_path):
    fl = Fleet(1, seed=0)
    fl.followers[0].load_window(1, **PATH.window(0, 120))
    fl.run(40.0)
    files = plot_tracking(fl.log.boat(0), PATH, tmp_path / "plots")
    assert [f.name for f in files] == ["track.png", "speed.png", "heading.png"]
    for f in files:
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f.stat().st_size > 10_000
