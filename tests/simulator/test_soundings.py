"""On board: soundings land in the right cell, fliers are rejected, σ is honest, logs round-trip."""

import io
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dialect.soundings import CellSummary, cell_centre, cell_of
from simulator.errors import SimulatorParameterError, SoundingLogError
from simulator.seabed import LIMFJORD_ORIGIN, Seabed
from simulator.sonar import Sonar, SonarSpec
from simulator.vehicle.soundings import (
    SOUNDING_DTYPE,
    DepthReporter,
    OnboardGrid,
    SoundingLog,
    georeference,
    ping_records,
    read_sounding_log,
)

ORIGIN = {"lat_deg": LIMFJORD_ORIGIN.lat_deg, "lon_deg": LIMFJORD_ORIGIN.lon_deg, "alt_m": 0.0}


def seabed(fn, name="test"):
    return Seabed(fn, LIMFJORD_ORIGIN, name)


#: No per-ping errors (heave, roll, sound speed): the sounder's own noise only.
STILL = {"heave_sigma_m": 0.0, "roll_sigma_rad": 0.0, "sound_speed_sigma": 0.0}
FLAT = seabed(lambda x, y: np.full(np.shape(x), 10.0), "flat")
SLOPE = seabed(lambda x, y: 10.0 + 0.02 * x + 0.03 * y, "slope")  # 3.6 % down to the NNE


def survey(sb, spec=None, lines=4, length_m=200.0, spacing_m=25.0, seed=1, grid=None):
    """Lawnmower lines at 2 m/s from (0, 0), east then west; every cell summary, and the grid."""
    spec = spec or SonarSpec()
    sonar, rng = Sonar(spec), np.random.default_rng(seed)
    grid = grid or OnboardGrid(5.0, spec.sigma_m)
    out: list[CellSummary] = []
    t_s = 0.0
    for line in range(lines):
        y, heading = line * spacing_m, (0.0 if line % 2 == 0 else math.pi)
        for k in range(int(length_m / 2.0 * spec.ping_rate_hz)):
            along = 2.0 * k / spec.ping_rate_hz
            x = along if line % 2 == 0 else length_m - along
            ping = sonar.ping(t_s, x, y, heading, 0.0, sb, rng)
            t_ms = int(round(t_s * 1000))
            grid.add(ping_records(t_ms, ping, x, y, heading, spec.draft_m))
            out += grid.poll(t_ms)
            t_s += 1.0 / spec.ping_rate_hz
        t_s += 15.0  # the turn
    out += grid.flush()
    return out, grid


def errors(cells, sb):
    ij = np.array([(c.i, c.j) for c in cells])
    cx, cy = (ij[:, 0] + 0.5) * 5.0, (ij[:, 1] + 0.5) * 5.0
    d = np.array([c.depth_m for c in cells])
    s = np.array([c.sigma_m for c in cells])
    return d - sb.depth_m(cx, cy), s, np.array([c.hits for c in cells])


def test_georeference_starboard_of_the_heading():
    # Heading east (ENU yaw 0): starboard is south; heading north: starboard is east.
    x, y, d = georeference(np.array([10.0]), np.array([math.radians(30)]), 100.0, 50.0, 0.0, 0.5)
    assert (x[0], y[0]) == pytest.approx((100.0, 45.0)) and d[0] == pytest.approx(
        10 * 0.866025 + 0.5
    )
    x, y, _ = georeference(np.array([10.0]), np.array([math.radians(30)]), 0.0, 0.0, math.pi / 2)
    assert (x[0], y[0]) == pytest.approx((5.0, 0.0))


@settings(max_examples=80, deadline=None)
@given(
    x=st.floats(-2000.0, 2000.0),
    y=st.floats(-2000.0, 2000.0),
    heading=st.floats(-math.pi, math.pi),
    depth=st.floats(2.0, 40.0),
    cell_m=st.sampled_from([1.0, 2.0, 5.0, 10.0]),
)
def test_a_sounding_under_the_boat_lands_in_its_cell_at_its_depth(x, y, heading, depth, cell_m):
    spec = SonarSpec.single_beam(sigma_a_m=1e-6, sigma_b=0.0, flier_p=0.0, **STILL)
    sb = seabed(lambda xx, yy: np.full(np.shape(xx), depth))
    ping = Sonar(spec).ping(3.0, x, y, heading, 0.0, sb, np.random.default_rng(0))
    grid = OnboardGrid(cell_m, spec.sigma_m)
    grid.add(ping_records(3000, ping, x, y, heading, spec.draft_m))
    assert grid.nadir_m == pytest.approx(depth, abs=1e-4) and grid.nadir_t_ms == 3000
    (cell,) = grid.flush()
    # The boat grids what it logs: positions as float32 (0.1 mm at 2 km).
    assert (cell.i, cell.j) == cell_of(float(np.float32(x)), float(np.float32(y)), cell_m)
    assert cell.hits == 1 and cell.depth_m == pytest.approx(depth, abs=1e-4)
    assert cell.min_m == cell.max_m == pytest.approx(depth, abs=1e-4)


def test_multibeam_cells_across_the_swath():
    """One pass over 10 m of water: the swath (2·9.7·tan 60° = 33.6 m) spans 7–8 cells across."""
    cells, grid = survey(FLAT, lines=1, length_m=100.0)
    js = sorted({c.j for c in cells})
    assert js == list(range(-4, 4))  # y from −16.8 to +16.8 m
    full = [c for c in cells if c.j in (-1, 0) and 2 <= c.i <= 17]
    assert all(c.hits > 300 for c in full)
    assert grid.open_cells == 0 and grid.closed == len(cells)


def test_fliers_are_rejected_on_board():
    spec = SonarSpec(flier_p=0.02)  # four times the default: 2 % of the soundings are gross
    cells, grid = survey(FLAT, spec)
    err, sigma, hits = errors(cells, FLAT)
    expected_fliers = 0.02 * grid.soundings
    assert grid.rejected >= 0.95 * expected_fliers  # some fliers are caught, some good ones too
    assert grid.rejected <= 1.3 * expected_fliers
    assert np.abs(err / sigma)[hits >= 5].max() < 4.5  # no cell keeps a 2 m flier's pull
    assert np.all([c.max_m < 10.5 and c.min_m > 9.5 for c, h in zip(cells, hits) if h >= 5])


@pytest.mark.parametrize("sb", [FLAT, SLOPE], ids=["flat", "slope"])
def test_the_gridded_sigma_is_honest(sb):
    cells, _ = survey(sb, lines=6)
    err, sigma, hits = errors(cells, sb)
    # Cells with 20 hits and more (the swath's edge cells among them): honest.
    ok = hits >= 20
    assert ok.sum() > 300
    ratio = np.sqrt(np.mean(err[ok] ** 2)) / np.sqrt(np.mean(sigma[ok] ** 2))
    assert 0.85 <= ratio <= 1.2
    z = err / sigma
    assert 0.85 <= np.sqrt(np.mean(z[ok] ** 2)) <= 1.2  # per cell too, not only the large σ
    # The few-hit cells the swath's edge grazed carry the slope prior's term: never overconfident.
    assert (~ok).sum() >= 5 and np.sqrt(np.mean(z[~ok] ** 2)) <= 1.2
    # A well-covered cell's σ does not fall as the sounder's σ/√n (0.02 m/√400 = 1 mm): the ping's
    # common errors (3 cm of heave over 2 s, seen for the 2.5 s the boat takes over the cell) stay.
    well = hits > 300
    assert 0.020 <= np.median(sigma[well]) <= 0.030
    assert np.median(sigma[well] * np.sqrt(hits[well])) > 0.3


def test_cells_close_when_the_boat_has_left_and_memory_is_bounded():
    spec = SonarSpec()
    sonar, rng = Sonar(spec), np.random.default_rng(0)
    grid = OnboardGrid(5.0, spec.sigma_m, idle_s=2.0, max_open_s=10.0, max_open_cells=16)
    ping = sonar.ping(0.0, 0.0, 0.0, 0.0, 0.0, FLAT, rng)
    grid.add(ping_records(0, ping, 0.0, 0.0, 0.0, spec.draft_m))
    assert grid.open_cells == 8 and grid.poll(1999) == []
    closed = grid.poll(2000)
    assert len(closed) == 8 and grid.open_cells == 0
    # Holding station: the cells under the boat are still reported every max_open_s.
    t = 0
    for t in range(0, 10_001, 100):
        grid.add(ping_records(t, sonar.ping(t / 1000, 0, 0, 0, 0, FLAT, rng), 0, 0, 0, 0.3))
        assert grid.poll(t) == [] or t == 10_000
    # Past the cap: the least recently touched cell closes early, none is lost.
    big = OnboardGrid(5.0, spec.sigma_m, max_open_cells=16)
    for k in range(4):
        x = 40.0 * k
        big.add(ping_records(k, sonar.ping(k, x, 0.0, 0.0, 0.0, FLAT, rng), x, 0.0, 0.0, 0.3))
    assert big.open_cells <= 16 and big.forced == 16
    assert len(big.poll(3)) == 16 and len(big.flush()) == 16


def test_depth_reports():
    rep = DepthReporter(5.0, max_pending=5)
    cells = [CellSummary(i, 0, 10.0, 0.01, 50, 9.9, 10.1) for i in range(4)]
    rep.push(1000, cells[:3])
    rep.push(1500, cells[3:])
    r = rep.take_report(1600, 2, nadir_m=9.8, nadir_t_ms=900)
    assert [c.i for c in r.cells] == [0, 1] and r.time_boot_ms == 1000 and r.nadir_age_ms == 100
    r = rep.take_report(1600, 8, nadir_m=9.8, nadir_t_ms=1550)
    assert [c.i for c in r.cells] == [2, 3] and r.time_boot_ms == 1500 and r.nadir_age_ms == 0
    r = rep.take_report(1700, 8, nadir_m=9.8, nadir_t_ms=1600)  # nadir only
    assert r.cells == () and r.time_boot_ms == 1700 and r.nadir_age_ms == 100 and r.cell_m == 5.0
    assert math.isnan(rep.take_report(1800, 8).nadir_m)
    rep.push(2000, cells + cells)
    assert rep.pending == 5 and rep.dropped == 3


def _log_pings(n_pings, seed=0):
    spec = SonarSpec()
    sonar, rng = Sonar(spec), np.random.default_rng(seed)
    recs = []
    for k in range(n_pings):
        ping = sonar.ping(0.1 * k, 2.0 * k * 0.1, 5.0, 0.1, 0.0, FLAT, rng)
        recs.append(ping_records(100 * k + 7, ping, 0.2 * k + 0.01, 5.0, 0.1, spec.draft_m))
    return spec, np.concatenate(recs)


def test_the_log_round_trips_bit_for_bit(tmp_path):
    spec, recs = _log_pings(60)
    path = tmp_path / "boat3.sndlog"
    with (
        path.open("wb") as fh,
        SoundingLog(
            fh, sysid=3, origin=ORIGIN, spec=spec, chunk_records=100, extra={"boot_s": 12.5}
        ) as log,
    ):
        for k in range(0, recs.size, 37):
            log.append(recs[k : k + 37])
        assert log.records == recs.size
    meta, back = read_sounding_log(path)
    assert back.tobytes() == recs.tobytes() and back.dtype == SOUNDING_DTYPE
    assert meta["sysid"] == 3 and meta["origin"] == ORIGIN and meta["boot_s"] == 12.5
    assert meta["sonar"]["beams"] == 64 and meta["record_size"] == 34
    assert path.stat().st_size == log.bytes_written and log.bytes_written % 2 == 0
    # Cut short mid-record (power lost): the whole records before the cut.
    raw = path.read_bytes()
    (tmp_path / "cut.sndlog").write_bytes(raw[:-50])
    _, cut = read_sounding_log(tmp_path / "cut.sndlog")
    assert cut.size == recs.size - 2 and cut.tobytes() == recs[:-2].tobytes()
    (tmp_path / "bad.sndlog").write_bytes(b"NOTALOG!" + raw[8:])
    with pytest.raises(SoundingLogError, match="magic"):
        read_sounding_log(tmp_path / "bad.sndlog")


def test_the_log_writes_in_chunks_and_caps_its_size():
    spec, recs = _log_pings(20)
    buf = io.BytesIO()
    log = SoundingLog(buf, sysid=1, origin=ORIGIN, spec=spec, chunk_records=500, max_records=1000)
    head = buf.tell()
    log.append(recs[:499])
    assert buf.tell() == head  # buffered
    log.append(recs[499:501])
    assert buf.tell() == head + 500 * 34  # one chunk, one write
    log.append(recs[501:])
    log.flush()
    assert buf.tell() == head + 1000 * 34 and log.dropped == recs.size - 1000
    with pytest.raises(SoundingLogError):
        log.append(np.zeros(3, dtype=np.float32))
    with pytest.raises(SimulatorParameterError):
        SoundingLog(io.BytesIO(), sysid=1, origin=ORIGIN, spec=spec, chunk_records=0)


def test_cell_centre_agrees_with_the_lattice():
    i, j = cell_of(12.3, -7.7)
    cx, cy = cell_centre(i, j)
    assert (i, j) == (2, -2) and (cx, cy) == (12.5, -7.5)
