"""The web console in a real headless Chromium (Debian's), against a real GCS, SITL boats and Zenoh
ACL.

One fleet for the module: ``oceano gcs`` (embedded router, a users file: ``operator`` may command,
``viewer`` only read), ``oceano sim`` with two boats on a long mission at Aalborg, and two
``oceano web`` servers, one logged in as the operator and one as the reader. A test-side Zenoh
session (the reader's account) records every state the GCS puts, so the page is checked against the
bus. Each page logs in with the URL its server printed (``?token=``), as a user would; one without
it is refused, and so is a page of another site that frames the console.
"""

from __future__ import annotations

import contextlib
import json
import re
import shutil
import threading
from urllib.parse import urlsplit

import pytest

from tests.procs import (
    free_tcp_port,
    free_udp_port,
    leg_mission,
    oceano_process,
    router_up,
    wait_until,
)

pytestmark = pytest.mark.e2e

SPEED = 5.0
WAIT_MS = 60_000  # a loaded CI machine (2 cores) can take long to start a fleet
# Every wait_for_function predicate is a function: Playwright polls a bare expression with eval()
# in the page, which the page's CSP (no 'unsafe-eval') refuses.


class BusRecorder:
    """Every state put on the bus, per vessel: ``{vessel: {t_s: payload}}`` and the latest."""

    def __init__(self, session, fleet: str) -> None:
        import json

        self.lock = threading.Lock()
        self.history: dict[int, dict[float, dict]] = {}
        self.latest: dict[int, dict] = {}

        def on_sample(sample) -> None:
            p = json.loads(sample.payload.to_bytes())
            with self.lock:
                self.history.setdefault(p["vessel"], {})[p["t_s"]] = p
                self.latest[p["vessel"]] = p

        self.sub = session.declare_subscriber(f"oceano/{fleet}/vessel/*/state", on_sample)

    def state(self, vid: int, t_s: float) -> dict | None:
        with self.lock:
            return self.history.get(vid, {}).get(t_s)

    def mode(self, vid: int) -> str | None:
        with self.lock:
            return (self.latest.get(vid) or {}).get("mode")


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    import zenoh

    from gcs.bus import BusConfig

    tmp = tmp_path_factory.mktemp("web")
    (tmp / "users.txt").write_text("operator:op-secret\nviewer:view-secret\n")
    (tmp / "op.pw").write_text("op-secret\n")
    (tmp / "viewer.pw").write_text("view-secret\n")
    for secret in ("users.txt", "op.pw", "viewer.pw"):  # files of passwords must be 0600
        (tmp / secret).chmod(0o600)
    # Legs of 3 km at 2 m/s: no boat finishes (and stops in HOLD) while the tests run, however slow.
    mission = tmp / "long.toml"
    mission.write_text(
        leg_mission((0.0, 0.0), (1500.0, 0.0), (1500.0, 40.0), (0.0, 40.0), name="web test")
    )
    udp, zport = free_udp_port(), free_tcp_port()
    endpoint = f"tcp/127.0.0.1:{zport}"
    with contextlib.ExitStack() as stack:
        gcs = stack.enter_context(
            oceano_process(
                *[
                    "gcs",
                    "--link",
                    f"udpin:127.0.0.1:{udp}",
                    "--zenoh-listen",
                    endpoint,
                    "--fleet",
                    "web",
                    "--zenoh-users",
                    str(tmp / "users.txt"),
                    "--zenoh-operator",
                    "operator",
                    "--time-scale",
                    str(SPEED),
                    "--mission",
                    f"1:{mission}",
                    "--mission",
                    f"2:{mission}",
                    "--states-out",
                    str(tmp / "states.jsonl"),
                    "--tlog",
                    str(tmp / "gcs.tlog"),
                    "-v",
                ],
                log=tmp / "gcs.log",
            )
        )
        sim = stack.enter_context(
            oceano_process(
                *[
                    "sim",
                    "--boats",
                    "2",
                    "--gcs",
                    f"udpout:127.0.0.1:{udp}",
                    "--speed",
                    str(SPEED),
                    "--duration",
                    "900",
                ],
                log=tmp / "sim.log",
            )
        )
        router_up(endpoint, [gcs, sim])
        servers = {}
        for account in ("operator", "viewer"):
            log = tmp / f"web-{account}.log"
            proc = stack.enter_context(
                oceano_process(
                    *[
                        "web",
                        "--connect",
                        endpoint,
                        "--fleet",
                        "web",
                        "--user",
                        account,
                        "--password-file",
                        str(tmp / ("op.pw" if account == "operator" else "viewer.pw")),
                        "--listen",
                        "127.0.0.1:0",
                        "--mission",
                        "limfjord",
                        "--command-timeout",
                        "3",
                    ],
                    log=log,
                )
            )
            servers[account] = (proc, log)
        urls = {}
        for account, (proc, log) in servers.items():
            found = wait_until(
                lambda log=log: re.search(r"at (http://\S+)", log.read_text()),
                f"oceano web ({account}) to listen",
                [gcs, sim, proc],
            )
            urls[account] = found.group(1)
        cfg = BusConfig.client((endpoint,), fleet="web", credentials=("viewer", "view-secret"))
        session = stack.enter_context(zenoh.open(cfg.to_zenoh()))
        bus = BusRecorder(session, "web")
        wait_until(lambda: len(bus.latest) == 2, "both boats' states on the bus", [gcs, sim])
        chromium = shutil.which("chromium") or shutil.which("chromium-browser")
        assert chromium, (
            "Debian's chromium is needed (apt-get install -y chromium; .ci/run installs it)"
        )
        from playwright.sync_api import sync_playwright

        pw = stack.enter_context(sync_playwright())
        browser = pw.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        stack.callback(browser.close)
        yield {
            "urls": urls,
            "bus": bus,
            "browser": browser,
            "procs": [gcs, sim] + [p for p, _ in servers.values()],
            "tmp": tmp,
        }


def _page(fleet, account: str):
    page = fleet["browser"].new_page(viewport={"width": 1400, "height": 760})
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    # The page's own script and style run under its CSP: a violation (an inline style) is an error.
    page.on(
        "console", lambda m: errors.append(m.text) if "Content Security Policy" in m.text else None
    )
    # Nothing may come from anywhere but this server (no CDN, no tiles): anything else is an error.
    base = urlsplit(fleet["urls"][account]).netloc + "/"
    page.on(
        "request",
        lambda r: None if r.url.split("//", 1)[1].startswith(base) else errors.append(r.url),
    )
    page.goto(fleet["urls"][account])  # the printed URL, with its token: the login
    page.wait_for_function(
        "() => document.querySelectorAll('g.vessel').length == 2", timeout=WAIT_MS
    )
    return page, errors


def _vessels(page) -> dict[int, tuple[float, float, float]]:
    rows = page.eval_on_selector_all(
        "g.vessel", "els => els.map(e => [e.dataset.vessel, e.dataset.x, e.dataset.y, e.dataset.t])"
    )
    return {int(v): (float(x), float(y), float(t)) for v, x, y, t in rows}


def test_the_page_shows_every_vessel_where_the_bus_has_it_and_they_move(fleet, capsys) -> None:
    page, errors = _page(fleet, "operator")
    bus = fleet["bus"]
    first = _vessels(page)
    assert set(first) == {1, 2}
    for vid, (x, y, t) in first.items():
        on_bus = bus.state(vid, t)
        assert on_bus is not None, (
            f"vessel {vid}: the page shows t_s={t}, which the bus never carried"
        )
        assert (x, y) == (on_bus["x_m"], on_bus["y_m"])
    # The page follows the bus: it shows what the bus had when asked, or a later state,
    # and moves on.
    with bus.lock:
        t_bus = {str(vid): bus.latest[vid]["t_s"] for vid in (1, 2)}
    page.wait_for_function(
        "([bus, first]) => [...document.querySelectorAll('g.vessel')].every(e =>"
        " Number(e.dataset.t) >= bus[e.dataset.vessel]"
        " && Number(e.dataset.t) > first[e.dataset.vessel])",
        arg=[t_bus, {str(vid): t for vid, (_, _, t) in first.items()}],
        timeout=WAIT_MS,
    )
    later = _vessels(page)
    for vid in (1, 2):
        assert later[vid][2] > first[vid][2]
        assert (later[vid][0], later[vid][1]) != (first[vid][0], first[vid][1])  # they moved
        on_bus = bus.state(vid, later[vid][2])
        assert on_bus is not None and (later[vid][0], later[vid][1]) == (
            on_bus["x_m"],
            on_bus["y_m"],
        )
    # The base map, each planned path, and the held window are drawn.
    assert page.locator("path.water").count() >= 1 and page.locator("path.fence").count() >= 1
    assert page.locator("polyline.path").count() == 2
    assert page.locator("polyline.held").count() >= 1
    shot = fleet["tmp"] / "web-console.png"
    page.screenshot(path=str(shot))
    with capsys.disabled():
        print(f"\nweb console screenshot: {shot}")
    assert shot.stat().st_size > 10_000
    assert errors == []
    page.close()


def test_the_token_url_logs_the_browser_in_and_leaves_the_address_bar(fleet) -> None:
    page, errors = _page(fleet, "operator")
    url = fleet["urls"]["operator"]
    parts = urlsplit(url)
    assert "token=" in url and page.url == f"http://{parts.netloc}/"  # redirected to the clean URL
    cookies = page.context.cookies()
    assert [c["name"] for c in cookies] == [f"oceano_session_{parts.port}"]
    assert cookies[0]["httpOnly"] and cookies[0]["sameSite"] == "Strict"
    assert parts.query.split("=", 1)[1] not in cookies[0]["value"]
    assert page.evaluate("document.cookie") == ""  # no script of the page can read the session
    assert page.inner_text("#who") == "logged in: token"
    assert errors == []
    page.close()


def test_logging_out_in_one_tab_sends_every_tab_of_that_login_to_the_form(fleet) -> None:
    base = "http://" + urlsplit(fleet["urls"]["operator"]).netloc
    context = fleet["browser"].new_context()
    try:
        tab = context.new_page()
        tab.goto(fleet["urls"]["operator"])
        other = context.new_page()  # the same browser, so the same cookie
        other.goto(base + "/")
        for page in (tab, other):
            page.wait_for_function(
                "() => document.querySelector('#conn').textContent == 'connected'", timeout=WAIT_MS
            )
        tab.click("#logout button")
        tab.wait_for_url(base + "/login", timeout=WAIT_MS)
        # The server closed the other tab's socket; refused on reconnecting, its page asks for a
        # login.
        other.wait_for_url(base + "/login", timeout=WAIT_MS)
        assert other.locator("form#login").count() == 1 and context.cookies() == []
    finally:
        context.close()


def test_a_browser_without_the_token_gets_the_login_form_and_no_socket(fleet) -> None:
    page = fleet["browser"].new_page()
    sockets: list[str] = []
    page.on("websocket", lambda ws: sockets.append(ws.url))
    base = "http://" + urlsplit(fleet["urls"]["operator"]).netloc
    page.goto(base + "/")
    assert page.locator("form#login").count() == 1 and page.locator("#map").count() == 0
    # A script on this origin that opens the socket itself is refused at the handshake.
    opened = page.evaluate(
        """url => new Promise(done => { const ws = new WebSocket(url);
        ws.onopen = () => done(true); ws.onclose = () => done(false); })""",
        base.replace("http", "ws") + "/ws",
    )
    assert opened is False
    page.goto(base + "/?token=" + "w" * 43)
    assert "That token is not this server's." in page.inner_text("form#login")
    # The form with the right token logs in (the form's Origin is this page's).
    page.fill("input[name=token]", urlsplit(fleet["urls"]["operator"]).query.split("=", 1)[1])
    page.click("form#login button[type=submit]")
    page.wait_for_function(
        "() => document.querySelectorAll('g.vessel').length == 2", timeout=WAIT_MS
    )
    assert (
        sockets[:2] == [base.replace("http", "ws") + "/ws"] * 2
    )  # the script's (refused), then the page's
    page.close()


def test_a_page_of_another_site_cannot_frame_the_console(fleet) -> None:
    page = fleet["browser"].new_page()
    page.goto(fleet["urls"]["operator"])  # logged in: the frame would be the live console
    page.goto("about:blank")  # another page, not of this server's origin
    src = f"http://{urlsplit(fleet['urls']['operator']).netloc}/"
    page.set_content(f'<iframe id="f" src="{src}"></iframe>')
    # Chromium refuses to render it (frame-ancestors 'none', X-Frame-Options DENY): an error page
    # instead.
    wait_until(
        lambda: any(f.url.startswith("chrome-error://") for f in page.frames),
        "the frame refused",
        fleet["procs"],
        timeout_s=60,
    )
    assert not any(f.url.startswith(src) for f in page.frames)
    assert page.frame_locator("#f").locator("#map, form").count() == 0
    page.close()


def test_the_table_updates(fleet) -> None:
    page, _ = _page(fleet, "operator")
    row = page.locator("tr[data-vessel='1']")
    t0, progress0 = float(row.get_attribute("data-t")), row.locator(".c-progress").inner_text()
    assert re.fullmatch(r"\d+/\d+ +\d+%", progress0), progress0
    assert float(row.locator(".c-speed").inner_text()) > 0
    assert row.locator(".c-mode").inner_text().startswith("AUTO")
    page.wait_for_function(
        "([t, p]) => { const r = document.querySelector(\"tr[data-vessel='1']\");"
        " return Number(r.dataset.t) > t && r.querySelector('.c-progress').textContent != p; }",
        arg=[t0, progress0],
        timeout=WAIT_MS,
    )
    assert float(row.get_attribute("data-t")) > t0
    # The GCS that owns the vessel's network, from its claim on the bus (as its log names it).
    name = re.search(
        r"GCS '([^']+)' owning network 0", (fleet["tmp"] / "gcs.log").read_text()
    ).group(1)
    page.wait_for_function(
        "n => document.querySelector(\"tr[data-vessel='1'] .c-gcs\").textContent == n",
        arg=name,
        timeout=WAIT_MS,
    )
    page.close()


def test_a_late_browser_gets_the_whole_fleet_at_once(fleet) -> None:
    # Paths are put once per plan: a page opened now can only draw them from the server's snapshot.
    page, _ = _page(fleet, "viewer")
    page.wait_for_function(
        "() => document.querySelectorAll('polyline.path').length == 2", timeout=5_000
    )
    assert page.locator("tr[data-vessel]").count() == 2
    # ... and where the vessels have been: each one's track, from the server's memory.
    tracks = page.evaluate("[...window.oceano.state.vessels.values()].map(v => v.track.length)")
    assert len(tracks) == 2 and min(tracks) > 10, tracks
    page.close()


def test_a_reader_account_cannot_command(fleet) -> None:
    page, _ = _page(fleet, "viewer")
    buttons = page.locator("button[data-verb]")
    assert buttons.count() == 8
    assert all(buttons.nth(i).is_disabled() for i in range(buttons.count()))
    assert page.inner_text("#access") == "commands: read-only"
    # Past the greyed buttons, straight down the socket: Zenoh's ACL drops the query.
    cid = page.evaluate("window.oceano.send({verb: 'hold', vessel: 2})")
    page.wait_for_selector(f"#replies li[data-id='{cid}'][data-ok='false']", timeout=WAIT_MS)
    assert "CommandTimeout" in page.inner_text(f"#replies li[data-id='{cid}']")
    page.wait_for_function(
        "() => document.querySelector('#alerts').textContent"
        ".includes('command hold to vessel 2 refused')",
        timeout=WAIT_MS,
    )
    assert not page.is_checked("#sound")  # alerts are silent unless asked
    assert fleet["bus"].mode(2) == "AUTO"
    page.close()


def test_an_operators_hold_reaches_the_boat(fleet) -> None:
    page, _ = _page(fleet, "operator")
    assert page.inner_text("#access") == "commands: operator"
    units = page.inner_text("header .units")
    assert "metres" in units and "compass" in units and "UTC" in units
    hold = page.locator("button[data-verb='hold'][data-vessel='1']")
    assert hold.is_enabled()
    hold.click()
    page.wait_for_selector("#replies li[data-ok='true']", timeout=WAIT_MS)
    bus = fleet["bus"]
    wait_until(lambda: bus.mode(1) == "HOLD", "vessel 1 in HOLD on the bus", fleet["procs"])
    page.wait_for_function(
        "() => document.querySelector(\"tr[data-vessel='1'] .c-mode\")"
        ".textContent.startsWith('HOLD')",
        timeout=WAIT_MS,
    )
    assert bus.mode(2) == "AUTO"
    page.close()


def test_a_route_drawn_on_the_map_is_assigned_to_the_boat(fleet) -> None:
    page, _ = _page(fleet, "operator")
    bus = fleet["bus"]
    with bus.lock:
        here = bus.latest[2]
    path_before = here["mission"]["path_id"]
    page.click("button[data-verb='assign'][data-vessel='2']")
    box = page.locator("#map").bounding_box()
    for dx, dy in ((20.0, 0.0), (40.0, 20.0), (20.0, 40.0)):  # metres from the boat, east and north
        sx, sy = page.evaluate(
            "([x, y]) => window.oceano.toScreen(x, y)", [here["x_m"] + dx, here["y_m"] + dy]
        )
        page.mouse.click(box["x"] + sx, box["y"] + sy)
    assert page.inner_text("#drawn") == "3"
    page.click("#drawsend")
    page.wait_for_selector("#replies li[data-ok='true']", timeout=WAIT_MS)
    wait_until(
        lambda: (bus.latest[2].get("mission") or {}).get("path_id", path_before) != path_before,
        "vessel 2 on its new path on the bus",
        fleet["procs"],
    )
    page.close()


def test_a_recorded_run_replays_in_the_browser(fleet) -> None:
    states = fleet["tmp"] / "states.jsonl"
    recorded = states.read_text().splitlines()
    replay = fleet["tmp"] / "replay.jsonl"
    replay.write_text("\n".join(recorded) + "\n")  # what the GCS wrote so far, frozen
    log = fleet["tmp"] / "web-replay.log"
    with oceano_process(
        *[
            "web",
            "--replay",
            str(replay),
            "--replay-speed",
            "200",
            "--fleet",
            "web",
            "--listen",
            "127.0.0.1:0",
            "--mission",
            "limfjord",
            "--anonymous-read",
        ],
        log=log,
    ) as proc:
        url = wait_until(
            lambda: re.search(r"at (http://\S+)", log.read_text()), "oceano web --replay", [proc]
        ).group(1)
        page = fleet["browser"].new_page(viewport={"width": 1200, "height": 700})
        page.goto(f"http://{urlsplit(url).netloc}/")  # no token: --anonymous-read lets it watch
        last_t = max(
            json.loads(line).get("t_s", 0) for line in recorded if '"oceano.state/1"' in line
        )
        # Played to its end: the last recorded time is on the page, with both vessels and their
        # paths.
        page.wait_for_function(
            "t => [...document.querySelectorAll('g.vessel')].some(e => Number(e.dataset.t) >= t)",
            arg=last_t,
            timeout=WAIT_MS,
        )
        assert page.locator("g.vessel").count() == 2 and page.locator("polyline.path").count() == 2
        assert (
            page.inner_text("#mode") == "replay"
            and page.inner_text("#access") == "replay: no commands"
        )
        assert page.inner_text("#who") == "not logged in (watching)"
        assert page.locator("button[data-verb]:enabled").count() == 0
        page.close()
    # The tlog of the same run replays too: the fusion again, both vessels.
    from gcs.operator.web.replay import read_tlog_states

    again = read_tlog_states(fleet["tmp"] / "gcs.tlog", "web")
    assert {e.key for _, e in again} == {"oceano/web/vessel/1/state", "oceano/web/vessel/2/state"}


def test_when_the_gcs_stops_the_page_says_so_and_turns_commands_off(fleet) -> None:
    # Last of the module: it stops the fleet's GCS.
    page, _ = _page(fleet, "operator")
    assert page.locator("button[data-verb='hold'][data-vessel='2']").is_enabled()
    gcs = fleet["procs"][0]
    gcs.terminate()
    gcs.wait(timeout=30)
    page.wait_for_function(
        "() => document.querySelector('#alerts').textContent"
        '.includes("command queryable is gone")',
        timeout=WAIT_MS,
    )
    assert page.inner_text("#access") == "commands: read-only"
    assert page.locator("button[data-verb]:enabled").count() == 0
    page.close()
