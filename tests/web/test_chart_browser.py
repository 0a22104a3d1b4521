"""A chart on the screen, in a real headless Chromium (Debian's): land and water of the mission's
water polygon, an operator's chart (PMTiles, MBTiles) under the vessels, turned ellipses, a table
that fits 1 280 px.

``oceano web --replay`` plays two vessels' states (written here) over a mission whose water is a
box with an island; with ``--chart`` a chart of 5 × 5 solid-colour zoom-16 tiles around the origin
(written here, :mod:`tests.web.charts`). The page's view is set to a known box, and the screenshot's
pixels are read where the test computes (independently of the server's geometry) which tile lies:
each must have that tile's colour (water) or that colour under the land's wash (land), the vessels'
icons must be drawn over it, and every request the page makes goes to this server. The screenshots
are written under the test's tmp dir (and their paths printed).
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import re
import shutil
from urllib.parse import urlsplit

import numpy as np
import pymap3d
import pytest

from tests.procs import oceano_process, wait_until
from tests.web.charts import ORIGIN, block, tile_of, tile_of_local, write_chart

pytestmark = pytest.mark.e2e
WAIT_MS = 60_000
Z = 16
WATER = [(-400.0, -250.0), (400.0, -250.0), (400.0, 250.0), (-400.0, 250.0)]
ISLAND = [(120.0, -160.0), (200.0, -160.0), (200.0, -80.0), (120.0, -80.0)]
#: Vessel: (x m, y m, heading rad, σx m, σy m, cxy m²).
VESSELS = {1: (-120.0, 40.0, 0.0, 8.0, 4.0, 20.0), 2: (60.0, 90.0, 1.0, 3.0, 6.0, -9.0)}
HALF_VIEW_M = 450.0
WATER_RGB, LAND_RGB = (0xA9, 0xCF, 0xE8), (0xE3, 0xD9, 0xB8)
ICON_RGB = (0x1F, 0x61, 0x8D)
LAND_WASH = ((120, 96, 40), 0.18)  # .land.over-chart: rgba(120, 96, 40, 0.18)


def _lonlat(ring):
    lat, lon, _ = pymap3d.enu2geodetic(
        np.array([p[0] for p in ring]), np.array([p[1] for p in ring]), 0.0, *ORIGIN, 0.0
    )
    return [[float(a), float(b)] for a, b in zip(lon, lat)] + [[float(lon[0]), float(lat[0])]]


def _files(tmp):
    water = {
        "type": "Feature",
        "properties": {"name": "a box of water with an island"},
        "geometry": {"type": "Polygon", "coordinates": [_lonlat(WATER), _lonlat(ISLAND)[::-1]]},
    }
    (tmp / "water.geojson").write_text(json.dumps(water))
    (tmp / "mission.toml").write_text(
        'name = "chart test"\ngeofence = "water.geojson"\n[origin]\nlat_deg = 57.0525\n'
        "lon_deg = 9.9270\n[[waypoint]]\nx_m = -200.0\ny_m = 0.0\n[[waypoint]]\nx_m = 200.0\n"
        "y_m = 0.0\n"
    )
    lines = []
    for t in range(5):
        for vid, (x, y, hdg, sx, sy, cxy) in VESSELS.items():
            lines.append(
                json.dumps(
                    {
                        "schema": "oceano.state/1",
                        "vessel": vid,
                        "t_s": float(t),
                        "x_m": x + t,
                        "y_m": y,
                        "heading_rad": hdg,
                        "speed_mps": 1.0,
                        "sigma_x_m": sx,
                        "sigma_y_m": sy,
                        "cov_xy_m2": cxy,
                        "sigma_pos_m": math.hypot(sx, sy),
                        "mode": "AUTO",
                        "armed": False,
                        "mission": {
                            "path_id": 1,
                            "current_index": 123,
                            "total": 456,
                            "held_end": 130,
                            "progress": 0.2703,
                            "finished": False,
                        },
                    }
                )
            )
            lines.append(
                json.dumps(
                    {"schema": "oceano.link/1", "vessel": vid, "loss": 0.1234, "lost": False}
                )
            )
    (tmp / "states.jsonl").write_text("\n".join(lines) + "\n")


@pytest.fixture(scope="module")
def browser():
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    assert chromium, (
        "Debian's chromium is needed (apt-get install -y chromium; .ci/run installs it)"
    )
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        try:
            yield b
        finally:
            b.close()


def _inside(ring, x, y, margin):
    xs, ys = [p[0] for p in ring], [p[1] for p in ring]
    return min(xs) + margin <= x <= max(xs) - margin and min(ys) + margin <= y <= max(ys) - margin


def _outside(ring, x, y, margin):
    xs, ys = [p[0] for p in ring], [p[1] for p in ring]
    return not (
        min(xs) - margin <= x <= max(xs) + margin and min(ys) - margin <= y <= max(ys) + margin
    )


def _far_from_tile_edges(x, y, margin_m):
    """Whether a local point is ``margin_m`` from every edge of the zoom-16 tiles (the tile's
    fractional coordinates, in m: a pixel there is of one tile only)."""
    lat, lon, _ = pymap3d.enu2geodetic(x, y, 0.0, *ORIGIN, 0.0)
    n = 2**Z
    fx = (float(lon) + 180) / 360 * n
    r = math.radians(float(lat))
    fy = (1 - math.log(math.tan(r) + 1 / math.cos(r)) / math.pi) / 2 * n
    tile_m = 2 * math.pi * 6378137.0 * math.cos(r) / n
    return min(fx % 1, 1 - fx % 1, fy % 1, 1 - fy % 1) * tile_m >= margin_m


def _near(a, b, tol):
    return all(abs(int(p) - int(q)) <= tol for p, q in zip(a, b))


@pytest.mark.parametrize("kind", ["pmtiles", "mbtiles", "none"])
def test_the_chart_and_the_shore_are_drawn_under_the_vessels(kind, browser, tmp_path, capsys):
    from PIL import Image

    _files(tmp_path)
    colours = block(Z, 2)
    args = ["web", "--replay", str(tmp_path / "states.jsonl"), "--replay-speed", "50"]
    args += [
        "--listen",
        "127.0.0.1:0",
        "--anonymous-read",
        "--mission",
        str(tmp_path / "mission.toml"),
    ]
    if kind != "none":
        chart = write_chart(tmp_path / f"c.{kind}", kind, colours, {"attribution": "© the test"})
        args += ["--chart", str(chart)]
    log = tmp_path / "web.log"
    with contextlib.ExitStack() as stack:
        proc = stack.enter_context(oceano_process(*args, log=log))
        url = wait_until(
            lambda: re.search(r"at (http://\S+)", log.read_text()), "oceano web to listen", [proc]
        ).group(1)
        base = f"http://{urlsplit(url).netloc}/"
        page = browser.new_page(viewport={"width": 1280, "height": 760})
        stack.callback(page.close)
        requests: list[str] = []
        errors: list[str] = []
        page.on("request", lambda r: requests.append(r.url))
        page.on("pageerror", lambda exc: errors.append(str(exc)))
        page.on(
            "console",
            lambda m: errors.append(m.text) if "Content Security Policy" in m.text else None,
        )
        page.goto(base)
        page.wait_for_function(
            "() => document.querySelectorAll('g.vessel').length == 2"
            " && [...document.querySelectorAll('g.vessel')].every(e => Number(e.dataset.t) == 4)",
            timeout=WAIT_MS,
        )
        box = page.locator("#map").bounding_box()
        k = min(box["width"], box["height"]) / (2 * HALF_VIEW_M)
        page.evaluate(
            "k => { const S = window.oceano.state; S.view = {cx: 0, cy: 0, k}; S.fitted = true;"
            " S.dirty = true; }",
            k,
        )
        if kind != "none":
            page.wait_for_function(
                "() => { const d = document.getElementById('chart').dataset;"
                " return Number(d.listed) > 0 && d.tiles == d.listed && d.z == '16'"
                " && d.pending == 'false'; }",
                timeout=WAIT_MS,
            )
            assert "chart: test chart · © the test" in page.inner_text("#chartnote")
        page.wait_for_function("() => !window.oceano.state.dirty", timeout=WAIT_MS)
        shot = tmp_path / f"web-chart-{kind}.png"
        png = page.screenshot(path=str(shot))
        with capsys.disabled():
            print(f"\nweb console with chart {kind}: {shot}")
        image = Image.open(io.BytesIO(png)).convert("RGB")

        # Sample points every 30 m over the view; a point is judged where nothing of svg#map (a
        # vessel, the fence, a label, a tool box) is over it.
        pts = [
            (float(x), float(y)) for x in np.arange(-420, 421, 30) for y in np.arange(-420, 421, 30)
        ]
        screen = page.evaluate("ps => ps.map(([x, y]) => window.oceano.toScreen(x, y))", pts)
        bare = page.evaluate(
            "([ps, bx, by]) => ps.map(([sx, sy]) => document.elementFromPoint(bx + sx, by + sy)?.id"
            " === 'map')",
            [screen, box["x"], box["y"]],
        )
        judged = {"water": 0, "land": 0, "island": 0}
        for (x, y), (sx, sy), free in zip(pts, screen, bare):
            px, py = round(box["x"] + sx), round(box["y"] + sy)
            if not free or not (0 <= px < image.width and 0 <= py < image.height):
                continue
            if _inside(WATER, x, y, 15) and _outside(ISLAND, x, y, 15):
                where = "water"
            elif _outside(WATER, x, y, 15):
                where = "land"
            elif _inside(ISLAND, x, y, 15):
                where = "island"
            else:
                continue
            if kind != "none" and not _far_from_tile_edges(x, y, 8.0):
                continue
            pixel = image.getpixel((px, py))
            want: tuple[float, ...]
            if kind == "none":
                want = WATER_RGB if where == "water" else LAND_RGB
            else:
                rgb = colours[(Z, *tile_of_local(x, y, Z))]
                wash, a = LAND_WASH
                want = (
                    rgb
                    if where == "water"
                    else tuple(c * (1 - a) + w * a for c, w in zip(rgb, wash))
                )
            assert _near(pixel, want, 3), f"{kind}: {where} at ({x}, {y}) m: {pixel}, not {want}"
            judged[where] += 1
        assert judged["water"] >= 150 and judged["land"] >= 40 and judged["island"] >= 2, judged

        # The vessels' icons are over the chart: the screenshot has the icon's colour at each one.
        for vid in VESSELS:
            sx, sy = page.evaluate(
                "v => { const e = document.querySelector(`g.vessel[data-vessel='${v}']`);"
                " return window.oceano.toScreen(Number(e.dataset.x), Number(e.dataset.y)); }",
                vid,
            )
            pixel = image.getpixel((round(box["x"] + sx), round(box["y"] + sy)))
            assert _near(pixel, ICON_RGB, 3), f"vessel {vid}: {pixel}"

        # The ellipses are turned as their covariance says (the angle of the major axis, ENU).
        for vid, (_, _, _, sx, sy, cxy) in VESSELS.items():
            lam, vec = np.linalg.eigh(np.array([[sx * sx, cxy], [cxy, sy * sy]]))
            angle = (math.degrees(math.atan2(vec[1, 1], vec[0, 1])) + 90) % 180 - 90
            ell = page.locator(f"g.vessel[data-vessel='{vid}'] ellipse")
            assert float(ell.get_attribute("data-angle")) == pytest.approx(angle, abs=0.01)
            assert float(ell.get_attribute("rx")) == pytest.approx(
                2 * math.sqrt(lam[1]) * k, abs=0.06
            )
            assert float(ell.get_attribute("ry")) == pytest.approx(
                2 * math.sqrt(lam[0]) * k, abs=0.06
            )
            turn = re.fullmatch(r"rotate\((\S+) \S+ \S+\)", ell.get_attribute("transform"))
            assert turn and float(turn.group(1)) == pytest.approx(-angle, abs=0.01)  # y runs down

        # No request left the machine: every one went to this server, the tiles included.
        assert requests and all(r.startswith(base) for r in requests), requests
        tiles = [r for r in requests if re.match(re.escape(base) + r"chart/16/\d+/\d+$", r)]
        assert (len(tiles) >= 9) == (kind != "none"), tiles
        if kind != "none":
            asked = {(int(r.rsplit("/", 2)[-2]), int(r.rsplit("/", 1)[-1])) for r in tiles}
            assert asked <= {(x, y) for _, x, y in colours} and tile_of(*ORIGIN, Z) in asked
        assert errors == []


def test_the_table_fits_1280_px(browser, tmp_path) -> None:
    _files(tmp_path)
    log = tmp_path / "web.log"
    with oceano_process(
        "web",
        "--replay",
        str(tmp_path / "states.jsonl"),
        "--replay-speed",
        "50",
        "--listen",
        "127.0.0.1:0",
        "--anonymous-read",
        log=log,
    ) as proc:
        url = wait_until(
            lambda: re.search(r"at (http://\S+)", log.read_text()), "oceano web to listen", [proc]
        ).group(1)
        page = browser.new_page(viewport={"width": 1280, "height": 720})
        try:
            page.goto(f"http://{urlsplit(url).netloc}/")
            page.wait_for_function(
                "() => document.querySelectorAll('tr[data-vessel]').length == 2", timeout=WAIT_MS
            )
            # The widest a row gets: a long GCS name, a disarmed mode, a long progress.
            page.evaluate(
                "() => { const S = window.oceano.state;"
                " S.owners = {'0': 'gcs-vm-222-a-long-host-name.example'}; S.dirty = true; }"
            )
            page.wait_for_function(
                "() => document.querySelector(\"tr[data-vessel='1'] .c-gcs\").textContent"
                ".startsWith('gcs-vm-222')",
                timeout=WAIT_MS,
            )
            assert page.inner_text("tr[data-vessel='1'] .c-mode") == "AUTO (disarmed)"
            assert page.inner_text("tr[data-vessel='1'] .c-progress") == "123/456 27%"
            fit = page.evaluate(
                "() => { const a = document.querySelector('aside'), t = a.querySelector('table');"
                " const r = t.getBoundingClientRect(), m = document.getElementById('mapbox');"
                " return {scroll: a.scrollWidth, client: a.clientWidth, right: r.right,"
                " aside: a.getBoundingClientRect().right,"
                " page: document.documentElement.scrollWidth,"
                " map: m.getBoundingClientRect().width, buttons: [...t.querySelectorAll('button')]"
                ".every(b => b.scrollWidth <= b.clientWidth)}; }"
            )
            assert fit["scroll"] <= fit["client"] and fit["right"] <= fit["aside"], fit
            assert fit["page"] <= 1280 and fit["map"] >= 600 and fit["buttons"], fit
        finally:
            page.close()
