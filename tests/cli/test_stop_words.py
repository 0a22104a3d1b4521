"""What issue 28's new user reads from real processes: ``oceano command`` naming the fleets on the
bus and its router wait, a port in use naming the flag that moves it, ``--print-config`` read back,
the line every process says when it stops (why, and the files it wrote), the state DB's files
after a clean exit, ``link-budget``'s count of the encoding in use, and ``sim``'s lanes."""

from __future__ import annotations

import json
import re
import signal
import socket
import subprocess
from pathlib import Path

import numpy as np
import pytest

from tests.procs import (
    PY,
    REPO,
    free_tcp_port,
    free_udp_port,
    leg_mission,
    oceano_process,
    wait_until,
)

pytestmark = pytest.mark.e2e
WAIT_S = 60.0
STAMP = r"\d\d:\d\d:\d\d "


def _run(*args: str, timeout_s: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        PY + list(args), cwd=REPO, capture_output=True, text=True, timeout=timeout_s
    )


def _text(path: Path) -> str:
    return path.read_text() if path.exists() else ""


def _gcs_up(proc: subprocess.Popen, err: Path) -> None:
    wait_until(lambda: "GCS up" in _text(err), "the GCS's up line", [proc], timeout_s=WAIT_S)


def _stopped(proc: subprocess.Popen, sig: int | None = None) -> int:
    if sig is not None:
        proc.send_signal(sig)
    return proc.wait(timeout=WAIT_S)


def test_command_names_the_fleets_on_the_bus_and_the_flag_that_picks_one(tmp_path) -> None:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    err = tmp_path / "gcs.err"
    link = f"udpin:127.0.0.1:{free_udp_port()}"
    with oceano_process(
        "gcs", "--fleet", "demo", "--link", link, "--zenoh-listen", endpoint, err=err
    ) as gcs:
        _gcs_up(gcs, err)
        wrong = _run("command", "status", "--connect", endpoint, "--fleet", "oceano")
        right = _run("command", "status", "--connect", endpoint, "--fleet", "demo", "--json")
    assert wrong.returncode == 2 and wrong.stdout == ""
    assert wrong.stderr == (
        "oceano command: no GCS answers for fleet 'oceano'; fleets on the bus: "
        "demo (1 GCS, 0 vessels) (try --fleet demo)\n"
    )
    assert right.returncode == 0 and json.loads(right.stdout)["ok"] is True


def test_command_without_a_router_says_how_long_it_waited_and_the_flags() -> None:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"  # nobody listens
    out = _run("command", "status", "--connect", endpoint, "--connect-timeout", "0.5")
    assert out.returncode == 2 and out.stdout == ""
    assert out.stderr.startswith(
        f"oceano command: no GCS or zenoh router answers at {endpoint} within 0.5 s "
        "(--connect-timeout): is oceano gcs running? --connect names where it listens "
        "(zenoh: Unable to connect"
    ), out.stderr
    assert len(out.stderr.splitlines()) == 1


def test_a_port_in_use_names_the_flag_that_moves_it() -> None:
    with (
        socket.socket(socket.AF_INET, socket.SOCK_STREAM) as tcp,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as udp,
    ):
        tcp.bind(("127.0.0.1", 0))
        tcp.listen()
        udp.bind(("127.0.0.1", 0))
        t, u = tcp.getsockname()[1], udp.getsockname()[1]
        free_link = f"udpin:127.0.0.1:{free_udp_port()}"
        zenoh_taken = _run(
            "gcs", "--link", free_link, "--zenoh-listen", f"tcp/127.0.0.1:{t}", "--duration", "30"
        )
        link_taken = _run("gcs", "--link", f"udpin:127.0.0.1:{u}", "--no-zenoh", "--duration", "30")
        tcp_taken = _run("gcs", "--link", f"tcpin:127.0.0.1:{t}", "--no-zenoh", "--duration", "30")
        out_taken = _run(
            "gcs",
            "--link",
            free_link,
            "--mavlink-out",
            f"udpin:127.0.0.1:{u}",
            "--no-zenoh",
            "--duration",
            "30",
        )
    assert zenoh_taken.returncode == 2 and zenoh_taken.stderr == (
        f"oceano gcs: --zenoh-listen tcp/127.0.0.1:{t}: the port is in use (another oceano gcs, "
        "or a zenohd?); move it with --zenoh-listen tcp/127.0.0.1:PORT, or run --no-zenoh\n"
    )
    for done, url, flag in (
        (link_taken, f"udpin:127.0.0.1:{u}", "--link"),
        (tcp_taken, f"tcpin:127.0.0.1:{t}", "--link"),
        (out_taken, f"udpin:127.0.0.1:{u}", "--mavlink-out"),
    ):
        port = url.rpartition(":")[2]
        assert done.returncode == 2 and done.stderr == (
            f"oceano gcs: {flag} {url}: port {port} is in use (another oceano gcs, or another "
            f"program, holds it); give {flag} another port\n"
        ), done.stderr


def test_print_config_writes_a_file_that_reads_back_to_itself(tmp_path) -> None:
    from gcs.config import GcsConfig, load_config

    printed = _run("gcs", "--print-config")
    assert printed.returncode == 0 and printed.stderr == ""
    first = tmp_path / "gcs.toml"
    first.write_text(printed.stdout)
    assert load_config(first).links == GcsConfig().links
    again = _run("gcs", "--config", str(first), "--print-config", "--fleet", "limfjord")
    assert again.returncode == 0, again.stderr
    # the same file but the flag's one key: a fixed point of read and write
    changed = [
        (a, b) for a, b in zip(printed.stdout.splitlines(), again.stdout.splitlines()) if a != b
    ]
    assert changed == [('fleet = "default"', 'fleet = "limfjord"')]
    helped = _run("gcs", "--help")
    assert "oceano gcs --print-config > gcs.toml" in " ".join(helped.stdout.split())


def test_the_gcs_says_why_it_stopped_names_its_files_and_leaves_no_wal(tmp_path) -> None:
    summary, tlog, db = tmp_path / "s.json", tmp_path / "g.tlog", tmp_path / "gcs.db"
    flags = ["--no-zenoh", "--tlog", str(tlog), "--state-db", str(db)]
    timed = _run(
        "gcs",
        "--link",
        f"udpin:127.0.0.1:{free_udp_port()}",
        "--duration",
        "2",
        "--summary-out",
        str(summary),
        *flags,
    )
    assert timed.returncode == 0, timed.stderr
    last = timed.stderr.splitlines()[-1]
    assert re.fullmatch(
        f"{STAMP}GCS stopped at the end of --duration 2 s; wrote {summary}, {tlog}, {db}", last
    ), last
    assert json.loads(summary.read_text())  # the summary it named
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.tlog", "gcs.db", "s.json"]
    for sig, why in ((signal.SIGTERM, "by SIGTERM"), (signal.SIGINT, r"by Ctrl-C \(SIGINT\)")):
        err = tmp_path / "gcs.err"
        with oceano_process(
            "gcs", "--link", f"udpin:127.0.0.1:{free_udp_port()}", *flags, err=err
        ) as gcs:
            _gcs_up(gcs, err)
            assert _stopped(gcs, sig) == 0
        last = _text(err).splitlines()[-1]
        assert re.fullmatch(f"{STAMP}GCS stopped {why} after \\d+ s; wrote {tlog}, {db}", last)
        assert not (tmp_path / "gcs.db-wal").exists() and not (tmp_path / "gcs.db-shm").exists()


def test_the_console_says_why_it_stopped(tmp_path) -> None:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    err, console_err, console_out = tmp_path / "gcs.err", tmp_path / "c.err", tmp_path / "c.out"
    link = f"udpin:127.0.0.1:{free_udp_port()}"
    with oceano_process("gcs", "--link", link, "--zenoh-listen", endpoint, err=err) as gcs:
        _gcs_up(gcs, err)
        timed = _run("console", "--connect", endpoint, "--duration", "1", "--wait", "1")
        with oceano_process(
            "console", "--connect", endpoint, log=console_out, err=console_err
        ) as console:
            wait_until(
                lambda: "oceano fleet 'default'" in _text(console_out),
                "the console's table",
                [console, gcs],
                timeout_s=WAIT_S,
            )
            assert _stopped(console, signal.SIGTERM) == 0
    assert timed.returncode == 0, timed.stderr
    assert timed.stderr.splitlines()[-1] == "oceano console: stopped at the end of --duration 1 s"
    assert re.fullmatch(
        r"oceano console: stopped by SIGTERM after \d+ s", _text(console_err).splitlines()[-1]
    )


def test_web_says_why_it_stopped(tmp_path) -> None:
    states, err, out = tmp_path / "states.jsonl", tmp_path / "web.err", tmp_path / "web.out"
    states.write_text("")  # a replay of nothing: no router needed, the server still serves
    args = ["--replay", str(states), "--listen", "127.0.0.1:0"]
    with oceano_process("web", *args, log=out, err=err) as web:
        wait_until(lambda: " at http://" in _text(out), "the web's URL", [web], timeout_s=WAIT_S)
        assert _stopped(web, signal.SIGTERM) == 0
    assert re.fullmatch(
        r"oceano web: stopped by SIGTERM after \d+ s; 0 browser connection\(s\), 0 frames sent",
        _text(err).splitlines()[-1],
    ), _text(err)


def test_sim_spreads_one_mission_onto_lanes_and_says_why_it_stopped(tmp_path) -> None:
    mission, truth = tmp_path / "m.toml", tmp_path / "truth.npz"
    mission.write_text(leg_mission((0.0, 0.0), (400.0, 0.0)))  # east: the lanes lie north
    gcs = f"udpout:127.0.0.1:{free_udp_port()}"
    timed = _run(
        "sim",
        "--boats",
        "3",
        "--mission",
        str(mission),
        "--gcs",
        gcs,
        "--speed",
        "20",
        "--duration",
        "30",
        "--truth-out",
        str(truth),
    )
    assert timed.returncode == 0, timed.stderr
    assert timed.stdout.startswith("oceano sim: 3 boats, ")
    assert timed.stderr.splitlines()[-1] == (
        f"oceano sim: stopped at the end of --duration 30 simulated s; wrote {truth}"
    )
    tracks = np.load(truth)
    y = {s: tracks[f"y_m_{s}"][-50:] for s in (1, 2, 3)}  # the last 10 simulated s
    x = {s: tracks[f"x_m_{s}"] for s in (1, 2, 3)}
    for s, lane_m in ((1, 0.0), (2, 10.0), (3, 20.0)):
        assert np.all(np.abs(y[s] - lane_m) < 1.0), (s, y[s].min(), y[s].max())
        assert x[s][-1] - x[s][0] > 40.0  # each sailed its lane, none behind another
    err = tmp_path / "sim.err"
    with oceano_process(
        "sim", "--boats", "1", "--gcs", gcs, err=err, log=tmp_path / "sim.out"
    ) as sim:
        wait_until(lambda: "oceano sim: boat 1 on" in _text(err), "the boat's line", [sim])
        assert _stopped(sim, signal.SIGTERM) == 0
    assert re.fullmatch(
        r"oceano sim: stopped by SIGTERM after \d+ simulated s", _text(err).splitlines()[-1]
    )
    assert _text(tmp_path / "sim.out").startswith("oceano sim: 1 boat, ")


def test_link_budget_prices_the_encoding_in_use_as_the_readme_says() -> None:
    plain = _run("link-budget", "--json")
    signed = _run("link-budget", "--json", "--signed")
    assert plain.returncode == 0 and signed.returncode == 0
    doc, sdoc = json.loads(plain.stdout), json.loads(signed.stdout)
    assert doc["in_use"] == "oceano_telemetry"
    telemetry = doc["encodings"]["oceano_telemetry"]
    assert telemetry["max_boats"] == 12 and sdoc["encodings"]["oceano_telemetry"]["max_boats"] == 10
    assert doc["encodings"]["oceano_batch"]["max_boats"] == 9  # the encoding before: fewer
    assert telemetry["bytes_per_sample"] < doc["encodings"]["oceano_batch"]["bytes_per_sample"]
    readme = " ".join((REPO / "README.md").read_text().split())
    said = re.search(r"slots and guards included: (\d+) boats at 5 Hz .*?\((\d+) signed\)", readme)
    assert said is not None and (int(said[1]), int(said[2])) == (12, 10)
    table = _run("link-budget")
    assert "in use: oceano_telemetry, 12 boats at 5 Hz" in table.stdout


def test_link_says_why_it_stopped_and_names_its_report(tmp_path) -> None:
    stats = tmp_path / "link.json"
    out = _run(
        "link",
        "--boats-side",
        "udpin:127.0.0.1:0",
        "--gcs-side",
        f"udpout:127.0.0.1:{free_udp_port()}",
        "--duration",
        "1",
        "--stats-json",
        str(stats),
    )
    assert out.returncode == 0, out.stderr
    assert out.stderr.splitlines()[-1] == (
        f"oceano link: stopped at the end of --duration 1 s; wrote {stats}"
    ), out.stderr
    assert json.loads(stats.read_text())["frames_sent"] == 0
