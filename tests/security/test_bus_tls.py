"""The ship's network encrypted: Zenoh over TLS, with the CA and certificates README's openssl
commands make.

Real zenoh sessions on loopback: a console that holds the CA connects and logs in, one without it
(or trusting another CA, or without a client certificate under mutual TLS) is refused, and a
recording TCP relay between console and router sees neither the login nor the command over TLS (and,
as the control in the same test, sees both over plain tcp).
"""

from __future__ import annotations

import socket
import subprocess
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
import zenoh

from gcs.bus import BusConfig, BusConfigError, BusOpenError, FleetBus, send_command
from tests.procs import free_tcp_port

FLEET = "tls"
PASSWORD = "op-secret-7f3a9c"


def _openssl(*args: str, cwd: Path) -> None:
    subprocess.run(["openssl", *args], cwd=cwd, check=True, capture_output=True, timeout=60)


def make_ca(where: Path, name: str = "ca") -> None:
    """``name.pem``/``name.key``: a CA, as README's "The ship's network (TLS)" makes it."""
    _openssl(
        "req",
        "-x509",
        "-newkey",
        "ec",
        "-pkeyopt",
        "ec_paramgen_curve:P-256",
        "-nodes",
        "-days",
        "30",
        "-subj",
        f"/CN=oceano test {name}",
        "-keyout",
        f"{name}.key",
        "-out",
        f"{name}.pem",
        cwd=where,
    )


def make_cert(where: Path, name: str, ca: str = "ca") -> None:
    """``name.pem``/``name.key`` signed by ``ca``, for 127.0.0.1 and localhost; the key 0600."""
    _openssl(
        "req",
        "-newkey",
        "ec",
        "-pkeyopt",
        "ec_paramgen_curve:P-256",
        "-nodes",
        "-subj",
        f"/CN={name}",
        "-keyout",
        f"{name}.key",
        "-out",
        f"{name}.csr",
        cwd=where,
    )
    (where / f"{name}.ext").write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\n")
    _openssl(
        "x509",
        "-req",
        "-in",
        f"{name}.csr",
        "-CA",
        f"{ca}.pem",
        "-CAkey",
        f"{ca}.key",
        "-CAcreateserial",
        "-days",
        "30",
        "-extfile",
        f"{name}.ext",
        "-out",
        f"{name}.pem",
        cwd=where,
    )
    (where / f"{name}.key").chmod(0o600)


@pytest.fixture(scope="module")
def pki(tmp_path_factory) -> Path:
    where = tmp_path_factory.mktemp("pki")
    make_ca(where)
    make_ca(where, "other-ca")
    make_cert(where, "router")
    make_cert(where, "console")
    make_cert(where, "stranger", ca="other-ca")
    (where / "users.txt").write_text(f"operator:{PASSWORD}\nconsole:read-only\n")
    (where / "users.txt").chmod(0o600)
    return where


@contextmanager
def router(
    pki: Path, protocol: str = "tls", mtls: bool = False, gated: bool = False
) -> Iterator[str]:
    """The GCS's embedded router on a fresh loopback port, logins required; yields its endpoint.

    ``gated``: behind the login gate, as on the ship's LAN (loopback is otherwise not gated).
    """
    endpoint = f"{protocol}/127.0.0.1:{free_tcp_port()}"
    tls = (
        {}
        if protocol != "tls"
        else {
            "tls_ca": str(pki / "ca.pem"),
            "tls_cert": str(pki / "router.pem"),
            "tls_key": str(pki / "router.key"),
            "tls_mtls": mtls,
        }
    )
    cfg = BusConfig(
        fleet=FLEET,
        listen=(endpoint,),
        users_file=str(pki / "users.txt"),
        login_exempt=() if gated else ("127.0.0.0/8",),
        **tls,
    )
    assert cfg.gated() == ((endpoint,) if gated else ())
    with FleetBus(cfg) as bus:
        bus.serve_commands(lambda request: {"verb": request["verb"]})
        yield endpoint


def _console(endpoint: str, **tls) -> BusConfig:
    return BusConfig.client(
        (endpoint,), fleet=FLEET, connect_timeout_s=1.0, credentials=("operator", PASSWORD), **tls
    )


class RecordingRelay:
    """A TCP relay on 127.0.0.1 to ``target`` that keeps every byte it carries, both ways."""

    def __init__(self, target: tuple[str, int]) -> None:
        self._target = target
        self._server = socket.create_server(("127.0.0.1", 0))
        self.port = self._server.getsockname()[1]
        self._lock = threading.Lock()
        self._seen = bytearray()
        self._threads: list[threading.Thread] = []
        self._sockets: list[socket.socket] = []
        self._spawn(self._accept)

    def _spawn(self, target, *args) -> None:
        thread = threading.Thread(target=target, args=args, daemon=True)
        self._threads.append(thread)
        thread.start()

    def _accept(self) -> None:
        while True:
            try:
                near, _ = self._server.accept()
            except OSError:  # closed
                return
            far = socket.create_connection(self._target)
            self._sockets += [near, far]
            self._spawn(self._pump, near, far)
            self._spawn(self._pump, far, near)

    def _pump(self, src: socket.socket, dst: socket.socket) -> None:
        try:
            while data := src.recv(65536):
                with self._lock:
                    self._seen += data
                dst.sendall(data)
        except OSError:
            pass
        finally:
            for s in (src, dst):
                try:
                    s.shutdown(socket.SHUT_RDWR)
                except OSError:
                    pass

    def seen(self) -> bytes:
        with self._lock:
            return bytes(self._seen)

    def close(self) -> None:
        self._server.close()
        for s in list(self._sockets):
            try:
                s.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
        for thread in self._threads:
            thread.join(timeout=5)
        for s in self._sockets:
            s.close()


@pytest.mark.parametrize("gated", [False, True], ids=["direct", "through-the-login-gate"])
def test_a_console_with_the_ca_connects_over_tls_and_commands(pki: Path, gated: bool) -> None:
    with router(pki, gated=gated) as endpoint:
        reply = send_command(
            _console(endpoint, tls_ca=str(pki / "ca.pem")), FLEET, {"verb": "hold"}, 3.0
        )
        # the gate relays TLS untouched: the console still checks the router's certificate
        # end to end
        with pytest.raises(BusOpenError):
            FleetBus(_console(endpoint, tls_ca=str(pki / "other-ca.pem"))).open().close()
    assert reply == {"ok": True, "result": {"verb": "hold"}}


def test_a_console_without_the_ca_or_trusting_another_is_refused(pki: Path) -> None:
    with router(pki) as endpoint:
        for tls in ({"tls_ca": str(pki / "other-ca.pem")}, {"tls_ca": str(pki / "router.pem")}):
            with pytest.raises(BusOpenError):
                FleetBus(_console(endpoint, **tls)).open().close()
        # no CA at all: refused before any connection, since zenoh would fall back on web roots
        with pytest.raises(BusConfigError, match="tls_ca"):
            _console(endpoint)
        host_port = endpoint.split("/", 1)[1]
        # zenoh's own config without ours (no root CA): its web roots do not know our CA either
        raw = zenoh.Config()
        for key, value in (
            ("mode", '"client"'),
            ("connect/endpoints", f'["tls/{host_port}"]'),
            ("scouting/multicast/enabled", "false"),
            ("connect/timeout_ms", "1000"),
            ("connect/exit_on_failure", "true"),
            ("transport/auth/usrpwd", f'{{"user": "operator", "password": "{PASSWORD}"}}'),
        ):
            raw.insert_json5(key, value)
        with pytest.raises(zenoh.ZError):
            zenoh.open(raw).close()


def test_mutual_tls_refuses_a_console_without_a_certificate_of_the_ca(pki: Path) -> None:
    with router(pki, mtls=True) as endpoint:
        ca = str(pki / "ca.pem")
        mine = {
            "tls_ca": ca,
            "tls_cert": str(pki / "console.pem"),
            "tls_key": str(pki / "console.key"),
            "tls_mtls": True,
        }
        reply = send_command(_console(endpoint, **mine), FLEET, {"verb": "status"}, 3.0)
        assert reply["ok"]
        strange = dict(mine, tls_cert=str(pki / "stranger.pem"), tls_key=str(pki / "stranger.key"))
        for tls in ({"tls_ca": ca}, strange):
            with pytest.raises(BusOpenError):
                FleetBus(_console(endpoint, **tls)).open().close()


@pytest.mark.parametrize("protocol", ["tcp", "tls"])
def test_a_capture_on_loopback_shows_the_login_and_command_over_tcp_only(
    pki: Path, protocol: str
) -> None:
    with router(pki, protocol) as endpoint:
        host, port = endpoint.split("/", 1)[1].rsplit(":", 1)
        relay = RecordingRelay((host, int(port)))
        try:
            relayed = f"{protocol}/127.0.0.1:{relay.port}"
            tls = {"tls_ca": str(pki / "ca.pem")} if protocol == "tls" else {}
            reply = send_command(
                _console(relayed, **tls), FLEET, {"verb": "hold", "note": "x" * 64}, 3.0
            )
            assert reply["ok"]
        finally:
            relay.close()
        seen = relay.seen()
    assert len(seen) > 500  # the login and the command went through the relay
    # zenoh's login sends an HMAC of the password with the router's nonce, never the password
    # itself: but over tcp that HMAC, the account's name and every command are there to read
    # (and to guess the password from, offline); over TLS none of them is
    assert PASSWORD.encode() not in seen
    assert (b"operator" in seen) == (protocol == "tcp")
    assert (b'"hold"' in seen) == (protocol == "tcp")


def test_tls_settings_are_checked_before_any_session_opens(pki: Path, tmp_path: Path) -> None:
    with pytest.raises(BusConfigError, match="tls_cert and tls_key"):
        BusConfig(listen=("tls/127.0.0.1:7447",))
    with pytest.raises(BusConfigError, match="no tls/ endpoint"):
        BusConfig.client(("tcp/127.0.0.1:7447",), tls_ca=str(pki / "ca.pem"))
    with pytest.raises(BusConfigError, match="give both"):
        BusConfig(listen=("tls/127.0.0.1:7447",), tls_cert=str(pki / "router.pem"))
    with pytest.raises(BusConfigError, match="no such file"):
        BusConfig.client(("tls/127.0.0.1:7447",), tls_ca=str(tmp_path / "missing.pem"))
    shared = tmp_path / "router.key"
    shared.write_bytes((pki / "router.key").read_bytes())
    shared.chmod(0o644)
    with pytest.raises(BusConfigError, match=r"tls_key .*router.key.*mode 0644"):
        BusConfig(
            listen=("tls/127.0.0.1:7447",), tls_cert=str(pki / "router.pem"), tls_key=str(shared)
        )


def test_oceano_gcs_and_command_over_tls_through_their_flags(pki: Path) -> None:
    import sys

    from tests.procs import free_udp_port, oceano_process, wait_until

    endpoint = f"tls/127.0.0.1:{free_tcp_port()}"
    pw = pki / "operator.pw"
    pw.write_text(PASSWORD + "\n")
    pw.chmod(0o600)
    log = pki / "gcs.log"
    with oceano_process(
        "gcs",
        "--link",
        f"udpin:127.0.0.1:{free_udp_port()}",
        "--fleet",
        FLEET,
        "--zenoh-listen",
        endpoint,
        "--zenoh-users",
        str(pki / "users.txt"),
        "--zenoh-tls-ca",
        str(pki / "ca.pem"),
        "--zenoh-tls-cert",
        str(pki / "router.pem"),
        "--zenoh-tls-key",
        str(pki / "router.key"),
        "-v",
        log=log,
    ) as gcs:

        def command(*tls: str) -> subprocess.CompletedProcess:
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
                    endpoint,
                    "--user",
                    "operator",
                    "--password-file",
                    str(pw),
                    "--timeout",
                    "2",
                    *tls,
                ],
                capture_output=True,
                text=True,
                timeout=60,
            )

        ok = wait_until(
            lambda: (out := command("--tls-ca", str(pki / "ca.pem"))).returncode == 0 and out,
            "oceano command over TLS",
            [gcs],
            timeout_s=60,
        )
        assert '"ok":true' in ok.stdout
        refused = command("--tls-ca", str(pki / "other-ca.pem"))
        assert refused.returncode == 2 and "Unable to connect" in refused.stderr
        unsure = command()
        assert unsure.returncode == 2 and "tls_ca" in unsure.stderr


def test_the_gcs_toml_names_the_tls_files_beside_it(pki: Path) -> None:
    from gcs.config import config_from_dict

    cfg = config_from_dict(
        {
            "link": [{"url": "udpin:127.0.0.1:14550"}],
            "zenoh": {
                "listen": ["tls/0.0.0.0:7447"],
                "ca": "ca.pem",
                "cert": "router.pem",
                "key": "router.key",
                "mtls": True,
                "logins_per_s": 0.5,
            },
        },
        "gcs.toml",
        base=pki,
    )
    z = cfg.zenoh
    assert (z.ca, z.cert, z.key) == tuple(
        str(pki / n) for n in ("ca.pem", "router.pem", "router.key")
    )
    assert z.mtls and z.logins_per_s == 0.5
