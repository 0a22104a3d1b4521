"""Wrong-password logins a second from one source, and what the login gate costs a console.

The GCS's embedded router with a users file on loopback, two ways:

- ``zenoh``: no gate (``logins_per_s=0``): zenoh's own listener, the peer;
- ``gate``: :class:`gcs.bus.gate.LoginGate` in front (its defaults: a burst of 5, then 1 a second;
  loopback not exempt here, so the flood counts).

First, ``--attempts`` logins with a wrong password from one source, as fast as one client process
can make them: attempts a second, and how many reached zenoh's password check. Then, for an
operator who logged in, the price of the relay: the round trip of ``--queries`` gets of the
latest values (median and 99th percentile, ms) and the fraction of ``--puts`` puts of ~330 bytes a
subscriber receives (with the rate it took them at: a loaded machine makes that figure noisy),
direct and through the gate. Ratios gate / zenoh at the end.
Run: ``python benchmarks/login_flood.py``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

# Run as a script, this folder comes first on sys.path, and its gcs.py would hide the gcs package:
# the repository goes before it.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gcs.bus import BusConfig, BusOpenError, FleetBus
from gcs.demo import free_tcp_port

FLEET = "bench"
STATE = {
    "sysid": 1,
    "t_s": 1234.5,
    "x_m": 1532.25,
    "y_m": -812.5,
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


def run(way: str, users: str, attempts: int, queries: int, puts: int) -> dict:
    import zenoh

    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    gate = {"logins_per_s": 0.0} if way == "zenoh" else {"login_exempt": ()}
    out: dict = {}
    with FleetBus(BusConfig(fleet=FLEET, listen=(endpoint,), users_file=users, **gate)) as bus:
        refused = 0
        t0 = time.perf_counter()
        for i in range(attempts):
            try:
                FleetBus(
                    BusConfig.client(
                        (endpoint,),
                        fleet=FLEET,
                        connect_timeout_s=0,
                        credentials=("operator", f"guess-{i}"),
                    )
                ).open().close()
            except BusOpenError:
                refused += 1
        out["flood_per_s"] = attempts / (time.perf_counter() - t0)
        out["refused"] = refused
        s = bus.stats()
        out["reached_zenoh"] = attempts if way == "zenoh" else s.sessions_admitted
        # the operator logs in from another source, as the flood's source is spent
        operator = endpoint if way == "zenoh" else f"{endpoint}#bind=127.0.0.2:0"
        cfg = BusConfig.client(
            (operator,), fleet=FLEET, connect_timeout_s=2.0, credentials=("operator", "op-pw")
        )
        bus.put(1, "state", STATE)
        with zenoh.open(cfg.to_zenoh()) as session:
            rtt = []
            for _ in range(queries):
                t = time.perf_counter()
                replies = list(session.get(f"oceano/{FLEET}/vessel/*/state", timeout=2.0))
                rtt.append((time.perf_counter() - t) * 1e3)
                assert replies and replies[0].ok is not None
            out["get_ms_median"] = statistics.median(rtt)
            out["get_ms_p99"] = sorted(rtt)[int(0.99 * (len(rtt) - 1))]
            got = [0]
            done = threading.Event()

            def on_sample(_sample) -> None:
                got[0] += 1
                if got[0] == puts:
                    done.set()

            sub = session.declare_subscriber(f"oceano/{FLEET}/vessel/*/state", on_sample)
            time.sleep(0.5)  # a benchmark, not a test: let the subscription reach the router
            t = time.perf_counter()
            for n in range(puts):
                bus.put(1, "state", dict(STATE, n=n))
            done.wait(10.0)
            out["puts_per_s"] = got[0] / (time.perf_counter() - t)
            out["delivered"] = got[0] / puts
            sub.undeclare()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--attempts", type=int, default=200)
    parser.add_argument("--queries", type=int, default=300)
    parser.add_argument("--puts", type=int, default=20000)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        users = Path(tmp) / "users.txt"
        users.write_text("operator:op-pw\n")
        users.chmod(0o600)
        results = {
            way: run(way, str(users), args.attempts, args.queries, args.puts)
            for way in ("zenoh", "gate")
        }
    keys = (
        "flood_per_s",
        "refused",
        "reached_zenoh",
        "get_ms_median",
        "get_ms_p99",
        "puts_per_s",
        "delivered",
    )
    print(f"{'':16}" + "".join(f"{k:>15}" for k in keys))
    for way, r in results.items():
        print(
            f"{way:16}"
            + "".join(f"{r[k]:>15.3f}" if isinstance(r[k], float) else f"{r[k]:>15}" for k in keys)
        )
    z, g = results["zenoh"], results["gate"]
    print(
        f"gate / zenoh: wrong passwords checked {g['reached_zenoh']}/{z['reached_zenoh']} "
        f"= {g['reached_zenoh'] / z['reached_zenoh']:.3f}; get round trip (median) "
        f"{g['get_ms_median'] / z['get_ms_median']:.2f}x, "
        f"p99 {g['get_ms_p99'] / z['get_ms_p99']:.2f}x; "
        f"puts delivered {g['delivered'] / z['delivered']:.3f}x"
    )


if __name__ == "__main__":
    main()
