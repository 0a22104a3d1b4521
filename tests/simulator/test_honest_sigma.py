"""Honest uncertainty over a realistic run: RMS error / RMS stated σ per cell class, boat and GCS.

The run is SimFleet-free: survey lines at 2 m/s over :func:`simulator.seabed.limfjord_seabed`
(across the dredged channel's walls and over the shoal), pinged from the **true** pose and gridded
on board with the boat's **navigation** pose, which is what the sim's boat believes: its GNSS
(0.5 m white, 5 Hz) and compass through its own :class:`simulator.navigation.NavFilter`, 0.1–0.7 m
off. The cells' summaries go to a :class:`gcs.survey.grid.LiveGrid` as over the radio. Each cell
is held against the seabed at its centre and put in a class by the truth around it:

- ``wall``: the seabed's steepest slope in the cell over 0.05 m/m (the channel's tapered sides);
- ``shoal``: within 40 m of the shoal's top (curvature of both signs);
- ``edge``: fewer than 20 hits (a cell the swath's outer beams grazed);
- ``flat``: the rest (the natural bottom's gentle undulations, the channel's floor).

``python tests/simulator/test_honest_sigma.py`` prints the table; the tests assert its numbers.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass

import numpy as np
import pytest
from shapely.geometry import box

from dialect.soundings import CellSummary
from gcs.survey.grid import LiveGrid
from simulator.navigation import NavFilter, NavParams
from simulator.seabed import (
    LIMFJORD_SHOAL_X_M,
    LIMFJORD_SHOAL_Y_M,
    Seabed,
    limfjord_seabed,
)
from simulator.sensors import SensorParams, SensorSuite
from simulator.sonar import Sonar, SonarSpec
from simulator.vehicle.soundings import OnboardGrid, ping_records

CELL_M = 5.0
SPEED_MPS = 2.0
#: East–west lines (y_m, x0_m, x1_m) over the channel's walls (y ≈ −100 … 40) and the shoal
#: (y ≈ 150 … 225), 22 m apart: a swath over 8–13.5 m of water is 27–46 m wide, so they overlap.
LINES = tuple((y, 700.0, 1000.0) for y in (-110.0, -88.0, -66.0, -44.0, -22.0, 0.0, 22.0))
LINES += tuple((y, 860.0, 1000.0) for y in (143.0, 165.0, 187.0, 209.0, 231.0))
CLASSES = ("flat", "wall", "shoal", "edge")


@dataclass
class Run:
    cells: list[CellSummary]
    grid: OnboardGrid
    pings: int
    grid_s: float  # wall time spent in OnboardGrid.add/poll
    nav_err_m: np.ndarray  # (ticks, 2): the boat's belief minus the truth, local ENU m


def survey(
    spec: SonarSpec | None = None,
    *,
    lines=LINES,
    nav_error: bool = True,
    seed: int = 7,
    grid: OnboardGrid | None = None,
    know_position: bool = True,
    seabed: Seabed | None = None,
    sensors: SensorParams | None = None,
    stated_horizontal_sigma_m: float | None = None,
) -> Run:
    """Sail ``lines`` (alternate directions), ping the seabed, grid on board; all cell summaries."""
    spec = spec or SonarSpec()
    seabed = seabed or limfjord_seabed()
    sonar, rng = Sonar(spec), np.random.default_rng([seed, 1])
    grid = grid or OnboardGrid(CELL_M, spec=spec)
    sensors = sensors or SensorParams()
    suite = SensorSuite(1, sensors, np.random.default_rng([seed, 2]))
    out: list[CellSummary] = []
    t_s, pings, grid_s = 0.0, 0, 0.0
    nav_err: list[tuple[float, float]] = []
    for n, (y, x0, x1) in enumerate(LINES if lines is None else lines):
        east = n % 2 == 0
        heading = 0.0 if east else math.pi
        start = x0 if east else x1
        state = np.array([[start, y, SPEED_MPS, heading, 0.0]])
        nav = NavFilter(state, NavParams.from_sensors(sensors))
        dt = sensors.dt_s
        ticks = int((x1 - x0) / SPEED_MPS / dt)
        per_tick = round(spec.ping_rate_hz * dt)
        for k in range(ticks):
            along = SPEED_MPS * k * dt
            x = start + (along if east else -along)
            truth = np.array([[x, y, SPEED_MPS, heading, 0.0]])
            xdot = np.array([[SPEED_MPS * math.cos(heading), 0.0, 0.0, 0.0, 0.0]])
            if nav_error:
                nav.update(suite.sample(t_s, truth, xdot))
                nx, ny = (float(v) for v in nav.position[0])
                nvx, nvy = (float(v) for v in nav.velocity[0])
                nh = float(nav.theta[0])
                if know_position:
                    grid.horizontal_sigma_m = (
                        math.sqrt(float(nav.P[0, 0, 0]))
                        if stated_horizontal_sigma_m is None
                        else stated_horizontal_sigma_m
                    )
                nav_err.append((nx - x, ny - y))
            else:
                nx, ny, nvx, nvy, nh = x, y, float(xdot[0, 0]), 0.0, heading
            for p in range(per_tick):
                tp = t_s + p / spec.ping_rate_hz
                dtp = tp - t_s
                ping = sonar.ping(tp, x + xdot[0, 0] * dtp, y, heading, 0.0, seabed, rng)
                recs = ping_records(
                    int(round(tp * 1000)), ping, nx + nvx * dtp, ny + nvy * dtp, nh, spec.draft_m
                )
                c0 = time.perf_counter()
                grid.add(recs)
                out += grid.poll(int(round(tp * 1000)))
                grid_s += time.perf_counter() - c0
                pings += 1
            t_s += dt
        t_s += 20.0  # the turn
    c0 = time.perf_counter()
    out += grid.flush()
    grid_s += time.perf_counter() - c0
    return Run(out, grid, pings, grid_s, np.array(nav_err).reshape(-1, 2))


def classify(cells: list[CellSummary]) -> dict[str, np.ndarray]:
    """Each cell's class (masks over ``cells``), from the true seabed sampled at 0.5 m in it."""
    seabed = limfjord_seabed()
    ij = np.array([(c.i, c.j) for c in cells], dtype=float)
    hits = np.array([c.hits for c in cells])
    u = (np.arange(10) + 0.5) / 10.0 * CELL_M
    gx = ij[:, 0, None, None] * CELL_M + u[None, None, :]
    gy = ij[:, 1, None, None] * CELL_M + u[None, :, None]
    gx, gy = np.broadcast_arrays(gx, gy)
    d = seabed.depth_m(gx, gy)
    slope = np.hypot(np.gradient(d, 0.5, axis=2), np.gradient(d, 0.5, axis=1)).max(axis=(1, 2))
    cx, cy = (ij[:, 0] + 0.5) * CELL_M, (ij[:, 1] + 0.5) * CELL_M
    shoal = np.hypot(cx - LIMFJORD_SHOAL_X_M, cy - LIMFJORD_SHOAL_Y_M) < 40.0
    edge = hits < 20
    wall = ~edge & ~shoal & (slope > 0.05)
    shoal &= ~edge
    return {"flat": ~edge & ~shoal & ~wall, "wall": wall, "shoal": shoal, "edge": edge}


def errors(i, j, depth_m, sigma_m):
    """Error against the seabed at the cells' centres (m) and the error over σ."""
    cx, cy = (np.asarray(i) + 0.5) * CELL_M, (np.asarray(j) + 0.5) * CELL_M
    truth = limfjord_seabed().depth_m(cx, cy)
    err = np.asarray(depth_m) - truth
    return err, err / np.asarray(sigma_m)


def ratio(err: np.ndarray, sigma: np.ndarray) -> float:
    """RMS error / RMS stated σ."""
    return float(np.sqrt(np.mean(err**2)) / np.sqrt(np.mean(sigma**2)))


def boat_table(cells: list[CellSummary]) -> dict[str, dict[str, float]]:
    """Per class: cells, RMS error and σ (m), their ratio, RMS of error/σ, max |error|."""
    i = np.array([c.i for c in cells])
    j = np.array([c.j for c in cells])
    sig = np.array([c.sigma_m for c in cells])
    err, z = errors(i, j, [c.depth_m for c in cells], sig)
    masks = classify(cells)
    masks["all"] = np.ones(len(cells), bool)
    return {k: _row(err[m], sig[m], z[m]) for k, m in masks.items() if m.any()}


def _row(err, sig, z) -> dict[str, float]:
    return {
        "n": int(err.size),
        "rms_err_m": float(np.sqrt(np.mean(err**2))),
        "rms_sigma_m": float(np.sqrt(np.mean(sig**2))),
        "ratio": ratio(err, sig),
        "rms_z": float(np.sqrt(np.mean(z**2))),
        "max_err_m": float(np.abs(err).max()),
    }


def live_grid(cells: list[CellSummary], horizontal_sigma_m: float = 0.0) -> LiveGrid:
    """The boats' summaries merged as the GCS does."""
    grid = LiveGrid(CELL_M, "1a", box(600.0, -150.0, 1100.0, 300.0))
    grid.add(cells, horizontal_sigma_m, CELL_M)
    grid.flush()
    return grid


def live_table(grid: LiveGrid) -> dict[str, float]:
    """The live grid's cells with 5 hits and more against the truth."""
    lay = grid.layers()
    gx, gy = np.meshgrid(lay.x_m(), lay.y_m())
    has = np.isfinite(lay.depth_m) & (lay.hits >= 5)
    i = np.floor(gx[has] / CELL_M).astype(int)
    j = np.floor(gy[has] / CELL_M).astype(int)
    sig = lay.u95_m[has] / 1.96
    err, z = errors(i, j, lay.depth_m[has], sig)
    return _row(err, sig, z)


def _print(title: str, table: dict[str, dict[str, float]]) -> None:
    print(title)
    head = ("class", "n", "rms err", "rms σ", "ratio", "rms z", "max")
    print("  {:6} {:>5} {:>8} {:>8} {:>6} {:>6} {:>6}".format(*head))
    for k, r in table.items():
        print(
            f"  {k:6} {r['n']:5d} {r['rms_err_m']:8.4f} {r['rms_sigma_m']:8.4f} "
            f"{r['ratio']:6.2f} {r['rms_z']:6.2f} {r['max_err_m']:6.3f}"
        )


def main(argv: list[str]) -> None:
    nav = "--no-nav" not in argv
    run = survey(nav_error=nav)
    rate = run.grid.soundings / run.grid_s
    print(f"{run.pings} pings, {run.grid.soundings} soundings, gridding {rate:,.0f} soundings/s")
    if run.nav_err_m.size:
        e = run.nav_err_m
        lag = 25  # 5 s at 5 Hz
        corr = float(np.mean(e[lag:] * e[:-lag]) / np.mean(e * e))
        rms = float(np.sqrt(np.mean(e**2)))
        print(f"nav error: RMS per axis {rms:.3f} m, 5 s autocorrelation {corr:.2f}")
    _print("boat's cell summaries:", boat_table(run.cells))
    _print("live grid (5+ hits):", {"all": live_table(live_grid(run.cells))})


if __name__ == "__main__":
    main(sys.argv[1:])


# --- the tests: a shorter run of the same kind (4 lines over the channel's walls, 3 over the
# shoal), the boat knowing its navigation filter's σ --------------------------------------------

TEST_LINES = tuple((y, 760.0, 940.0) for y in (-66.0, -44.0, -22.0, 0.0))
TEST_LINES += tuple((y, 880.0, 985.0) for y in (165.0, 187.0, 209.0))


@pytest.fixture(scope="module")
def realistic() -> Run:
    return survey(lines=TEST_LINES)


def test_the_boats_cells_are_honest_over_a_realistic_run(realistic):
    table = boat_table(realistic.cells)
    assert table["all"]["n"] > 900 and table["wall"]["n"] > 200 and table["shoal"]["n"] > 100
    assert 0.85 <= table["all"]["ratio"] <= 1.2
    for k in ("flat", "wall", "shoal", "all"):
        assert 0.85 <= table[k]["rms_z"] <= 1.25, (k, table[k])
    # The grazed cells are stated with their extrapolation: no longer 0.9 m off at 0.15 m σ.
    assert table["edge"]["rms_z"] <= 1.6 and table["edge"]["max_err_m"] < 0.8


def test_the_live_grid_of_honest_summaries_is_honest(realistic):
    row = live_table(live_grid(realistic.cells))
    assert row["n"] > 600
    assert 0.85 <= row["rms_z"] <= 1.2
    assert 0.85 <= row["ratio"] <= 1.2


@pytest.fixture(scope="module")
def fixed_prior() -> Run:
    """The same run gridded with the fixed prior the learnt one replaced (slopes 0.1 m/m)."""
    grid = OnboardGrid(CELL_M, spec=SonarSpec(), slope_prior=0.1, empirical_prior=False)
    return survey(lines=TEST_LINES, grid=grid)


def test_the_learnt_prior_states_the_line_ends_as_the_seabed_is_and_no_cell_worse(
    realistic, fixed_prior
):
    """The line ends' cells, extrapolated along track, were stated by the fixed prior's 0.1 m/m
    (σ ≈ 0.26 m against errors of 0.03 m): the live grid's RMS error/σ 0.74. With the along-track
    prior the boat's own well-covered cells show, 0.91, and no class's RMS of error/σ strays
    farther from 1 by more than 0.02 (measured: live 0.99 → 0.975; the boat's edge cells
    1.58 → 0.95, the others within 0.03 of where they were, nearer 1)."""
    learnt = realistic.grid.learnt_prior()
    assert learnt is not None
    slope, curvature = learnt  # along track: 1σ m/m, bound 1/m (across: the caps 0.2, 0.02)
    assert 0.02 <= slope < 0.07 and 0.002 <= curvature < 0.02
    before, after = live_table(live_grid(fixed_prior.cells)), live_table(live_grid(realistic.cells))
    assert before["ratio"] < 0.76 and 0.88 <= after["ratio"] <= 1.2
    assert abs(after["rms_z"] - 1.0) <= abs(before["rms_z"] - 1.0) + 0.02
    old, new = boat_table(fixed_prior.cells), boat_table(realistic.cells)
    for k in CLASSES + ("all",):
        assert abs(new[k]["rms_z"] - 1.0) <= abs(old[k]["rms_z"] - 1.0) + 0.02, (k, old[k], new[k])
    assert new["edge"]["rms_z"] < 1.1 < old["edge"]["rms_z"]
    ends = [c for c in fixed_prior.cells if c.hits < 20 and c.sigma_m > 0.25]
    assert len(ends) >= 10


def test_without_the_pings_common_errors_the_cells_are_overconfident():
    """The cause, shown: a gridder that takes every sounding as independent (the sounder's σ/√n)
    states 1–2 mm where the heave leaves 2–3 cm."""
    spec = SonarSpec()
    naive = OnboardGrid(
        CELL_M, spec=SonarSpec(heave_sigma_m=0.0, roll_sigma_rad=0.0, sound_speed_sigma=0.0)
    )
    run = survey(spec, lines=TEST_LINES[:2], nav_error=False, grid=naive)
    table = boat_table(run.cells)
    assert table["flat"]["ratio"] > 3.0 and table["flat"]["rms_sigma_m"] < 0.01


def test_a_slope_turns_the_boats_horizontal_error_into_depth_error():
    """GNSS that wanders (0.5 m, 30 s: the boat 0.4 m off): on the channel's walls that is a
    depth error; the boat that states its position σ says so in the cell's σ."""
    sensors = SensorParams(gnss_corr_time_s=30.0)
    blind = boat_table(survey(lines=TEST_LINES[:4], sensors=sensors, know_position=False).cells)
    grid = OnboardGrid(CELL_M, spec=SonarSpec(), horizontal_tau_s=30.0)
    run = survey(lines=TEST_LINES[:4], sensors=sensors, stated_horizontal_sigma_m=0.5, grid=grid)
    told = boat_table(run.cells)
    assert float(np.sqrt(np.mean(run.nav_err_m**2))) > 0.3
    assert blind["wall"]["rms_z"] > 1.6
    assert 0.8 <= told["wall"]["rms_z"] <= 1.2 and 0.85 <= told["all"]["rms_z"] <= 1.2
    # (the RMS ratio over all cells is 0.80: the 33 cells the swath grazes on the walls state
    # the across-track slope prior, 0.2 m/m, σ 0.27 m against errors of 0.17 m, error/σ 1.10)
    assert 0.75 <= told["all"]["ratio"] <= 1.2
