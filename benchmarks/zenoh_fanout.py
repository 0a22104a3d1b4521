"""Fan-out of fleet state to K consoles: FleetBus (zenoh router) against two peers.

One process publishes the state of ``--vessels`` vessels at ``--rate-hz`` per vessel for
``--seconds`` to K subscriber processes (K = 1, 3, 10 by default), three ways:

- ``bus``: :class:`gcs.bus.FleetBus` in router mode, clients subscribed to
  ``oceano/bench/vessel/*/state`` (encode once, cached publishers, congestion control drop);
- ``zenoh-raw``: the same router session, ``session.put(key, json)`` without the bus
  (no cached publisher, no latest-value store, no timestamp);
- ``udp``: the same JSON, ``sendto`` once per subscriber on a plain UDP socket (the
  "write your own fan-out" peer: no routing, no late-joiner query, no liveliness).

It prints, per K and method, the fraction of puts each subscriber received (mean and
minimum over subscribers) and the publisher's wall time per put (JSON encoding included),
then the ratios of the bus to each peer. Run: ``python benchmarks/zenoh_fanout.py``.
Subscribers are this same script with ``--role``; they count in a callback (zenoh) or a
``recv`` loop (UDP) and report their count on stdin's ``stop``.
"""

from __future__ import annotations

import argparse
import json
import math
import socket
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


def _state(sysid: int, n: int) -> dict:
    # Roughly what the GCS puts: fused state plus a covariance summary, ~330 bytes.
    return {
        "sysid": sysid,
        "n": n,
        "kind": "oceano",
        "t_s": 1234.5 + n * 0.01,
        "x_m": 1532.25 + sysid,
        "y_m": -812.5 - sysid,
        "lat_deg": 57.0481234,
        "lon_deg": 9.9198765,
        "speed_mps": 1.98,
        "heading_rad": 0.7853981,
        "yaw_rate_radps": 0.0012,
        "vx_mps": 1.40,
        "vy_mps": 1.40,
        "sigma_pos_m": 0.41,
        "sigma_x_m": 0.40,
        "sigma_y_m": 0.42,
        "heading_sigma_rad": 0.015,
        "mission_index": 12,
        "mission_total": 40,
        "nis": 2.7,
        "masked": 0,
    }


# ------------------------------------------------------------------ subscriber roles


def _zenoh_subscriber(connect: str) -> None:
    import zenoh

    from gcs.bus import BusConfig

    count = [0]
    lock = threading.Lock()

    def on_sample(_sample) -> None:
        with lock:
            count[0] += 1

    with zenoh.open(BusConfig.client((connect,), fleet=FLEET).to_zenoh()) as session:
        session.declare_subscriber(f"oceano/{FLEET}/vessel/*/state", on_sample)
        # Round trip through the router: our subscriber is declared there before "ready".
        list(session.get(f"oceano/{FLEET}/vessel/*/link", timeout=5))
        print("ready", flush=True)
        sys.stdin.readline()
        with lock:
            print(json.dumps({"count": count[0]}), flush=True)


def _udp_subscriber() -> None:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
    sock.bind(("127.0.0.1", 0))
    count = [0]
    stop = threading.Event()

    def pump() -> None:
        sock.settimeout(0.2)
        while not stop.is_set():
            try:
                sock.recv(65536)
                count[0] += 1
            except TimeoutError:
                pass

    thread = threading.Thread(target=pump, daemon=True)
    thread.start()
    print(f"ready {sock.getsockname()[1]}", flush=True)
    sys.stdin.readline()
    stop.set()
    thread.join()
    print(json.dumps({"count": count[0]}), flush=True)


# ------------------------------------------------------------------ publisher side


def _spawn(role: str, *extra: str) -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen(
        [sys.executable, str(Path(__file__).resolve()), "--role", role, *extra],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    line = proc.stdout.readline().split()
    if not line or line[0] != "ready":
        raise RuntimeError(f"subscriber {role} did not start: {line}")
    return proc, (line[1] if len(line) > 1 else "")


def _collect(procs: list[subprocess.Popen]) -> list[int]:
    counts = []
    for proc in procs:
        proc.stdin.write("stop\n")
        proc.stdin.flush()
        counts.append(json.loads(proc.stdout.readline())["count"])
        proc.wait(10)
    return counts


def _paced(n_vessels: int, rate_hz: float, seconds: float, put) -> tuple[int, float, float]:
    """Call ``put(sysid, n)`` for every vessel ``rate_hz`` times a second.

    Returns the number of puts, the time spent inside them and the elapsed time (s).
    """
    rounds = int(rate_hz * seconds)
    spent = 0.0
    start = time.perf_counter()
    for n in range(rounds):
        target = start + n / rate_hz
        now = time.perf_counter()
        if target > now:
            time.sleep(target - now)
        t0 = time.perf_counter()
        for sysid in range(1, n_vessels + 1):
            put(sysid, n)
        spent += time.perf_counter() - t0
    return rounds * n_vessels, spent, time.perf_counter() - start


def run_once(
    method: str, k: int, n_vessels: int, rate_hz: float, seconds: float, drain_s: float
) -> dict:
    """One method with ``k`` subscriber processes; returns delivered fractions and cost."""
    from gcs.bus import BusConfig, FleetBus, encode_payload

    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    with FleetBus(BusConfig(fleet=FLEET, listen=(endpoint,))) as bus:
        procs: list[subprocess.Popen] = []
        try:
            if method == "udp":
                ports = []
                for _ in range(k):
                    proc, port = _spawn("usub")
                    procs.append(proc)
                    ports.append(("127.0.0.1", int(port)))
                sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

                def put(sysid: int, n: int) -> None:
                    data, _ = encode_payload("state", _state(sysid, n))
                    for addr in ports:
                        try:
                            sock.sendto(data, addr)
                        except BlockingIOError:  # a full socket buffer: dropped, as zenoh
                            pass

                sock.setblocking(False)
            else:
                for _ in range(k):
                    procs.append(_spawn("zsub", "--connect", endpoint)[0])
                session = bus.session
                keys = {s: bus.key(s, "state") for s in range(1, n_vessels + 1)}
                if method == "bus":

                    def put(sysid: int, n: int) -> None:
                        bus.put_state(sysid, _state(sysid, n))
                else:

                    def put(sysid: int, n: int) -> None:
                        data, _ = encode_payload("state", _state(sysid, n))
                        session.put(keys[sysid], data)

            puts, spent, elapsed = _paced(n_vessels, rate_hz, seconds, put)
            time.sleep(drain_s)  # let the last samples arrive before asking for counts
            counts = _collect(procs)
        finally:
            for proc in procs:
                if proc.poll() is None:
                    proc.kill()
                    proc.wait(10)
    fractions = [c / puts for c in counts] or [math.nan]  # K = 0: the publisher alone
    return {
        "method": method,
        "k": k,
        "puts": puts,
        "us_per_put": 1e6 * spent / puts,
        "puts_per_s": puts / elapsed,
        "delivered_mean": sum(fractions) / len(fractions),
        "delivered_min": min(fractions),
    }


def main(
    subs: list[int], n_vessels: int, rate_hz: float, seconds: float, drain_s: float
) -> list[dict]:
    results = []
    print(
        f"{n_vessels} vessels x {rate_hz:g} Hz = {n_vessels * rate_hz:g} puts/s for "
        f"{seconds:g} s; payload ~{len(json.dumps(_state(1, 1), separators=(',', ':')))} B"
    )
    print(
        f"{'K':>3} {'method':<10} {'puts':>7} {'puts/s':>7} {'us/put':>8} {'deliv mean':>10} "
        f"{'deliv min':>9}"
    )
    for k in subs:
        row = {}
        for method in ("bus", "zenoh-raw", "udp"):
            r = run_once(method, k, n_vessels, rate_hz, seconds, drain_s)
            row[method] = r
            results.append(r)
            print(
                f"{k:>3} {method:<10} {r['puts']:>7} {r['puts_per_s']:>7.0f} "
                f"{r['us_per_put']:>8.2f} "
                f"{r['delivered_mean']:>10.4f} {r['delivered_min']:>9.4f}",
                flush=True,
            )
        bus, raw, udp = row["bus"], row["zenoh-raw"], row["udp"]
        if k == 0:
            continue
        print(
            f"{k:>3} ratio      bus/zenoh-raw cost {bus['us_per_put'] / raw['us_per_put']:.2f}x, "
            f"bus/udp cost {bus['us_per_put'] / udp['us_per_put']:.2f}x, "
            f"bus/udp delivered {bus['delivered_mean'] / max(udp['delivered_mean'], 1e-9):.3f}",
            flush=True,
        )
    return results


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--role", choices=("zsub", "usub"), default=None, help=argparse.SUPPRESS)
    parser.add_argument("--connect", default=None, help=argparse.SUPPRESS)
    parser.add_argument(
        "--subs",
        default="0,1,3,10",
        help="subscriber counts K (default 0,1,3,10; 0: the publisher alone)",
    )
    parser.add_argument("--vessels", type=int, default=100, help="vessels (default 100)")
    parser.add_argument(
        "--rate-hz",
        type=float,
        default=50.0,
        help="state puts per vessel per second (default 50; the GCS does 5)",
    )
    parser.add_argument("--seconds", type=float, default=2.0, help="publishing time (default 2)")
    parser.add_argument(
        "--drain",
        type=float,
        default=0.5,
        help="wait after publishing before reading counts (default 0.5 s)",
    )
    args = parser.parse_args()
    if args.role == "zsub":
        _zenoh_subscriber(args.connect)
    elif args.role == "usub":
        _udp_subscriber()
    else:
        main(
            [int(k) for k in args.subs.split(",")],
            args.vessels,
            args.rate_hz,
            args.seconds,
            args.drain,
        )
