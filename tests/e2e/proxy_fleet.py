"""A fleet behind the emulated radio with the GCS's MAVLink vehicle proxy, as real processes.

``oceano gcs`` (no Zenoh, tlog, the proxy on a ``udpin`` endpoint), ``oceano link`` (the radio
relay, lossless so the checks are deterministic, or losing ``loss`` of the frames at random
with a fixed seed), ``oceano sim`` with two SITL boats; all sped up ``SPEED`` times on every
clock (or ``speed``: 1 is wall-clock time, as a ground station meets a fleet), the radio baud
with them. With ``signing`` the fleet signs
(``fleet.key``: the GCS's uplink, the boats' telemetry) and the proxy takes only what is signed
with the operators' own key (``operators.key``, ``--mavlink-out-key``). The GCS writes its exit
summary (with the proxy's counters) to ``gcs-summary.json``.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from dialect.signing import create_key_file
from gcs.demo import Processes
from tests.procs import free_udp_port

SPEED = 5.0
PY = [sys.executable, "-m", "gcs.cli"]


@dataclass(frozen=True)
class ProxyFleet:
    proxy_port: int  # the proxy's udpin port on 127.0.0.1
    out: Path
    procs: Processes
    fleet_key: bytes | None = None  # with signing: the boats' and the GCS's uplink key
    operators_key: bytes | None = None  # with signing: the only key the proxy takes

    @property
    def url(self) -> str:
        return f"udpout:127.0.0.1:{self.proxy_port}"


@contextlib.contextmanager
def proxy_fleet(
    out: Path, boats: int = 2, speed: float = SPEED, signing: bool = False, loss: float = 0.0
) -> Iterator[ProxyFleet]:
    gcs_port, boats_port, proxy_port = free_udp_port(), free_udp_port(), free_udp_port()
    gcs_keys, sim_keys, keys = [], [], {}
    if signing:
        keys = {
            "fleet_key": create_key_file(out / "fleet.key"),
            "operators_key": create_key_file(out / "operators.key"),
        }
        gcs_keys = [
            "--signing-key",
            str(out / "fleet.key"),
            "--mavlink-out-key",
            str(out / "operators.key"),
        ]
        sim_keys = ["--signing-key", str(out / "fleet.key"), "--sign-telemetry"]
    procs = Processes(out)
    try:
        procs.start(
            "gcs",
            PY
            + [
                "gcs",
                "--link",
                f"udpin:127.0.0.1:{gcs_port}",
                "--no-zenoh",
                "--mavlink-out",
                f"udpin:127.0.0.1:{proxy_port}",
                "--tlog",
                str(out / "gcs.tlog"),
                "--states-out",
                str(out / "states.jsonl"),
                "--summary-out",
                str(out / "gcs-summary.json"),
                "--time-scale",
                str(speed),
                "-v",
                *gcs_keys,
            ],
        )
        procs.start(
            "link",
            PY
            + [
                "link",
                "--boats-side",
                f"udpin:127.0.0.1:{boats_port}",
                "--gcs-side",
                f"udpout:127.0.0.1:{gcs_port}",
                "--speed",
                str(speed),
                "--loss",
                str(loss),
                "--seed",
                "1",
            ],
        )
        procs.start(
            "sim",
            PY
            + [
                "sim",
                "--boats",
                str(boats),
                "--gcs",
                f"udpout:127.0.0.1:{boats_port}",
                "--speed",
                str(speed),
                "--gcs-timeout",
                "60",
                *sim_keys,
            ],
        )
        yield ProxyFleet(proxy_port, out, procs, **keys)
    finally:
        procs.stop_all()
