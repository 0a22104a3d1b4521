"""The web console under load: 100 vessels at 5 Hz fanned out to 10 browser sockets, and one slow
one.

A :class:`gcs.bus.FleetBus` in router mode (the GCS's side) puts ``--vessels`` states at
``--rate-hz`` each, every payload stamped with its wall time of put (ns). ``oceano web`` runs
as its own process, connected as a Zenoh client; ``--clients`` WebSocket clients (aiohttp, as a
browser's socket) read its frames, and, as the named peer, a plain Zenoh subscriber in the same
process reads the same states straight from the router. For each it records put→receive latency.

Phases of ``--seconds`` each, per ``--max-rate`` (the server's per-browser frame cap):

- ``fast``: the clients only;
- ``slow``: the same, plus one more socket that never reads (a browser on a stalled link;
  its receive buffer is 4 KiB).

It prints, per phase, the latency p50/p99 through the web server and straight from Zenoh (the
peer), their difference and ratio (the added latency), the states each web client received
against the peer's count, the server's CPU (share of one core, from /proc) and its pending
messages (``/stats``: what the stalled client holds, bounded by coalescing). Run:
``python benchmarks/web.py`` (about 70 s).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import re
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

# Run as a script, this folder comes first on sys.path, and its gcs.py would hide the gcs package:
# the repository goes before it.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import aiohttp
import numpy as np

from gcs.bus import BusConfig, FleetBus
from gcs.demo import free_tcp_port

FLEET = "bench"
REPO = Path(__file__).resolve().parents[1]


def publisher(bus: FleetBus, vessels: int, rate_hz: float, stop: threading.Event) -> None:
    period = 1.0 / rate_hz
    next_t = time.monotonic()
    k = 0
    while not stop.is_set():
        for vid in range(1, vessels + 1):
            bus.put_state(
                vid,
                {
                    "vessel": vid,
                    "t_s": k * period,
                    "x_m": float(k),
                    "y_m": float(vid),
                    "speed_mps": 1.5,
                    "heading_rad": 0.3,
                    "sigma_x_m": 0.1,
                    "sigma_y_m": 0.1,
                    "sigma_pos_m": 0.1,
                    "mode": "AUTO",
                    "put_ns": time.time_ns(),
                },
            )
        k += 1
        next_t += period
        time.sleep(max(0.0, next_t - time.monotonic()))


def cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def stalled_socket(port: int, token: str) -> socket.socket:
    """A WebSocket handshake (logged in with the token), then never a read again (4 KiB receive
    buffer)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    s.connect(("127.0.0.1", port))
    s.sendall(
        b"GET /ws HTTP/1.1\r\nHost: 127.0.0.1:%d\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
        b"Authorization: Bearer %s\r\n"
        b"Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n"
        % (port, token.encode())
    )
    return s


async def web_client(
    port: int, token: str, lat: list, counts: list, i: int, stop: asyncio.Event
) -> None:
    # Each client logs in as a browser does (the token URL, then its own session cookie).
    async with aiohttp.ClientSession(cookie_jar=aiohttp.CookieJar(unsafe=True)) as http:
        await http.get(f"http://127.0.0.1:{port}/?token={token}")
        async with http.ws_connect(f"http://127.0.0.1:{port}/ws") as ws:
            await _receive(ws, lat, counts, i, stop)


async def _receive(ws, lat: list, counts: list, i: int, stop: asyncio.Event) -> None:
    while not stop.is_set():
        try:
            msg = await asyncio.wait_for(ws.receive(), 0.5)
        except TimeoutError:
            continue
        if msg.type != aiohttp.WSMsgType.TEXT:
            break
        now = time.time_ns()
        for m in json.loads(msg.data):
            if m.get("t") == "state" and "put_ns" in m["d"]:
                lat.append(now - m["d"]["put_ns"])
                counts[i] += 1


async def phase(
    port: int, token: str, session, clients: int, seconds: float, slow: bool, pid: int
) -> dict:
    lat_web: list[int] = []
    lat_peer: list[int] = []
    counts = [0] * clients
    recording = threading.Event()

    def on_peer(sample) -> None:
        if recording.is_set():
            lat_peer.append(time.time_ns() - json.loads(sample.payload.to_bytes())["put_ns"])

    sub = session.declare_subscriber(f"oceano/{FLEET}/vessel/*/state", on_peer)
    stop = asyncio.Event()
    gate: list[int] = []  # web latencies before the window are dropped
    auth = {"Authorization": f"Bearer {token}"}
    tasks = [
        asyncio.ensure_future(web_client(port, token, gate, counts, i, stop))
        for i in range(clients)
    ]
    stalled = stalled_socket(port, token) if slow else None
    await asyncio.sleep(2.0)  # connected, snapshots taken
    # The stalled socket first fills its kernel buffers (up to tcp_wmem's 4 MiB, some 30 s of
    # this fleet); only then does the server's sender wait and its outbox coalesce.
    waited = 0.0
    while slow and waited < 60.0:
        async with aiohttp.ClientSession(headers=auth) as http:
            if (await (await http.get(f"http://127.0.0.1:{port}/stats")).json()).get("stalled"):
                break
        await asyncio.sleep(1.0)
        waited += 1.0
    gate.clear()
    counts[:] = [0] * clients
    recording.set()
    c0, w0 = cpu_s(pid), time.monotonic()
    await asyncio.sleep(seconds)
    cpu = (cpu_s(pid) - c0) / (time.monotonic() - w0)
    recording.clear()
    lat_web = list(gate)
    async with aiohttp.ClientSession(headers=auth) as http:
        stats = await (await http.get(f"http://127.0.0.1:{port}/stats")).json()
    stop.set()
    await asyncio.gather(*tasks, return_exceptions=True)
    sub.undeclare()
    if stalled is not None:
        stalled.close()
    web, peer = np.array(lat_web) / 1e6, np.array(lat_peer) / 1e6
    return {
        "web_p50_ms": float(np.percentile(web, 50)),
        "web_p99_ms": float(np.percentile(web, 99)),
        "peer_p50_ms": float(np.percentile(peer, 50)),
        "peer_p99_ms": float(np.percentile(peer, 99)),
        "per_client_vs_peer": min(counts) / max(1, len(peer)),
        "cpu_core": cpu,
        "pending": stats.get("max_pending", 0),
        "stalled": stats.get("stalled", 0),
        "waited_s": waited,
    }


def run(args) -> None:
    zport = free_tcp_port()
    bus = FleetBus(BusConfig(fleet=FLEET, listen=(f"tcp/127.0.0.1:{zport}",))).open()
    stop = threading.Event()
    pub = threading.Thread(
        target=publisher, args=(bus, args.vessels, args.rate_hz, stop), daemon=True
    )
    pub.start()
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    print(
        f"{args.vessels} vessels x {args.rate_hz:g} Hz = "
        f"{args.vessels * args.rate_hz:.0f} states/s; {args.clients} web clients; "
        f"{args.seconds:g} s a phase; peer: a Zenoh subscriber on the router"
    )
    print(
        f"{'max-rate':>8} {'phase':>5} {'web p50':>8} {'web p99':>8} {'peer p99':>8} "
        f"{'added p99':>9} {'ratio':>6} {'recv/peer':>9} {'cpu':>5} {'max pending':>11} "
        f"{'stalled':>7}"
    )
    try:
        for rate in args.max_rate:
            port = free_tcp_port()
            proc = subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "gcs.cli",
                    "web",
                    "--connect",
                    f"tcp/127.0.0.1:{zport}",
                    "--fleet",
                    FLEET,
                    "--listen",
                    f"127.0.0.1:{port}",
                    "--max-rate",
                    str(rate),
                ],
                cwd=REPO,
                env=env,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                text=True,
            )
            try:
                line = proc.stdout.readline()
                found = re.search(r"at http://\S+\?token=(\S+)", line)
                assert found, line
                for slow in (False, True):
                    r = asyncio.run(
                        phase(
                            port,
                            found.group(1),
                            bus.session,
                            args.clients,
                            args.seconds,
                            slow,
                            proc.pid,
                        )
                    )
                    print(
                        f"{rate:>8g} {'slow' if slow else 'fast':>5} "
                        f"{r['web_p50_ms']:>6.1f}ms {r['web_p99_ms']:>6.1f}ms "
                        f"{r['peer_p99_ms']:>6.1f}ms "
                        f"{r['web_p99_ms'] - r['peer_p99_ms']:>7.1f}ms "
                        f"{r['web_p99_ms'] / max(r['peer_p99_ms'], 1e-3):>6.1f} "
                        f"{r['per_client_vs_peer']:>9.2f} "
                        f"{100 * r['cpu_core']:>4.0f}% {r['pending']:>11d} {r['stalled']:>7d}",
                        flush=True,
                    )
            finally:
                proc.terminate()
                proc.wait(timeout=15)
    finally:
        stop.set()
        pub.join()
        bus.close()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--vessels", type=int, default=100)
    p.add_argument("--rate-hz", type=float, default=5.0)
    p.add_argument("--clients", type=int, default=10)
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--max-rate", type=float, nargs="+", default=[20.0, 200.0])
    run(p.parse_args())


if __name__ == "__main__":
    main()
