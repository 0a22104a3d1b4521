"""Speed of the SITL boat: simulated seconds per wall second, one boat and a fleet of 20.

What is timed is the whole inner loop (physics with fixed-step RK4, sensors, navigation
filter, guidance, LQR) on the demo survey path with sensor noise. The named peer is
``scipy.integrate.solve_ivp`` (RK45) stepping the same model ``simulator.dynamics.f`` over
each 0.2 s control period with the same controller, measured in the same run.
Run: ``python benchmarks/simulator.py``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

# This script is named like the package it measures; put the repository root first on the
# import path so that ``import simulator`` finds the package, not this file.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
from scipy.integrate import solve_ivp

from simulator.boat import Fleet
from simulator.dynamics import f, rk4_step
from simulator.paths import cross_track_error, demo_survey_path


def fleet_speed(n_boats: int, sim_s: float) -> tuple[float, float]:
    path = demo_survey_path()
    x0 = np.zeros((n_boats, 5))
    x0[:, 1] = 4.0 * np.arange(n_boats)
    fleet = Fleet(n_boats, x0=x0, seed=1)
    for i, fol in enumerate(fleet.followers):
        w = path.window(0, len(path))
        w["y_m"] = w["y_m"] + 4.0 * i
        fol.load_window(1, **w)
    t0 = time.perf_counter()
    fleet.run(sim_s)
    wall = time.perf_counter() - t0
    log = fleet.log.boat(0)
    m = log.mode == 1
    e = cross_track_error(log.x_m[m], log.y_m[m], path.x_m, path.y_m)
    return sim_s / wall, float(np.sqrt(np.mean(e**2)))


def physics_speeds(n_boats: int, sim_s: float) -> tuple[float, float]:
    """Physics only, inputs held per 0.2 s period: ours (vectorised RK4) vs solve_ivp per boat."""
    fleet = Fleet(n_boats, seed=1, log=False)
    params = fleet.boat
    rng = np.random.default_rng(0)
    n_periods = int(round(sim_s / 0.2))
    U = np.stack(
        [rng.uniform(50, 200, (n_periods, n_boats)), rng.uniform(-10, 10, (n_periods, n_boats))],
        axis=-1,
    )
    x = np.zeros((n_boats, 5))
    t0 = time.perf_counter()
    for k in range(n_periods):
        for j in range(fleet.n_sub):
            x = rk4_step(f, k * 0.2 + j * fleet.physics_dt_s, x, U[k], fleet.physics_dt_s, params)
    ours = sim_s / (time.perf_counter() - t0)
    x = np.zeros((n_boats, 5))
    t0 = time.perf_counter()
    for k in range(n_periods):
        for i in range(n_boats):
            u = U[k, i]
            sol = solve_ivp(
                lambda tt, xx, u=u: f(tt, xx, u, params),
                (k * 0.2, k * 0.2 + 0.2),
                x[i],
                rtol=1e-6,
                atol=1e-8,
            )
            x[i] = sol.y[:, -1]
    peer = sim_s / (time.perf_counter() - t0)
    return ours, peer


def main() -> None:
    one, rms = fleet_speed(1, 300.0)
    twenty, _ = fleet_speed(20, 100.0)
    print("full loop (physics + sensors + navigation + guidance + LQR + log):")
    print(f"  1 boat   : {one:8.1f} x real time  (target >= 50), cross-track RMS {rms:.2f} m")
    print(
        f"  20 boats : {twenty:8.1f} x real time  (target >= 5), "
        f"{20 * twenty:.0f} boat-seconds per s"
    )
    print(
        "physics only, same model f, inputs held per 0.2 s; peer: scipy.integrate.solve_ivp "
        "(RK45, rtol 1e-6) per boat per period:"
    )
    for n, sim_s in ((1, 200.0), (20, 50.0)):
        ours, peer = physics_speeds(n, sim_s)
        print(
            f"  {n:2d} boat(s): ours {ours:9.1f} x, solve_ivp {peer:7.1f} x, "
            f"ratio {ours / peer:6.1f}"
        )


if __name__ == "__main__":
    main()
