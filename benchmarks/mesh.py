"""Several GCS processes on one Zenoh mesh against one GCS with the whole fleet, on one machine.

``mesh``: 4 GCS processes, each with 250 vessels on its own network at 5 Hz (GCS 0 is the Zenoh
router, the others join it as peers, each claims its network on the bus, :mod:`gcs.mesh`);
``single``: one GCS process with all 1 000 vessels at 5 Hz. Either way one subscriber process
(a console's client session on the router) takes every vessel's ``state``. The vessels are
synthetic: each GCS process puts state payloads through its :class:`gcs.bus.FleetBus` (the GCS's
bus layer: cached publishers, encode once, latest-value store), spread over each 0.2 s period,
each stamped with its put time (``wall_s``). It prints, per setup, the share of puts the
subscriber received, the put-to-subscriber latency (p50, p99), and the CPU each process used
(% of one core), then the mesh's figures as ratios of the single GCS's.

Run: ``python benchmarks/mesh.py`` (about 50 s; ``--seconds`` sets each run's length).
Processes are this script with ``--role``; they take ``go``/``stop`` on stdin and answer one
JSON line.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import threading
import time
from pathlib import Path

# Run as a script, this folder comes first on sys.path, and its gcs.py would hide the gcs package:
# the repository goes before it.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gcs.demo import free_tcp_port

FLEET = "bench"
RATE_HZ = 5.0
SLICES = 10  # puts of a period spread over this many slices


def _state(vid: int, network: int, n: int) -> dict:
    # about what the GCS core puts for a fused state (~350 bytes)
    return {
        "fleet": FLEET,
        "vessel": vid,
        "network": network,
        "sysid": vid % 1000,
        "kind": "oceano",
        "t_s": 1234.5 + n * 0.2,
        "x_m": 1532.25 + vid,
        "y_m": -812.5 - vid,
        "lat_deg": 57.0481234,
        "lon_deg": 9.9198765,
        "speed_mps": 1.98,
        "heading_rad": 0.7853981,
        "yaw_rate_radps": 0.0012,
        "sigma_pos_m": 0.41,
        "sigma_x_m": 0.40,
        "sigma_y_m": 0.42,
        "heading_sigma_rad": 0.015,
        "mission": {
            "path_id": 3,
            "current_index": 12,
            "total": 40,
            "held_end": 30,
            "progress": 0.3,
        },
    }


# ------------------------------------------------------------------------- roles
def _gcs(
    index: int, networks: int, vessels: int, listen: str | None, connect: str | None, seconds: float
) -> None:
    """A GCS process's bus: claims its networks, then puts ``vessels`` states at 5 Hz for
    ``seconds``."""
    from gcs.bus import BusConfig, FleetBus
    from gcs.mesh import MeshRole, MeshShell

    cfg = (
        BusConfig(fleet=FLEET, listen=(listen,))
        if listen
        else BusConfig(fleet=FLEET, mode="peer", connect=(connect,), listen=())
    )
    nets = list(range(index * networks, (index + 1) * networks))
    per_net = vessels // networks
    vids = [n * 1000 + s for n in nets for s in range(1, per_net + 1)]
    with FleetBus(cfg) as bus:
        shell = MeshShell(bus, MeshRole(f"gcs{index}", frozenset(nets)))
        shell.open()
        print("ready", flush=True)
        sys.stdin.readline()
        period = 1.0 / RATE_HZ
        slices = [vids[i::SLICES] for i in range(SLICES)]
        puts = 0
        cpu0, t0 = time.process_time(), time.monotonic()
        k = 0
        while time.monotonic() - t0 < seconds:
            due = t0 + k * period / SLICES
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            n = k // SLICES
            for vid in slices[k % SLICES]:
                payload = _state(vid, vid // 1000, n)
                payload["wall_s"] = time.time()
                bus.put_state(vid, payload)
                puts += 1
            k += 1
        cpu, wall = time.process_time() - cpu0, time.monotonic() - t0
        print(json.dumps({"puts": puts, "cpu_pct": 100.0 * cpu / wall, "wall_s": wall}), flush=True)
        sys.stdin.readline()
        shell.close()


def _subscriber(connect: str) -> None:
    import zenoh

    from gcs.bus import BusConfig
    from gcs.mesh import owners

    lat: list[float] = []
    lock = threading.Lock()
    counting = threading.Event()

    def on_sample(sample) -> None:
        now = time.time()
        if not counting.is_set():
            return
        sent = json.loads(sample.payload.to_bytes()).get("wall_s")
        with lock:
            lat.append(now - sent)

    with zenoh.open(BusConfig.client((connect,), fleet=FLEET).to_zenoh()) as session:
        session.declare_subscriber(f"oceano/{FLEET}/vessel/*/state", on_sample)
        list(
            session.get(f"oceano/{FLEET}/vessel/*/link", timeout=5)
        )  # declared at the router first
        print("ready", flush=True)
        sys.stdin.readline()
        counting.set()
        cpu0, t0 = time.process_time(), time.monotonic()
        sys.stdin.readline()
        cpu, wall = time.process_time() - cpu0, time.monotonic() - t0
        with lock:
            got = sorted(lat)
        owned = owners(session, FLEET)
        q = (
            (lambda p: got[min(len(got) - 1, int(p * len(got)))] * 1000.0)
            if got
            else (lambda p: float("nan"))
        )
        print(
            json.dumps(
                {
                    "received": len(got),
                    "p50_ms": q(0.50),
                    "p99_ms": q(0.99),
                    "cpu_pct": 100.0 * cpu / wall,
                    "owners": len(owned),
                }
            ),
            flush=True,
        )


# ------------------------------------------------------------------------- driver
def _spawn(*args: str) -> subprocess.Popen:
    proc = subprocess.Popen(
        [sys.executable, str(Path(__file__).resolve()), *args],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    line = proc.stdout.readline().strip()
    if line != "ready":
        proc.kill()
        raise RuntimeError(f"{args[:2]} did not start: {line!r}")
    return proc


def _say(proc: subprocess.Popen, word: str) -> None:
    proc.stdin.write(word + "\n")
    proc.stdin.flush()


def run(processes: int, vessels: int, seconds: float) -> dict:
    """One setup: ``processes`` GCS processes sharing ``vessels`` (250 per network) for
    ``seconds``."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    per = vessels // processes
    networks = max(1, per // 250)
    gcs = [
        _spawn(
            "--role",
            "gcs",
            "--index",
            "0",
            "--networks",
            str(networks),
            "--vessels",
            str(per),
            "--listen",
            endpoint,
            "--seconds",
            str(seconds),
        )
    ]
    for i in range(1, processes):
        gcs.append(
            _spawn(
                "--role",
                "gcs",
                "--index",
                str(i),
                "--networks",
                str(networks),
                "--vessels",
                str(per),
                "--connect",
                endpoint,
                "--seconds",
                str(seconds),
            )
        )
    sub = _spawn("--role", "subscriber", "--connect", endpoint)
    time.sleep(1.0)  # the peers' routes settle
    _say(sub, "go")
    for p in gcs:
        _say(p, "go")
    results = [json.loads(p.stdout.readline()) for p in gcs]
    time.sleep(0.5)  # the last puts drain
    _say(sub, "stop")
    seen = json.loads(sub.stdout.readline())
    for p in gcs:
        _say(p, "stop")
    for p in [*gcs, sub]:
        p.wait(20)
    puts = sum(r["puts"] for r in results)
    return {
        "processes": processes,
        "vessels": vessels,
        "puts": puts,
        "delivered": seen["received"] / puts,
        "p50_ms": seen["p50_ms"],
        "p99_ms": seen["p99_ms"],
        "owners": seen["owners"],
        "gcs_cpu_pct": [round(r["cpu_pct"], 1) for r in results],
        "subscriber_cpu_pct": seen["cpu_pct"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--role", choices=("gcs", "subscriber"))
    parser.add_argument("--index", type=int, default=0)
    parser.add_argument("--networks", type=int, default=1)
    parser.add_argument("--vessels", type=int, default=1000)
    parser.add_argument("--listen")
    parser.add_argument("--connect")
    parser.add_argument(
        "--seconds", type=float, default=15.0, help="length of each run (s, default 15)"
    )
    args = parser.parse_args()
    if args.role == "gcs":
        _gcs(args.index, args.networks, args.vessels, args.listen, args.connect, args.seconds)
        return
    if args.role == "subscriber":
        _subscriber(args.connect)
        return
    mesh = run(4, 1000, args.seconds)
    single = run(1, 1000, args.seconds)
    print(f"{1000} vessels at {RATE_HZ:g} Hz for {args.seconds:g} s, one subscriber process:")
    print(
        "setup            puts   delivered  p50 ms  p99 ms  owners  "
        "GCS CPU % (each)        subscriber CPU %"
    )
    for name, r in (("4 GCS x 250", mesh), ("1 GCS x 1000", single)):
        print(
            f"{name:<14} {r['puts']:>6}   {r['delivered']:9.4f}  {r['p50_ms']:6.2f}  "
            f"{r['p99_ms']:6.1f}  {r['owners']:>6}  "
            f"{', '.join(f'{c:.1f}' for c in r['gcs_cpu_pct']):<22}  "
            f"{r['subscriber_cpu_pct']:.1f}"
        )
    print(
        f"mesh / single: delivered {mesh['delivered'] / single['delivered']:.3f}, "
        f"p50 {mesh['p50_ms'] / single['p50_ms']:.2f}, "
        f"p99 {mesh['p99_ms'] / single['p99_ms']:.2f}, "
        f"largest GCS CPU {max(mesh['gcs_cpu_pct']) / max(single['gcs_cpu_pct']):.2f}, "
        f"total GCS CPU {sum(mesh['gcs_cpu_pct']) / sum(single['gcs_cpu_pct']):.2f}"
    )


if __name__ == "__main__":
    main()
