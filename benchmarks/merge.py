"""The final merge's speed, against a per-sounding Python loop in the same run.

1. Re-georeferencing (:func:`gcs.survey.merge.georeference`: ``searchsorted``, a cubic Hermite
   on the smoothed track, the across-track offset, the horizontal σ), in soundings per second,
   for 1 M soundings of a 10 Hz multibeam (256 beams) along a 5 Hz track, against a Python loop
   doing the same per sounding (``bisect`` and ``math``) on a 20 000-sounding slice. The
   issue's target: ≥ 1 M soundings/s on one core.
   The soundings go through the boats' one log format: written by the boat's
   :class:`simulator.vehicle.soundings.SoundingLog` to a temporary file and read back by the
   merge's :func:`gcs.survey.merge.read_sounding_log` (a memory map), timed against reading the
   whole file into memory (``np.frombuffer`` over ``read_bytes``, what a naive reader does).
2. Gridding (:func:`gcs.survey.merge.grid_soundings`) of the same soundings, per second, with
   their vertical σ from the log's sonar metadata (:func:`gcs.survey.merge.vertical_sigma_m`).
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
    georeference,
    grid_soundings,
    read_sounding_log,
    vertical_sigma_m,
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
        sig = vertical_sigma_m(log)
    print(
        f"read the boat's log of {rec.size} soundings ({size / 1e6:.1f} MB) and sum a field: "
        f"{read * 1e3:.1f} ms memory-mapped; whole file read in {naive * 1e3:.1f} ms; "
        f"read / memory map = {naive / read:.2f}×"
    )
    t = rec["t_ms"] * 1e-3
    rng_m, ang = rec["range_m"].astype(float), rec["angle_rad"].astype(float)
    n = t.size
    vec = _best(lambda: georeference(t, rng_m, ang, tr))
    m = 20_000
    loop = _best(lambda: _loop(t[:m], rng_m[:m], ang[:m], tr), repeat=2)
    placed = georeference(t, rng_m, ang, tr)
    ref = np.array(_loop(t[:m], rng_m[:m], ang[:m], tr))
    agree = max(
        np.max(np.abs(placed.x_m[:m] - ref[:, 0])), np.max(np.abs(placed.sigma_h_m[:m] - ref[:, 2]))
    )
    v_rate, l_rate = n / vec, m / loop
    print(f"re-georeference {n} soundings: {vec * 1e3:.1f} ms, {v_rate / 1e6:.2f} M soundings/s")
    print(
        f"  per-sounding Python loop: {l_rate / 1e3:.0f} k soundings/s; vectorised / loop = "
        f"{v_rate / l_rate:.0f}× (agree within {agree:.1e} m)"
    )
    depth = rec["depth_m"].astype(float)
    g = _best(lambda: grid_soundings(placed.x_m, placed.y_m, depth, sig, 5.0))
    print(f"grid {n} soundings into 5 m cells: {g * 1e3:.1f} ms, {n / g / 1e6:.2f} M soundings/s")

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
