"""The simulated fleet's echosounders: each boat pings the seabed as it sails, logs every sounding
and hands its vehicle core the cells it closed (simulator.sounder in simulator.fleet.SimFleet)."""

from __future__ import annotations

import io

import numpy as np

from dialect.soundings import cell_centre
from planner import GeoOrigin, bundled_mission_path, load_mission
from simulator.fleet import SimFleet
from simulator.seabed import limfjord_seabed
from simulator.sonar import SonarSpec
from simulator.vehicle.soundings import read_sounding_log

ORIGIN = GeoOrigin(57.0525, 9.9270, 0.0)


def _fleet(tmp_path, n: int = 2, **kw) -> tuple[SimFleet, list, dict]:
    files: dict[int, io.BufferedWriter] = {}

    def opener(sysid: int):
        files[sysid] = (tmp_path / f"boat_{sysid}.snd").open("wb")
        return files[sysid]

    fleet = SimFleet(
        n,
        ORIGIN,
        mission=load_mission(bundled_mission_path()),
        seed=3,
        seabed=limfjord_seabed(ORIGIN),
        sonar=SonarSpec(),
        sounding_log=opener,
        **kw,
    )
    reports: list = []
    for core in fleet.cores:  # a spy on the sans-IO core's input: what the sounder hands it
        queue = core.queue_depth
        core.queue_depth = lambda r, now, q=queue, s=core.sysid: (reports.append((s, r)), q(r, now))
    return fleet, reports, files


def test_boats_grid_the_seabed_they_sail_over(tmp_path) -> None:
    fleet, reports, files = _fleet(tmp_path)
    fleet.advance_to(90.0)
    fleet.finish_soundings()
    seabed = limfjord_seabed(ORIGIN)
    for sysid in (1, 2):
        cells = [c for s, r in reports if s == sysid for c in r.cells]
        assert len(cells) > 150  # 90 s at ~2 m/s, seven cells across the swath
        ij = [(c.i, c.j) for c in cells]
        assert len(set(ij)) == len(ij)  # a cell is closed once while the boat stays out of it
        x, y = np.array([cell_centre(c.i, c.j) for c in cells]).T
        err = np.array([c.depth_m for c in cells]) - seabed.depth_m(x, y)
        # The plane fit at the cell's centre against the seabed there: the sounder's noise is
        # 1 cm + 0.1 % of depth a beam; the formula bottom curves within a cell (its channel walls).
        assert np.percentile(np.abs(err), 95) < 0.1, np.percentile(np.abs(err), 95)
        truth = fleet.truth(sysid - 1)
        d = np.hypot(x[:, None] - truth.x_m[None, :], y[:, None] - truth.y_m[None, :]).min(axis=1)
        swath_half_m = 2 * 15.0 * np.tan(np.radians(60.0))  # deepest water of the area, 15 m
        assert d.max() < swath_half_m + 5.0
    for sysid, fh in files.items():
        fh.close()
        meta, records = read_sounding_log(tmp_path / f"boat_{sysid}.snd")
        sounder = fleet.sounders[sysid - 1]
        assert meta["sysid"] == sysid
        assert records.size == sounder.counts["soundings"] > 30_000
        assert sounder.counts["pings"] == 900  # 10 Hz for 90 s


def test_sonar_draws_leave_the_fleet_s_random_streams_alone(tmp_path) -> None:
    with_sonar, _, files = _fleet(tmp_path, n=1)
    plain = SimFleet(1, ORIGIN, mission=load_mission(bundled_mission_path()), seed=3)
    with_sonar.advance_to(30.0)
    plain.advance_to(30.0)
    for fh in files.values():
        fh.close()
    np.testing.assert_array_equal(with_sonar.fleet.x, plain.fleet.x)
