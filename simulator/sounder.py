"""A boat's echosounder as the simulated fleet runs it: pings, its full-rate log, its on-board grid.

:class:`BoatSounder` ties the pieces of one boat together: the :class:`~simulator.sonar.Sonar`
pings the :mod:`seabed <simulator.seabed>` from the boat's **true** pose (where the beams
really hit), each ping's returns become log records with the boat's **navigation** pose (where
the boat believes it was: :func:`~simulator.vehicle.soundings.ping_records`), which go to the
full-rate :class:`~simulator.vehicle.soundings.SoundingLog` (when the fleet's owner gave a file)
and to the :class:`~simulator.vehicle.soundings.OnboardGrid`; the cells it closes come back as a
:class:`~dialect.soundings.DepthReport` for the vehicle core's OCEANO_DEPTH_CELLS frames.

A control tick is 0.1–0.2 s and a multibeam pings at 10 Hz, so a tick holds a ping or two: each
ping takes the poses of the tick's start moved on by their velocities to the ping's time (true
and believed alike, so the sounding geometry stays consistent), and is recorded once its
latency has passed (a ping's returns reach the logger ``latency_s`` after it). Time is the
fleet's simulated seconds; a ping's log time is the boat's boot clock in ms (the telemetry's).

Sans-IO: the log writes to a binary file object its owner opened. Each boat draws its sonar
noise from a random stream of its own (seeded from the fleet's seed and its system id), so
switching the sonar on leaves the physics' and sensors' random draws as they were.
"""

from __future__ import annotations

import math
from typing import BinaryIO

import numpy as np

from dialect.depth_codec import NADIR_AGE_MAX_MS
from dialect.soundings import DEFAULT_CELL_M, DepthReport
from planner import GeoOrigin

from .sonar import Ping, SeabedLike, Sonar, SonarSpec
from .vehicle.soundings import OnboardGrid, SoundingLog, ping_records

#: Pings waiting for their latency at most (a stalled owner must not grow the list).
MAX_PENDING_PINGS = 64


class BoatSounder:
    """One boat's sonar, log and on-board grid (see the module docstring).

    Parameters
    ----------
    sysid : int
    spec : SonarSpec
    seabed : SeabedLike
        What the beams hit (depth m, positive down, at local ENU points; NaN: no bottom).
    origin : GeoOrigin
        The local ENU frame's origin (written into the log's metadata).
    seed : int
        The fleet's seed; the boat's stream is ``(seed, sysid)``.
    cell_m : float
        The survey lattice's cell size (m).
    log_file : binary file, optional
        Where the full-rate log goes (None: not logged).
    """

    def __init__(
        self,
        sysid: int,
        spec: SonarSpec,
        seabed: SeabedLike,
        origin: GeoOrigin,
        *,
        seed: int = 0,
        cell_m: float = DEFAULT_CELL_M,
        log_file: BinaryIO | None = None,
    ) -> None:
        self.sysid = int(sysid)
        self.spec = spec
        self.seabed = seabed
        self.sonar = Sonar(spec)
        self.rng = np.random.default_rng([int(seed), self.sysid, 26])
        self.grid = OnboardGrid(cell_m, spec=spec)
        self.cell_m = float(cell_m)
        where = {"lat_deg": origin.lat_deg, "lon_deg": origin.lon_deg, "alt_m": origin.alt_m}
        self.log = (
            None
            if log_file is None
            else SoundingLog(log_file, sysid=self.sysid, origin=where, spec=spec)
        )
        self._pending: list[tuple[Ping, float, float, float]] = []  # ping, nav x, y, heading
        self.counts = {"pings": 0, "soundings": 0, "cells": 0, "pings_dropped": 0}

    def step(
        self,
        t0_s: float,
        t1_s: float,
        true_pose: tuple[float, float, float, float, float, float],
        nav_pose: tuple[float, float, float, float, float],
        boot_s: float,
        nav_sigma_m: float = 0.0,
    ) -> DepthReport | None:
        """Ping over ``[t0_s, t1_s)`` and record what is ready by ``t1_s``.

        ``true_pose`` is ``(x_m, y_m, vx_mps, vy_mps, heading_rad, yaw_rate_radps)`` at ``t0_s``
        (local ENU, ENU yaw), ``nav_pose`` the boat's belief ``(x_m, y_m, vx_mps, vy_mps,
        heading_rad)`` then, ``nav_sigma_m`` its own 1σ position uncertainty (m: on a slope it is
        depth error too); ``boot_s`` is when the boat's clock started (s). Returns the cells
        closed by ``t1_s`` with the nadir depth (None: nothing closed).
        """
        self.grid.horizontal_sigma_m = max(float(nav_sigma_m), 0.0)
        x, y, vx, vy, heading, yaw_rate = true_pose
        nx, ny, nvx, nvy, nheading = nav_pose
        for t in self.sonar.ping_times(t0_s, t1_s):
            dt = float(t) - t0_s
            ping = self.sonar.ping(
                float(t),
                x + vx * dt,
                y + vy * dt,
                heading + yaw_rate * dt,
                yaw_rate,
                self.seabed,
                self.rng,
            )
            self.counts["pings"] += 1
            if len(self._pending) >= MAX_PENDING_PINGS:
                self._pending.pop(0)
                self.counts["pings_dropped"] += 1
            self._pending.append((ping, nx + nvx * dt, ny + nvy * dt, nheading + yaw_rate * dt))
        ready = [p for p in self._pending if p[0].ready_s <= t1_s + 1e-9]
        if ready:
            self._pending = [p for p in self._pending if p[0].ready_s > t1_s + 1e-9]
            recs = [
                ping_records(_ms(ping.t_s - boot_s), ping, px, py, ph, self.spec.draft_m)
                for ping, px, py, ph in ready
            ]
            records = np.concatenate(recs) if len(recs) > 1 else recs[0]
            self.counts["soundings"] += int(records.size)
            if self.log is not None:
                self.log.append(records)
            self.grid.add(records)
        now_ms = _ms(t1_s - boot_s)
        cells = self.grid.poll(now_ms)
        return self._report(now_ms, cells)

    def finish(self, t_s: float, boot_s: float) -> DepthReport | None:
        """The survey's end: every open cell closed, the log flushed."""
        if self.log is not None:
            self.log.flush()
        return self._report(_ms(t_s - boot_s), self.grid.flush())

    def _report(self, now_ms: int, cells: list) -> DepthReport | None:
        if not cells:
            return None
        self.counts["cells"] += len(cells)
        nadir_t = self.grid.nadir_t_ms
        nadir = self.grid.nadir_m
        age = 0 if nadir_t is None or not math.isfinite(nadir) else max(now_ms - int(nadir_t), 0)
        if age > NADIR_AGE_MAX_MS:  # too old to say anything of the water under the boat now
            nadir, age = math.nan, 0
        return DepthReport(now_ms, self.cell_m, float(nadir), int(age), tuple(cells))


def _ms(t_s: float) -> int:
    return max(int(round(t_s * 1000.0)), 0)


__all__ = ["MAX_PENDING_PINGS", "BoatSounder"]
