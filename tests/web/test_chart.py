"""The web console's chart and ellipse, without a browser: the position ellipse against known
covariances, the PMTiles and MBTiles readers against files written by others' code, the tiles of a
view placed in the local frame, and the tile server over a real socket refusing what is not a tile.

tests/web/test_chart_browser.py draws the same charts in Chromium.
"""

from __future__ import annotations

import asyncio
import math
import socket
import sqlite3

import aiohttp
import numpy as np
import pymap3d
import pytest

from gcs.cli import main
from gcs.operator.web.basemap import load_basemap
from gcs.operator.web.chart import (
    MAX_TILE_BYTES,
    MBTilesChart,
    PMTilesChart,
    open_chart,
    zxy_to_tile_id,
)
from gcs.operator.web.feed import WebFeed, vessel_message
from gcs.operator.web.geometry import (
    MAX_VIEW_TILES,
    TileRequestError,
    position_ellipse,
    tile_bounds_deg,
    view_tiles,
)
from gcs.operator.web.guard import Door
from gcs.operator.web.server import WebServer
from planner import GeoOrigin
from tests.web.charts import (
    ORIGIN,
    block,
    solid_png,
    tile_of,
    write_chart,
    write_mbtiles,
    write_pmtiles,
)

TOKEN = "c" * 32
AUTH = {"Authorization": f"Bearer {TOKEN}"}
Z = 16


# ------------------------------------------------------------------ the ellipse
def test_the_ellipse_of_a_known_covariance_is_turned_45_degrees() -> None:
    # C = [[2, 1], [1, 2]] m²: eigenvalues 3 and 1, the major axis along (1, 1), 45° from east.
    e = position_ellipse({"sigma_x_m": math.sqrt(2), "sigma_y_m": math.sqrt(2), "cov_xy_m2": 1.0})
    assert e is not None
    assert e.angle_rad == pytest.approx(math.pi / 4, abs=1e-12)
    assert (e.major_m, e.minor_m) == pytest.approx((2 * math.sqrt(3), 2.0), abs=1e-12)
    # A negative cross term turns it the other way (-45°, north-west to south-east).
    e = position_ellipse({"sigma_x_m": math.sqrt(2), "sigma_y_m": math.sqrt(2), "cov_xy_m2": -1.0})
    assert e is not None and e.angle_rad == pytest.approx(-math.pi / 4, abs=1e-12)


@pytest.mark.parametrize("sx, sy, cxy", [(3.0, 1.0, 2.5), (0.4, 2.2, -0.7), (1.5, 0.9, 0.0)])
def test_the_ellipse_axes_and_angle_are_the_covariance_eigenvectors(sx, sy, cxy) -> None:
    e = position_ellipse({"sigma_x_m": sx, "sigma_y_m": sy, "cov_xy_m2": cxy})
    lam, vec = np.linalg.eigh(np.array([[sx * sx, cxy], [cxy, sy * sy]]))
    assert e is not None
    assert (e.major_m, e.minor_m) == pytest.approx((2 * math.sqrt(lam[1]), 2 * math.sqrt(lam[0])))
    major = vec[:, 1] * np.sign(vec[0, 1] or 1.0)  # the eigenvector's sign is arbitrary
    assert math.atan2(major[1], major[0]) == pytest.approx(e.angle_rad, abs=1e-9)


def test_the_ellipse_without_a_cross_term_is_axis_aligned_and_a_bad_one_is_none() -> None:
    tall = position_ellipse({"sigma_x_m": 1.0, "sigma_y_m": 3.0})  # the GCS's fusion: no cxy
    assert tall is not None and tall.angle_rad == pytest.approx(math.pi / 2)
    assert (tall.major_m, tall.minor_m) == (6.0, 2.0)
    circle = position_ellipse({"sigma_pos_m": 2.0})  # hypot(σx, σy) = 2: σ = √2 each
    assert circle is not None and circle.major_m == pytest.approx(2 * math.sqrt(2))
    assert position_ellipse({"sigma_x_m": 1.0, "sigma_y_m": 1.0, "cov_xy_m2": 1.5}) is None
    assert position_ellipse({"sigma_x_m": -1.0, "sigma_y_m": 1.0}) is None
    assert position_ellipse({"x_m": 1.0}) is None
    # The page is sent it with each state, in degrees nowhere: [major m, minor m, angle rad].
    msg = vessel_message("state", 3, {"sigma_x_m": 3.0, "sigma_y_m": 1.0, "cov_xy_m2": 2.5})
    assert msg["ell"][2] == pytest.approx(0.5 * math.atan2(5.0, 8.0), abs=1e-4)


# ------------------------------------------------------------------ readers
def test_pmtiles_tile_ids_are_the_reference_writers() -> None:
    from pmtiles.tile import zxy_to_tileid

    rng = np.random.default_rng(7)
    for z in range(25):
        for _ in range(40):
            x, y = (int(v) for v in rng.integers(0, 1 << z, 2))
            assert zxy_to_tile_id(z, x, y) == zxy_to_tileid(z, x, y)


def test_the_pmtiles_reader_finds_every_tile_through_leaf_directories_and_runs(tmp_path) -> None:
    # 8 000 tiles scattered over zoom 12, of scattered sizes: a directory gzip cannot squeeze under
    # 16 kB, so the reference writer puts them in leaves.
    rng = np.random.default_rng(11)
    tiles = {
        (12, int(x), int(y)): b"\x89PNG\r\n\x1a\n" + rng.bytes(int(n))
        for x, y, n in zip(*rng.integers(0, 4096, (2, 8000)), rng.integers(1, 400, 8000))
    }
    # A run: four tiles of the same bytes in a row along the Hilbert curve, one entry.
    from pmtiles.tile import tileid_to_zxy

    base = zxy_to_tile_id(13, 0, 0)
    for k in range(4):
        tiles[tileid_to_zxy(base + k)] = b"\x89PNG\r\n\x1a\nrun"
    write_pmtiles(tmp_path / "c.pmtiles", tiles, {"name": "leafy"})
    chart = open_chart(tmp_path / "c.pmtiles")
    try:
        assert isinstance(chart, PMTilesChart) and chart.name == "leafy"
        assert chart.zooms == (12, 13) and chart.format == "png"
        assert chart._leaves == {} and len(chart._root_dir) < 100  # the tiles are in leaves
        for zxy, data in list(tiles.items())[::37]:
            assert chart.tile(*zxy) == data
        for k in range(4):
            assert chart.tile(*tileid_to_zxy(base + k)) == b"\x89PNG\r\n\x1a\nrun"
        absent = next((12, x, 7) for x in range(4096) if (12, x, 7) not in tiles)
        assert chart.tile(*absent) is None and not chart.has(*absent)
        assert chart.tile(9, 0, 0) is None and chart.tile(14, 0, 0) is None
        assert len(chart._leaves) >= 2
    finally:
        chart.close()


def test_the_mbtiles_reader_turns_tms_rows_into_xyz_rows(tmp_path) -> None:
    colours = block(Z, 1)
    write_chart(tmp_path / "c.mbtiles", "mbtiles", colours, {"attribution": "© test"})
    chart = open_chart(tmp_path / "c.mbtiles")
    try:
        assert isinstance(chart, MBTilesChart)
        assert chart.zooms == (Z, Z) and chart.attribution == "© test"
        for zxy, rgb in colours.items():
            assert chart.tile(*zxy) == solid_png(rgb)
        cx, cy = tile_of(*ORIGIN, Z)
        assert chart.tile(Z, cx, cy + 2) is None and chart.has(Z, cx, cy + 1)
    finally:
        chart.close()


def _bad_files(tmp_path):
    vector = {(1, 0, 0): b"\x1a\x00"}
    write_pmtiles(tmp_path / "vector.pmtiles", vector, {})
    raw = bytearray((tmp_path / "vector.pmtiles").read_bytes())
    raw[99] = 1  # tile type: MVT
    (tmp_path / "vector.pmtiles").write_bytes(bytes(raw))
    write_mbtiles(tmp_path / "vector.mbtiles", {(1, 0, 0): b"\x1a\x00"}, {}, fmt="pbf")
    write_mbtiles(tmp_path / "empty.mbtiles", {}, {})
    (tmp_path / "junk.pmtiles").write_bytes(b"<html>not a chart</html>")
    db = sqlite3.connect(tmp_path / "other.sqlite")
    db.execute("CREATE TABLE t (a)")
    db.commit()
    db.close()
    (tmp_path / "folder.pmtiles").mkdir()
    return {
        "folder.pmtiles": "not a regular file",
        "vector.pmtiles": "vector tiles (MVT) are not drawn",
        "vector.mbtiles": "vector tiles (format pbf) are not drawn",
        "empty.mbtiles": "an MBTiles file without tiles",
        "junk.pmtiles": "neither a PMTiles archive nor an MBTiles file",
        "other.sqlite": "not an MBTiles file",
        "missing.pmtiles": "No such file",
    }


def test_a_bad_chart_is_refused_at_start_naming_chart(tmp_path, capsys) -> None:
    replay = tmp_path / "s.jsonl"
    replay.write_text("")
    for name, words in _bad_files(tmp_path).items():
        path = tmp_path / name
        args = ["web", "--replay", str(replay), "--listen", "127.0.0.1:0", "--mission", "limfjord"]
        assert main([*args, "--chart", str(path)]) == 2, name
        err = capsys.readouterr().err
        assert f"oceano web: --chart {path}: " in err and words in err, err
    write_chart(tmp_path / "ok.pmtiles", "pmtiles", block(Z, 0))
    assert main(["web", "--replay", str(replay), "--chart", str(tmp_path / "ok.pmtiles")]) == 2
    assert "needs --mission, whose origin places the chart's tiles" in capsys.readouterr().err


def test_a_listen_port_in_use_names_listen(tmp_path, capsys) -> None:
    replay = tmp_path / "s.jsonl"
    replay.write_text("")
    with socket.socket() as held:
        held.bind(("127.0.0.1", 0))
        held.listen()
        port = held.getsockname()[1]
        assert main(["web", "--replay", str(replay), "--listen", f"127.0.0.1:{port}"]) == 1
    err = capsys.readouterr().err
    assert f"--listen 127.0.0.1:{port}: the address is in use" in err
    assert "choose another --listen HOST:PORT (port 0: a free one)" in err
    assert "Errno" not in err


# ------------------------------------------------------------------ the tiles of a view
def test_a_views_tiles_have_their_corners_where_pymap3d_puts_them() -> None:
    origin = GeoOrigin(*ORIGIN)
    cx, cy = tile_of(*ORIGIN, Z)
    # z 16's pixels are 1.30 m at 57° N, z 17's 0.65 m: a page at 1 m a pixel gets z 17 (finer),
    # one at 1.3 m z 16.
    view = view_tiles((-300.0, -200.0, 300.0, 200.0), 1.0, origin, (10, 18))
    assert view.z == 17
    view = view_tiles((-300.0, -200.0, 300.0, 200.0), 1.3, origin, (10, Z))
    assert view.z == Z and not view.too_wide
    assert {(t[0], t[1]) for t in view.tiles} >= {(cx, cy)}
    for x, y, *corners in view.tiles:
        w, s, e, n = tile_bounds_deg(Z, int(x), int(y))
        lat, lon = np.array([n, n, s]), np.array([w, e, w])
        ex, ny, _ = pymap3d.geodetic2enu(lat, lon, 0 * lat, *ORIGIN, 0.0)
        assert np.allclose(corners, np.column_stack([ex, ny]).ravel(), atol=0.01)
        # The tile's top edge runs east within 0.01° of the frame's x axis (meridian convergence).
        assert abs(math.degrees(math.atan2(corners[3] - corners[1], corners[2] - corners[0]))) < 0.1
    # Only the tiles the chart holds, and none outside its bounds.
    held = {(cx, cy)}
    view = view_tiles(
        (-300.0, -200.0, 300.0, 200.0), 1.3, origin, (Z, Z), exists=lambda z, x, y: (x, y) in held
    )
    assert [(t[0], t[1]) for t in view.tiles] == [(cx, cy)]
    far = view_tiles((-300.0, -200.0, 300.0, 200.0), 1.3, origin, (Z, Z), (0.0, 0.0, 1.0, 1.0))
    assert far.tiles == []
    # A continent at z 16..16 is too many tiles: none, said so.
    wide = view_tiles((-5e5, -5e5, 5e5, 5e5), 1.3, origin, (Z, Z))
    assert wide.too_wide and wide.tiles == [] and MAX_VIEW_TILES < 1e6


@pytest.mark.parametrize(
    "box, mpp",
    [
        ((0.0, 0.0, -1.0, 1.0), 1.0),
        ((0.0, 0.0, 1.0, 1.0), 0.0),
        ((0.0, 0.0, float("nan"), 1.0), 1.0),
        ((0.0, 0.0, 3e6, 1.0), 1.0),
        ((0.0, 0.0, 1.0, 1.0), float("inf")),
    ],
)
def test_a_view_out_of_bounds_is_refused(box, mpp) -> None:
    with pytest.raises(TileRequestError):
        view_tiles(box, mpp, GeoOrigin(*ORIGIN), (0, 18))


# ------------------------------------------------------------------ the tile server
def _serve_chart(tmp_path, extra: dict | None = None):
    colours = block(Z, 1)
    tiles = {zxy: solid_png(rgb) for zxy, rgb in colours.items()}
    cx, cy = tile_of(*ORIGIN, Z)
    tiles.update(extra or {})
    write_pmtiles(tmp_path / "c.pmtiles", tiles, {"name": "served"})
    chart = open_chart(tmp_path / "c.pmtiles")
    server = WebServer(
        WebFeed("f"),
        None,
        basemap=load_basemap("limfjord"),
        door=Door(frozenset(), TOKEN),
        chart=chart,
    )
    return server, chart, tiles, (cx, cy)


def test_the_tile_server_serves_tiles_and_refuses_what_is_not_one(tmp_path) -> None:
    big = (Z + 1, 0, 0)
    html = (Z + 1, 1, 0)
    server, chart, tiles, (cx, cy) = _serve_chart(
        tmp_path,
        {big: b"\x89PNG\r\n\x1a\n" + bytes(MAX_TILE_BYTES), html: b"<script>alert(1)</script>"},
    )

    async def run() -> None:
        host, port = await server.start("127.0.0.1", 0)
        url = f"http://{host}:{port}"
        async with aiohttp.ClientSession(headers=AUTH) as http:

            async def get(path: str, **kw) -> tuple[int, bytes, str]:
                async with http.get(url + path, **kw) as r:
                    return r.status, await r.read(), r.headers.get("Content-Type", "")

            status, body, mime = await get(f"/chart/{Z}/{cx}/{cy}")
            assert (status, mime) == (200, "image/png") and body == tiles[(Z, cx, cy)]
            cases = {
                "/chart/25/0/0": 400,  # zoom beyond 24
                "/chart/999/0/0": 400,
                f"/chart/{Z}/{1 << Z}/0": 400,  # x beyond 2^z - 1
                f"/chart/{Z}/0/{1 << Z}": 400,
                "/chart/3/8/0": 400,
                f"/chart/{Z}/0/9999999999": 404,  # not the route's shape: 10 digits
                f"/chart/{Z}/-1/0": 404,
                "/chart/a/0/0": 404,
                f"/chart/{Z}/{cx}/{cy}/0": 404,
                "/chart/1234/0/0": 404,
                f"/chart/{Z}/{cx}/{cy + 5}": 404,  # not in the chart
                f"/chart/{Z + 1}/0/0": 404,  # over MAX_TILE_BYTES: never read, never served
                f"/chart/{Z + 1}/1/0": 404,  # not an image: never served as anything
            }
            for path, want in cases.items():
                assert (await get(path))[0] == want, path
            bad_views = [
                "",
                "?x0=0&y0=0&x1=1",
                "?x0=a&y0=0&x1=1&y1=1&mpp=1",
                "?x0=0&y0=0&x1=nan&y1=1&mpp=1",
                "?x0=5&y0=0&x1=1&y1=1&mpp=1",
                "?x0=0&y0=0&x1=1&y1=1&mpp=-2",
            ]
            for q in bad_views:
                assert (await get("/chart/view" + q))[0] == 400, q
            status, body, _ = await get("/chart/view?x0=-400&y0=-300&x1=400&y1=300&mpp=1.3")
            import json

            view = json.loads(body)
            assert status == 200 and view["z"] == Z
            assert {(t[0], t[1]) for t in view["tiles"]} <= {(x, y) for _, x, y in block(Z, 1)}
            assert (cx, cy) in {(t[0], t[1]) for t in view["tiles"]}
            async with (
                aiohttp.ClientSession() as anonymous,  # no login: no tiles
                anonymous.get(url + f"/chart/{Z}/{cx}/{cy}") as r,
            ):
                assert r.status == 401
            stats = server.stats()
            assert stats["chart_tiles"] == 1 and stats["chart_refused"] == 5 + len(bad_views)
            assert stats["chart_missing"] == 3
        await server.stop()

    try:
        asyncio.run(run())
    finally:
        chart.close()


def test_the_hello_names_the_chart(tmp_path) -> None:
    server, chart, _, _ = _serve_chart(tmp_path)

    async def run() -> None:
        host, port = await server.start("127.0.0.1", 0)
        async with (
            aiohttp.ClientSession() as http,
            http.ws_connect(f"http://{host}:{port}/ws", headers=AUTH) as ws,
        ):
            import json

            hello = json.loads((await ws.receive(timeout=10)).data)[0]
            assert hello["chart"]["name"] == "served" and hello["chart"]["kind"] == "pmtiles"
            assert (hello["chart"]["min_zoom"], hello["chart"]["max_zoom"]) == (Z, Z)
        await server.stop()

    try:
        asyncio.run(run())
    finally:
        chart.close()
