"""Chart files read back: the GeoTIFF with rasterio, the netCDF with xarray; values, nodata, and a
cell's centre in the file's CRS mapping back to its lat/lon through pyproj."""

from __future__ import annotations

import numpy as np
import pytest
from pyproj import CRS, Transformer
from shapely.geometry import box

from dialect.soundings import CellSummary
from gcs.survey.exports import write_geotiff, write_netcdf, write_report_png
from gcs.survey.grid import LiveGrid
from planner import GeoOrigin, to_geodetic

ORIGIN = GeoOrigin(57.0525, 9.927)


def _grid() -> LiveGrid:
    g = LiveGrid(5.0, "1a", box(-100.0, 50.0, 100.0, 150.0))  # cells i -20..19, j 10..29
    g.add(
        [
            CellSummary(i, j, 5.0 + 0.1 * i + 0.2 * j, 0.05, 10 + (i % 3), 4.9, 12.0)
            for i in range(-20, 20)
            for j in range(10, 30)
            if not (0 <= i < 3 and 15 <= j < 17)
        ],
        0.2,
    )
    return g


def _latlon(x, y):
    lat, lon = to_geodetic(np.array([x]), np.array([y]), ORIGIN)
    return float(lat[0]), float(lon[0])


def test_geotiff_bands_values_nodata_and_crs(tmp_path):
    import rasterio

    path = write_geotiff(_grid(), ORIGIN, tmp_path / "bathymetry.tif")
    with rasterio.open(path) as src:
        assert src.count == 3 and src.descriptions == ("depth", "uncertainty", "hits")
        assert (src.width, src.height) == (40, 20) and src.res == (5.0, 5.0)
        depth, u95, hits = src.read(1), src.read(2), src.read(3)
        # cell (i=-17, j=12): centre x = -82.5, y = 62.5
        row, col = src.index(-82.5, 62.5)
        assert depth[row, col] == pytest.approx(5.0 - 1.7 + 2.4, abs=1e-5)
        assert u95[row, col] == pytest.approx(1.96 * 0.05, abs=1e-5)
        assert hits[row, col] == 10 + (-17 % 3)
        r2, c2 = src.index(2.5, 77.5)  # the hole: cell (0, 15)
        assert np.isnan(depth[r2, c2]) and np.isnan(src.nodata)
        to_ll = Transformer.from_crs(src.crs.to_wkt(), CRS.from_epsg(4326), always_xy=True)
        x, y = src.xy(row, col)
        lon, lat = to_ll.transform(x, y)
    want = _latlon(-82.5, 62.5)
    assert lat == pytest.approx(want[0], abs=1e-8) and lon == pytest.approx(want[1], abs=1e-8)


def test_netcdf_is_cf_with_its_grid_mapping(tmp_path):
    import xarray as xr

    path = write_netcdf(_grid(), ORIGIN, tmp_path / "bathymetry.nc")
    with xr.open_dataset(path) as ds:
        assert ds.attrs["Conventions"] == "CF-1.8"
        d = ds["depth"]
        assert d.attrs["positive"] == "down" and d.attrs["units"] == "m"
        assert d.attrs["standard_name"] == "sea_floor_depth_below_sea_surface"
        assert d.attrs["grid_mapping"] == "crs"
        assert ds["x"].attrs["standard_name"] == "projection_x_coordinate"
        assert ds["y"].attrs["units"] == "m"
        assert ds["crs"].attrs["grid_mapping_name"] == "orthographic"
        v = d.sel(x=-82.5, y=62.5).item()
        assert v == pytest.approx(5.7, abs=1e-5)
        assert np.isnan(d.sel(x=2.5, y=77.5).item())
        assert int(ds["hits"].sel(x=2.5, y=77.5)) == 0
        assert ds["uncertainty"].sel(x=-82.5, y=62.5).item() == pytest.approx(0.098, abs=1e-5)
        crs = CRS.from_wkt(ds["crs"].attrs["crs_wkt"])
        lon, lat = Transformer.from_crs(crs, CRS.from_epsg(4326), always_xy=True).transform(
            -82.5, 62.5
        )
        assert float(ds["lat"].sel(x=-82.5, y=62.5)) == pytest.approx(lat, abs=1e-9)
    want = _latlon(-82.5, 62.5)
    assert lat == pytest.approx(want[0], abs=1e-8) and lon == pytest.approx(want[1], abs=1e-8)


def test_report_png_is_written(tmp_path):
    g = _grid()
    hol = [h.polygon for h in g.holidays()]
    assert len(hol) == 1
    path = write_report_png(
        g, tmp_path / "report.png", hol, {1: np.array([[-90.0, 60.0], [90.0, 140.0]])}
    )
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000
