"""oceano replay rebuilds the live bathymetry from the tlog: the same depth reports, the same grid
cell for cell (gcs.survey.rebuild), and the CLI writes it as GeoTIFF and netCDF."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import rasterio
import xarray as xr
from shapely.geometry import box

from gcs.core import CoreConfig, GcsCore, Soundings
from gcs.core.linkplan import SURVEY_DEPTH_BYTES_PER_S
from gcs.records.tlog import TlogWriter
from gcs.sitl.harness import Harness
from gcs.survey.grid import LiveGrid
from gcs.survey.rebuild import rebuild_grid
from planner import bundled_mission_path, load_mission
from simulator.fleet import SimFleet
from simulator.radio import RadioChannel, RadioParams
from simulator.seabed import limfjord_seabed
from simulator.sonar import SonarSpec

MISSION = load_mission(bundled_mission_path())
AREA = box(-600.0, -400.0, 600.0, 400.0)


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("replay_grid")
    config = CoreConfig(origin=MISSION.origin, depth_bytes_per_s=SURVEY_DEPTH_BYTES_PER_S)
    core = GcsCore(config)
    sim = SimFleet(
        2, MISSION.origin, mission=MISSION, seed=8, seabed=limfjord_seabed(MISSION.origin),
        sonar=SonarSpec(),
    )  # fmt: skip
    h = Harness(core, sim, RadioChannel(RadioParams(loss_p=0.05), seed=8), keep_states=False)
    live = LiveGrid(5.0, "1a", AREA)
    tlog = TlogWriter(out / "gcs.tlog")
    receive = core.receive

    def logged(link, addr, data, t_s):  # as the service: every frame in the tlog first
        tlog.write_frames(t_s, data)
        return receive(link, addr, data, t_s)

    core.receive = logged

    def on_action(a, t_s: float) -> None:
        if isinstance(a, Soundings):
            live.add(a.report.cells, a.horizontal_sigma_m, a.report.cell_m)

    h.on_action = on_action
    h.run(100.0)
    tlog.close()
    return {"out": out, "live": live, "config": config}


def test_the_tlog_gives_the_live_grid_back_cell_for_cell(run) -> None:
    live = run["live"].layers()
    again = rebuild_grid(run["out"] / "gcs.tlog", run["config"], AREA).layers()
    assert (live.hits > 0).sum() > 100
    np.testing.assert_array_equal(again.hits, live.hits)
    np.testing.assert_array_equal(again.depth_m, live.depth_m)
    np.testing.assert_array_equal(again.u95_m, live.u95_m)


def test_oceano_replay_grid_writes_the_chart(run, tmp_path) -> None:
    tlog = run["out"] / "gcs.tlog"
    done = subprocess.run(
        [sys.executable, "-m", "gcs.cli", "replay", str(tlog), "--grid", str(tmp_path)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "cells with data" in done.stdout
    with rasterio.open(tmp_path / "bathymetry_live.tif") as src:
        depth = src.read(1)
        assert src.crs is not None and src.res == (5.0, 5.0)
    ds = xr.open_dataset(tmp_path / "bathymetry.nc")
    try:
        n_tif = int(np.isfinite(depth).sum())
        assert n_tif == int(np.isfinite(ds["depth"].values).sum()) > 100
    finally:
        ds.close()
    bad = subprocess.run(
        [sys.executable, "-m", "gcs.cli", "replay", str(tmp_path / "none.tlog"), "--grid", "x"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert bad.returncode == 2 and "none.tlog" in bad.stderr
