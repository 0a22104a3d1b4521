"""The fused track again, smoothed, and the soundings placed on it: the final merge's steps 2 and 3.

:mod:`gcs.survey.merge` makes the final grid from the boats' sounding logs; this module holds the
part of it that is about *positions*, and nothing about logs, cells or files. It rebuilds each
vessel's fused track from the tlog (:func:`tracks_from_tlog`: the frames through a fresh
:class:`~gcs.core.GcsCore` as ``oceano replay`` does, the kept samples run again through
:class:`estimator.VesselFilter` with its history recorded and smoothed by
:func:`estimator.smoother.smooth_run`, interval by interval) and evaluates it at any time
(:func:`track_at`: a cubic Hermite on positions and velocities, the heading linear on its wrapped
difference, the covariance linear). :func:`regeoreference` then replaces a log's own pose by the
smoothed one, once a ping, and says where each sounding lands, with its horizontal 1σ (the
position covariance's larger axis plus the heading's σ times the across-track offset).

The seam is where the merge's inputs change from the GCS's view (tlog frames, fused states) to
the boat's (records, cells): everything here is vectorised numpy on a :class:`Track`, testable
without a sounding log, and the gridding in :mod:`gcs.survey.merge` only reads what
:class:`Regeo` gives it. Errors are :class:`~gcs.errors.MergeError`, as the merge's.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from dialect.messages import GCS_SYSTEM_ID, VesselSample
from estimator import Measurement, VesselFilter
from estimator.smoother import FilterHistory, smooth_run
from simulator.vehicle import soundings as boatlog

from ..core import CoreConfig, GcsCore, Publish
from ..core.fusion import FusedState, Fusion, to_estimator
from ..errors import MergeError, TlogError
from ..records.replay import source_system
from ..records.tlog import read_tlogs

_ANGULAR = np.arange(9) == 6  # the heading, in the estimator's state order
_IX, _IVX, _IY, _IVY, _IH = 0, 1, 3, 4, 6


# ------------------------------------------------------------------------------- fused tracks
class Track(NamedTuple):
    """A vessel's smoothed fused track (local ENU, m; the vessel's boot clock, s).

    ``segment`` numbers the smoothing intervals: no interpolation crosses two. ``P_xy`` is the
    smoothed (2, 2) position covariance, m²; ``var_heading`` the heading's variance, rad².
    ``filtered_xy`` the forward pass's (filtered) positions at the same times, for comparison.
    """

    t_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    vx_mps: np.ndarray
    vy_mps: np.ndarray
    heading_rad: np.ndarray
    P_xy: np.ndarray
    var_heading: np.ndarray
    segment: np.ndarray
    filtered_xy: np.ndarray


class _KeepingFusion(Fusion):
    """The GCS's fusion, keeping every vessel's samples as it fuses them (split at reboots)."""

    def __init__(self) -> None:
        super().__init__()
        self.kept: dict[int, list[list[VesselSample]]] = {}
        self._fusing = False

    def reset(self, vid: int) -> None:
        super().reset(vid)
        # A restart from outside (a reboot: the clock went back) starts a new interval; the
        # fusion's own gap restarts are found again from the samples' times.
        if not self._fusing and self.kept.get(vid, [[]])[-1]:
            self.kept[vid].append([])

    def fuse(self, batches: Mapping[int, Sequence[VesselSample]]) -> list[FusedState]:
        for vid, samples in batches.items():
            self.kept.setdefault(vid, [[]])[-1].extend(samples)
        self._fusing = True
        try:
            return super().fuse(batches)
        finally:
            self._fusing = False


def _smooth(samples: Sequence[VesselSample], config: Any) -> tuple[np.ndarray, ...] | None:
    t, z, valid = to_estimator(samples)
    history = FilterHistory()
    f = VesselFilter(config, history=history)
    for k in range(t.size):
        f.step(Measurement(t[k], z[k], valid[k]))
    if len(history) < 2:
        return None
    run = history.run()
    x, P = smooth_run(run, _ANGULAR)
    return run.t_s, x, P, run.x_post


def tracks_from_tlog(
    path: str | Path, config: CoreConfig | None = None, max_gap_s: float | None = None
) -> dict[int, Track]:
    """Each vessel's smoothed fused track (keyed by vessel id) from a tlog (or a rotated log).

    :class:`MergeError` naming the file if it cannot be read or holds no fused state.
    """
    fusion = _KeepingFusion()
    gap = fusion.max_gap_s if max_gap_s is None else max_gap_s
    core = GcsCore(config or CoreConfig(), fusion=fusion)
    core.add_link("replay", datagram=True)
    states = 0
    try:
        for t_s, frame in read_tlogs(path):
            if source_system(frame) == GCS_SYSTEM_ID:
                continue  # what the GCS sent: not input to the fusion
            for action in core.receive("replay", "tlog", frame, t_s):
                states += isinstance(action, Publish) and action.what == "state"
    except (TlogError, OSError) as exc:
        raise MergeError(f"{path}: cannot replay the tlog ({exc})") from None
    if not states:
        raise MergeError(f"{path}: no fused state in the tlog (no vessel telemetry)")
    out: dict[int, Track] = {}
    for vid, segments in fusion.kept.items():
        parts: list[tuple[np.ndarray, ...]] = []
        for samples in segments:
            if not samples:
                continue
            ms = np.array([s.time_boot_ms for s in samples], dtype=np.int64)
            cuts = np.flatnonzero(np.diff(ms) > gap * 1e3) + 1
            for piece in np.split(np.arange(ms.size), cuts):
                got = _smooth([samples[i] for i in piece], fusion.filter.config)
                if got is not None:
                    parts.append(got)
        if not parts:
            continue
        t = np.concatenate([p[0] for p in parts])
        if np.any(np.diff(t) <= 0):
            raise MergeError(
                f"{path}: vessel {vid}'s clock went back (a reboot) and the intervals overlap; "
                "merge each boot's log against its own part of the tlog"
            )
        x = np.concatenate([p[1] for p in parts])
        P = np.concatenate([p[2] for p in parts])
        xf = np.concatenate([p[3] for p in parts])
        seg = np.concatenate([np.full(p[0].size, k) for k, p in enumerate(parts)])
        out[vid] = Track(
            t,
            x[:, _IX],
            x[:, _IY],
            x[:, _IVX],
            x[:, _IVY],
            x[:, _IH],
            P[:, [[_IX, _IX], [_IY, _IY]], [[_IX, _IY], [_IX, _IY]]],
            P[:, _IH, _IH],
            seg,
            xf[:, [_IX, _IY]],
        )
    return out


# -------------------------------------------------------------------------- re-georeferencing
class TrackAt(NamedTuple):
    """A smoothed track at given times: position (local ENU, m), heading (ENU yaw, rad), the
    position covariance terms ``pxx, pxy, pyy`` (m²) and the heading's variance (rad²); ``inside``
    False where the track does not cover the time (those rows are NaN)."""

    x_m: np.ndarray
    y_m: np.ndarray
    heading_rad: np.ndarray
    pxx: np.ndarray
    pxy: np.ndarray
    pyy: np.ndarray
    var_heading: np.ndarray
    inside: np.ndarray


def track_at(t_s: np.ndarray, track: Track) -> TrackAt:
    """The smoothed pose at times ``t_s`` (the vessel's clock, s), vectorised.

    Position: a cubic Hermite between the two track states around each time (their positions
    and velocities). Heading: linear on the wrapped difference. Covariance: linear between the
    two states. A time outside the track, or between two smoothing intervals, is not inside.
    """
    t_s = np.asarray(t_s, dtype=float)
    tt = track.t_s
    n = tt.size
    if n < 2:
        nan = np.full(t_s.shape, np.nan)
        return TrackAt(nan, nan, nan, nan, nan, nan, nan, np.zeros(t_s.shape, bool))
    k = np.clip(np.searchsorted(tt, t_s, side="right") - 1, 0, n - 2)
    k1 = k + 1
    dt = tt[k1] - tt[k]
    u = (t_s - tt[k]) / dt
    inside = (u >= 0.0) & (u <= 1.0) & (track.segment[k] == track.segment[k1])
    u2, u3 = u * u, u * u * u
    h00, h10, h01, h11 = 2 * u3 - 3 * u2 + 1, u3 - 2 * u2 + u, 3 * u2 - 2 * u3, u3 - u2
    px = (
        h00 * track.x_m[k]
        + h10 * dt * track.vx_mps[k]
        + h01 * track.x_m[k1]
        + h11 * dt * track.vx_mps[k1]
    )
    py = (
        h00 * track.y_m[k]
        + h10 * dt * track.vy_mps[k]
        + h01 * track.y_m[k1]
        + h11 * dt * track.vy_mps[k1]
    )
    h0 = track.heading_rad[k]
    dh = track.heading_rad[k1] - h0
    dh -= 2 * np.pi * np.round(dh / (2 * np.pi))
    hdg = h0 + u * dh
    w0 = 1.0 - u
    P = track.P_xy
    out = TrackAt(
        px,
        py,
        hdg,
        w0 * P[k, 0, 0] + u * P[k1, 0, 0],
        w0 * P[k, 0, 1] + u * P[k1, 0, 1],
        w0 * P[k, 1, 1] + u * P[k1, 1, 1],
        w0 * track.var_heading[k] + u * track.var_heading[k1],
        inside,
    )
    for a in out[:-1]:
        a[~inside] = np.nan
    return out


def _sigma_h(across: np.ndarray, c: np.ndarray, s: np.ndarray, at: TrackAt) -> np.ndarray:
    """The larger axis (1σ, m) of a sounding's horizontal covariance: the position's, plus a
    heading error δθ moving the offset ``across`` by ``across·δθ`` along ``(cos θ, sin θ)``."""
    sw = across * across * at.var_heading
    a = at.pxx + sw * c * c
    b = at.pxy + sw * c * s
    d = at.pyy + sw * s * s
    return np.sqrt(np.maximum(0.5 * (a + d) + np.sqrt(0.25 * (a - d) ** 2 + b * b), 0.0))


class Placed(NamedTuple):
    """Soundings re-georeferenced (local ENU, m); ``inside`` False where the track does not cover
    the sounding's time (those rows are NaN)."""

    x_m: np.ndarray
    y_m: np.ndarray
    sigma_h_m: np.ndarray
    inside: np.ndarray


def georeference(
    t_s: np.ndarray, range_m: np.ndarray, angle_rad: np.ndarray, track: Track
) -> Placed:
    """Place soundings (times on the vessel's clock, s) with a smoothed track, vectorised: the
    pose of :func:`track_at` plus the across-track offset ``range·sin(angle)`` to starboard
    (right of the heading: ``(sin θ, −cos θ)`` for ENU yaw θ), as the boat's gridder places them
    (:func:`simulator.vehicle.soundings.georeference`)."""
    at = track_at(t_s, track)
    c, s = np.cos(at.heading_rad), np.sin(at.heading_rad)
    across = np.asarray(range_m, dtype=float) * np.sin(np.asarray(angle_rad, dtype=float))
    return Placed(at.x_m + across * s, at.y_m - across * c, _sigma_h(across, c, s, at), at.inside)


class Regeo(NamedTuple):
    """A log's records re-georeferenced (:func:`regeoreference`).

    ``records`` (:data:`SOUNDING_DTYPE`) are those the track covers, in time order, their
    ``x_m``, ``y_m``, ``heading_rad`` the smoothed track's at the ping's time; per record, where
    the sounding lands (``x_m``, ``y_m``, local ENU m), its horizontal 1σ (m) and how far that is
    from where the boat put it (``dx_m``, ``dy_m``: smoothed minus own)."""

    records: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    sigma_h_m: np.ndarray
    dx_m: np.ndarray
    dy_m: np.ndarray


def own_positions(records: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where the boat itself put its soundings: its position plus the across-track offset along
    its own heading (local ENU, m)."""
    x, y, _ = boatlog.georeference(
        records["range_m"], records["angle_rad"], records["x_m"], records["y_m"],
        records["heading_rad"],
    )  # fmt: skip
    return x, y


def regeoreference(records: np.ndarray, track: Track) -> Regeo:
    """``records`` with the boat's pose replaced by ``track``'s (see :class:`Regeo`).

    The pose is computed once a ping (records of one ``t_ms``) and repeated over its beams; a log
    out of time order is sorted first (stably: the beams keep their order).
    """
    t_ms = np.asarray(records["t_ms"])
    if t_ms.size > 1 and bool(np.any(t_ms[1:] < t_ms[:-1])):
        records = records[np.argsort(t_ms, kind="stable")]
        t_ms = np.asarray(records["t_ms"])
    n = t_ms.size
    start = (
        np.flatnonzero(np.concatenate(([True], t_ms[1:] != t_ms[:-1])))
        if n
        else np.empty(0, np.int64)
    )
    count = np.diff(np.append(start, n))
    at = track_at(t_ms[start] * 1e-3, track)
    keep = at.inside
    if keep.all():
        out = np.array(records)
    else:
        out = records[np.repeat(keep, count)]
        count = count[keep]
        at = TrackAt(*(a[keep] for a in at))
    ox, oy = own_positions(out)
    hdg = at.heading_rad
    c, s = np.repeat(np.cos(hdg), count), np.repeat(np.sin(hdg), count)
    px, py = np.repeat(at.x_m, count), np.repeat(at.y_m, count)
    out["x_m"] = px
    out["y_m"] = py
    hr = np.repeat(hdg, count)
    out["heading_rad"] = hr
    across = out["range_m"].astype(float) * np.sin(out["angle_rad"].astype(float))
    x = px + across * s
    y = py - across * c
    pxx, pxy, pyy, vh = (np.repeat(a, count) for a in (at.pxx, at.pxy, at.pyy, at.var_heading))
    per = TrackAt(px, py, hr, pxx, pxy, pyy, vh, np.ones(out.size, bool))
    return Regeo(out, x, y, _sigma_h(across, c, s, per), x - ox, y - oy)


__all__ = [
    "Placed",
    "Regeo",
    "Track",
    "TrackAt",
    "georeference",
    "own_positions",
    "regeoreference",
    "track_at",
    "tracks_from_tlog",
]
