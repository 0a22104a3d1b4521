"""Zenoh logins throttled per source: a password-guessing flood from one address gets a few tries,
the operator on another address logs in meanwhile, and every refusal is counted.

The flood is real zenoh clients with a wrong password against the GCS's embedded router on loopback;
the operator's session binds its source to 127.0.0.2 (zenoh's ``#bind=`` endpoint option), another
source as far as the gate can tell. Loopback is exempt by default (a process on the GCS's host can
reach Zenoh's own listener anyway), so these routers exempt nothing.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from gcs.bus import BusConfig, BusConfigError, BusOpenError, FleetBus, send_command
from gcs.bus.gate import LoginThrottle
from tests.procs import free_tcp_port, wait_until

FLEET = "logins"
ATTEMPTS = 200


@pytest.fixture()
def gcs(tmp_path: Path):
    users = tmp_path / "users.txt"
    users.write_text("operator:op-secret\nconsole:read-only\n")
    users.chmod(0o600)
    port = free_tcp_port()
    # one login per 100 s after a burst of 5: the flood (a second or so) gets exactly its burst
    cfg = BusConfig(
        fleet=FLEET,
        listen=(f"tcp/127.0.0.1:{port}",),
        users_file=str(users),
        login_exempt=(),
        logins_per_s=0.01,
        login_burst=5,
    )
    with FleetBus(cfg) as bus:
        bus.serve_commands(lambda request: {"verb": request["verb"]})
        yield bus, port


def _login(endpoint: str, password: str) -> bool:
    try:
        FleetBus(
            BusConfig.client(
                (endpoint,), fleet=FLEET, connect_timeout_s=0, credentials=("operator", password)
            )
        ).open().close()
    except BusOpenError:
        return False
    return True


def test_a_login_flood_from_one_source_is_throttled_while_another_logs_in(gcs) -> None:
    bus, port = gcs
    flooding = f"tcp/127.0.0.1:{port}"
    t0 = time.monotonic()
    wrong_ok = [_login(flooding, f"guess-{i}") for i in range(ATTEMPTS)]
    elapsed_s = time.monotonic() - t0
    assert not any(wrong_ok) and elapsed_s < 100
    # the throttle is per source, not per password: the flooding address waits its turn like anyone
    assert not _login(flooding, "op-secret")
    # the operator from another address: at once, and commands
    elsewhere = f"tcp/127.0.0.1:{port}#bind=127.0.0.2:0"
    reply = send_command(
        BusConfig.client(
            (elsewhere,), fleet=FLEET, connect_timeout_s=0, credentials=("operator", "op-secret")
        ),
        FLEET,
        {"verb": "hold"},
        3.0,
    )
    assert reply == {"ok": True, "result": {"verb": "hold"}}
    stats = wait_until(
        lambda: (
            (s := bus.stats()).sessions_admitted + s.sessions_refused_rate >= ATTEMPTS + 2 and s
        ),
        "the gate to count every attempt",
        timeout_s=10,
    )
    assert stats.sessions_admitted == 5 + 1  # the flood's burst, and the operator
    assert (
        stats.sessions_refused_rate == ATTEMPTS - 5 + 1
    )  # and the flooding source's right password


def test_an_operator_who_does_not_flood_is_never_refused(gcs) -> None:
    bus, port = gcs
    endpoint = f"tcp/127.0.0.1:{port}"
    assert all(_login(endpoint, "op-secret") for _ in range(5))  # the burst: five at once
    assert bus.stats().sessions_refused_rate == 0


def test_the_throttle_is_a_token_bucket_per_source() -> None:
    throttle = LoginThrottle(rate_per_s=2.0, burst=3, exempt=("10.9.0.0/16",), max_sources=100)
    assert [throttle.allow("10.0.0.1", 0.0) for _ in range(4)] == [True, True, True, False]
    assert throttle.allow("10.0.0.2", 0.0)  # another source has its own bucket
    assert not throttle.allow("10.0.0.1", 0.4) and throttle.allow("10.0.0.1", 0.55)  # 2 a second
    assert all(throttle.allow("10.9.3.4", 0.0) for _ in range(50))  # exempt
    # one IPv6 host owns its /64: its addresses share a bucket; an IPv4-mapped address is IPv4
    assert all(throttle.allow(f"2001:db8:1:2::{i}", 1.0) for i in range(3))
    assert not throttle.allow("2001:db8:1:2:ffff::1", 1.0) and throttle.allow(
        "2001:db8:1:3::1", 1.0
    )
    assert not throttle.allow("::ffff:10.0.0.1", 0.55)
    # memory stays bounded whatever the sources
    for i in range(1000):
        throttle.allow(f"192.0.{i // 250}.{i % 250}", 2.0)
    assert throttle.sources == 100
    assert LoginThrottle(1.0, 5).allow("127.0.0.1", 0.0) and LoginThrottle(1.0, 5).exempt("::1")


def test_throttle_settings_are_checked() -> None:
    with pytest.raises(BusConfigError, match="login_burst"):
        BusConfig(login_burst=0)
    with pytest.raises(BusConfigError, match="logins_per_s"):
        BusConfig(logins_per_s=-1.0)
    with pytest.raises(BusConfigError, match="exempt"):
        LoginThrottle(1.0, 5, exempt=("not-a-network",))


def test_the_gate_relays_at_most_max_connections_at_once() -> None:
    import socket

    from gcs.bus.gate import LoginGate

    target = socket.create_server(("127.0.0.1", 0))
    gate = LoginGate(
        ("127.0.0.1", 0), target.getsockname(), LoginThrottle(1.0, 10, exempt=()), max_connections=2
    ).open()
    held = []
    try:
        for _ in range(2):
            held.append(socket.create_connection(("127.0.0.1", gate.port), timeout=5))
            far, _ = target.accept()  # relayed: the gate connected to its target
            held.append(far)
        wait_until(
            lambda: gate.stats().sessions_admitted == 2, "two relayed connections", timeout_s=10
        )
        third = socket.create_connection(("127.0.0.1", gate.port), timeout=5)
        held.append(third)
        try:
            closed = third.recv(1) == b""
        except ConnectionResetError:
            closed = True
        assert closed
        s = wait_until(
            lambda: (st := gate.stats()).sessions_refused_busy == 1 and st,
            "the refusal",
            timeout_s=10,
        )
        assert s.sessions_admitted == 2 and s.sessions_refused_rate == 0
        held[0].sendall(b"through")  # what is relayed arrives
        assert held[1].recv(7) == b"through"
    finally:
        gate.close()
        for sock in held + [target]:
            sock.close()


def test_only_endpoints_others_can_reach_are_gated(tmp_path: Path) -> None:
    users = tmp_path / "users.txt"
    users.write_text("operator:op-secret\n")
    users.chmod(0o600)
    listen = (
        "tcp/127.0.0.1:7447",
        "tls/[::1]:7448",
        "tcp/0.0.0.0:7449",
        "tls/[::]:7450",
        "udp/0.0.0.0:7451",
    )
    tls = {"tls_cert": str(users), "tls_key": str(users)}  # any file will do: nothing opens
    assert BusConfig(listen=listen, users_file=str(users), **tls).gated() == (
        "tcp/0.0.0.0:7449",
        "tls/[::]:7450",
    )
    assert (
        BusConfig(listen=listen, users_file=str(users), login_exempt=(), **tls).gated()
        == listen[:4]
    )
    assert BusConfig(listen=listen, **tls).gated() == ()  # no logins, nothing to throttle
    assert BusConfig(listen=listen, users_file=str(users), logins_per_s=0, **tls).gated() == ()
    with pytest.raises(BusConfigError, match="login_exempt"):
        BusConfig(login_exempt=("10.0.0.0/33",))


def test_oceano_gcs_counts_the_refused_logins_in_its_status(tmp_path: Path) -> None:
    import json
    import subprocess
    import sys

    from tests.procs import free_udp_port, oceano_process

    users = tmp_path / "users.txt"
    users.write_text("operator:op-secret\n")
    pw = tmp_path / "operator.pw"
    pw.write_text("op-secret\n")
    for secret in (users, pw):
        secret.chmod(0o600)
    port = free_tcp_port()
    toml = tmp_path / "gcs.toml"
    toml.write_text(
        f'fleet = "{FLEET}"\n[[link]]\nurl = "udpin:127.0.0.1:{free_udp_port()}"\n[zenoh]\n'
        f'listen = ["tcp/127.0.0.1:{port}"]\nusers_file = "users.txt"\nlogin_exempt = []\n'
        "logins_per_s = 0.01\nlogin_burst = 3\n"
    )
    elsewhere = f"tcp/127.0.0.1:{port}#bind=127.0.0.2:0"

    def status() -> subprocess.CompletedProcess:
        return subprocess.run(
            [
                sys.executable,
                "-m",
                "gcs.cli",
                "command",
                "status",
                "--json",
                "--fleet",
                FLEET,
                "--connect",
                elsewhere,
                "--user",
                "operator",
                "--password-file",
                str(pw),
                "--timeout",
                "2",
            ],
            capture_output=True,
            text=True,
            timeout=60,
        )

    with oceano_process("gcs", "--config", str(toml), "-v", log=tmp_path / "gcs.log") as gcs:
        first = wait_until(
            lambda: (out := status()).returncode == 0 and out,
            "the GCS to answer",
            [gcs],
            timeout_s=60,
        )
        before = json.loads(first.stdout)["result"]["service"]["bus"]
        flooding = f"tcp/127.0.0.1:{port}"
        assert not any(_login(flooding, f"guess-{i}") for i in range(20))
        out = status()  # the operator's source has its own bucket: its second login of 3
        assert out.returncode == 0, out.stderr
        bus = json.loads(out.stdout)["result"]["service"]["bus"]
    assert bus["sessions_refused_rate"] - before["sessions_refused_rate"] == 20 - 3
    assert bus["sessions_admitted"] - before["sessions_admitted"] == 3 + 1


def test_a_gate_port_already_taken_fails_open_naming_the_gate(tmp_path: Path) -> None:
    import socket

    users = tmp_path / "users.txt"
    users.write_text("operator:op-secret\n")
    users.chmod(0o600)
    with socket.create_server(("127.0.0.1", 0)) as taken:
        port = taken.getsockname()[1]
        bus = FleetBus(
            BusConfig(
                fleet=FLEET,
                listen=(f"tcp/127.0.0.1:{port}",),
                users_file=str(users),
                login_exempt=(),
            )
        )
        with pytest.raises(BusOpenError, match=f"login gate on 127.0.0.1:{port}"):
            bus.open()
        assert not bus.is_open
