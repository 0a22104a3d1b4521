"""A fleet survey on the web console's map, in a real headless Chromium (Debian's).

``oceano gcs`` (its embedded Zenoh router, no boats) and ``oceano web``; a test-side Zenoh client
puts the payloads a GCS running a survey puts (:mod:`gcs.survey.record`, from a real
:class:`gcs.survey.SurveyBook`), first before a browser connects (so it comes in the server's
snapshot) and then as the survey moves on. The page must draw each line in its state, the
holidays, and the coverage the bus says.
"""

from __future__ import annotations

import contextlib
import json
import re
import shutil

import pytest

from tests.procs import free_tcp_port, free_udp_port, oceano_process, router_up, wait_until
from tests.web.test_feed import _survey_book

pytestmark = pytest.mark.e2e
WAIT_MS = 60_000


def _put(session, book) -> dict:
    from gcs.survey import coverage_payload, lines_payload, plan_payload

    sent = {}
    for kind, make in (
        ("plan", plan_payload),
        ("lines", lines_payload),
        ("coverage", coverage_payload),
    ):
        sent[kind] = make(book)
        session.put(f"oceano/sv/survey/{book.survey_id}/{kind}", json.dumps(sent[kind]))
    return sent


def test_the_map_draws_the_survey_lines_in_their_states_the_holidays_and_the_coverage(
    tmp_path,
) -> None:
    import zenoh

    from gcs.bus import BusConfig

    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    with contextlib.ExitStack() as stack:
        gcs = stack.enter_context(
            oceano_process(
                "gcs",
                "--link",
                f"udpin:127.0.0.1:{free_udp_port()}",
                "--zenoh-listen",
                endpoint,
                "--fleet",
                "sv",
                log=tmp_path / "gcs.log",
            )
        )
        router_up(endpoint, [gcs])
        web = stack.enter_context(
            oceano_process(
                "web",
                "--connect",
                endpoint,
                "--fleet",
                "sv",
                "--listen",
                "127.0.0.1:0",
                "--mission",
                "limfjord",
                log=tmp_path / "web.log",
            )
        )
        url = wait_until(
            lambda: re.search(r"at (http://\S+)", (tmp_path / "web.log").read_text()),
            "oceano web to listen",
            [gcs, web],
        ).group(1)
        session = stack.enter_context(
            zenoh.open(BusConfig.client((endpoint,), fleet="sv").to_zenoh())
        )
        book = _survey_book()
        chromium = shutil.which("chromium") or shutil.which("chromium-browser")
        assert chromium, (
            "Debian's chromium is needed (apt-get install -y chromium; .ci/run installs it)"
        )
        from playwright.sync_api import sync_playwright

        pw = stack.enter_context(sync_playwright())
        browser = pw.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        stack.callback(browser.close)
        # Put until the server holds it (its subscription may still be on its way), then a new page
        # gets it from the snapshot alone.
        probe = browser.new_page()
        probe.goto(url)
        sent = wait_until(
            lambda: _put(session, book) if probe.locator("line.sline").count() == 0 else True,
            "the survey on a page",
            [gcs, web],
        )
        sent = _put(session, book)
        probe.close()
        page = browser.new_page(viewport={"width": 1400, "height": 760})
        errors: list[str] = []
        page.on("pageerror", lambda exc: errors.append(str(exc)))
        page.goto(url)
        page.wait_for_function(
            f"() => document.querySelectorAll('line.sline').length == {len(book.lines)}",
            timeout=WAIT_MS,
        )
        states = dict(
            page.eval_on_selector_all(
                "line.sline", "els => els.map(e => [e.dataset.line, e.dataset.state])"
            )
        )
        code = {"p": "pending", "r": "running", "t": "partial", "d": "done"}
        assert states == {lid: code[c] for lid, c, _, _ in sent["lines"]["lines"]}
        assert list(states.values()).count("done") == 1
        assert page.locator("path.sarea").count() >= 1
        assert page.locator("path.holiday").count() == len(sent["coverage"]["holidays"]) >= 1
        item = page.locator("#surveys li[data-survey='s1']")
        assert float(item.get_attribute("data-coverage")) == sent["coverage"]["coverage_pct"]
        assert f"{sent['coverage']['coverage_pct']:.1f} % covered" in item.inner_text()
        # The survey goes on: the second line sailed too; the page follows the bus.
        a, b = book.lines.xy_m[1]
        for f in [i / 200 for i in range(-10, 211)]:
            book.observe(2, float(a[0] + f * (b[0] - a[0])), float(a[1] + f * (b[1] - a[1])))
        book.update()
        later = _put(session, book)
        assert later["coverage"]["coverage_pct"] > sent["coverage"]["coverage_pct"]
        page.wait_for_function(
            "() => document.querySelectorAll(\"line.sline[data-state='done']\").length == 2",
            timeout=WAIT_MS,
        )
        page.wait_for_function(
            f"() => document.querySelector(\"#surveys li[data-survey='s1']\").dataset.coverage"
            f" == '{later['coverage']['coverage_pct']}'",
            timeout=WAIT_MS,
        )
        page.screenshot(path=str(tmp_path / "web-survey.png"))
        assert errors == []
