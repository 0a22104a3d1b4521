"""``oceano survey --merge``: the final grid from files the test writes, end to end."""

from __future__ import annotations

import json

import numpy as np
import pytest
import rasterio
import xarray as xr
from pyproj import CRS
from shapely.geometry import box

from gcs.cli import main
from gcs.records.store import Store
from gcs.survey import LiveGrid, SurveyBook, to_record
from gcs.survey.exports import local_crs_wkt
from planner.geodesy import GeoOrigin
from planner.survey_area import plan_lines
from tests.survey.synthetic import ORIGIN, soundings, write_log, write_tlog


def _seabed(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return 8.0 + 0.02 * (x - 100.0) + 0.01 * y  # a gentle slope, m positive down


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("merge")
    tlog = write_tlog(d / "gcs.tlog", (1, 2), seconds=60.0)
    t = np.arange(2.0, 58.0, 0.1)
    logs = [
        write_log(d / "boat1.snd", soundings(t, 1, (1.5, 0.0), _seabed), sysid=1),
        write_log(d / "boat2.snd", soundings(t, 2, depth_fn=_seabed), sysid=2),
    ]
    return d, tlog, logs, t


def _merge(capsys, *args) -> tuple[int, str, str]:
    code = main(["survey", "--merge", *map(str, args)])
    out, err = capsys.readouterr()
    return code, out, err


def test_end_to_end_writes_a_geotiff_that_reads_back(run, capsys) -> None:
    d, tlog, logs, t = run
    code, out, err = _merge(capsys, *logs, "--tlog", tlog, "--out", d / "out")
    assert code == 0, err
    assert "final grid:" in out and "boat1.snd: vessel 1" in out
    assert "0 rejected as fliers" in out and "S-44 1a compliant" in out
    tif, nc, js = (d / "out" / f for f in ("bathymetry.tif", "bathymetry.nc", "merge.json"))
    assert tif.is_file() and nc.is_file() and js.is_file()
    fig = json.loads(js.read_text())
    assert fig["grid"]["area"] == "bounding box of the cells" and fig["grid"]["order"] == "1a"
    with rasterio.open(tif) as src:
        assert src.count == 3 and src.descriptions == ("depth", "uncertainty", "hits")
        crs = CRS.from_wkt(src.crs.to_wkt())
        assert crs == CRS.from_wkt(local_crs_wkt(GeoOrigin(ORIGIN["lat_deg"], ORIGIN["lon_deg"])))
        op = crs.coordinate_operation
        assert op is not None and op.method_name == "Orthographic"
        assert src.res == (5.0, 5.0)
        depth, u95, hits = src.read(1), src.read(2), np.nan_to_num(src.read(3))
        assert hits.sum() == 2 * t.size * 9 == fig["grid"]["soundings"]
        rows, cols = np.nonzero(hits >= 20)
        xs, ys = rasterio.transform.xy(src.transform, rows, cols)
    with xr.open_dataset(nc) as ds:
        assert int(ds["hits"].sum()) == fig["grid"]["soundings"]
    # each well-hit cell's depth is the plane's at the cell's centre: the seabed's there, within
    # the fused track's ~0.1 m over the 2 % slope (measured max 0.013 m)
    err_m = depth[rows, cols] - _seabed(np.asarray(xs), np.asarray(ys))
    assert rows.size > 50
    assert np.max(np.abs(err_m)) < 0.03, np.max(np.abs(err_m))
    # nine beams 3-5 m apart: most cells hold one beam's line, whose slope across it the plane's
    # prior (0.1 m/m) holds, and their σ says so (up to 0.1 m/m × the line's offset from the
    # centre; measured u95 0.005-0.41 m, |error| at most 0.54 u95)
    assert np.all(u95[rows, cols] > 0) and np.all(u95[rows, cols] < 0.5), u95[rows, cols].max()
    assert np.all(np.abs(err_m) < u95[rows, cols])
    assert np.isnan(depth[hits == 0]).all()
    assert fig["logs"][0]["mean_shift_xy_m"][0] == pytest.approx(-1.5, abs=0.15)


def test_live_grid_disagreement_is_reported(run, capsys) -> None:
    d, tlog, logs, _ = run
    assert _merge(capsys, *logs, "--tlog", tlog, "--out", d / "a")[0] == 0
    live = d / "live.tif"
    with rasterio.open(d / "a" / "bathymetry.tif") as src:
        profile = src.profile
        bands = src.read()
    r, c = np.nonzero(bands[2] >= 20)
    bands[0, r[:3], c[:3]] += 1.0  # three well-hit cells 1 m off
    with rasterio.open(live, "w", **profile) as dst:
        dst.write(bands)
    code, out, err = _merge(capsys, *logs, "--tlog", tlog, "--out", d / "b", "--live", live)
    assert code == 0, err
    lv = json.loads((d / "b" / "merge.json").read_text())["live"]
    n = int((bands[2] > 0).sum())
    assert lv["cells_compared"] == n
    assert lv["beyond_2x_u95"] == 3
    assert lv["rms_m"] == pytest.approx(np.sqrt(3.0 / n), rel=1e-4)
    assert sorted(w["diff_m"] for w in lv["worst"]) == [-1.0, -1.0, -1.0]
    assert "3 beyond 2× their combined u95" in out


def test_a_state_db_without_networks_is_accepted(run, capsys, tmp_path) -> None:
    _, tlog, logs, _ = run
    db = tmp_path / "gcs.db"
    Store(db).close()
    code, _, err = _merge(capsys, *logs, "--tlog", tlog, "--db", db, "--out", tmp_path / "o")
    assert code == 0, err
    code, _, err = _merge(
        capsys, *logs, "--tlog", tlog, "--db", tmp_path / "no.db", "--out", tmp_path / "o"
    )
    assert code == 1 and "no.db: no such state DB" in err


def test_a_log_cut_in_its_last_record_merges_and_counts_the_cut_bytes(
    run, capsys, tmp_path
) -> None:
    _, tlog, logs, t = run
    p = tmp_path / "cut.snd"
    p.write_bytes(logs[0].read_bytes()[:-7])  # the boat lost power mid-record
    code, out, err = _merge(capsys, p, logs[1], "--tlog", tlog, "--out", tmp_path / "o")
    assert code == 0, err
    assert "cut.snd: vessel 1" in out
    fig = json.loads((tmp_path / "o" / "merge.json").read_text())
    assert [log["cut_bytes"] for log in fig["logs"]] == [27, 0]
    assert fig["logs"][0]["soundings"] == t.size * 9 - 1
    assert fig["grid"]["soundings"] == 2 * t.size * 9 - 1


@pytest.mark.parametrize("bad", ["header", "magic", "outside"])
def test_bad_inputs_exit_1_naming_the_file(run, capsys, tmp_path, bad) -> None:
    _, tlog, logs, _ = run
    p = tmp_path / f"{bad}.snd"
    if bad == "header":
        p.write_bytes(logs[0].read_bytes()[:40])  # cut inside the JSON metadata
        why = "header cut short"
    elif bad == "magic":
        p.write_bytes(b"NOTSND1\n" + logs[0].read_bytes()[8:])
        why = "not a sounding log"
    else:
        write_log(p, soundings(np.arange(500.0, 510.0, 0.5), 1))
        why = "outside vessel 1's fused track"
    code, _, err = _merge(capsys, logs[1], p, "--tlog", tlog, "--out", tmp_path / "o")
    assert code == 1
    assert f"{bad}.snd" in err and why in err
    assert not (tmp_path / "o" / "bathymetry.tif").exists()


def test_merge_needs_a_tlog_and_an_out_dir(run, capsys) -> None:
    _, _, logs, _ = run
    code, _, err = _merge(capsys, *logs)
    assert code == 2 and "--tlog" in err


def _survey_db(path, area, order="special", ids=("bay",)):
    """A state DB holding survey records over ``area`` (local ENU, m)."""
    water = area.buffer(60.0)
    store = Store(path)
    store.save_surveys(
        {
            sid: to_record(
                SurveyBook(sid, area, water, plan_lines(area, 40.0, 0.1, water=water), order=order)
            )
            for sid in ids
        }
    )
    store.close()
    return path


def test_a_state_dbs_survey_gives_the_area_and_order_of_the_live_grid(
    run, capsys, tmp_path
) -> None:
    _, tlog, logs, t = run
    area = box(50.0, -60.0, 300.0, 120.0)
    db = _survey_db(tmp_path / "gcs.db", area)
    code, out, err = _merge(capsys, *logs, "--tlog", tlog, "--db", db, "--out", tmp_path / "o")
    assert code == 0, err
    assert "over survey bay" in out and "S-44 special compliant" in out
    fig = json.loads((tmp_path / "o" / "merge.json").read_text())
    live = LiveGrid(5.0, "special", area).layers()  # the GCS's live grid of that survey
    g = fig["grid"]
    assert fig["surveys"] == ["bay"] and g["area"] == "survey" and g["order"] == "special"
    assert (g["i0"], g["j0"], tuple(g["shape"])) == (live.i0, live.j0, live.depth_m.shape)
    assert g["area_cells"] == int(live.in_area.sum()) == 50 * 36
    assert g["soundings"] == 2 * t.size * 9 and g["summaries"]["refused_outside"] == 0
    with rasterio.open(tmp_path / "o" / "bathymetry.tif") as src:
        assert (src.height, src.width) == live.depth_m.shape
        assert (src.transform.c, src.transform.f) == (live.i0 * 5.0, 120.0)
    with xr.open_dataset(tmp_path / "o" / "bathymetry.nc") as ds:
        assert np.allclose(ds["x"].values, live.x_m()) and np.allclose(ds["y"].values, live.y_m())
    # --order overrides the survey's
    code, out, err = _merge(
        capsys, *logs, "--tlog", tlog, "--db", db, "--order", "2", "--out", tmp_path / "o2"
    )
    assert code == 0 and "S-44 2 compliant" in out, err


def test_a_state_db_of_several_surveys_needs_the_one_named(run, capsys, tmp_path) -> None:
    _, tlog, logs, _ = run
    db = _survey_db(tmp_path / "gcs.db", box(50.0, -60.0, 300.0, 120.0), ids=("a", "b"))
    code, _, err = _merge(capsys, *logs, "--tlog", tlog, "--db", db, "--out", tmp_path / "o")
    assert code == 1 and "surveys ['a', 'b']: name the one to grid with --survey" in err
    code, _, err = _merge(
        capsys, *logs, "--tlog", tlog, "--db", db, "--survey", "c", "--out", tmp_path / "o"
    )
    assert code == 1 and "no survey 'c'" in err
    code, out, err = _merge(
        capsys, *logs, "--tlog", tlog, "--db", db, "--survey", "b", "--out", tmp_path / "o"
    )
    assert code == 0 and "over survey b" in out, err
    code, _, err = _merge(capsys, *logs, "--tlog", tlog, "--survey", "b", "--out", tmp_path / "o")
    assert code == 2 and "--survey ID needs --db" in err
