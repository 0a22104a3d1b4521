"""The merge after recovery: the sounding log reader, re-georeferencing, the grid, the track."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import rasterio

from gcs.survey.merge import (
    MergeError,
    Track,
    georeference,
    grid_soundings,
    merge,
    own_positions,
    read_sounding_log,
    tracks_from_tlog,
)
from planner.geodesy import GeoOrigin
from simulator.seabed import limfjord_seabed
from simulator.sonar import Sonar, SonarSpec
from simulator.vehicle.soundings import MAGIC, SOUNDING_DTYPE, SoundingLog, ping_records
from tests.survey.synthetic import ORIGIN, T0_MS, soundings, truth, write_log, write_tlog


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


def test_grid_soundings_weights_by_variance_and_counts_hits() -> None:
    # cell (0, 0): 10.0 ± 0.1 and 10.3 ± 0.2 -> weights 100 and 25 -> 10.06; cell (3, -1): one
    x = np.array([1.0, 4.9, 15.2, np.nan])
    y = np.array([0.5, 4.0, -0.1, 0.0])
    d = np.array([10.0, 10.3, 7.0, 9.0])
    s = np.array([0.1, 0.2, 0.05, 0.1])
    g = grid_soundings(x, y, d, s, 5.0)
    assert (g.i0, g.j0) == (0, -1)
    assert g.depth_m.shape == (2, 4)
    assert g.hits.tolist() == [[0, 0, 0, 1], [2, 0, 0, 0]]
    assert g.depth_m[1, 0] == pytest.approx(10.06)
    # σ: the formal 1/√125 = 0.0894 against the weighted spread over √2: √(0.0144) / √2 = 0.0849
    assert g.u95_m[1, 0] == pytest.approx(1.96 / math.sqrt(125.0))
    assert g.depth_m[0, 3] == 7.0 and g.u95_m[0, 3] == pytest.approx(1.96 * 0.05)
    assert (g.min_m[1, 0], g.max_m[1, 0]) == (10.0, 10.3)
    assert np.isnan(g.depth_m[0, 0])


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


def test_a_boats_log_of_real_sonar_pings_merges_to_the_seabed(tmp_path: Path) -> None:
    """End to end through the one format: the boat's sonar pings the bundled Limfjord seabed from
    its true pose along the tlog's line, the boat logs the pings with its own pose (2 m E, 1 m S
    off) through its own writer, and the merge puts them back on the fused track."""
    seabed = limfjord_seabed(GeoOrigin(ORIGIN["lat_deg"], ORIGIN["lon_deg"]))
    # no fliers: the merge's grid is a weighted mean with no flier test (the default 0.5 % moves
    # a well-hit cell by up to 0.12 m, a cell of a few hits by metres)
    spec = SonarSpec(flier_p=0.0)
    sonar, rng = Sonar(spec), np.random.default_rng(1)
    tlog = write_tlog(tmp_path / "run.tlog", (1,), seconds=60.0)
    snd = tmp_path / "boat1.snd"
    with snd.open("wb") as fh, SoundingLog(fh, sysid=1, origin=ORIGIN, spec=spec) as log:
        for t in sonar.ping_times(2.0, 58.0):
            x, y, _, _, h = truth(np.array([t]))
            ping = sonar.ping(t, float(x[0]), float(y[0]), h, 0.0, seabed, rng)
            t_ms = T0_MS + round(t * 1e3)
            log.append(ping_records(t_ms, ping, x[0] + 2.0, y[0] - 1.0, h, spec.draft_m))
    fig = merge([snd], tlog, tmp_path / "out")
    (b1,) = fig["logs"]
    assert b1["soundings"] == b1["placed"] == 560 * 64 and b1["cut_bytes"] == 0
    assert b1["mean_shift_xy_m"][0] == pytest.approx(-2.0, abs=0.1)
    assert b1["mean_shift_xy_m"][1] == pytest.approx(1.0, abs=0.1)
    with rasterio.open(tmp_path / "out" / "bathymetry.tif") as src:
        depth, hits = src.read(1), src.read(3)
        rows, cols = np.nonzero(hits >= 20)
        xs, ys = rasterio.transform.xy(src.transform, rows, cols)
    err_m = depth[rows, cols] - seabed.depth_m(np.asarray(xs), np.asarray(ys))
    # Measured (seeds 1-3): 140 cells, max 0.021-0.027 m, rms 0.006 m, mean ~0. The rest is the
    # grid's mean: the soundings' centroid sits ~0.9 m off a cell's centre on a ~1 % slope (with
    # the true positions the error is the same). A draft counted twice would be 0.3 m, a mirrored
    # swath or a misread record metres.
    assert rows.size >= 130
    assert np.max(np.abs(err_m)) < 0.04, np.max(np.abs(err_m))
    assert np.sqrt(np.mean(err_m**2)) < 0.01
    assert abs(np.mean(err_m)) < 0.005
