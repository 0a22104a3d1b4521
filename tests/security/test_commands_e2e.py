"""Operator commands against a real ``oceano gcs`` over Zenoh: the killers of before, oversized and
deeply nested payloads and a grammar-driven fuzz all get typed error replies; the GCS goes on."""

from __future__ import annotations

import json
import random
import signal
import socket
import subprocess
import sys

import pytest
import zenoh

from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder
from gcs.bus import BusConfig, send_command
from tests.gcs.test_commands import _fuzz_request
from tests.procs import free_tcp_port, free_udp_port, wait_until

pytestmark = pytest.mark.e2e
PY = [sys.executable, "-m", "gcs.cli"]
TYPED = {"CommandError", "OperatorFileError", "CommandRefused", "CommandPayloadError"}


def test_killer_commands_huge_and_deep_payloads_and_fuzz_get_typed_errors_and_the_gcs_lives() -> (
    None
):
    port, zport = free_udp_port(), free_tcp_port()
    gcs = subprocess.Popen(
        PY
        + ["gcs", "--link", f"udpin:127.0.0.1:{port}", "--zenoh-listen", f"tcp/127.0.0.1:{zport}"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    boat = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    enc = Encoder(1, 1)
    endpoint = f"tcp/127.0.0.1:{zport}"
    try:
        with zenoh.open(BusConfig.client([endpoint], connect_timeout_s=30.0).to_zenoh()) as session:

            def ask(payload, timeout_s: float = 10.0) -> dict:
                return send_command(session, "default", payload, timeout_s)

            def serving() -> bool:  # the GCS serves commands and knows vessel 1
                for b in dm.split_batches(realistic_samples(5), 5):
                    boat.sendto(enc.encode(b), ("127.0.0.1", port))
                try:
                    return bool(ask({"verb": "status"}, 1.0)["result"]["vessels"])
                except Exception:
                    return False  # not serving yet: the next poll asks again

            wait_until(serving, "the GCS serving commands, vessel 1 known", [gcs], timeout_s=120.0)
            errors = []
            for bad in (
                {"verb": "set_rates", "rate_hz": 0.001},
                {"verb": "set_rates", "rate_hz": 1e9},
                {"verb": "assign", "vessel": 1, "waypoints": [[0, 0], [3e7, 0]]},
                {
                    "verb": "assign",
                    "vessel": 1,
                    "waypoints": [[0, 0], [19_000, 0], [-19_000, 0]] * 30,
                },
            ):
                errors.append(ask(bad))
            # Bounds before parsing: 20 MB and 100 000-deep JSON, straight onto the queryable.
            for raw in (b'{"verb": "status", "pad": "' + b"x" * 20_000_000 + b'"}', b"[" * 100_000):
                got = session.get("oceano/default/command", payload=raw, timeout=10.0)
                errors += [json.loads(r.ok.payload.to_bytes()) for r in got if r.ok is not None]
            rng = random.Random(5)
            for _ in range(200):
                req = _fuzz_request(rng)
                try:
                    text = json.dumps(req, allow_nan=False)  # what a client can send at all
                except ValueError:
                    continue
                if isinstance(req, dict) and isinstance(req.get("verb"), str) and req["verb"]:
                    reply = ask(json.loads(text))
                    if not reply["ok"]:
                        errors.append(reply)
            assert len(errors) > 100
            assert all(not e["ok"] and e["error"]["type"] in TYPED for e in errors), {
                e["error"]["type"] for e in errors
            } - TYPED
            status = ask({"verb": "status"})["result"]
        assert gcs.poll() is None, "the GCS died"
        assert status["plan"]["rate_hz"] == 5.0  # no refused set_rates left its value behind
        assert (
            status["stats"]["command_errors"] >= 4
            and status["service"]["bus"]["commands_refused"] == 2
        )
        assert status["service"]["faults"] == {}
    finally:
        boat.close()
        gcs.send_signal(signal.SIGINT)
        try:
            _, err = gcs.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            gcs.kill()
            _, err = gcs.communicate(timeout=10)
    assert "Traceback" not in err
