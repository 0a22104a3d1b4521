"""What a person running ``oceano gcs`` and ``oceano command`` sees: a real GCS on free loopback
ports, a test boat sending oceano samples from a socket, and the lines on the GCS's stderr (up,
found, lost, the fleet summary; none with ``-q``) and the status table of ``oceano command``."""

from __future__ import annotations

import contextlib
import json
import queue
import re
import signal
import socket
import subprocess
import threading
import time
from collections.abc import Iterator

import pytest
import zenoh

from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder
from gcs.bus import BusConfig, BusError, send_command
from tests.procs import PY, REPO, free_tcp_port, free_udp_port, wait_until

pytestmark = pytest.mark.e2e
WAIT_S = 30.0
STAMP = re.compile(r"^\d\d:\d\d:\d\d ")


class Gcs:
    """``oceano gcs`` on free ports, its stderr lines read on a thread so a test waits with a
    deadline."""

    def __init__(self, *flags: str) -> None:
        self.port, zport = free_udp_port(), free_tcp_port()
        self.link = f"udpin:127.0.0.1:{self.port}"
        self.endpoint = f"tcp/127.0.0.1:{zport}"
        self.proc = subprocess.Popen(
            PY
            + [
                "gcs",
                "--link",
                self.link,
                "--zenoh-listen",
                self.endpoint,
                "--lost-after",
                "1",
                "--time-scale",
                "10",
                *flags,
            ],
            cwd=REPO,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.lines: list[str] = []
        self._new: queue.Queue = queue.Queue()
        self._reader = threading.Thread(target=self._pump, daemon=True)
        self._reader.start()

    def _pump(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self._new.put(line.rstrip("\n"))
        self._new.put(None)

    def wait_for(self, pattern: str, timeout_s: float = WAIT_S) -> str:
        """The first stderr line matching ``pattern`` (a regex); fails the test at the deadline."""
        deadline = time.monotonic() + timeout_s
        for line in self.lines:
            if re.search(pattern, line):
                return line
        while time.monotonic() < deadline:
            try:
                line = self._new.get(timeout=0.05)
            except queue.Empty:
                continue
            if line is None:
                break
            self.lines.append(line)
            if re.search(pattern, line):
                return line
        raise AssertionError(f"no line matching {pattern!r} on the GCS's stderr: {self.lines}")

    def command(self, *args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            PY + ["command", *args, "--connect", self.endpoint, "--timeout", "10"],
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=60,
        )

    def stop(self) -> list[str]:
        """SIGINT, then every line it wrote."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(timeout=10)
        self._reader.join(timeout=10)
        while not self._new.empty():
            line = self._new.get()
            if line is not None:
                self.lines.append(line)
        return self.lines


@contextlib.contextmanager
def gcs_process(*flags: str) -> Iterator[Gcs]:
    gcs = Gcs(*flags)
    try:
        yield gcs
    finally:
        gcs.stop()


@contextlib.contextmanager
def boat(port: int) -> Iterator[None]:
    """Vessel 1 sending a batch of 5 samples, in time order, every 50 ms until the block ends."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    enc = Encoder(1, 1)
    batches = dm.split_batches(realistic_samples(2000), 5)
    stop = threading.Event()

    def send() -> None:
        for b in batches:
            sock.sendto(enc.encode(b), ("127.0.0.1", port))
            if stop.wait(0.05):
                return

    sender = threading.Thread(target=send)
    sender.start()
    try:
        yield
    finally:
        stop.set()
        sender.join()
        sock.close()


def test_gcs_says_it_is_up_a_vessel_found_and_lost_and_the_fleet_summary_and_status_is_a_table():
    with gcs_process() as gcs:
        up = gcs.wait_for(r"GCS up")
        assert (
            gcs.link in up
            and gcs.endpoint in up
            and "fleet default" in up
            and "no MAVLink out" in up
        )
        with boat(gcs.port):
            gcs.wait_for(r"vessel 1 found$")
            table = gcs.command("status")
            answer = gcs.command("status", "--json")
            hold = gcs.command("hold", "--vessel", "1")
            unknown = gcs.command("hold", "--vessel", "7")
        # silent from here
        lost = gcs.wait_for(r"vessel 1 lost: silent for")
        summary = gcs.wait_for(
            r"fleet: 0 vessels heard, 1 lost; [\d.]+ samples/s, 0 frames refused"
        )
        lines = gcs.stop()

    assert table.returncode == 0, table.stderr
    header, row = table.stdout.splitlines()[:2]
    assert header.split() == [
        "vessel",
        "kind",
        "mode",
        "armed",
        "lost",
        "samples",
        "last",
        "seen",
        "mission",
    ]
    assert row.split()[:5] == ["1", "oceano", "-", "no", "no"] and int(row.split()[5]) >= 5
    assert "network 0: plan " in table.stdout and "refused: none" in table.stdout
    assert "faults: none" in table.stdout and re.search(
        r"counters: frames \d+, samples \d+", table.stdout
    )
    assert answer.returncode == 0 and json.loads(answer.stdout)["ok"] is True
    assert json.loads(answer.stdout)["result"]["vessels"][0]["vessel"] == 1
    assert (
        hold.returncode == 0
        and hold.stdout.strip() == "vessel 1: hold queued for the uplink (mode HOLD)"
    ), hold.stdout
    assert unknown.returncode == 1 and unknown.stdout == ""
    assert unknown.stderr.startswith(
        "oceano command: hold refused (CommandError): vessel 7 is not known"
    )
    # every line is the person's: a short time first, in order, no tracebacks, each news said once
    assert all(STAMP.match(line) for line in lines), lines
    assert lines.index(up) < lines.index(
        next(x for x in lines if x.endswith("vessel 1 found"))
    ) < lines.index(lost) and lines.index(lost) <= lines.index(summary)
    assert sum(x.endswith("vessel 1 found") for x in lines) == 1
    assert sum("vessel 1 lost" in x for x in lines) == 1
    assert not any("Traceback" in x or "WARNING" in x or "ERROR" in x for x in lines), lines


def test_quiet_gcs_says_nothing_of_what_happens() -> None:
    with (
        gcs_process("-q") as gcs,
        zenoh.open(BusConfig.client([gcs.endpoint], connect_timeout_s=30.0).to_zenoh()) as session,
    ):

        def vessels(**request) -> list:
            try:
                reply = send_command(session, "default", {"verb": "status", **request}, 1.0)
                return reply["result"]["vessels"] if reply["ok"] else []  # not serving yet either
            except BusError:  # not serving commands yet
                return []

        with boat(gcs.port):
            wait_until(vessels, "the GCS knows the boat", [gcs.proc], timeout_s=WAIT_S)
        assert [v["vessel"] for v in vessels()] == [1]

        def lost_long() -> (
            dict | None
        ):  # lost, and more than a summary period (30 GCS s = 3 s) after the start
            v = (vessels(vessel=1) or [{}])[0]
            return v if v.get("lost") and v["last_seen_s"] > 35 else None

        wait_until(lost_long, "vessel 1 lost more than 35 GCS s", [gcs.proc], timeout_s=WAIT_S)
        assert gcs.stop() == []


def test_gcs_says_when_a_vessel_finishes_its_mission(tmp_path) -> None:
    """A real SITL boat flies a 40 m mission; the GCS says once that it finished."""
    from tests.procs import leg_mission, sim_process

    mission = tmp_path / "m.toml"
    mission.write_text(leg_mission((0.0, 0.0), (40.0, 0.0)))
    with (
        gcs_process("--mission", f"1:{mission}") as gcs,
        sim_process("--boats", "1", "--gcs", gcs.link.replace("udpin", "udpout"), "--speed", "10"),
    ):
        gcs.wait_for(r"vessel 1 found")
        line = gcs.wait_for(r"vessel 1 finished its mission", timeout_s=120.0)
    assert STAMP.match(line) and "path 1" in line
    assert sum("finished its mission" in s for s in gcs.lines) == 1
