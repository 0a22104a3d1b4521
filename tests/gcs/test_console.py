"""FleetView (sans-IO) and the ``oceano console`` / ``oceano command`` processes.

The process tests run ``python -m gcs.cli`` against a FleetBus in this process, on a free
loopback port, and read the console's ``--json`` lines as they come.
"""

from __future__ import annotations

import itertools
import json
import math
import queue
import subprocess
import sys
import threading
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.bus import BusConfig, FleetBus
from gcs.operator.console import FleetView, compass_deg, fleets_on_bus
from tests.gcs.test_bus import free_endpoint
from tests.procs import wait_until

WAIT_S = 15.0


def _state(sysid: int, **extra) -> dict:
    state = {
        "schema": "oceano.state/1",
        "sysid": sysid,
        "kind": "oceano",
        "x_m": 123.4,
        "y_m": -56.7,
        "lat_deg": 57.048123,
        "lon_deg": 9.919876,
        "speed_mps": 1.95,
        "heading_rad": 0.0,
        "sigma_pos_m": 0.52,
    }
    state.update(extra)
    return state


def _row(table: str, sysid: int) -> str:
    rows = [line for line in table.splitlines() if line.split() and line.split()[0] == str(sysid)]
    assert len(rows) == 1, table
    return rows[0]


# ------------------------------------------------------------------ FleetView


def test_render_shows_the_numbers_of_each_vessel():
    view = FleetView("f")
    mission = {"path_id": 4, "current_index": 3, "total": 12, "progress": 0.25}
    view.apply("oceano/f/vessel/2/state", _state(2, mission=mission), 100.0)
    view.apply("oceano/f/vessel/2/link", {"schema": "oceano.link/1", "loss": 0.031}, 100.5)
    view.liveliness("oceano/f/vessel/2/alive", True)
    table = view.render(102.0)
    cells = _row(table, 2).split()
    assert cells == [
        "2",
        "oceano",
        "123.4",
        "-56.7",
        "57.048123",
        "9.919876",
        "1.95",
        "90.0",
        "0.52",
        "3.1",
        "3/12",
        "25%",
        "1.5",
        "-",
        "alive",
    ]  # "-": no GCS claims
    assert "compass" in table.splitlines()[0]  # says which heading convention


def test_heading_is_shown_as_compass_degrees():
    assert compass_deg(0.0) == pytest.approx(90.0)  # ENU east
    assert compass_deg(math.pi / 2) == pytest.approx(0.0)  # north
    assert compass_deg(-math.pi / 2) == pytest.approx(180.0)  # south
    assert compass_deg(math.pi) == pytest.approx(270.0)  # west


@settings(max_examples=60, deadline=None)
@given(st.floats(-4 * math.pi, 4 * math.pi, allow_nan=False))
def test_compass_heading_is_in_range_and_inverts(theta):
    deg = compass_deg(theta)
    assert 0.0 <= deg < 360.0
    back = math.radians(90.0 - deg)
    assert math.isclose(math.cos(back), math.cos(theta), abs_tol=1e-3)
    assert math.isclose(math.sin(back), math.sin(theta), abs_tol=1e-3)


def test_lost_and_stale_vessels_are_marked():
    view = FleetView("f", stale_after_s=5.0)
    for sysid in (1, 2, 3, 4):
        view.apply(f"oceano/f/vessel/{sysid}/state", _state(sysid), 10.0)
    view.liveliness("oceano/f/vessel/1/alive", True)
    view.liveliness("oceano/f/vessel/2/alive", True)
    view.liveliness("oceano/f/vessel/2/alive", False)
    view.liveliness("oceano/f/vessel/3/alive", True)
    view.apply("oceano/f/vessel/1/state", _state(1), 20.0)
    view.apply("oceano/f/vessel/4/state", _state(4), 20.0)
    table = view.render(21.0)
    assert _row(table, 1).endswith("alive")
    assert _row(table, 2).endswith("lost")
    assert _row(table, 3).endswith("stale")  # token held, nothing heard for 11 s
    assert _row(table, 4).endswith("-")  # presence not known yet
    view.presence_synced()
    assert _row(view.render(21.0), 4).endswith("lost")  # no token once all are known


def test_unknown_schema_and_foreign_keys_are_counted_not_applied():
    view = FleetView("f")
    assert not view.apply("oceano/f/vessel/1/state", _state(1, schema="oceano.state/2"), 1.0)
    assert not view.apply("oceano/f/vessel/1/state", {"x_m": 1.0}, 1.0)  # no schema
    assert not view.apply("oceano/f/vessel/1/path", _state(1), 1.0)  # state schema on path
    assert not view.apply("oceano/other/vessel/1/state", _state(1), 1.0)
    assert not view.apply("oceano/f/vessel/1/battery", _state(1), 1.0)
    assert not view.apply("oceano/f/vessel/1/state", [1, 2], 1.0)
    assert sum(n for reason, n in view.ignored.items() if reason.startswith("schema:")) == 3
    assert view.ignored["foreign_key"] == 2 and view.ignored["not_object"] == 1
    assert view.vessels == {} and view.applied == 0
    assert "schema:oceano.state/2 1" in view.render(2.0)


def test_older_stamp_does_not_overwrite_a_newer_payload():
    view = FleetView("f")
    assert view.apply("oceano/f/vessel/1/state", _state(1, x_m=2.0), 1.0, stamp=200)
    assert not view.apply("oceano/f/vessel/1/state", _state(1, x_m=1.0), 1.1, stamp=100)
    assert view.vessels[1].state["x_m"] == 2.0
    assert view.ignored["stale"] == 1


def test_mission_progress_from_flat_fields_or_the_path():
    view = FleetView("f")
    view.apply(
        "oceano/f/vessel/5/path",
        {"schema": "oceano.path/1", "active_index": 1, "points": [[0, 0], [1, 0], [1, 1], [0, 1]]},
        1.0,
    )
    row = _row(view.render(1.0), 5)
    assert "1/4  25%" in row
    assert row.split()[1:10] == ["-"] * 9  # no state yet: every state cell is blank
    view.apply("oceano/f/vessel/5/state", _state(5, mission_index=6, mission_total=8), 2.0)
    assert "6/8  75%" in _row(view.render(2.0), 5)
    view.apply("oceano/f/vessel/6/state", _state(6, progress=0.5), 2.0)
    assert _row(view.render(2.0), 6).split()[10] == "50%"


# ------------------------------------------------------------------ processes


def test_an_empty_fleet_says_which_fleets_are_on_the_bus():
    keys = [
        "oceano/limfjord/vessel/1/alive",
        "oceano/limfjord/vessel/2/alive",
        "oceano/limfjord/vessel/2/state",
        "oceano/kattegat/vessel/2017/alive",
        "oceano/default/vessel/x/alive",
        "elsewhere/a/b",
    ]
    assert fleets_on_bus(keys) == {"kattegat": 1, "limfjord": 2}
    view = FleetView("default")
    assert view.hint() is None  # not asked yet
    hint = view.saw_fleets(keys)
    assert hint == (
        "no vessel of fleet 'default'; fleets on the bus: kattegat (1 vessel), limfjord (2 vessels)"
    )
    assert view.render(0.0).splitlines()[-1] == hint
    assert (
        FleetView("x").saw_fleets([])
        == "no vessel of fleet 'x', and no other fleet visible on the bus"
    )
    view.apply("oceano/default/vessel/4/state", _state(4), 1.0)
    assert view.hint() is None and hint not in view.render(1.0)


def _oceano(*args: str) -> list[str]:
    return [sys.executable, "-m", "gcs.cli", *args]


class LineReader:
    """Reads a process's stdout lines on a thread, so the test can wait with a deadline."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self.lines: queue.Queue = queue.Queue()
        self.eof = False
        self._thread = threading.Thread(target=self._pump, args=(proc,), daemon=True)
        self._thread.start()

    def _pump(self, proc: subprocess.Popen) -> None:
        for line in proc.stdout:
            self.lines.put(line)
        self.lines.put(None)

    def until(self, predicate, records: list, timeout_s: float = WAIT_S) -> bool:
        """Append parsed JSON lines to ``records`` until ``predicate(records)`` or EOF."""
        deadline = time.monotonic() + timeout_s
        while not predicate(records):
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            try:
                line = self.lines.get(timeout=left)
            except queue.Empty:
                return False
            if line is None:
                self.eof = True
                return predicate(records)
            records.append(json.loads(line))
        return True

    def to_eof(self, records: list, timeout_s: float = WAIT_S) -> bool:
        """Read every remaining line; True if the process closed its stdout in time."""
        self.until(lambda r: False, records, timeout_s)
        return self.eof


@pytest.fixture
def proc_cleanup():
    procs: list[subprocess.Popen] = []
    yield procs
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
        proc.wait(WAIT_S)
        for stream in (proc.stdout, proc.stderr):
            if stream is not None:
                stream.close()


def _states(records: list, via: str | None = None) -> list[dict]:
    return [
        r["payload"]
        for r in records
        if r["key"].endswith("/state") and (via is None or r["via"] == via)
    ]


def test_console_json_gets_the_fleet_then_every_put(proc_cleanup):
    endpoint = free_endpoint()
    with FleetBus(BusConfig(fleet="t", listen=(endpoint,))) as bus:
        for sysid in (1, 2, 3):
            bus.declare_alive(sysid)
            bus.put_state(sysid, _state(sysid, n=-1))
        proc = subprocess.Popen(
            _oceano("console", "--connect", endpoint, "--fleet", "t", "--json"),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        proc_cleanup.append(proc)
        reader = LineReader(proc)
        records: list = []
        # The initial query: every vessel's latest state at once (the console subscribed
        # before it queried, so from here on it sees every put). A console whose querier
        # learnt of the source only after its first query asks again (SourceMatching), so a
        # vessel may come twice; each is its latest state.
        assert reader.until(lambda r: {p["sysid"] for p in _states(r, "get")} == {1, 2, 3}, records)
        assert all(p["n"] == -1 for p in _states(records, "get"))
        rounds = 20
        for n in range(rounds):
            for sysid in (1, 2, 3):
                bus.put_state(sysid, _state(sysid, n=n))
        assert reader.until(lambda r: len(_states(r, "sub")) == 3 * rounds, records)
        bus.undeclare_alive(2)
        assert reader.until(
            lambda r: any(x.get("alive") is False and "/2/alive" in x["key"] for x in r), records
        )
        # Stopped once everything came, not by a --duration that a loaded machine may outrun
        # (test_console_json_of_an_absent_fleet... holds --duration): SIGTERM still flushes it.
        proc.terminate()
        assert reader.to_eof(records)
        assert proc.wait(WAIT_S) == 0
    subs = _states(records, "sub")
    for sysid in (1, 2, 3):
        assert [p["n"] for p in subs if p["sysid"] == sysid] == list(range(rounds))
    presence = [(r["key"].split("/")[3], r["alive"]) for r in records if r["via"] == "liveliness"]
    assert sorted(presence[:3]) == [("1", True), ("2", True), ("3", True)]
    assert presence[3:] == [("2", False)]  # changes only: the history and the query agree
    assert all(isinstance(r["recv_wall_s"], float) for r in records)


def test_console_reconnects_when_the_router_comes_back(proc_cleanup):
    endpoint = free_endpoint()
    records: list = []
    bus = FleetBus(BusConfig(fleet="t", listen=(endpoint,))).open()
    try:
        bus.declare_alive(7)
        bus.put_state(7, _state(7, n=0))
        proc = subprocess.Popen(
            _oceano("console", "--connect", endpoint, "--fleet", "t", "--json"),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        proc_cleanup.append(proc)
        reader = LineReader(proc)
        assert reader.until(lambda r: len(_states(r, "get")) == 1, records)
    finally:
        bus.close()
    assert reader.until(lambda r: any(x.get("alive") is False for x in r), records)
    with FleetBus(BusConfig(fleet="t", listen=(endpoint,))) as again:
        # Put while the console is still away: it learns the path by re-querying.
        again.put(7, "path", {"points": [[0, 0], [9, 9]], "active_index": 0})
        again.declare_alive(7)
        assert reader.until(lambda r: any(x["key"].endswith("/path") for x in r), records)
        puts = itertools.count(1)

        def state_heard() -> bool:
            if reader.until(
                lambda r: any(p.get("n", 0) >= 1 for p in _states(r, "sub")), records, timeout_s=0.1
            ):
                return True
            again.put_state(7, _state(7, n=next(puts)))
            return False

        wait_until(state_heard, "a state put after the router came back", [proc], timeout_s=WAIT_S)
        assert reader.until(
            lambda r: [x.get("alive") for x in r if x["via"] == "liveliness"][-1] is True, records
        )
    proc.kill()
    path = next(r for r in records if r["key"].endswith("/path"))
    assert path["payload"]["points"] == [[0, 0], [9, 9]]


def test_console_once_prints_a_table_with_every_vessel(proc_cleanup):
    endpoint = free_endpoint()
    with FleetBus(BusConfig(fleet="t", listen=(endpoint,))) as bus:
        for sysid in (3, 11, 42):
            bus.declare_alive(sysid)
            bus.put_state(sysid, _state(sysid, x_m=float(sysid) * 10.0))
            bus.put(sysid, "link", {"loss": 0.5})
        bus.undeclare_alive(42)
        out = subprocess.run(
            _oceano("console", "--connect", endpoint, "--fleet", "t", "--once"),
            capture_output=True,
            text=True,
            timeout=WAIT_S,
        )
    assert out.returncode == 0, out.stderr
    for sysid in (3, 11, 42):
        cells = _row(out.stdout, sysid).split()
        assert cells[2] == f"{sysid * 10.0:.1f}" and cells[9] == "50.0"
    assert _row(out.stdout, 3).endswith("alive")
    assert _row(out.stdout, 42).endswith("lost")


def test_console_without_a_router_exits_2():
    out = subprocess.run(
        _oceano("console", "--connect", free_endpoint(), "--once", "--wait", "0.2"),
        capture_output=True,
        text=True,
        timeout=WAIT_S,
    )
    assert out.returncode == 2
    assert "cannot connect" in out.stderr


def test_console_with_an_endpoint_without_protocol_says_the_expected_form():
    out = subprocess.run(
        _oceano("console", "--connect", "127.0.0.1:7447", "--once"),
        capture_output=True,
        text=True,
        timeout=WAIT_S,
    )
    assert out.returncode == 2
    assert out.stderr == (
        "oceano console: --connect '127.0.0.1:7447': no protocol; "
        "a Zenoh endpoint is PROTOCOL/HOST:PORT, e.g. tcp/127.0.0.1:7447\n"
    )


def test_console_with_a_bad_cfg_value_says_so_in_one_line_without_rust_paths():
    out = subprocess.run(
        _oceano("console", "--connect", free_endpoint(), "--cfg", "mode:peer", "--once"),
        capture_output=True,
        text=True,
        timeout=WAIT_S,
    )
    assert out.returncode == 2
    assert out.stderr.count("\n") == 1 and ".rs" not in out.stderr and "Json5Err" not in out.stderr
    assert "mode=peer: expected" in out.stderr


def _other_fleets(endpoint: str):
    """A GCS of fleet 'limfjord' (3 vessels) and a client GCS of 'kattegat' (1) on one router."""
    limfjord = FleetBus(BusConfig(fleet="limfjord", listen=(endpoint,))).open()
    kattegat = FleetBus(BusConfig.client((endpoint,), fleet="kattegat")).open()
    for vessel in (1, 2, 3):
        limfjord.declare_alive(vessel)
        limfjord.put_state(vessel, _state(vessel))
    kattegat.declare_alive(2017)
    # the kattegat token has reached the router once a round trip through it is back
    list(kattegat.session.get("oceano/kattegat/vessel/*/link", timeout=WAIT_S))
    return limfjord, kattegat


HINT = "no vessel of fleet 'default'; fleets on the bus: kattegat (1 vessel), limfjord (3 vessels)"


def test_console_once_of_an_absent_fleet_names_the_fleets_on_the_bus():
    endpoint = free_endpoint()
    limfjord, kattegat = _other_fleets(endpoint)
    try:
        out = subprocess.run(
            _oceano("console", "--connect", endpoint, "--once", "--wait", "2"),
            capture_output=True,
            text=True,
            timeout=WAIT_S,
        )
    finally:
        kattegat.close()
        limfjord.close()
    assert out.returncode == 0, out.stderr
    assert "0 vessels;" in out.stdout and HINT in out.stdout.splitlines()


def test_console_json_of_an_absent_fleet_says_so_on_stderr_after_the_wait(proc_cleanup):
    endpoint = free_endpoint()
    limfjord, kattegat = _other_fleets(endpoint)
    try:
        out = subprocess.run(
            _oceano("console", "--connect", endpoint, "--json", "--wait", "0.5", "--duration", "2"),
            capture_output=True,
            text=True,
            timeout=WAIT_S,
        )
    finally:
        kattegat.close()
        limfjord.close()
    assert out.returncode == 0, out.stderr
    assert out.stdout == ""  # nothing of fleet 'default'
    assert (
        out.stderr.splitlines().count(f"oceano console: {HINT}") == 1
    )  # said once, not every sweep


def test_command_cli_exit_codes_follow_the_reply():
    endpoint = free_endpoint()

    def handler(payload: dict) -> dict:
        if payload.get("fail"):
            raise LookupError(f"sysid={payload.get('sysid')}: no such vessel")
        return {
            "verb": payload["verb"],
            "sysid": payload.get("sysid"),
            "speed_mps": payload.get("speed_mps"),
        }

    with FleetBus(BusConfig(fleet="t", listen=(endpoint,))) as bus:
        bus.serve_commands(handler)
        base = ("--connect", endpoint, "--fleet", "t")
        ok = subprocess.run(
            _oceano("command", "hold", "--json", "--sysid", "2", "--arg", "speed_mps=1.5", *base),
            capture_output=True,
            text=True,
            timeout=WAIT_S,
        )
        failed = subprocess.run(
            _oceano("command", "hold", "--json", "--sysid", "9", "--arg", "fail=true", *base),
            capture_output=True,
            text=True,
            timeout=WAIT_S,
        )
    assert ok.returncode == 0, ok.stderr
    assert json.loads(ok.stdout) == {
        "ok": True,
        "result": {"verb": "hold", "sysid": 2, "speed_mps": 1.5},
    }
    assert failed.returncode == 1
    assert json.loads(failed.stdout)["error"] == {
        "type": "LookupError",
        "message": "sysid=9: no such vessel",
    }


def test_command_cli_times_out_with_exit_2_when_nobody_serves_commands():
    endpoint = free_endpoint()
    with FleetBus(BusConfig(fleet="t", listen=(endpoint,))):
        out = subprocess.run(
            _oceano("command", "hold", "--connect", endpoint, "--fleet", "t", "--timeout", "0.5"),
            capture_output=True,
            text=True,
            timeout=WAIT_S,
        )
    assert out.returncode == 2
    assert out.stderr.startswith(  # a router and no GCS: said so, with where it asked
        f"oceano command: no GCS answers for fleet 't', and no GCS or vessel of any fleet is on "
        f"the bus at {endpoint}"
    )


def test_the_table_names_each_vessels_gcs_and_lists_a_takeover():
    view = FleetView("f")
    for vid in (1, 1001):
        view.apply(f"oceano/f/vessel/{vid}/state", _state(vid), 10.0)
    assert view.gcs_token("oceano/f/gcs/alpha/owns/0/1", True) == [
        "network 0: owned by GCS 'alpha' (term 1)"
    ]
    assert view.gcs_token("oceano/f/gcs/bravo/owns/1/1", True) == [
        "network 1: owned by GCS 'bravo' (term 1)"
    ]
    assert view.gcs_token("oceano/f/gcs/alpha/alive", True) == []
    table = view.render(11.0)
    assert _row(table, 1).split()[-2] == "alpha" and _row(table, 1001).split()[-2] == "bravo"
    # alpha dies; bravo's standby... here bravo itself takes network 0 over in term 2
    assert view.gcs_token("oceano/f/gcs/alpha/owns/0/1", False) == [
        "network 0: no GCS owns it now ('alpha' gone)"
    ]
    assert _row(view.render(11.0), 1).split()[-2] == "-"
    assert view.gcs_token("oceano/f/gcs/bravo/owns/0/2", True) == [
        "network 0: GCS 'bravo' took over from 'alpha' (term 2)"
    ]
    table = view.render(12.0)
    assert _row(table, 1).split()[-2] == "bravo"
    assert table.splitlines()[-1] == "gcs: network 0: GCS 'bravo' took over from 'alpha' (term 2)"
    # a lower-term claim of a network already owned does not change its owner
    assert view.gcs_token("oceano/f/gcs/charlie/owns/0/1", True) == []
    assert (
        view.gcs_token("oceano/f/gcs/x/owns/zero/1", True) == []
        and view.ignored["foreign_key"] == 1
    )
