"""The final merge's speed, each stage against a named peer in the same run.

1. Re-georeferencing (:func:`gcs.survey.merge.regeoreference`: the smoothed pose at each ping's
   time by ``searchsorted`` and a cubic Hermite on the track, written into a copy of the log's
   records, and each sounding's landing point, horizontal σ and shift from the boat's own), in
   soundings per second, for 1 M soundings of a 10 Hz multibeam (256 beams) along a 5 Hz track,
   against a Python loop doing the same per sounding (``bisect`` and ``math``) on a
   20 000-sounding slice. The issue's target: ≥ 1 M soundings/s on one core.
   The soundings go through the boats' one log format: written by the boat's
   :class:`simulator.vehicle.soundings.SoundingLog` to a temporary file and read back by the
   merge's :func:`gcs.survey.merge.read_sounding_log` (a memory map), timed against reading the
   whole file into memory (``np.frombuffer`` over ``read_bytes``, what a naive reader does).
2. Gridding the same soundings: the boat's gridder on them (:func:`gcs.survey.merge.grid_log`,
   :class:`simulator.vehicle.soundings.OnboardGrid`: swath despike, per-cell seeds and flier
   test, plane fits, a second of pings between polls) and the live grid's merge of its cell
   summaries (:func:`gcs.survey.merge.final_grid`), per second, against the stand-in it
   replaced (an inverse-variance mean per cell by ``np.bincount``, no flier test: kept here as
   the peer).
3. The RTS smoother's backward pass (:func:`estimator.smoother.rts_smooth`) over an hour of a
   boat at 5 Hz (18 000 steps), against filterpy's ``rts_smoother`` on the same history.

Run: ``taskset -c 0 python benchmarks/merge.py`` (one core).
"""

from __future__ import annotations

import bisect
import math
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np
from filterpy.kalman import rts_smoother

from estimator import Measurement, VesselFilter
from estimator.smoother import FilterHistory, rts_smooth
from gcs.survey.merge import (
    Track,
    final_grid,
    grid_log,
    read_sounding_log,
    regeoreference,
    sonar_spec,
)
from simulator.sonar import SonarSpec
from simulator.vehicle.soundings import SOUNDING_DTYPE, SoundingLog


def _track(seconds: float) -> Track:
    t = np.arange(0.0, seconds, 0.2)
    n = t.size
    th = 0.3 + 0.2 * np.sin(t / 60.0)
    v = 2.0
    x = np.cumsum(v * np.cos(th)) * 0.2
    y = np.cumsum(v * np.sin(th)) * 0.2
    P = np.tile(np.diag([0.01, 0.012]), (n, 1, 1))
    return Track(
        t,
        x,
        y,
        v * np.cos(th),
        v * np.sin(th),
        th,
        P,
        np.full(n, 1e-4),
        np.zeros(n, np.int64),
        np.zeros((n, 2)),
    )


def _loop(t_s, range_m, angle_rad, tr: Track) -> list[tuple[float, float, float]]:
    """The peer: the same arithmetic, one sounding at a time."""
    tt = tr.t_s.tolist()
    xs, ys, vx, vy, hd = (
        a.tolist() for a in (tr.x_m, tr.y_m, tr.vx_mps, tr.vy_mps, tr.heading_rad)
    )
    P, vh = tr.P_xy.tolist(), tr.var_heading.tolist()
    out = []
    for ts, r, a in zip(t_s.tolist(), range_m.tolist(), angle_rad.tolist()):
        k = min(max(bisect.bisect_right(tt, ts) - 1, 0), len(tt) - 2)
        dt = tt[k + 1] - tt[k]
        u = (ts - tt[k]) / dt
        u2, u3 = u * u, u * u * u
        h00, h10, h01, h11 = 2 * u3 - 3 * u2 + 1, u3 - 2 * u2 + u, 3 * u2 - 2 * u3, u3 - u2
        px = h00 * xs[k] + h10 * dt * vx[k] + h01 * xs[k + 1] + h11 * dt * vx[k + 1]
        py = h00 * ys[k] + h10 * dt * vy[k] + h01 * ys[k + 1] + h11 * dt * vy[k + 1]
        dh = hd[k + 1] - hd[k]
        dh -= 2 * math.pi * round(dh / (2 * math.pi))
        h = hd[k] + u * dh
        c, s = math.cos(h), math.sin(h)
        across = r * math.sin(a)
        w0 = 1.0 - u
        sw = across * across * (w0 * vh[k] + u * vh[k + 1])
        pa = w0 * P[k][0][0] + u * P[k + 1][0][0] + sw * c * c
        pb = w0 * P[k][0][1] + u * P[k + 1][0][1] + sw * c * s
        pd = w0 * P[k][1][1] + u * P[k + 1][1][1] + sw * s * s
        sig = math.sqrt(0.5 * (pa + pd) + math.sqrt(0.25 * (pa - pd) ** 2 + pb * pb))
        out.append((px + across * s, py - across * c, sig))
    return out


def _stand_in(
    x_m: np.ndarray, y_m: np.ndarray, depth_m: np.ndarray, sigma_m: np.ndarray, cell_m: float
) -> tuple[np.ndarray, ...]:
    """The peer: the merge's former grid, an inverse-variance mean per cell (no flier test)."""
    i = np.floor(x_m / cell_m).astype(np.int64)
    j = np.floor(y_m / cell_m).astype(np.int64)
    i0, j0 = int(i.min()), int(j.min())
    nx = int(i.max()) - i0 + 1
    size = nx * (int(j.max()) - j0 + 1)
    flat = (j - j0) * nx + (i - i0)
    w = 1.0 / (sigma_m * sigma_m)
    hits = np.bincount(flat, minlength=size)
    sw = np.bincount(flat, w, size)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.bincount(flat, w * depth_m, size) / sw
        res = depth_m - mean[flat]
        spread = np.bincount(flat, w * res * res, size) / sw
        sigma = np.maximum(np.sqrt(1.0 / sw), np.sqrt(spread / np.maximum(hits, 1)))
    lo = np.full(size, np.inf)
    hi = np.full(size, -np.inf)
    np.minimum.at(lo, flat, depth_m)
    np.maximum.at(hi, flat, depth_m)
    return mean, 1.96 * sigma, hits, lo, hi


def _best(fn, repeat: int = 3) -> float:
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _log_records(pings: int, beams: int, tr: Track, rng: np.random.Generator) -> np.ndarray:
    """A 10 Hz multibeam's records over a 10 m flat bottom along ``tr`` (the boat's own pose)."""
    t = np.repeat(np.arange(pings) / 10.0 + 0.05, beams)
    ang = np.tile(np.linspace(-np.pi / 3, np.pi / 3, beams), pings)
    rec = np.zeros(t.size, SOUNDING_DTYPE)
    rec["t_ms"] = np.round(t * 1e3)
    rec["beam"] = np.tile(np.arange(beams), pings)
    rec["range_m"] = 10.0 / np.cos(ang) + rng.normal(0, 0.02, t.size)
    rec["angle_rad"] = ang
    rec["x_m"] = np.interp(t, tr.t_s, tr.x_m)
    rec["y_m"] = np.interp(t, tr.t_s, tr.y_m)
    rec["heading_rad"] = np.interp(t, tr.t_s, tr.heading_rad)
    rec["depth_m"] = rec["range_m"] * np.cos(ang)
    rec["temp_c"] = 12.0
    return rec


def main() -> None:
    rng = np.random.default_rng(1)
    n = 1_000_000
    beams = 256
    pings = n // beams
    tr = _track(pings / 10.0 + 1.0)
    spec = SonarSpec(beams=beams, draft_m=0.0)
    origin = {"lat_deg": 57.0525, "lon_deg": 9.927, "alt_m": 0.0}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "boat1.snd"
        with path.open("wb") as fh, SoundingLog(fh, sysid=1, origin=origin, spec=spec) as boat:
            boat.append(_log_records(pings, beams, tr, rng))
        size = path.stat().st_size
        header = size - boat.records * SOUNDING_DTYPE.itemsize
        read = _best(lambda: np.asarray(read_sounding_log(path).records["range_m"]).sum())
        naive = _best(
            lambda: np.frombuffer(path.read_bytes(), SOUNDING_DTYPE, offset=header)["range_m"].sum()
        )
        log = read_sounding_log(path)
        rec = np.array(log.records)  # in memory before the temporary file goes
        spec = sonar_spec(log)
    print(
        f"read the boat's log of {rec.size} soundings ({size / 1e6:.1f} MB) and sum a field: "
        f"{read * 1e3:.1f} ms memory-mapped; whole file read in {naive * 1e3:.1f} ms; "
        f"read / memory map = {naive / read:.2f}×"
    )
    t = rec["t_ms"] * 1e-3
    rng_m, ang = rec["range_m"].astype(float), rec["angle_rad"].astype(float)
    n = t.size
    vec = _best(lambda: regeoreference(rec, tr))
    m = 20_000
    loop = _best(lambda: _loop(t[:m], rng_m[:m], ang[:m], tr), repeat=2)
    regeo = regeoreference(rec, tr)
    ref = np.array(_loop(t[:m], rng_m[:m], ang[:m], tr))
    agree = max(
        np.max(np.abs(regeo.x_m[:m] - ref[:, 0])),
        np.max(np.abs(regeo.sigma_h_m[:m] - ref[:, 2])),
    )
    v_rate, l_rate = n / vec, m / loop
    print(
        f"re-georeference {n} soundings (records with the smoothed pose, landing points, σ): "
        f"{vec * 1e3:.1f} ms, {v_rate / 1e6:.2f} M soundings/s"
    )
    print(
        f"  per-sounding Python loop: {l_rate / 1e3:.0f} k soundings/s; vectorised / loop = "
        f"{v_rate / l_rate:.0f}× (agree within {agree:.1e} m)"
    )
    g_log = _best(lambda: grid_log(regeo, spec, 5.0), repeat=2)
    gridded = grid_log(regeo, spec, 5.0)
    g_live = _best(lambda: final_grid([gridded], 5.0), repeat=2)
    depth = regeo.records["depth_m"].astype(float)
    sig = spec.sigma_m(depth, regeo.records["angle_rad"])
    g_peer = _best(lambda: _stand_in(regeo.x_m, regeo.y_m, depth, sig, 5.0))
    ours = g_log + g_live
    print(
        f"grid {n} soundings into 5 m cells: the boat's gridder {g_log * 1e3:.0f} ms "
        f"({gridded.counts['cells']} cells, {gridded.counts['rejected_fliers']} rejected), the "
        f"live grid's merge {g_live * 1e3:.1f} ms: {n / ours / 1e6:.2f} M soundings/s; the "
        f"stand-in mean {g_peer * 1e3:.1f} ms ({n / g_peer / 1e6:.1f} M/s); ours / stand-in = "
        f"{ours / g_peer:.1f}× the time"
    )

    # an hour at 5 Hz through the per-vessel filter, then both smoothers on its history
    steps = 18_000
    from tests.estimator.truth import boat_run

    run = boat_run(duration_s=steps * 0.2, seed=2)
    history = FilterHistory()
    f = VesselFilter(history=history)
    for ts, z in zip(run.t_s, run.z):
        f.step(Measurement(ts, z, 0xFF))
    r = history.run()
    ours = _best(lambda: rts_smooth(r.x_post, r.P_post, r.x_prior, r.P_prior, r.F), repeat=2)
    Fs = np.concatenate([r.F[1:], r.F[:1]])
    Qs = np.concatenate([r.Q[1:], r.Q[:1]])
    theirs = _best(lambda: rts_smoother(r.x_post, r.P_post, Fs, Qs), repeat=2)
    print(
        f"RTS smoother over {len(r)} steps (an hour at 5 Hz): {ours * 1e3:.0f} ms; filterpy's "
        f"rts_smoother {theirs * 1e3:.0f} ms; filterpy / ours = {theirs / ours:.2f}×"
    )


if __name__ == "__main__":
    main()
