"""``oceano demo`` starts the web console with the fleet and prints its address with the login
token."""

from __future__ import annotations

import json
import re
import signal
import threading
import time
import urllib.request
from pathlib import Path

import pytest

from tests.procs import free_tcp_port, oceano_process

pytestmark = pytest.mark.e2e


def test_the_demo_prints_the_web_consoles_address_and_it_shows_the_boat(tmp_path: Path) -> None:
    web_port = free_tcp_port()
    with oceano_process(
        "demo",
        "--boats",
        "1",
        "--speed",
        "10",
        "--duration",
        "300",
        "--consoles",
        "0",
        "--no-table",
        "--out",
        str(tmp_path / "out"),
        "--zenoh-port",
        str(free_tcp_port()),
        "--web-port",
        str(web_port),
    ) as proc:
        lines: list[str] = []
        reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
        reader.start()
        url, token, vessels, end = None, None, 0, time.monotonic() + 90
        while time.monotonic() < end and proc.poll() is None and not vessels:
            found = [
                m
                for line in list(lines)
                if (m := re.search(r"web console: (http://\S+/)\?token=(\S+)", line))
            ]
            if found:
                url, token = found[0].groups()
                try:
                    with urllib.request.urlopen(url + "stats?token=" + token, timeout=5) as r:
                        vessels = json.load(r)["vessels"]
                except OSError:
                    pass  # printed when started: it listens a moment later
            time.sleep(0.2)  # polling the demo's output and the server, not waiting for time
        assert url == f"http://127.0.0.1:{web_port}/", lines
        assert vessels == 1, lines
        assert token == (tmp_path / "out" / "web.token").read_text().strip()
        assert (tmp_path / "out" / "web.token").stat().st_mode & 0o077 == 0
        with urllib.request.urlopen(url, timeout=5) as r:  # no login: the form, not the console
            assert b'<form id="login"' in r.read()
        # With the printed token (sent as a script sends it): the console.
        request = urllib.request.Request(url, headers={"Authorization": f"Bearer {token}"})
        with urllib.request.urlopen(request, timeout=5) as r:
            assert b'<svg id="map"' in r.read()
        proc.send_signal(signal.SIGINT)  # the demo stops its fleet (the web server with it)
        proc.wait(timeout=60)
        reader.join(timeout=5)
    assert any("interrupted" in line for line in lines), lines
    with pytest.raises(OSError):
        urllib.request.urlopen(url, timeout=2)
