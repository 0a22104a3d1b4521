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
import sys
from pathlib import Path

# This file's name would hide the gcs package when run as a script.
sys.path = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import socket
import subprocess
import tempfile
import time

import numpy as np

from dialect.messages import SampleBatch, Valid, VesselSample
from dialect.stream import Encoder
from gcs.demo import free_tcp_port, free_udp_port
from gcs.vessel_id import vessel_id

SUBSCRIBER = """
import signal, sys, time, zenoh
from gcs.bus import BusConfig
conf = BusConfig.client((sys.argv[1],), fleet="bench").to_zenoh()
got = []
def on_state(sample):  # keep the callback light: decoded after the run
    got.append((sample.payload.to_bytes(), time.time()))
def finish(*_):
    import json
    with open(sys.argv[2], "w") as out:
        for data, recv in got:
            p = json.loads(data)
            out.write(f"{p['vessel']} {p['t_s']} {recv} {p['wall_s']}\\n")
    sys.exit(0)
signal.signal(signal.SIGTERM, finish)
with zenoh.open(conf) as session:
    session.declare_subscriber("oceano/bench/vessel/*/state", on_state)
    while True:
        time.sleep(1)
"""
PER_NETWORK = 250
EPOCH_S = 10.0  # sample clocks start 10 s before the run, so a batch's first sample time is positive


def _cpu_s(pid: int, task: int | None = None) -> float:
    """CPU seconds of a process (or of one of its threads, ``task``)."""
    path = f"/proc/{pid}/stat" if task is None else f"/proc/{pid}/task/{task}/stat"
    with open(path) as f:
        parts = f.read().rsplit(")", 1)[1].split()
    return (int(parts[11]) + int(parts[12])) / os.sysconf("SC_CLK_TCK")


def _wait_started(pid: int, timeout_s: float = 60.0) -> None:
    """Wait until the GCS has finished starting (imports, kernel load): its CPU goes idle."""
    end = time.monotonic() + timeout_s
    time.sleep(0.5)
    while time.monotonic() < end:
        before = _cpu_s(pid)
        time.sleep(0.3)
        if _cpu_s(pid) - before < 0.03:
            return
    raise SystemExit(f"the GCS (pid {pid}) was still busy starting after {timeout_s:g} s")


def _batch(n: int, end_ms: int, batch: int, period_ms: int, rng) -> SampleBatch:
    samples = []
    for k in range(batch):
        t = end_ms - (batch - 1 - k) * period_ms
        x = 10.0 * n + 0.4 * t / 1000
        samples.append(VesselSample(t, x + rng.normal(0, 0.5), 5.0 + rng.normal(0, 0.5), 0.4, 0.0, 0.0, 0.0,
                                    0.0, 0.0, Valid.ALL))
    return SampleBatch(tuple(samples))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--vessels", type=int, default=1000, help="250 per MAVLink network (one UDP link each)")
    ap.add_argument("--rate", type=float, default=5.0, help="samples per second per vessel")
    ap.add_argument("--batch", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=20.0)
    args = ap.parse_args()
    if not 1 <= args.vessels <= PER_NETWORK * 100:
        raise SystemExit(f"--vessels: 1 to {PER_NETWORK * 100}")
    networks = -(-args.vessels // PER_NETWORK)
    ports, zport = [free_udp_port() for _ in range(networks)], free_tcp_port()
    links = [a for n, port in enumerate(ports) for a in ("--link", f"udpin:127.0.0.1:{port}?network={n}")]
    gcs = subprocess.Popen([sys.executable, "-m", "gcs.cli", "gcs", *links,
                            "--zenoh-listen", f"tcp/127.0.0.1:{zport}", "--fleet", "bench", "--lost-after", "30"],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _wait_started(gcs.pid)
    period_ms = int(1000 / args.rate)
    batch_period = args.batch / args.rate
    # The subscriber is a process of its own, as a console is: its Python never competes with
    # the load generator's for the interpreter lock, so the tail is the GCS's and Zenoh's.
    out_file = Path(tempfile.gettempdir()) / f"oceano-bench-{os.getpid()}.txt"
    sub = subprocess.Popen([sys.executable, "-c", SUBSCRIBER, f"tcp/127.0.0.1:{zport}", str(out_file)],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rng = np.random.default_rng(0)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 22)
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
            frame = encs[i].encode(_batch(i + 1, end_ms, args.batch, period_ms, rng))
            plan.append((offset_s, vessel_id(network, k + 1), end_ms, frame, ("127.0.0.1", ports[network])))
    sent_wall: dict[tuple[int, int], float] = {}
    sent_samples = 0
    cpu0, main0 = _cpu_s(gcs.pid), _cpu_s(gcs.pid, gcs.pid)
    try:
        time.sleep(1.5)
        gen0, sub0 = time.process_time(), _cpu_s(sub.pid)
        start = time.monotonic()
        for offset_s, vid, end_ms, frame, dest in plan:
            delay = start + offset_s - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            sent_wall[(vid, end_ms)] = time.time()
            sock.sendto(frame, dest)
            sent_samples += args.batch
        gen_cpu = time.process_time() - gen0
        time.sleep(2.0)
    finally:
        cpu, main_cpu = _cpu_s(gcs.pid) - cpu0, _cpu_s(gcs.pid, gcs.pid) - main0
        sub_cpu = _cpu_s(sub.pid) - sub0
        sub.terminate()
        sub.wait(10)
        gcs.terminate()
        gcs.wait(10)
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
    print(f"load: {args.vessels} vessels on {networks} networks x {args.rate:g} Hz in batches of {args.batch} over UDP "
          f"for {args.seconds:g} s (one datagram per vessel per batch, slots spread over the cycle)")
    print(f"samples sent {sent_samples}, states received over Zenoh {received}, "
          f"lost {max(0, sent_samples - received)} ({max(0, sent_samples - received) / sent_samples:.2%})")
    if lat.size:
        print(f"arrival -> Zenoh publication latency: p50 {np.percentile(lat, 50):.2f} ms, "
              f"p99 {np.percentile(lat, 99):.2f} ms, max {lat.max():.2f} ms (n={lat.size})")
        gcs_lat = np.array(in_gcs) * 1000  # to the put, by the GCS's wall_s stamp (same clock)
        print(f"  of which in the GCS (send -> put): p50 {np.percentile(gcs_lat, 50):.2f} ms, "
              f"p99 {np.percentile(gcs_lat, 99):.2f} ms, max {gcs_lat.max():.2f} ms; Zenoh and the "
              f"subscriber the rest")
        print("per second of the run (s: p50 / p99 ms):  " + "  ".join(
            f"{k}: {np.percentile(lat[w], 50):.1f} / {np.percentile(lat[w], 99):.1f}"
            for k in range(int(np.ceil(sent_at.max())) + 1) if (w := (sent_at >= k) & (sent_at < k + 1)).any()))
    span = args.seconds + 2.5
    print(f"GCS CPU: {cpu:.1f} s over {span:.1f} s = {cpu / span:.0%} of one core "
          f"(the Python thread {main_cpu / span:.0%}, zenoh's threads {(cpu - main_cpu) / span:.0%}); "
          f"load generator {gen_cpu / args.seconds:.0%}, subscriber {sub_cpu / span:.0%} of one core")


if __name__ == "__main__":
    main()
