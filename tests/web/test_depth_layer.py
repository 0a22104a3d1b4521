"""A survey's live depth grid on the web console's map, in a real headless Chromium (Debian's).

``oceano gcs`` (its embedded Zenoh router, no boats) and ``oceano web``; a test-side Zenoh client
puts what a GCS building a survey's live grid puts (issue 26's contract, built by
:func:`tests.web.test_depth_grid.synthetic_survey`: 8 tiles, 8 144 cells with data): every full tile
and the bathymetry summary, then a delta of one cell, a stale delta and a malformed tile. The page
must draw every cell (canvas), colour the delta's cell by its new depth, keep the stale delta's
cell as it was, count the malformed tile out, show the legend's depth range, the data coverage and
the least depth, the data holidays, toggle the layer, and give a page that connects late the merged
grid. The screenshot of the layer is saved under the test's tmp dir.
"""

from __future__ import annotations

import contextlib
import json
import re
import shutil
import time

import pytest

from tests.procs import free_tcp_port, free_udp_port, oceano_process, router_up, wait_until
from tests.web.test_depth_grid import CELL_M, OTHER, PROBE, TILES, synthetic_survey

pytestmark = pytest.mark.e2e
WAIT_MS = 60_000

# The colour of the canvas pixel at a local ENU point (m), and what the ramp gives a depth (m).
PIXEL = """([x, y]) => {
  const [sx, sy] = window.oceano.toScreen(x, y), cv = document.getElementById('depth');
  const r = window.devicePixelRatio || 1, ctx = cv.getContext('2d');
  return Array.from(ctx.getImageData(Math.round(sx * r), Math.round(sy * r), 1, 1).data);
}"""
RAMP = "d => window.oceano.depthColour(d)"
STATS = "() => fetch('/stats', {cache: 'no-store'}).then(r => r.json())"


def _centre(ij: tuple[int, int]) -> list[float]:
    return [(ij[0] + 0.5) * CELL_M, (ij[1] + 0.5) * CELL_M]


def _near(a: list[int], b: list[int]) -> bool:
    return all(abs(p - q) <= 2 for p, q in zip(a, b))


def test_the_map_draws_the_live_depth_grid_its_legend_compliance_and_holidays(tmp_path) -> None:
    import zenoh

    from gcs.bus import BusConfig

    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    survey = synthetic_survey()
    bathymetry = survey.bathymetry()

    def put(key: str, payload) -> None:
        session.put(key, payload if isinstance(payload, str) else json.dumps(payload))

    def put_grid() -> None:
        for ti, tj in TILES:
            put(survey.key(ti, tj, "sv"), survey.tile_payload(ti, tj))
        put("oceano/sv/survey/s1/bathymetry", bathymetry)

    with contextlib.ExitStack() as stack:
        gcs = stack.enter_context(
            oceano_process(
                *["gcs", "--link", f"udpin:127.0.0.1:{free_udp_port()}"],
                *["--zenoh-listen", endpoint, "--fleet", "sv"],
                log=tmp_path / "gcs.log",
            )
        )
        router_up(endpoint, [gcs])
        web = stack.enter_context(
            oceano_process(
                *["web", "--connect", endpoint, "--fleet", "sv", "--listen", "127.0.0.1:0"],
                *["--mission", "limfjord"],
                log=tmp_path / "web.log",
            )
        )
        procs = [gcs, web]
        url = wait_until(
            lambda: re.search(r"at (http://\S+)", (tmp_path / "web.log").read_text()),
            "oceano web to listen",
            procs,
        ).group(1)
        session = stack.enter_context(
            zenoh.open(BusConfig.client((endpoint,), fleet="sv").to_zenoh())
        )
        chromium = shutil.which("chromium") or shutil.which("chromium-browser")
        assert chromium, (
            "Debian's chromium is needed (apt-get install -y chromium; .ci/run installs it)"
        )
        from playwright.sync_api import sync_playwright

        pw = stack.enter_context(sync_playwright())
        browser = pw.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        stack.callback(browser.close)
        page = browser.new_page(viewport={"width": 1400, "height": 760})
        errors: list[str] = []
        page.on("pageerror", lambda exc: errors.append(str(exc)))
        page.on(
            "console",
            lambda m: errors.append(m.text) if "Content Security Policy" in m.text else None,
        )
        page.goto(url)
        cells = len(survey.cells)
        # Full tiles replace what is held: put them until the server's subscription has them all.
        wait_until(
            lambda: (
                (
                    page.evaluate("() => window.oceano.state.grids.get('s1')?.tiles.size ?? 0")
                    == len(TILES)
                    and page.locator("#surveys .sdata").count() == 1
                )
                or put_grid()
            ),
            "the grid on the page",
            procs,
        )
        page.click("#fit")  # the view takes the grid in
        page.wait_for_function(
            f"() => document.getElementById('depth').dataset.cells == '{cells}'", timeout=WAIT_MS
        )
        layer = page.eval_on_selector("#depth", "e => ({...e.dataset})")
        ok = sum(c["ok"] for c in survey.cells.values())
        flagged = sum(c["flag"] != 0 for c in survey.cells.values())
        assert int(layer["tiles"]) == 8 and int(layer["noncompliant"]) == cells - ok > 500
        assert int(layer["flagged"]) == flagged == 20 and layer["bad"] == "0"
        lo, hi = bathymetry["depth_range_m"]
        assert page.inner_text("#depthrange") == f"{lo:.1f} – {hi:.1f} m"
        assert page.is_visible("#depthlegend") and "S-44 order 1a" in page.inner_text("#depthnote")
        line = page.locator("#surveys li[data-survey='s1'] .sdata")
        share = bathymetry["compliant_share"]
        assert float(line.get_attribute("data-share")) == share
        text = line.inner_text()
        assert f"data coverage {100 * share:.1f} %" in text
        assert f"{ok} of 8192 cells compliant); {cells} cells with data" in text
        assert f"least depth {bathymetry['least_depth_m']:.2f} m; 1 holiday" in text
        assert page.locator("path.dholiday").count() == 1 and page.locator("g.least").count() == 1
        # The probed cell is the ramp's colour of its depth; the stale delta's cell too.
        old = survey.cells[PROBE]["depth_m"]
        before = page.evaluate(PIXEL, _centre(PROBE))
        assert _near(before, [*page.evaluate(RAMP, old), 255]), (before, old)
        other = page.evaluate(PIXEL, _centre(OTHER))
        # A delta: one cell, deeper.
        survey.cells[PROBE] = {**survey.cells[PROBE], "depth_m": 14.5, "max_m": 14.6, "hits": 55}
        put(survey.key(0, 0, "sv"), survey.tile_payload(0, 0, seq=2, full=False, only={PROBE}))
        page.wait_for_function(
            "() => window.oceano.state.grids.get('s1').tiles.get('0_0').seq == 2", timeout=WAIT_MS
        )
        page.wait_for_function(f"() => document.getElementById('depth').dataset.cells == '{cells}'")
        after = page.evaluate(PIXEL, _centre(PROBE))
        assert _near(after, [*page.evaluate(RAMP, 14.5), 255]) and not _near(after, before)
        # A stale delta (seq 2 again) and a malformed tile: counted by the server, never drawn.
        stale = survey.tile_payload(0, 0, seq=2, full=False, only={OTHER})
        stale["cells"]["depth_m"], stale["cells"]["max_m"] = [14.0], [14.1]
        put(survey.key(0, 0, "sv"), stale)
        bad = survey.tile_payload(3, 0)
        bad["tile"] = [3, 0]
        bad["cells"] = {**survey.tile_payload(0, 0)["cells"], "k": [2000] * 1024}
        put(survey.key(3, 0, "sv"), bad)
        put(survey.key(3, 0, "sv"), "{not json")
        counted = wait_until(
            lambda: (
                (s := page.evaluate(STATS))["ignored"].get("grid:cells") == 1
                and s["ignored"].get("bad_json") == 1
                and s["ignored"].get("grid:old_seq") == 1
                and s
            ),
            "the stale delta and malformed tile counted",
            procs,
        )
        assert counted["grid_tiles"] == 8
        page.wait_for_function("() => document.getElementById('depth').dataset.tiles == '8'")
        assert page.evaluate(PIXEL, _centre(OTHER)) == other
        shot = tmp_path / "depth-layer.png"
        page.locator("#mapbox").screenshot(path=str(shot))
        print(f"depth layer screenshot: {shot}")
        assert shot.stat().st_size > 10_000
        # The layer toggles off and on.
        page.uncheck("#depthon")
        page.wait_for_function("() => document.getElementById('depth').dataset.cells == '0'")
        assert page.locator("path.dholiday").count() == 0 and not page.is_visible("#depthlegend")
        page.check("#depthon")
        page.wait_for_function(f"() => document.getElementById('depth').dataset.cells == '{cells}'")
        # Smoothness: redraw the 8 144 cells at new zooms (the page's own timing of its layer).
        draws = []
        for _ in range(5):
            k = page.eval_on_selector("#depth", "e => e.dataset.k")
            page.mouse.move(300, 300)
            page.mouse.wheel(0, -100)
            page.wait_for_function(
                "k => document.getElementById('depth').dataset.k != k", arg=k, timeout=WAIT_MS
            )
            draws.append(float(page.eval_on_selector("#depth", "e => e.dataset.ms")))
        print(f"depth layer redraw at new zooms, ms: {draws}")
        zoomed = tmp_path / "depth-layer-zoomed.png"
        page.locator("#mapbox").screenshot(path=str(zoomed))
        print(f"depth layer screenshot, zoomed in 3x: {zoomed}")
        # A page that connects late gets the merged grid in the snapshot.
        late = browser.new_page(viewport={"width": 1400, "height": 760})
        late.on("pageerror", lambda exc: errors.append(str(exc)))
        started = time.monotonic()
        late.goto(url)
        late.wait_for_function(
            "() => window.oceano.state.grids.get('s1')?.tiles.size == 8", timeout=WAIT_MS
        )
        late.click("#fit")
        late.wait_for_function(
            f"() => document.getElementById('depth').dataset.cells == '{cells}'", timeout=WAIT_MS
        )
        print(f"late page drew the grid from its snapshot in {time.monotonic() - started:.2f} s")
        assert _near(late.evaluate(PIXEL, _centre(PROBE)), after)
        assert late.inner_text("#depthrange") == f"{lo:.1f} – {hi:.1f} m"
        assert errors == []


def test_the_terminal_console_prints_the_data_coverage_and_takes_the_tiles_quietly(tmp_path):
    """``oceano console`` (the table, refreshed) against a GCS's router: the bathymetry summary
    makes the survey's data coverage line; the grid's tiles are not counted as foreign payloads."""
    import zenoh

    from gcs.bus import BusConfig

    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    survey = synthetic_survey()
    b = survey.bathymetry()
    log = tmp_path / "console.log"
    with contextlib.ExitStack() as stack:
        gcs = stack.enter_context(
            oceano_process(
                *["gcs", "--link", f"udpin:127.0.0.1:{free_udp_port()}"],
                *["--zenoh-listen", endpoint, "--fleet", "sv"],
                log=tmp_path / "gcs.log",
            )
        )
        router_up(endpoint, [gcs])
        console = stack.enter_context(
            oceano_process(
                *["console", "--connect", endpoint, "--fleet", "sv", "--refresh", "0.5"],
                log=log,
            )
        )
        # The console's first table: the GCS's router is up and the console is on it.
        wait_until(lambda: "oceano fleet 'sv'" in log.read_text(), "the console", [gcs, console])
        session = stack.enter_context(
            zenoh.open(BusConfig.client((endpoint,), fleet="sv").to_zenoh())
        )

        def put() -> bool:
            session.put(survey.key(0, 0, "sv"), json.dumps(survey.tile_payload(0, 0)))
            session.put("oceano/sv/survey/s1/bathymetry", json.dumps(b))
            return "data coverage" in log.read_text()

        wait_until(put, "the data coverage in the console's table", [gcs, console])
        line = next(x for x in log.read_text().splitlines() if "data coverage" in x)
        assert line == (
            f"  data coverage {100 * b['compliant_share']:.1f} % (S-44 1a: {b['compliant']} of "
            f"8192 cells compliant, {len(survey.cells)} with data); least depth "
            f"{b['least_depth_m']:.2f} m at x {b['least_depth_xy_m'][0]:.1f} m, y "
            f"{b['least_depth_xy_m'][1]:.1f} m"
        )
        assert "ignored" not in log.read_text()
