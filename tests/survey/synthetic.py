"""Synthetic inputs of the merge tests: a boat's track and its tlog (written here in the
documented format), and its sounding log, written by the boat's own writer
(:class:`simulator.vehicle.soundings.SoundingLog`): one format, the one the boats write."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dialect import messages as dm
from dialect.stream import Encoder
from gcs.records.tlog import TlogWriter
from simulator.sonar import Sonar, SonarSpec
from simulator.vehicle.soundings import SOUNDING_DTYPE, SoundingLog, ping_records

ORIGIN = {"lat_deg": 57.0525, "lon_deg": 9.927, "alt_m": 0.0}
T0_MS = 1_000_000  # the boat's boot clock at the first sample
#: The sounder of :func:`soundings`: 9 beams over ±60°, the transducer 0.3 m down.
SPEC = SonarSpec(beams=9, draft_m=0.3)


def write_log(
    path: Path,
    records: np.ndarray,
    sysid: int = 1,
    origin: dict | None = None,
    spec: SonarSpec = SPEC,
    chunk_records: int = 1000,
) -> Path:
    """``records`` (:data:`SOUNDING_DTYPE`) as the boat logs them, through its writer."""
    with (
        path.open("wb") as fh,
        SoundingLog(
            fh, sysid=sysid, origin=origin or ORIGIN, spec=spec, chunk_records=chunk_records
        ) as log,
    ):
        log.append(np.asarray(records, dtype=SOUNDING_DTYPE))
    return path


def truth(t_s: np.ndarray, y0_m: float = 0.0, heading_rad: float = 0.3, speed_mps: float = 2.0):
    """A boat on a straight line (x, y, vx, vy, heading) at times ``t_s`` from its first sample."""
    c, s = np.cos(heading_rad), np.sin(heading_rad)
    x = 100.0 + speed_mps * c * t_s
    y = y0_m + speed_mps * s * t_s
    return x, y, np.full_like(t_s, speed_mps * c), np.full_like(t_s, speed_mps * s), heading_rad


def write_tlog(
    path: Path, sysids=(1,), seconds: float = 60.0, seed: int = 4, spacing_m: float = 40.0
) -> Path:
    """5 Hz telemetry of each boat (boat k on the line y0 = ``spacing_m``·(k − 1)) with GNSS
    noise 0.5 m."""
    rng = np.random.default_rng(seed)
    n = int(seconds * 5)
    t = np.arange(n) * 0.2
    with TlogWriter(path) as tlog:
        encs = {sid: Encoder(sid, 1) for sid in sysids}
        batches = {}
        for sid in sysids:
            x, y, vx, vy, h = truth(t, spacing_m * (sid - 1))
            vals = (
                x + rng.normal(0, 0.5, n),
                y + rng.normal(0, 0.5, n),
                vx + rng.normal(0, 0.05, n),
                vy + rng.normal(0, 0.05, n),
                rng.normal(0, 0.05, n),
                rng.normal(0, 0.05, n),
                h + rng.normal(0, 0.02, n),
                rng.normal(0, 0.005, n),
            )
            batches[sid] = [
                dm.VesselSample.from_values(
                    T0_MS + 200 * k, [float(v[k]) for v in vals], dm.Valid.ALL
                )
                for k in range(n)
            ]
        for k in range(0, n, 5):
            for sid in sysids:
                frame = encs[sid].encode(dm.SampleBatch(tuple(batches[sid][k : k + 5])))
                tlog.write(1.7e9 + t[k], frame)
    return path


def soundings(
    t_s: np.ndarray, sysid: int = 1, offset_xy=(0.0, 0.0), depth_fn=None, beams: int = 9
) -> np.ndarray:
    """A multibeam's soundings along :func:`truth`'s line: ``beams`` beams over ±60°, the boat's
    own position off the truth by ``offset_xy``; depth ``depth_fn(x, y)`` (default 10 m flat) where
    each beam meets it."""
    angles = np.linspace(-np.pi / 3, np.pi / 3, beams)
    tt = np.repeat(t_s, beams)
    ang = np.tile(angles, t_s.size)
    x, y, _, _, h = truth(tt, 40.0 * (sysid - 1))
    draft = SPEC.draft_m
    # the sea floor under each beam: where the beam meets the seabed (a fixed point, from 10 m)
    depth = np.full(tt.shape, 10.0)
    for _ in range(0 if depth_fn is None else 30):
        across = (depth - draft) * np.tan(ang)
        depth = depth_fn(x + across * np.sin(h), y - across * np.cos(h))
    rng_m = (depth - draft) / np.cos(ang)
    rec = np.zeros(tt.size, SOUNDING_DTYPE)
    rec["t_ms"] = np.round(T0_MS + tt * 1e3)
    rec["beam"] = np.tile(np.arange(beams), t_s.size)
    rec["range_m"] = rng_m
    rec["angle_rad"] = ang
    rec["x_m"] = x + offset_xy[0]
    rec["y_m"] = y + offset_xy[1]
    rec["heading_rad"] = h
    rec["depth_m"] = rng_m * np.cos(ang) + draft
    rec["temp_c"] = 12.0
    return rec


def write_sonar_log(
    path: Path,
    seabed,
    sysid: int = 1,
    *,
    spec: SonarSpec | None = None,
    offset_xy=(0.0, 0.0),
    spacing_m: float = 40.0,
    t_s=(2.0, 58.0),
    seed: int = 1,
) -> Path:
    """A real :class:`simulator.sonar.Sonar` pinging ``seabed`` from boat ``sysid``'s true pose
    on :func:`truth`'s line (y0 = ``spacing_m``·(sysid − 1)) over ``t_s`` (s from its first
    sample), logged through the boat's writer with its own pose ``offset_xy`` (m) off the truth.
    ``spec`` defaults to the sounder's data sheet (64 beams, 120°, fliers 0.5 %)."""
    spec = SonarSpec() if spec is None else spec
    sonar, rng = Sonar(spec), np.random.default_rng([seed, sysid])
    y0 = spacing_m * (sysid - 1)
    with (
        path.open("wb") as fh,
        SoundingLog(fh, sysid=sysid, origin=ORIGIN, spec=spec) as log,
    ):
        for t in sonar.ping_times(*t_s):
            x, y, _, _, h = truth(np.array([t]), y0)
            ping = sonar.ping(t, float(x[0]), float(y[0]), h, 0.0, seabed, rng)
            log.append(
                ping_records(
                    T0_MS + round(t * 1e3),
                    ping,
                    x[0] + offset_xy[0],
                    y[0] + offset_xy[1],
                    h,
                    spec.draft_m,
                )
            )
    return path
