"""Benchmark the planner against pyclothoids G1 Hermite turns and Dubins CSC turns.

Usage: ``python benchmarks/planner.py [--runs N]``

One seeded random 100-waypoint mission (legs 60-200 m, deflections up to ±150°), sampled
every 1 m at the default limits (2 m/s, a_max 0.5 m/s², α_max 0.1 rad/s²). Each turn is
replaced, between the same tangent points A and E (and headings) that Oceano's turn uses,
by:

* Oceano exact: clothoid (-arc-clothoid), curvature continuous (G2);
* Oceano Hermite: the paper's cubic Hermite fit through the key points;
* pyclothoids ``Clothoid.G1Hermite``: one clothoid matching position and heading at A and
  E; its end curvatures are not 0, so it jumps where it meets the straights;
* Dubins: the shortest of LSL/RSR/LSR/RSL at radius 1/κ_max (the ``dubins`` package does
  not build here; a small implementation below, checked against its own end poses).

Figures per method: largest curvature jump between neighbouring 1 m samples (and at the
junctions), largest |κ|, path length, and planning time (building the turns plus sampling
the whole path at 1 m; for the peers the tangent points are given). The 20 ms budget is
for Oceano's ``plan_path`` on this mission, on one core.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

# This script is called planner.py: put the repository root first on the path so that
# ``import planner`` finds the package, not this file.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from planner import VehicleLimits, plan_path


def random_mission(n: int = 100, seed: int = 7) -> np.ndarray:
    rng = np.random.default_rng(seed)
    heads = rng.uniform(-np.pi, np.pi) + np.concatenate(
        [[0.0], np.cumsum(rng.uniform(-2.6, 2.6, n - 2))]
    )
    legs = rng.uniform(60.0, 200.0, n - 1)
    steps = np.column_stack([legs * np.cos(heads), legs * np.sin(heads)])
    return np.vstack([[0.0, 0.0], np.cumsum(steps, axis=0)])


# ---------------------------------------------------------------------------- Dubins CSC
def dubins_csc(p0, th0, p1, th1, radius):
    """Shortest of LSL, RSR, LSR, RSL from pose (p0, th0) to (p1, th1).

    Returns (length, [(kind, length, signed curvature), ...]) with three pieces: arc,
    straight, arc. Geometric construction: circle centres beside each pose, then the outer
    (same direction) or inner (opposite direction) common tangent.
    """
    best = None
    for s0 in (1, -1):
        for s1 in (1, -1):
            c0 = p0 + s0 * radius * np.array([-math.sin(th0), math.cos(th0)])
            c1 = p1 + s1 * radius * np.array([-math.sin(th1), math.cos(th1)])
            dvec = c1 - c0
            d = math.hypot(*dvec)
            gamma = math.atan2(dvec[1], dvec[0])
            if s0 == s1:
                psi, straight = gamma, d
            else:
                if d < 2 * radius:
                    continue
                psi = gamma + math.asin(2 * s0 * radius / d)
                straight = math.sqrt(d * d - 4 * radius * radius)
            a0 = ((s0 * (psi - th0)) % (2 * math.pi)) * radius
            a1 = ((s1 * (th1 - psi)) % (2 * math.pi)) * radius
            total = a0 + straight + a1
            if best is None or total < best[0]:
                best = (
                    total,
                    [("arc", a0, s0 / radius), ("line", straight, 0.0), ("arc", a1, s1 / radius)],
                )
    return best


def sample_pieces(p0, th0, pieces, ds):
    """Sample a chain of arcs/lines (constant curvature each) every ds: (x, y, θ, κ)."""
    xs, ys, ths, ks = [], [], [], []
    x, y, th = float(p0[0]), float(p0[1]), th0
    for _, length, k in pieces:
        u = np.arange(0.0, length, ds)
        if k == 0.0:
            xs.append(x + u * math.cos(th))
            ys.append(y + u * math.sin(th))
            ths.append(np.full(u.shape, th))
            x, y = x + length * math.cos(th), y + length * math.sin(th)
        else:
            t = th + k * u
            xs.append(x + (np.sin(t) - math.sin(th)) / k)
            ys.append(y - (np.cos(t) - math.cos(th)) / k)
            ths.append(t)
            te = th + k * length
            x, y, th = (
                x + (math.sin(te) - math.sin(th)) / k,
                y - (math.cos(te) - math.cos(th)) / k,
                te,
            )
        ks.append(np.full(u.shape, k))
    return (np.concatenate(xs), np.concatenate(ys), np.concatenate(ths), np.concatenate(ks)), (
        x,
        y,
        th,
    )


# ---------------------------------------------------------------------------- peers
def peer_path(path, wp, ds, method, radius):
    """Whole path with each turn replaced by the peer between the same tangent points.

    Returns curvature samples (with junction values), total length, and end-pose error of
    the peer turns (to check them)."""
    from pyclothoids import Clothoid

    kappa_parts = []
    length = 0.0
    worst_end = 0.0
    prev_end = wp[0]
    turns = [t for t in path.turns if t.key_points]
    for t in turns:
        names = list(t.key_points)
        a, e = np.array(t.key_points[names[0]]), np.array(t.key_points[names[-1]])
        k = t.waypoint_index
        th_in = math.atan2(*(wp[k] - wp[k - 1])[::-1])
        th_out = math.atan2(*(wp[k + 1] - wp[k])[::-1])
        straight = float(np.hypot(*(a - prev_end)))
        n_line = max(int(straight / ds), 1)
        kappa_parts.append(np.zeros(n_line))
        length += straight
        if method == "pyclothoids":
            c = Clothoid.G1Hermite(a[0], a[1], th_in, e[0], e[1], th_out)
            n = max(int(c.length / ds), 1)
            c.SampleXY(n + 1)
            s = np.linspace(0.0, c.length, n + 1)
            kappa_parts.append(c.KappaStart + c.dk * s)
            length += c.length
        else:
            total, pieces = dubins_csc(a, th_in, e, th_out, radius)
            (_, _, _, kk), end = sample_pieces(a, th_in, pieces, ds)
            worst_end = max(
                worst_end,
                math.hypot(end[0] - e[0], end[1] - e[1]),
                abs(math.remainder(end[2] - th_out, 2 * math.pi)),
            )
            kappa_parts.append(kk)
            length += total
        prev_end = e
    straight = float(np.hypot(*(wp[-1] - prev_end)))
    kappa_parts.append(np.zeros(max(int(straight / ds), 1)))
    length += straight
    return np.concatenate(kappa_parts), length, worst_end


def timed(fn, runs):
    fn()
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), float(np.min(times))


def main(runs: int = 30) -> None:
    lim = VehicleLimits()
    ds = 1.0
    wp = random_mission()
    radius = 1.0 / lim.kappa_max_1pm()
    exact = plan_path(wp, limits=lim, spacing_m=ds)
    herm = plan_path(wp, limits=lim, spacing_m=ds, turn_model="hermite")
    t_exact = timed(lambda: plan_path(wp, limits=lim, spacing_m=ds), runs)
    t_herm = timed(
        lambda: plan_path(wp, limits=lim, spacing_m=ds, turn_model="hermite"), max(5, runs // 3)
    )
    k_pc, len_pc, _ = peer_path(exact, wp, ds, "pyclothoids", radius)
    k_db, len_db, end_err = peer_path(exact, wp, ds, "dubins", radius)
    assert end_err < 1e-6, f"Dubins construction misses its end pose by {end_err}"
    t_pc = timed(lambda: peer_path(exact, wp, ds, "pyclothoids", radius), max(5, runs // 3))
    t_db = timed(lambda: peer_path(exact, wp, ds, "dubins", radius), max(5, runs // 3))

    n_turns = sum(1 for t in exact.turns if t.key_points)
    print(
        f"mission: {len(wp)} waypoints, {n_turns} turns, {len(exact)} sub-waypoints at {ds:g} m, "
        f"{exact.length_m:.1f} m; kappa_max {lim.kappa_max_1pm():.4f} 1/m, "
        f"sigma*ds {lim.sharpness_1pm2() * ds:.4f} 1/m, lowered turns "
        f"{sum(t.speed_lowered for t in exact.turns)}"
    )
    hdr = (
        f"{'method':<22}{'max |dk| (1/m)':>16}{'max |k| (1/m)':>15}{'length (m)':>13}"
        f"{'time median (ms)':>18}{'min (ms)':>10}"
    )
    print(hdr)
    rows = [
        (
            "oceano exact (G2)",
            np.abs(np.diff(exact.curvature_1pm)).max(),
            np.abs(exact.curvature_1pm).max(),
            exact.length_m,
            t_exact,
        ),
        (
            "oceano hermite",
            np.abs(np.diff(herm.curvature_1pm)).max(),
            np.abs(herm.curvature_1pm).max(),
            herm.length_m,
            t_herm,
        ),
        ("pyclothoids G1Hermite", np.abs(np.diff(k_pc)).max(), np.abs(k_pc).max(), len_pc, t_pc),
        ("dubins CSC (own impl)", np.abs(np.diff(k_db)).max(), np.abs(k_db).max(), len_db, t_db),
    ]
    for name, dk, kmax, length, (med, mn) in rows:
        print(
            f"{name:<22}{dk:>16.4f}{kmax:>15.4f}{length:>13.1f}{med * 1e3:>18.2f}{mn * 1e3:>10.2f}"
        )
    dev = max(t.hermite_deviation_m for t in herm.turns if t.hermite_deviation_m is not None)
    print(f"hermite fit: largest deviation from the exact curve {dev * 100:.2f} cm")
    print(
        f"ratios: time oceano/pyclothoids {t_exact[0] / t_pc[0]:.2f}, "
        f"oceano/dubins {t_exact[0] / t_db[0]:.2f}; "
        f"max curvature jump pyclothoids/oceano {rows[2][1] / rows[0][1]:.1f}, "
        f"dubins/oceano {rows[3][1] / rows[0][1]:.1f}"
    )
    budget = 20.0
    print(
        f"budget: 100-waypoint mission at 1 m in {t_exact[0] * 1e3:.2f} ms (median) "
        f"<= {budget:.0f} ms: {'OK' if t_exact[0] * 1e3 <= budget else 'OVER'}"
    )


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=30)
    main(parser.parse_args().runs)
