"""The seabed: the bundled Limfjord formula, and files (GeoTIFF, netCDF, XYZ) read back in place."""

import math

import numpy as np
import pytest
import xarray as xr

from planner.geodesy import GeoOrigin, to_geodetic
from simulator.errors import SeabedFileError, SimulatorShapeError
from simulator.seabed import (
    LIMFJORD_CHANNEL_A_M,
    LIMFJORD_CHANNEL_B_M,
    LIMFJORD_CHANNEL_DEPTH_M,
    LIMFJORD_EXTENT_M,
    LIMFJORD_ORIGIN,
    LIMFJORD_SHOAL_LEAST_DEPTH_M,
    LIMFJORD_SHOAL_X_M,
    LIMFJORD_SHOAL_Y_M,
    Seabed,
    SeabedGrid,
    grid_of,
    limfjord_depth_m,
    limfjord_seabed,
    limfjord_shoal_geodetic,
    load_seabed,
    write_geotiff,
    write_netcdf,
    write_xyz,
)

ORIGIN = LIMFJORD_ORIGIN
#: The survey area's box in the local frame (m), from planner/data/limfjord_survey.geojson.
AREA = (546.0, 1032.0, -145.0, 290.0)


def _smooth(x, y):
    """A test seabed with known curvature: |d_xx| ≤ 5.6e-4, |d_xy| ≤ 7.4e-4, |d_yy| ≤ 9.9e-4 /m."""
    return 8.0 + 2.0 * np.sin(x / 60.0) * np.cos(y / 45.0)


#: Bilinear error bound for node spacing h (m): h²/8 · (|d_xx| + 2|d_xy| + |d_yy|), plus the
#: file's float32 depth (6e-7 relative) and the CRS's nodes not being square in metres (×2).
def _bound(h_m):
    return 2.0 * h_m**2 / 8.0 * (5.6e-4 + 2 * 7.4e-4 + 9.9e-4) + 1e-5


SMOOTH = Seabed(_smooth, ORIGIN, "smooth")
BOUNDS = (-100.0, 300.0, -150.0, 250.0)


def _points(n=400, seed=3):
    rng = np.random.default_rng(seed)
    x0, x1, y0, y1 = BOUNDS
    return rng.uniform(x0 + 20, x1 - 20, n), rng.uniform(y0 + 20, y1 - 20, n)


def test_limfjord_is_2_to_15_m_with_its_shoal_and_channel():
    x0, x1, y0, y1 = LIMFJORD_EXTENT_M
    gx, gy = np.meshgrid(np.arange(x0, x1, 2.0), np.arange(y0, y1, 2.0))
    d = limfjord_depth_m(gx, gy)
    assert np.all(np.isfinite(d))
    assert d.min() >= 2.5 and d.max() <= 13.5 + 1e-12
    # The least depth is the constant, at the constant's place, and nowhere shallower.
    at = limfjord_depth_m([LIMFJORD_SHOAL_X_M], [LIMFJORD_SHOAL_Y_M])[0]
    assert at == pytest.approx(LIMFJORD_SHOAL_LEAST_DEPTH_M, abs=1e-12)
    fx, fy = np.meshgrid(
        LIMFJORD_SHOAL_X_M + np.linspace(-40, 40, 321),
        LIMFJORD_SHOAL_Y_M + np.linspace(-40, 40, 321),
    )
    fd = limfjord_depth_m(fx, fy)
    k = np.argmin(fd)
    assert fd.min() >= LIMFJORD_SHOAL_LEAST_DEPTH_M
    assert math.hypot(fx.flat[k] - LIMFJORD_SHOAL_X_M, fy.flat[k] - LIMFJORD_SHOAL_Y_M) < 0.3
    # Shallower than 5 m over a few tens of metres.
    assert 20.0 < 2 * np.sqrt((fd < 5.0).sum() * 0.25**2 / np.pi) < 50.0
    # The channel: its design depth on the centre line, ~30 m wide, across the whole area.
    (ax, ay), (bx, by) = LIMFJORD_CHANNEL_A_M, LIMFJORD_CHANNEL_B_M
    t = np.linspace(0, 1, 50)
    on = limfjord_depth_m(ax + t * (bx - ax), ay + t * (by - ay))
    np.testing.assert_allclose(on, LIMFJORD_CHANNEL_DEPTH_M)
    # Elsewhere gentle: the median slope over the area under 2 %.
    a = (gx >= AREA[0]) & (gx <= AREA[1]) & (gy >= AREA[2]) & (gy <= AREA[3])
    gyd, gxd = np.gradient(d, 2.0)
    assert np.median(np.hypot(gxd, gyd)[a]) < 0.02
    # Outside its extent: unknown.
    assert np.isnan(limfjord_depth_m([x1 + 1.0], [0.0])[0])


def test_limfjord_stays_on_the_globe_for_another_origin():
    other = GeoOrigin(57.05, 9.93, 0.0)
    lat, lon = limfjord_shoal_geodetic()
    from planner.geodesy import to_local

    x, y = to_local([lat], [lon], other)
    assert limfjord_seabed(other).depth_m(x, y)[0] == pytest.approx(2.5, abs=1e-6)
    assert limfjord_seabed().depth_m(np.array([900.0]), np.array([0.0])).shape == (1,)


def test_depth_query_shapes():
    sb = limfjord_seabed()
    assert sb.depth_m(np.zeros((3, 4)), np.zeros((3, 4))).shape == (3, 4)
    with pytest.raises(SimulatorShapeError):
        sb.depth_m(np.zeros(3), np.zeros(4))


@pytest.mark.parametrize(
    ("crs", "step_m"), [("EPSG:4326", 4.0), ("EPSG:32632", 4.0), ("EPSG:25832", 5.0)]
)
def test_geotiff_round_trip(tmp_path, crs, step_m):
    grid = grid_of(SMOOTH, crs, BOUNDS, step_m)
    path = tmp_path / "seabed.tif"
    write_geotiff(grid, path)
    loaded = load_seabed(path, ORIGIN)
    x, y = _points()
    err = loaded.depth_m(x, y) - _smooth(x, y)
    assert np.all(np.isfinite(err))
    assert np.abs(err).max() < _bound(step_m)
    # Beyond the file: no bottom.
    assert np.isnan(loaded.depth_m(np.array([BOUNDS[1] + 500.0]), np.array([0.0]))[0])


def test_geotiff_nodata_is_no_bottom(tmp_path):
    grid = grid_of(SMOOTH, "EPSG:32632", BOUNDS, 5.0)
    z = grid.depth_m.copy()
    z[: z.shape[0] // 2, :] = np.nan  # the southern half is land
    write_geotiff(SeabedGrid(grid.x, grid.y, z, grid.crs), tmp_path / "half.tif")
    loaded = load_seabed(tmp_path / "half.tif", ORIGIN)
    d = loaded.depth_m(np.array([100.0, 100.0]), np.array([-120.0, 220.0]))
    assert np.isnan(d[0]) and d[1] == pytest.approx(_smooth(100.0, 220.0), abs=0.05)


@pytest.mark.parametrize(
    ("crs", "variable"),
    [("EPSG:4326", "depth"), ("EPSG:4326", "elevation"), ("EPSG:32632", "elevation")],
)
def test_netcdf_round_trip(tmp_path, crs, variable):
    grid = grid_of(SMOOTH, crs, BOUNDS, 4.0)
    path = tmp_path / "seabed.nc"
    write_netcdf(grid, path, variable)
    with xr.open_dataset(path) as ds:  # CF: the variable names its grid mapping
        assert ds[variable].attrs["grid_mapping"] == "crs" and "crs_wkt" in ds["crs"].attrs
    loaded = load_seabed(path, ORIGIN)
    x, y = _points()
    err = loaded.depth_m(x, y) - _smooth(x, y)
    assert np.abs(err).max() < _bound(4.0)


def test_netcdf_descending_latitude_and_cf_grid_mapping_only(tmp_path):
    """A file written north-first, its CRS stated by CF parameters without WKT."""
    grid = grid_of(SMOOTH, "EPSG:32632", BOUNDS, 5.0)
    from pyproj import CRS

    cf = {k: v for k, v in CRS.from_epsg(32632).to_cf().items() if k != "crs_wkt"}
    ds = xr.Dataset(
        {
            "depth": (("y", "x"), grid.depth_m[::-1], {"units": "m", "grid_mapping": "utm"}),
            "utm": ((), np.int32(0), cf),
        },
        coords={"x": grid.x, "y": grid.y[::-1]},
    )
    ds.to_netcdf(tmp_path / "north_first.nc")
    loaded = load_seabed(tmp_path / "north_first.nc", ORIGIN)
    x, y = _points()
    assert np.abs(loaded.depth_m(x, y) - _smooth(x, y)).max() < _bound(5.0)


def test_xyz_round_trip(tmp_path):
    rng = np.random.default_rng(8)
    n = 12_000  # one point per ~13 m² over the 400 m × 400 m box: ~3.6 m apart
    px = rng.uniform(BOUNDS[0], BOUNDS[1], n)
    py = rng.uniform(BOUNDS[2], BOUNDS[3], n)
    lat, lon = to_geodetic(px, py, ORIGIN)
    write_xyz(tmp_path / "soundings.csv", lon, lat, _smooth(px, py))
    loaded = load_seabed(tmp_path / "soundings.csv", ORIGIN)
    x, y = _points()
    err = loaded.depth_m(x, y) - _smooth(x, y)
    # Linear on triangles with edges up to ~10 m: the same bound at h = 8 m holds.
    assert np.abs(err).max() < _bound(8.0)
    assert np.sqrt(np.mean(err**2)) < 0.2 * _bound(8.0)
    assert np.isnan(loaded.depth_m(np.array([BOUNDS[1] + 50.0]), np.array([0.0]))[0])


def test_file_errors_name_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"nowhere\.tif"):
        load_seabed(tmp_path / "nowhere.tif", ORIGIN)
    (tmp_path / "seabed.grd").write_text("x")
    with pytest.raises(SeabedFileError, match="unknown extension"):
        load_seabed(tmp_path / "seabed.grd", ORIGIN)
    xr.Dataset({"temperature": (("lat", "lon"), np.zeros((2, 2)))}).to_netcdf(tmp_path / "t.nc")
    with pytest.raises(SeabedFileError, match="no variable 'depth' or 'elevation'"):
        load_seabed(tmp_path / "t.nc", ORIGIN)
    xr.Dataset(
        {"depth": (("y", "x"), np.zeros((2, 2)))}, coords={"x": [0.0, 1.0], "y": [0.0, 1.0]}
    ).to_netcdf(tmp_path / "nocrs.nc")
    with pytest.raises(SeabedFileError, match="states no CRS"):
        load_seabed(tmp_path / "nocrs.nc", ORIGIN)
    (tmp_path / "bad.csv").write_text("lon,lat,depth\n1,2\n")
    with pytest.raises(SeabedFileError, match=r"bad\.csv"):
        load_seabed(tmp_path / "bad.csv", ORIGIN)
    import rasterio  # type: ignore[import-untyped]

    with rasterio.open(
        tmp_path / "nocrs.tif", "w", driver="GTiff", height=2, width=2, count=1,
        dtype="float32", transform=rasterio.Affine(1.0, 0.0, 0.0, 0.0, -1.0, 2.0),
    ) as dst:  # fmt: skip
        dst.write(np.zeros((1, 2, 2), dtype=np.float32))
    with pytest.raises(SeabedFileError, match="states no CRS"):
        load_seabed(tmp_path / "nocrs.tif", ORIGIN)
