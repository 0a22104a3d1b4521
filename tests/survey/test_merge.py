"""The merge after recovery: the sounding log reader, re-georeferencing, the boat's gridder on the
smoothed track, the live grid's merge of the boats, the files, the track."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import rasterio
import xarray as xr
from pyproj import CRS
from shapely.geometry import box

from gcs.survey import LiveGrid
from gcs.survey.exports import local_crs_wkt
from gcs.survey.merge import (
    MergeError,
    Track,
    georeference,
    grid_log,
    merge,
    own_positions,
    read_sounding_log,
    regeoreference,
    track_at,
    tracks_from_tlog,
)
from planner.geodesy import GeoOrigin
from simulator.seabed import limfjord_seabed
from simulator.sonar import Sonar, SonarSpec
from simulator.vehicle import soundings as boatlog
from simulator.vehicle.soundings import MAGIC, SOUNDING_DTYPE, SoundingLog, ping_records
from tests.survey.synthetic import (
    ORIGIN,
    T0_MS,
    soundings,
    truth,
    write_log,
    write_sonar_log,
    write_tlog,
)

GEO = GeoOrigin(ORIGIN["lat_deg"], ORIGIN["lon_deg"])

#: A sonar on a steady platform: no errors that a ping's beams share (heave, roll, sound speed),
#: so the bounds below are the gridder's and the geometry's own (with them, a cell's depth is
#: honest to its ~3 cm σ: tests/simulator/test_honest_sigma.py).
STEADY = {"heave_sigma_m": 0.0, "roll_sigma_rad": 0.0, "sound_speed_sigma": 0.0}


def _line_track(heading_rad: float, t_s=None, x0=100.0, y0=50.0, speed=2.0, sigma=0.1) -> Track:
    """A noise-free track on a straight line (the vessel's clock from 0 s), σ ``sigma`` m."""
    t = np.arange(0.0, 20.0, 0.2) if t_s is None else t_s
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    n = t.size
    P = np.zeros((n, 2, 2))
    P[:, 0, 0] = P[:, 1, 1] = sigma**2
    return Track(
        t,
        x0 + speed * c * t,
        y0 + speed * s * t,
        np.full(n, speed * c),
        np.full(n, speed * s),
        np.full(n, heading_rad),
        P,
        np.full(n, 1e-4),
        np.zeros(n, np.int64),
        np.zeros((n, 2)),
    )


@pytest.mark.parametrize(
    ("heading_rad", "angle_rad", "expect_dxy"),
    [
        (0.0, math.radians(30), (0.0, -5.0)),  # east-bound: starboard is south
        (0.0, math.radians(-30), (0.0, 5.0)),  # port is north
        (math.pi / 2, math.radians(30), (5.0, 0.0)),  # north-bound: starboard is east
        (math.pi, math.radians(30), (0.0, 5.0)),  # west-bound: starboard is north
        (-math.pi / 2, math.radians(-30), (5.0, 0.0)),  # south-bound: port is east
    ],
)
def test_a_sounding_at_a_known_time_and_pose_lands_at_the_right_place(
    heading_rad, angle_rad, expect_dxy
) -> None:
    track = _line_track(heading_rad)
    # 5.1 s: between two states; the Hermite on a straight line at constant speed is exact
    t = np.array([5.1])
    placed = georeference(t, np.array([10.0]), np.array([angle_rad]), track)
    bx = 100.0 + 2.0 * math.cos(heading_rad) * 5.1
    by = 50.0 + 2.0 * math.sin(heading_rad) * 5.1
    assert placed.inside.tolist() == [True]
    assert placed.x_m[0] == pytest.approx(bx + expect_dxy[0], abs=1e-9)
    assert placed.y_m[0] == pytest.approx(by + expect_dxy[1], abs=1e-9)
    # horizontal σ: the position's 0.1 m and the heading's 0.01 rad over the 5 m offset
    assert placed.sigma_h_m[0] == pytest.approx(math.hypot(0.1, 5.0 * 0.01), rel=1e-9)


def test_hermite_follows_a_turn_between_states() -> None:
    # a circle of radius 50 m at 2 m/s sampled every 0.2 s: the cubic between states is within
    # millimetres of the arc, where a straight chord would cut it by ~ L²/8R = 0.4 mm... at 1 s
    # spacing a chord is 2.5 mm off, the Hermite ~ 1e-5 m
    r, w = 50.0, 2.0 / 50.0
    t = np.arange(0.0, 60.0, 1.0)
    n = t.size
    P = np.tile(np.eye(2) * 0.01, (n, 1, 1))
    th = w * t
    track = Track(
        t,
        r * np.sin(th),
        r * (1 - np.cos(th)),
        2.0 * np.cos(th),
        2.0 * np.sin(th),
        th,
        P,
        np.zeros(n),
        np.zeros(n, np.int64),
        np.zeros((n, 2)),
    )
    ts = np.linspace(0.5, 58.5, 200)
    placed = georeference(ts, np.zeros(200), np.zeros(200), track)
    err = np.hypot(placed.x_m - r * np.sin(w * ts), placed.y_m - r * (1 - np.cos(w * ts)))
    assert err.max() < 1e-4


def test_re_georeferencing_moves_the_soundings_by_the_navigation_offset() -> None:
    t = np.arange(0.0, 30.0, 0.1)
    rec = soundings(t, offset_xy=(3.0, -2.0))  # the boat's own position was 3 m E, 2 m S off
    x, y, vx, vy, h = truth(np.arange(0.0, 31.0, 0.2))
    n = x.size
    track = Track(
        np.arange(0.0, 31.0, 0.2) + T0_MS * 1e-3,
        x,
        y,
        vx,
        vy,
        np.full(n, h),
        np.tile(np.eye(2) * 0.04, (n, 1, 1)),
        np.full(n, 1e-6),
        np.zeros(n, np.int64),
        np.zeros((n, 2)),
    )
    placed = georeference(rec["t_ms"] * 1e-3, rec["range_m"], rec["angle_rad"], track)
    ox, oy = own_positions(rec)
    assert placed.inside.all()
    # float32 storage of the log's positions (~1e-5 m at 100 m) bounds the agreement
    assert np.max(np.abs(placed.x_m - ox + 3.0)) < 1e-4
    assert np.max(np.abs(placed.y_m - oy - 2.0)) < 1e-4


def test_soundings_outside_the_track_or_across_an_interval_are_not_placed() -> None:
    track = _line_track(0.0, t_s=np.arange(0.0, 10.0, 0.2))
    seg = track.segment.copy()
    seg[25:] = 1  # a restart between 4.8 s and 5.0 s
    track = track._replace(segment=seg)
    t = np.array([-0.1, 0.0, 4.9, 5.0, 9.8, 9.9])
    placed = georeference(t, np.full(6, 5.0), np.zeros(6), track)
    assert placed.inside.tolist() == [False, True, False, True, True, False]
    assert np.isnan(placed.x_m[[0, 2, 5]]).all()


def _truth_track(t_s: np.ndarray, y0_m: float = 0.0) -> Track:
    """:func:`truth`'s line as a noise-free smoothed track on the boat's clock (σ 0.1 m)."""
    x, y, vx, vy, h = truth(t_s, y0_m)
    n = t_s.size
    return Track(
        t_s + T0_MS * 1e-3,
        x,
        y,
        vx,
        vy,
        np.full(n, h),
        np.tile(np.eye(2) * 0.01, (n, 1, 1)),
        np.full(n, 1e-6),
        np.zeros(n, np.int64),
        np.zeros((n, 2)),
    )


def test_regeoreferenced_records_carry_the_smoothed_pose_the_gridder_places_them_by() -> None:
    t = np.arange(0.0, 30.0, 0.1)
    rec = soundings(t, offset_xy=(3.0, -2.0))
    track = _truth_track(np.linspace(-1.0, 19.85, 140))  # covers the pings of 0..19.8 s
    shuffled = rec.reshape(t.size, 9)[np.random.default_rng(3).permutation(t.size)].ravel()
    regeo = regeoreference(shuffled, track)  # a log out of time order is sorted, beams kept
    out = regeo.records
    inside = rec["t_ms"] * 1e-3 <= track.t_s[-1]
    assert out.size == int(inside.sum()) == 199 * 9
    assert np.array_equal(out["t_ms"], rec["t_ms"][inside])
    assert np.array_equal(out["beam"], rec["beam"][inside])
    assert np.array_equal(out["range_m"], rec["range_m"][inside])
    at = track_at(out["t_ms"] * 1e-3, track)
    assert np.max(np.abs(out["x_m"] - at.x_m)) < 1e-4  # float32 storage at ~150 m
    assert np.max(np.abs(out["heading_rad"] - at.heading_rad)) < 1e-6
    # the boat's gridder places them (its own formula, from the records) where the merge does
    gx, gy, gz = boatlog.georeference(
        out["range_m"], out["angle_rad"], out["x_m"], out["y_m"], out["heading_rad"], 0.3
    )
    placed = georeference(out["t_ms"] * 1e-3, out["range_m"], out["angle_rad"], track)
    assert np.max(np.abs(gx - placed.x_m)) < 1e-4 and np.max(np.abs(gy - placed.y_m)) < 1e-4
    assert np.max(np.abs(gx - regeo.x_m)) < 1e-4 and np.max(np.abs(gz - out["depth_m"])) < 1e-5
    # the boat was 3 m E, 2 m S off: the smoothed track moves every sounding back by that
    assert np.max(np.abs(regeo.dx_m + 3.0)) < 1e-4 and np.max(np.abs(regeo.dy_m - 2.0)) < 1e-4
    assert np.allclose(regeo.sigma_h_m, placed.sigma_h_m)


class _Plane:
    """A sloping seabed, m positive down: 6 % down to the east, 3 % to the north."""

    def depth_m(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return 8.0 + 0.06 * (np.asarray(x) - 100.0) + 0.03 * np.asarray(y)


def test_the_final_grid_is_the_plane_fit_at_the_cells_centre_not_the_cells_mean() -> None:
    """A noise-free multibeam over a slope, gridded by :func:`grid_log`: each cell's depth is
    the slope at its centre (the contract of dialect.soundings); the soundings' mean in the cell
    is off by slope × the centroid's offset where the swath grazes the cell."""
    seabed = _Plane()
    quiet = SonarSpec(
        sigma_a_m=1e-6, sigma_b=0.0, flier_p=0.0, footprint_rad=0.0, **STEADY
    )  # fmt: skip
    sonar, rng = Sonar(quiet), np.random.default_rng(0)
    recs = []
    for t in sonar.ping_times(0.0, 40.0):
        x, y, _, _, h = truth(np.array([t]))
        ping = sonar.ping(t, float(x[0]), float(y[0]), h, 0.0, seabed, rng)
        recs.append(ping_records(T0_MS + round(t * 1e3), ping, x[0], y[0], h, quiet.draft_m))
    regeo = regeoreference(np.concatenate(recs), _truth_track(np.arange(-1.0, 41.0, 0.2)))
    g = grid_log(regeo, SonarSpec(**STEADY))  # gridded with the data sheet's noise model
    assert g.counts["rejected_fliers"] == 0 and g.counts["gridded"] == regeo.records.size
    cx, cy = (g.i + 0.5) * 5.0, (g.j + 0.5) * 5.0
    well = (g.hits >= 20) & (g.sigma_m < 0.05)  # a grazed cell's slope is held by the prior
    err = g.depth_m - seabed.depth_m(cx, cy)
    # the same soundings' mean per cell, as the stand-in gridded them
    ci = np.floor(regeo.x_m / 5.0).astype(int)
    cj = np.floor(regeo.y_m / 5.0).astype(int)
    key = {(a, b): k for k, (a, b) in enumerate(zip(g.i.tolist(), g.j.tolist()))}
    flat = np.array([key.get(ij, -1) for ij in zip(ci.tolist(), cj.tolist())])
    ok = flat >= 0
    mean = np.bincount(flat[ok], regeo.records["depth_m"][ok], g.i.size) / np.maximum(
        np.bincount(flat[ok], minlength=g.i.size), 1
    )
    mean_err = mean - seabed.depth_m(cx, cy)
    # Measured (a plane fit then): 132 of 143 cells well determined; max error 0.0034 m there (the
    # weak slope prior's pull at a line's ends), the mean's 0.137 m (rms 0.028 m); |error| at
    # most 0.60 σ over every cell.
    assert well.sum() >= 120
    # (the gridder's quadratic fit with its curvature prior: at most 0.0101 m measured, in two
    # cells at a line's end; the rest under 2 mm)
    assert np.max(np.abs(err[well])) < 0.015, np.max(np.abs(err[well]))
    assert np.max(np.abs(mean_err[well])) > 0.1, np.max(np.abs(mean_err[well]))
    # where the prior holds a grazed cell's slope, its σ says so
    assert np.all(np.abs(err) < g.sigma_m), np.max(np.abs(err) / g.sigma_m)


def test_reader_round_trips_the_boats_format_and_names_the_file_on_bad_input(
    tmp_path: Path,
) -> None:
    rec = soundings(np.arange(0.0, 2.0, 0.2))
    p = write_log(tmp_path / "boat1.snd", rec, sysid=7)
    data = p.read_bytes()
    assert data[:8] == MAGIC == b"OCSNDLOG"
    log = read_sounding_log(p)
    assert log.sysid == 7 and log.draft_m == 0.3 and log.origin[0] == 57.0525
    assert log.sonar["sigma_a_m"] == 0.01 and log.sonar["beams"] == 9
    assert log.records.dtype == SOUNDING_DTYPE and log.cut_bytes == 0
    assert np.array_equal(log.records, rec)
    # power lost mid-record: the whole records are read, the 29 bytes of the cut one counted
    cut = tmp_path / "cut.snd"
    cut.write_bytes(data[:-5])
    short = read_sounding_log(cut)
    assert short.cut_bytes == SOUNDING_DTYPE.itemsize - 5 == 29
    assert np.array_equal(short.records, rec[:-1])
    # power lost before the first whole record: no records, the bytes counted all the same
    first = tmp_path / "first.snd"
    first.write_bytes(data[: len(data) - rec.nbytes + 20])
    assert read_sounding_log(first).records.size == 0
    assert read_sounding_log(first).cut_bytes == 20
    head = tmp_path / "head.snd"
    head.write_bytes(data[:20])
    with pytest.raises(MergeError, match=r"head\.snd: .*header cut short"):
        read_sounding_log(head)
    tiny = tmp_path / "tiny.snd"
    tiny.write_bytes(data[:10])
    with pytest.raises(MergeError, match=r"tiny\.snd: .*10 bytes, no header"):
        read_sounding_log(tiny)
    bad = tmp_path / "magic.snd"
    bad.write_bytes(b"OCNSND1\n" + data[8:])  # the format the merge once read
    with pytest.raises(MergeError, match=r"magic\.snd: not a sounding log .*magic b'OCNSND1"):
        read_sounding_log(bad)
    v2 = tmp_path / "v2.snd"
    v2.write_bytes(data[:8] + b"\x02\x00" + data[10:])
    with pytest.raises(MergeError, match=r"v2\.snd: .*version 2"):
        read_sounding_log(v2)
    with pytest.raises(MergeError, match=r"none\.snd: cannot read"):
        read_sounding_log(tmp_path / "none.snd")
    # a writer whose records are laid out otherwise, though of the same size
    other = tmp_path / "fields.snd"
    with other.open("wb") as fh:
        swapped = [["beam", "<u2"], ["t_ms", "<u4"]]
        SoundingLog(fh, sysid=1, origin=ORIGIN, spec=SonarSpec(), extra={"fields": swapped})
    with pytest.raises(MergeError, match=r"fields\.snd: records with fields \[\['beam'"):
        read_sounding_log(other)


def test_a_log_cut_in_its_last_record_merges_and_reports_the_cut_bytes(tmp_path: Path) -> None:
    tlog = write_tlog(tmp_path / "run.tlog", (1,), seconds=20.0)
    t = np.arange(2.0, 18.0, 0.1)
    whole = write_log(tmp_path / "whole.snd", soundings(t))
    cut = tmp_path / "cut.snd"
    cut.write_bytes(whole.read_bytes()[:-11])
    fig = merge([cut], tlog, tmp_path / "out")
    (log,) = fig["logs"]
    assert log["cut_bytes"] == SOUNDING_DTYPE.itemsize - 11
    assert log["soundings"] == log["placed"] == t.size * 9 - 1
    assert fig["grid"]["soundings"] == t.size * 9 - 1
    written = json.loads((tmp_path / "out" / "merge.json").read_text())
    assert written["logs"][0]["cut_bytes"] == 23
    assert merge([whole], tlog, tmp_path / "o2")["logs"][0]["cut_bytes"] == 0


def test_smoothed_track_from_the_tlog_beats_the_filtered_one(tmp_path: Path) -> None:
    tracks = tracks_from_tlog(write_tlog(tmp_path / "run.tlog", (1,), seconds=60.0))
    tr = tracks[1]
    assert tr.t_s.size == 300 and tr.t_s[0] == pytest.approx(T0_MS * 1e-3)
    x, y, *_ = truth(tr.t_s - T0_MS * 1e-3)
    keep = slice(25, None)
    rms_s = np.sqrt(np.mean((tr.x_m - x)[keep] ** 2 + (tr.y_m - y)[keep] ** 2))
    rms_f = np.sqrt(
        np.mean((tr.filtered_xy[:, 0] - x)[keep] ** 2 + (tr.filtered_xy[:, 1] - y)[keep] ** 2)
    )
    assert rms_s < 0.9 * rms_f, (rms_s, rms_f)
    assert rms_s < 0.15  # GNSS 0.5 m per sample


def test_merge_moves_soundings_by_the_navigation_offset_and_grids_them(tmp_path: Path) -> None:
    tlog = write_tlog(tmp_path / "run.tlog", (1, 2), seconds=60.0)
    t = np.arange(2.0, 58.0, 0.1)
    logs = [
        write_log(tmp_path / "b1.snd", soundings(t, 1, offset_xy=(3.0, -2.0)), sysid=1),
        write_log(tmp_path / "b2.snd", soundings(t, 2), sysid=2),
    ]
    fig = merge(logs, tlog, tmp_path / "out")
    b1, b2 = fig["logs"]
    # the fused track puts boat 1's soundings back by the offset, within the fusion's error
    assert b1["mean_shift_xy_m"][0] == pytest.approx(-3.0, abs=0.15)
    assert b1["mean_shift_xy_m"][1] == pytest.approx(2.0, abs=0.15)
    assert b2["shift_m"]["mean"] < 0.2
    assert b1["placed"] == b1["soundings"] == t.size * 9
    g = fig["grid"]
    assert g["soundings"] == 2 * t.size * 9
    assert g["depth_m"]["min"] == pytest.approx(10.0, abs=1e-4)
    assert g["depth_m"]["max"] == pytest.approx(10.0, abs=1e-4)
    assert (tmp_path / "out" / "bathymetry.tif").is_file()


def test_merge_errors_name_the_file(tmp_path: Path) -> None:
    tlog = write_tlog(tmp_path / "run.tlog", (1,), seconds=10.0)
    late = soundings(np.arange(100.0, 110.0, 0.5))
    with pytest.raises(MergeError, match=r"late\.snd: its 180 soundings .* outside vessel 1"):
        merge([write_log(tmp_path / "late.snd", late)], tlog, tmp_path / "out")
    other = write_log(tmp_path / "b3.snd", soundings(np.arange(1.0, 5.0, 0.5)), sysid=3)
    with pytest.raises(MergeError, match=r"b3\.snd: vessel 3 has no fused track .* \[1\]"):
        merge([other], tlog, tmp_path / "out")
    a = write_log(tmp_path / "a.snd", soundings(np.arange(1.0, 5.0, 0.5)))
    b = write_log(
        tmp_path / "b.snd",
        soundings(np.arange(1.0, 5.0, 0.5)),
        origin={"lat_deg": 56.0, "lon_deg": 9.9, "alt_m": 0.0},
    )
    with pytest.raises(MergeError, match=r"b\.snd: origin .* different local frames"):
        merge([a, b], tlog, tmp_path / "out")
    empty = tmp_path / "empty.tlog"
    empty.write_bytes(b"")
    with pytest.raises(MergeError, match=r"empty\.tlog: no fused state"):
        merge([a], empty, tmp_path / "out")


def _read_tif(path: Path):
    """Depth, u95, hits (0 where none) and the cells' centres of a grid GeoTIFF."""
    with rasterio.open(path) as src:
        depth, u95, hits = src.read(1), src.read(2), np.nan_to_num(src.read(3)).astype(int)
        rows, cols = np.indices(depth.shape)
        xs, ys = rasterio.transform.xy(src.transform, rows.ravel(), cols.ravel())
    return depth, u95, hits, np.reshape(xs, depth.shape), np.reshape(ys, depth.shape)


def test_a_boats_log_of_real_sonar_pings_merges_to_the_seabed(tmp_path: Path) -> None:
    """End to end through the one format: the boat's sonar (its data sheet: 64 beams, 120°,
    0.5 % fliers) pings the bundled Limfjord seabed from its true pose along the tlog's line, the
    boat logs the pings with its own pose (2 m E, 1 m S off) through its own writer, and the
    merge grids them with the boat's gridder on the fused track."""
    seabed = limfjord_seabed(GEO)
    tlog = write_tlog(tmp_path / "run.tlog", (1,), seconds=60.0)
    snd = write_sonar_log(
        tmp_path / "boat1.snd", seabed, 1, offset_xy=(2.0, -1.0), spec=SonarSpec(**STEADY)
    )
    fig = merge([snd], tlog, tmp_path / "out")
    (b1,) = fig["logs"]
    assert b1["soundings"] == b1["placed"] == 560 * 64 and b1["cut_bytes"] == 0
    assert b1["mean_shift_xy_m"][0] == pytest.approx(-2.0, abs=0.1)
    assert b1["mean_shift_xy_m"][1] == pytest.approx(1.0, abs=0.1)
    # ~0.5 % fliers drawn: the gridder's two stages reject about as many (166 measured; with
    # fliers off it rejects none), and what it grids is what the grid holds
    assert 0.0035 < b1["rejected_fliers"] / b1["soundings"] < 0.007, b1["rejected_fliers"]
    assert b1["gridded"] + b1["rejected_fliers"] == b1["soundings"]
    assert fig["grid"]["soundings"] == b1["gridded"] and fig["grid"]["cells"] == b1["cells"]
    assert fig["grid"]["flagged"] == {"flier": 0, "inconsistent": 0}
    assert fig["soundings"]["rejected_fliers"] == b1["rejected_fliers"]
    # THU from the smoothed track: 2.45 × the RMS horizontal σ of a cell's soundings (measured
    # 0.146 m rms against the log's 0.056 m: the outer beams' cells swing with the heading)
    thu = fig["grid"]["thu95_m"]["rms"] / b1["horizontal_sigma_m"]["rms"]
    assert 2.3 < thu < 3.0, thu
    depth, u95, hits, xs, ys = _read_tif(tmp_path / "out" / "bathymetry.tif")
    err_m = depth - seabed.depth_m(xs, ys)  # at the cells' centres
    well = hits >= 20
    e, z = err_m[well], err_m[well] / (u95[well] / 1.96)
    # Measured (seeds 1-5 of the sonar): 140-141 well-hit cells, max 0.055-0.091 m, rms
    # 0.008-0.014 m, mean within 0.002 m, |error| at most 1.83 u95, error / stated σ rms
    # 1.02-1.13; every cell (1+ hits) within 0.18-0.25 m. The mean this replaced: 0.12 m on
    # well-hit cells and 5.5 m on few-hit ones with these fliers, 2 u95 off on the slopes.
    assert well.sum() >= 130
    assert np.max(np.abs(e)) < 0.1, np.max(np.abs(e))
    assert np.sqrt(np.mean(e**2)) < 0.016
    assert abs(np.mean(e)) < 0.004
    assert np.all(np.abs(e) < 2.0 * u95[well]), np.max(np.abs(e) / u95[well])
    assert 0.85 < np.sqrt(np.mean(z**2)) < 1.25, np.sqrt(np.mean(z**2))
    # every cell (1+ hits) within 0.3 m or its own u95: the across-track slope prior is 0.2 m/m
    # (OnboardGrid), and a 2-hit cell 0.32 m off states u95 0.93 m; the others within 0.27 m
    some = hits > 0
    assert np.all(np.abs(err_m[some]) < np.maximum(0.3, u95[some]))


def test_two_boats_over_the_same_cells_combine_and_their_sigma_shrinks(tmp_path: Path) -> None:
    """Two boats 10 m apart (their 34 m swaths overlap by 24 m), each log merged alone and both
    together over one survey area: a cell both sounded holds both boats' soundings and a σ below
    either boat's, about their inverse-variance combination."""
    seabed = limfjord_seabed(GEO)
    tlog = write_tlog(tmp_path / "run.tlog", (1, 2), seconds=60.0, spacing_m=10.0)
    logs = [
        write_sonar_log(
            tmp_path / f"b{k}.snd", seabed, k, spacing_m=10.0, seed=7, spec=SonarSpec(**STEADY)
        )
        for k in (1, 2)
    ]
    area = box(60.0, -40.0, 260.0, 90.0)
    both = merge(logs, tlog, tmp_path / "both", area=area)
    alone = [merge([p], tlog, tmp_path / p.stem, area=area) for p in logs]
    d12, u12, h12, xs, ys = _read_tif(tmp_path / "both" / "bathymetry.tif")
    (d1, u1, h1, *_), (d2, u2, h2, *_) = (
        _read_tif(tmp_path / p.stem / "bathymetry.tif") for p in logs
    )
    assert np.array_equal(h12, h1 + h2)  # one layout (the area's), every sounding kept
    assert both["grid"]["soundings"] == sum(a["grid"]["soundings"] for a in alone)
    # the live grid's combination of two summaries: inverse variance; the consistent pairs pool
    # their between-summary variance to 0 (honest boats: measured), an inconsistent one (beyond
    # 3 σ) takes its own DerSimonian-Laird τ² (gcs.survey.judge)
    two = (h1 > 0) & (h2 > 0)
    formal = 1.0 / np.sqrt(1.0 / u1[two] ** 2 + 1.0 / u2[two] ** 2)
    z = 1.96 * np.abs(d1[two] - d2[two]) / np.sqrt(u1[two] ** 2 + u2[two] ** 2)  # σ = u95/1.96
    w1, w2 = (1.96 / u1[two]) ** 2, (1.96 / u2[two]) ** 2
    W, WW = w1 + w2, w1 * w1 + w2 * w2
    tau2 = np.maximum(z * z - 1.0, 0.0) / (W - WW / W)  # Q = z² for two summaries
    own = 1.96 * np.sqrt(1.0 / W + tau2 * WW / W**2)
    assert np.allclose(u12[two], np.where(z > 3.0, own, formal), rtol=2e-3)
    assert both["grid"]["flagged"]["inconsistent"] == int((z > 3.0).sum())
    shared = (h1 >= 20) & (h2 >= 20)
    low = np.minimum(u1, u2)[shared]
    t = seabed.depth_m(xs, ys)[shared]
    rms = [float(np.sqrt(np.mean(a**2))) for a in (u1[shared], u2[shared], u12[shared])]
    err = [float(np.sqrt(np.mean((d[shared] - t) ** 2))) for d in (d1, d2, d12)]
    # Measured (seed 7): 95 cells both sounded 20+ times; u95 rms 0.016 and 0.025 m alone,
    # 0.0023 m together; below the better boat's in 74 % of them (the rest: the two disagree
    # within their σ, and the consistency term says so); 16 of like σ: median 0.80 of it; the
    # depth error rms 0.0047 and 0.0070 m alone, 0.0011 m together; none inconsistent.
    assert shared.sum() >= 80
    assert rms[2] < 0.5 * min(rms[:2]), rms
    assert np.mean(u12[shared] < low) > 0.6
    like = np.maximum(u1, u2)[shared] < 1.5 * low
    assert like.sum() >= 8 and np.median(u12[shared][like] / low[like]) < 0.9
    assert err[2] < min(err[:2]), err
    assert [log["sysid"] for log in both["logs"]] == [1, 2]


def test_the_final_files_read_back_in_the_live_grids_layout(tmp_path: Path) -> None:
    """``bathymetry.tif`` (rasterio) and ``bathymetry.nc`` (xarray) of the final grid: the live
    grid's bands and variables, CRS and lattice over the survey's area, the same numbers."""
    tlog = write_tlog(tmp_path / "run.tlog", (1,), seconds=30.0)
    snd = write_log(tmp_path / "b1.snd", soundings(np.arange(2.0, 28.0, 0.1)))
    area = box(50.0, -50.0, 250.0, 60.0)
    fig = merge([snd], tlog, tmp_path / "out", area=area, order="special")
    live = LiveGrid(5.0, "special", area).layers()  # an empty live grid over the same survey
    g = fig["grid"]
    assert g["order"] == "special" and g["area"] == "survey"
    assert (g["i0"], g["j0"], tuple(g["shape"])) == (live.i0, live.j0, live.depth_m.shape)
    assert g["area_cells"] == int(live.in_area.sum())
    with rasterio.open(tmp_path / "out" / "bathymetry.tif") as src:
        assert src.count == 3 and src.descriptions == ("depth", "uncertainty", "hits")
        assert CRS.from_wkt(src.crs.to_wkt()) == CRS.from_wkt(local_crs_wkt(GEO))
        assert (src.height, src.width) == live.depth_m.shape
        assert src.transform.c == live.i0 * 5.0 and src.res == (5.0, 5.0)
        assert src.transform.f == (live.j0 + live.depth_m.shape[0]) * 5.0  # north edge, top row
        depth, u95, hits = src.read(1), src.read(2), src.read(3)
    with xr.open_dataset(tmp_path / "out" / "bathymetry.nc") as ds:
        assert ds.attrs["Conventions"] == "CF-1.8"
        assert ds["depth"].attrs["grid_mapping"] == "crs" and "crs_wkt" in ds["crs"].attrs
        assert np.allclose(ds["x"].values, live.x_m()) and np.allclose(ds["y"].values, live.y_m())
        nd, nu, nh = ds["depth"].values, ds["uncertainty"].values, ds["hits"].values
    # the netCDF's rows run south to north, the GeoTIFF's north to south: one grid
    assert np.array_equal(np.flipud(nd), depth, equal_nan=True)
    assert np.array_equal(np.flipud(nu), u95, equal_nan=True)
    assert np.array_equal(np.flipud(nh), np.nan_to_num(hits).astype(int))
    assert int(nh.sum()) == g["soundings"] == 260 * 9
    assert np.nanmax(np.abs(nd - 10.0)) < 1e-4
