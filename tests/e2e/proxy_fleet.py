"""A fleet behind the emulated radio with the GCS's MAVLink vehicle proxy, as real processes.

``oceano gcs`` (no Zenoh, tlog, the proxy on a ``udpin`` endpoint), ``oceano link`` (the radio
relay, lossless so the checks are deterministic), ``oceano sim`` with two SITL boats; all sped
up ``SPEED`` times on every clock, the radio baud with them.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from gcs.demo import Processes, free_udp_port

SPEED = 5.0
PY = [sys.executable, "-m", "gcs.cli"]


@dataclass(frozen=True)
class ProxyFleet:
    proxy_port: int  # the proxy's udpin port on 127.0.0.1
    out: Path
    procs: Processes

    @property
    def url(self) -> str:
        return f"udpout:127.0.0.1:{self.proxy_port}"


@contextlib.contextmanager
def proxy_fleet(out: Path, boats: int = 2, speed: float = SPEED) -> Iterator[ProxyFleet]:
    gcs_port, boats_port, proxy_port = free_udp_port(), free_udp_port(), free_udp_port()
    procs = Processes(out)
    try:
        procs.start("gcs", PY + ["gcs", "--link", f"udpin:127.0.0.1:{gcs_port}", "--no-zenoh",
                                 "--mavlink-out", f"udpin:127.0.0.1:{proxy_port}", "--tlog", str(out / "gcs.tlog"),
                                 "--states-out", str(out / "states.jsonl"),
                                 "--time-scale", str(speed), "-v"])
        procs.start("link", PY + ["link", "--boats-side", f"udpin:127.0.0.1:{boats_port}", "--gcs-side",
                                  f"udpout:127.0.0.1:{gcs_port}", "--speed", str(speed), "--loss", "0"])
        procs.start("sim", PY + ["sim", "--boats", str(boats), "--gcs", f"udpout:127.0.0.1:{boats_port}",
                                 "--speed", str(speed), "--gcs-timeout", "60"])
        yield ProxyFleet(proxy_port, out, procs)
    finally:
        procs.stop_all()
