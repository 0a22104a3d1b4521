"""Operator commands need an operator's login; consoles read the fleet but cannot command it."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import zenoh

from gcs.bus import BusConfig, BusConfigError, BusOpenError, CommandTimeout, FleetBus, send_command
from tests.procs import free_tcp_port


@pytest.fixture()
def secured(tmp_path: Path):
    users = tmp_path / "users.txt"
    users.write_text("operator:op-secret\nconsole:read-only\n")
    users.chmod(0o600)
    port = free_tcp_port()
    cfg = BusConfig(fleet="sec", listen=(f"tcp/127.0.0.1:{port}",), users_file=str(users))
    handled = []
    with FleetBus(cfg) as bus:
        bus.serve_commands(lambda req: handled.append(req) or {"done": req.get("verb")})
        yield bus, port, handled, tmp_path


def _client(port: int, creds=None) -> BusConfig:
    return BusConfig.client(
        (f"tcp/127.0.0.1:{port}",), fleet="sec", connect_timeout_s=2.0, credentials=creds
    )


def test_console_account_reads_but_its_commands_are_refused(secured) -> None:
    bus, port, handled, _ = secured
    got = threading.Event()
    with zenoh.open(_client(port, ("console", "read-only")).to_zenoh()) as session:
        sub = session.declare_subscriber("oceano/sec/vessel/*/state", lambda s: got.set())
        for _ in range(50):
            bus.put(1, "state", {"sysid": 1, "x_m": 1.0})
            if got.wait(0.1):
                break
        assert got.is_set()  # the subscription works
        with pytest.raises(CommandTimeout):
            send_command(session, "sec", {"verb": "hold", "sysid": 1}, timeout_s=1.0)
        sub.undeclare()
    assert handled == []  # nothing reached the GCS's handler


def test_operator_account_commands(secured) -> None:
    _, port, handled, _ = secured
    reply = send_command(
        _client(port, ("operator", "op-secret")), "sec", {"verb": "hold", "sysid": 2}, 3.0
    )
    assert reply["ok"] and reply["result"] == {"done": "hold"} and handled[-1]["sysid"] == 2


def test_no_or_wrong_login_cannot_connect(secured) -> None:
    _, port, _, _ = secured
    for creds in (None, ("console", "wrong"), ("intruder", "x")):
        with (
            pytest.raises(BusOpenError),
            FleetBus(
                BusConfig(
                    fleet="sec",
                    mode="client",
                    listen=(),
                    connect=(f"tcp/127.0.0.1:{port}",),
                    connect_timeout_s=0.5,
                    credentials=creds,
                )
            ),
        ):
            pass


def test_command_cli_with_the_console_account_is_refused(secured) -> None:
    _, port, handled, tmp = secured
    pw = tmp / "console.pw"
    pw.write_text("read-only\n")
    pw.chmod(0o600)
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "gcs.cli",
            "command",
            "hold",
            "--sysid",
            "1",
            "--fleet",
            "sec",
            "--connect",
            f"tcp/127.0.0.1:{port}",
            "--user",
            "console",
            "--password-file",
            str(pw),
            "--timeout",
            "1.5",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2 and handled == []
    pw.write_text("op-secret\n")
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "gcs.cli",
            "command",
            "status",
            "--json",
            "--fleet",
            "sec",
            "--connect",
            f"tcp/127.0.0.1:{port}",
            "--user",
            "operator",
            "--password-file",
            str(pw),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0 and json.loads(out.stdout)["ok"]


def test_users_file_errors_name_the_line(tmp_path: Path) -> None:
    bad = tmp_path / "users.txt"
    bad.write_text("operator:pw\nnocolon\n")
    bad.chmod(0o600)
    with pytest.raises(BusConfigError, match=r"users.txt:2"):
        BusConfig(users_file=str(bad))
    bad.write_text("console:pw\n")
    with pytest.raises(BusConfigError, match="operator"):
        BusConfig(users_file=str(bad))


@pytest.mark.parametrize("mode", [0o640, 0o604, 0o660], ids=lambda mode: f"{mode:04o}")
def test_a_users_file_others_may_read_is_refused_by_name(tmp_path: Path, mode: int) -> None:
    users = tmp_path / "users.txt"
    users.write_text("operator:op-secret\n")
    users.chmod(mode)
    with pytest.raises(
        BusConfigError, match=rf"users_file .*users.txt.*mode {mode:04o}.*chmod 600 users.txt"
    ):
        BusConfig(users_file=str(users))
    users.chmod(0o600)
    assert BusConfig(users_file=str(users)).users_file == str(users)


def test_a_password_file_others_may_read_is_refused_by_name(tmp_path: Path) -> None:
    from gcs.bus import read_credentials

    pw = tmp_path / "operator.pw"
    pw.write_text("op-secret\n")
    pw.chmod(0o644)
    with pytest.raises(BusConfigError, match=r"password file .*operator.pw.*mode 0644"):
        read_credentials("operator", str(pw))
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "gcs.cli",
            "command",
            "status",
            "--fleet",
            "sec",
            "--connect",
            "tcp/127.0.0.1:9",
            "--user",
            "operator",
            "--password-file",
            str(pw),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2 and "mode 0644" in out.stderr and "op-secret" not in out.stderr
    pw.chmod(0o600)
    assert read_credentials("operator", str(pw)) == ("operator", "op-secret")
