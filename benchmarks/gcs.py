"""GCS under synthetic fleet load: frame arrival to Zenoh publication latency, CPU, loss.

    python benchmarks/gcs.py [--vessels 1000] [--rate 5] [--batch 5] [--seconds 20]

Starts ``oceano gcs`` as its own process (embedded Zenoh router, no tlog), sends every
vessel's OCEANO_SAMPLE_BATCH frames over UDP on loopback from this process, and subscribes to
the fused states over Zenoh from a subscriber process of its own. Every frame is encoded
before the run, its last sample stamped with its planned send time; the latency of a frame is
the Zenoh arrival time of the state fused from that sample minus the moment the frame was
actually sent: UDP, parsing, fusion and the Zenoh hop together.

One MAVLink network holds at most 254 system ids, so the vessels are spread over
``ceil(vessels / 250)`` networks, one UDP link each (``--link udpin:...?network=N``), as a
fleet of that size would run one radio channel per network.
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(
    0, str(Path(__file__).resolve().parents[1])
)  # the repository, before benchmarks/gcs.py

import numpy as np
from fleet_load import EPOCH_S, PER_NETWORK, batch, cpu_s, start_gcs, stop

from dialect.stream import Encoder
from gcs.vessel_id import vessel_id

# The subscriber writes each state's figures as it arrives (a run of minutes would leave it
# millions of payloads to decode at the end, more than any timeout), and closes the file on SIGTERM.
SUBSCRIBER = """
import json, signal, sys, threading, time, zenoh
from gcs.bus import BusConfig
conf = BusConfig.client((sys.argv[1],), fleet="bench").to_zenoh()
out, lock = open(sys.argv[2], "w"), threading.Lock()
def on_state(sample):
    recv = time.time()
    p = json.loads(sample.payload.to_bytes())
    with lock:
        if not out.closed:
            out.write(f"{p['vessel']} {p['t_s']} {recv} {p['wall_s']}\\n")
def finish(*_):
    with lock:
        out.close()
    sys.exit(0)
signal.signal(signal.SIGTERM, finish)
with zenoh.open(conf) as session:
    session.declare_subscriber("oceano/bench/vessel/*/state", on_state)
    while True:
        time.sleep(1)
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "--vessels", type=int, default=1000, help="250 per MAVLink network (one UDP link each)"
    )
    ap.add_argument("--rate", type=float, default=5.0, help="samples per second per vessel")
    ap.add_argument("--batch", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=20.0)
    args = ap.parse_args()
    if not 1 <= args.vessels <= PER_NETWORK * 100:
        raise SystemExit(f"--vessels: 1 to {PER_NETWORK * 100}")
    networks = -(-args.vessels // PER_NETWORK)
    period_ms = int(1000 / args.rate)
    batch_period = args.batch / args.rate
    rng = np.random.default_rng(0)
    noise = iter(
        rng.normal(
            0, 0.5, (args.vessels * args.batch * int(args.seconds * args.rate / args.batch + 1), 2)
        )
    )
    # vessel i is system (i % 250) + 1 on network i // 250
    vessels = [(divmod(i, PER_NETWORK)) for i in range(args.vessels)]
    encs = [Encoder(k + 1, 1) for _, k in vessels]
    # The vessels spread over the cycle, as a link plan's slots would; the generator only sends.
    cycles = int(args.seconds / batch_period)
    plan = []
    for c in range(cycles):
        for i, (network, k) in enumerate(vessels):
            offset_s = c * batch_period + i * batch_period / args.vessels
            end_ms = int(round((offset_s + EPOCH_S) * 1000))
            frame = encs[i].encode(batch(i + 1, end_ms, args.batch, period_ms, noise))
            plan.append((offset_s, vessel_id(network, k + 1), end_ms, frame, network))
    # The subscriber is a process of its own, as a console is: its Python never competes with
    # the load generator's for the interpreter lock, so the tail is the GCS's and Zenoh's.
    out_file = Path(tempfile.gettempdir()) / f"oceano-bench-{os.getpid()}.txt"
    sent_wall: dict[tuple[int, int], float] = {}
    sent_samples = 0
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 22)
    gcs, ports, zport = start_gcs(args.vessels)
    procs = [gcs]
    try:  # every process started is stopped, whatever happens
        sub = subprocess.Popen(
            [sys.executable, "-c", SUBSCRIBER, f"tcp/127.0.0.1:{zport}", str(out_file)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        procs.append(sub)
        cpu0, main0 = cpu_s(gcs.pid), cpu_s(gcs.pid, gcs.pid)
        time.sleep(1.5)
        gen0, sub0 = time.process_time(), cpu_s(sub.pid)
        start = time.monotonic()
        for offset_s, vid, end_ms, frame, network in plan:
            delay = start + offset_s - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            sent_wall[(vid, end_ms)] = time.time()
            sock.sendto(frame, ("127.0.0.1", ports[network]))
            sent_samples += args.batch
        gen_cpu = time.process_time() - gen0
        time.sleep(2.0)
        cpu, main_cpu = cpu_s(gcs.pid) - cpu0, cpu_s(gcs.pid, gcs.pid) - main0
        sub_cpu = cpu_s(sub.pid) - sub0
    finally:
        stop(*reversed(procs))
        sock.close()
    latencies, in_gcs, sent_at, received = [], [], [], 0
    for line in out_file.read_text().splitlines():
        vid, t_s, recv, published = line.split()
        received += 1
        sent = sent_wall.get((int(vid), round(float(t_s) * 1000)))
        if sent is not None:  # the state of a batch's last sample
            latencies.append(float(recv) - sent)
            in_gcs.append(float(published) - sent)
            sent_at.append(float(t_s) - EPOCH_S)
    out_file.unlink()
    lat = np.array(latencies) * 1000
    sent_at = np.array(sent_at)
    print(
        f"load: {args.vessels} vessels on {networks} networks x {args.rate:g} Hz "
        f"in batches of {args.batch} over UDP for {args.seconds:g} s "
        "(one datagram per vessel per batch, slots spread over the cycle)"
    )
    print(
        f"samples sent {sent_samples}, states received over Zenoh {received}, "
        f"lost {max(0, sent_samples - received)} "
        f"({max(0, sent_samples - received) / sent_samples:.2%})"
    )
    if lat.size:
        print(
            f"arrival -> Zenoh publication latency: p50 {np.percentile(lat, 50):.2f} ms, "
            f"p99 {np.percentile(lat, 99):.2f} ms, max {lat.max():.2f} ms (n={lat.size})"
        )
        gcs_lat = np.array(in_gcs) * 1000  # to the put, by the GCS's wall_s stamp (same clock)
        print(
            f"  of which in the GCS (send -> put): p50 {np.percentile(gcs_lat, 50):.2f} ms, "
            f"p99 {np.percentile(gcs_lat, 99):.2f} ms, max {gcs_lat.max():.2f} ms; Zenoh and the "
            f"subscriber the rest"
        )
        print(
            "per second of the run (s: p50 / p99 ms):  "
            + "  ".join(
                f"{k}: {np.percentile(lat[w], 50):.1f} / {np.percentile(lat[w], 99):.1f}"
                for k in range(int(np.ceil(sent_at.max())) + 1)
                if (w := (sent_at >= k) & (sent_at < k + 1)).any()
            )
        )
    span = args.seconds + 2.5
    print(
        f"GCS CPU: {cpu:.1f} s over {span:.1f} s = {cpu / span:.0%} of one core "
        f"(the Python thread {main_cpu / span:.0%}, "
        f"zenoh's threads {(cpu - main_cpu) / span:.0%}); "
        f"load generator {gen_cpu / args.seconds:.0%}, subscriber {sub_cpu / span:.0%} of one core"
    )


if __name__ == "__main__":
    main()
