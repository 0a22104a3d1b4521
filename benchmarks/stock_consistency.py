"""Filter consistency for stock and oceano boats: old model (peer) against the new one, seeded runs.

Each run sails the bundled Limfjord mission in one process on the simulator's clock
(:mod:`gcs.sitl.seeded`, 5 % of messages lost) and is fused by the GCS's
:class:`~gcs.core.fusion.Fusion` four ways for a stock boat, on the same recorded messages:

- ``white`` (the peer: the GCS before :mod:`estimator.autopilot`): its GLOBAL_POSITION_INT fused
  as white noise of σ 0.5 m like a raw GNSS fix;
- ``inflated``: the same, with σ inflated by the correlation time (``σ_b √coth(Δt/2τ)``);
- ``autopilot`` (new): the report is the autopilot's estimate with first-order Gauss–Markov
  error; the filter fuses only its new part and publishes σ with the autopilot's own error;
- ``raw``: positions only from GPS_RAW_INT (white, its rate), velocity and heading from the reports.

and once for an oceano boat (raw sensors, unchanged). Per model: the fused RMSE, RMS |e| / RMS σ
pooled over the runs (and its per-run range), the average 2-D NEES with its 95 % band for the
number of runs (Bar-Shalom §5.4), and the share of report times at which the NEES averaged
over the runs lies in its band. ``--tune`` instead fits the autopilot's error (σ per axis, τ)
from the recorded reports against the truth (:func:`estimator.tuning.estimate_gauss_markov`),
on seeds apart from the evaluation's.

    python benchmarks/stock_consistency.py [--runs 20] [--duration 300] [--seed 0] [--tune]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from estimator.consistency import chi2_band
from estimator.tuning import estimate_gauss_markov
from gcs.sitl.seeded import fuse, record


def consistency(runs: list) -> dict:
    """Pooled figures of a list of :class:`~gcs.sitl.seeded.SeededRun`."""
    e = np.concatenate([r.err_m for r in runs])
    s = np.concatenate([r.sigma_m for r in runs])
    e2 = np.sum(e * e, axis=1)
    lo, hi = chi2_band(2, runs=len(runs))
    # NEES averaged over the runs at each report time (times on the report grid, ms).
    by_t: dict[int, list[float]] = {}
    for r in runs:
        for t, v in zip(np.round(r.t_s * 1000).astype(int), r.nees):
            by_t.setdefault(int(t), []).append(float(v))
    inside = [
        chi2_band(2, runs=len(v))[0] <= np.mean(v) <= chi2_band(2, runs=len(v))[1]
        for v in by_t.values()
        if len(v) >= len(runs) // 2
    ]
    return {
        "rmse_m": float(np.sqrt(e2.mean())),
        "ratio": float(np.sqrt(e2.mean() / np.sum(s * s, axis=1).mean())),
        "ratio_min": min(r.sigma_ratio for r in runs),
        "ratio_max": max(r.sigma_ratio for r in runs),
        "nees": float(np.mean(np.sum((e / s) ** 2, axis=1))),
        "band": (lo, hi),
        "inside": float(np.mean(inside)) if inside else float("nan"),
    }


def tune(seeds: range, duration_s: float) -> None:
    sig, tau = [], []
    for seed in seeds:
        rec = record(seed, kind="standard", duration_s=duration_s)
        run = fuse(rec, "white")
        s, t = estimate_gauss_markov(run.reported_t_s, run.reported_err_m)
        sig.append(s)
        tau.append(t)
    print(
        f"stock autopilot's reported-position error over {len(seeds)} runs of {duration_s:g} s "
        f"(seeds {seeds.start}..{seeds.stop - 1}):"
    )
    print(
        f"  sigma per axis (RMS over runs) {np.sqrt(np.mean(np.square(sig))):.3f} m "
        f"(runs {min(sig):.3f}..{max(sig):.3f}); "
        f"correlation time (median) {np.nanmedian(tau):.1f} s "
        f"(runs {np.nanmin(tau):.1f}..{np.nanmax(tau):.1f})"
    )


def main(runs: int = 20, duration_s: float = 300.0, seed: int = 0) -> None:
    t0 = time.process_time()
    seeds = range(seed, seed + runs)
    stock = [record(s, kind="standard", duration_s=duration_s) for s in seeds]
    oceano = [record(s, kind="oceano", duration_s=duration_s) for s in seeds]
    rows = [
        ("stock", m, consistency([fuse(r, m) for r in stock]))
        for m in ("white", "inflated", "autopilot", "raw")
    ]
    rows.append(("oceano", "raw sensors", consistency([fuse(r) for r in oceano])))
    lo, hi = rows[0][2]["band"]
    print(
        f"{runs} seeded runs of {duration_s:g} s (seeds {seeds.start}..{seeds.stop - 1}), "
        "5 % loss; stock boat at the GCS's rates (GLOBAL_POSITION_INT 2 Hz, GPS_RAW_INT 0.5 Hz)"
    )
    print(f"2-D NEES 95 % band for {runs} runs: {lo:.2f}..{hi:.2f} (expectation 2)")
    print(
        f"{'boat':7} {'model':12} {'RMSE m':>7} {'RMS|e|/RMSσ':>12} {'per run':>11} "
        f"{'avg NEES':>9} {'in band':>8} {'t in band':>9} {'RMSE/peer':>9}"
    )
    peer = rows[0][2]["rmse_m"]
    for boat, model, c in rows:
        ok = "yes" if c["band"][0] <= c["nees"] <= c["band"][1] else "no"
        vs = f"{c['rmse_m'] / peer:9.2f}" if boat == "stock" else f"{'':>9}"
        print(
            f"{boat:7} {model:12} {c['rmse_m']:7.3f} {c['ratio']:12.3f} "
            f"{c['ratio_min']:5.2f}-{c['ratio_max']:<5.2f} "
            f"{c['nees']:9.2f} {ok:>8} {c['inside']:9.0%} {vs}"
        )
    print(f"(peer: stock 'white'; CPU {time.process_time() - t0:.1f} s)")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--duration", type=float, default=300.0, help="simulated seconds per run")
    ap.add_argument("--seed", type=int, default=0, help="first seed")
    ap.add_argument(
        "--tune", action="store_true", help="fit the autopilot's error on seeds 100.. instead"
    )
    a = ap.parse_args()
    if a.tune:
        tune(range(100, 100 + a.runs), a.duration)
    else:
        main(a.runs, a.duration, a.seed)
