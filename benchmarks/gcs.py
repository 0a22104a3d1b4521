"""GCS under synthetic fleet load: frame arrival to Zenoh publication latency, CPU, loss.

    python benchmarks/gcs.py [--vessels 1000] [--rate 5] [--batch 5] [--seconds 20]
                             [--no-summaries] [--cells-per-frame 31] [--frame-period 12]

Starts ``oceano gcs`` as its own process (embedded Zenoh router, no tlog), sends every
vessel's OCEANO_SAMPLE_BATCH frames over UDP on loopback from this process, and subscribes to
the fused states over Zenoh from a subscriber process of its own. Every frame is encoded
before the run, its last sample stamped with its planned send time; the latency of a frame is
the Zenoh arrival time of the state fused from that sample minus the moment the frame was
actually sent: UDP, parsing, fusion and the Zenoh hop together.

One MAVLink network holds at most 254 system ids, so the vessels are spread over
``ceil(vessels / 250)`` networks, one UDP link each (``--link udpin:...?network=N``), as a
fleet of that size would run one radio channel per network.

With summaries (the default; ``--no-summaries`` sends telemetry only) every vessel also sends
OCEANO_DEPTH_CELLS frames as a surveying boat's transmitter does (:mod:`fleet_load`: a frame of
``--cells-per-frame`` 5 m cells every ``--frame-period`` s, rows of 7 cells across a 120° swath
over 10 m of water at 2 m/s; the issue's budget of 8 B/s a boat), each boat's frames at a phase
of its own, over the cells of the bundled Limfjord survey area, and the GCS runs a ``[survey]``
there: the core decodes every vessel's frames, and the live grid merges those of the survey's
boats (a survey takes at most 64: its first 64 vessels). The first second is the one in which
the GCS finds the whole fleet; the script prints each second's p99 and the first second's
against a steady second's (the median of the per-second p99 from second 2 on).
"""

from __future__ import annotations

import argparse
import json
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
from fleet_load import (
    EPOCH_S,
    PER_NETWORK,
    SURVEY_BOATS,
    batch,
    cpu_s,
    depth_lanes,
    depth_report,
    start_gcs,
    stop,
    survey_config,
)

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
    ap.add_argument(
        "--summaries",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="each vessel also sends OCEANO_DEPTH_CELLS to a survey the GCS runs (default: yes)",
    )
    ap.add_argument("--cells-per-frame", type=int, default=31, help="cells a depth frame carries")
    ap.add_argument(
        "--frame-period", type=float, default=12.0, help="s between a vessel's depth frames"
    )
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
    events = [  # (offset s, vessel index, depth frame number or -1: a telemetry batch)
        (c * batch_period + i * batch_period / args.vessels, i, -1)
        for c in range(cycles)
        for i in range(args.vessels)
    ]
    extra: list[str] = []
    tmp = tempfile.TemporaryDirectory(prefix="oceano-bench-")
    if args.summaries:
        lanes, cell_m = depth_lanes(args.vessels)
        phases = rng.uniform(0, args.frame_period, args.vessels)
        events += [
            (float(phases[i]) + n * args.frame_period, i, n)
            for i in range(args.vessels)
            for n in range(int((args.seconds - phases[i]) / args.frame_period) + 1)
            if phases[i] + n * args.frame_period < args.seconds
        ]
        config = Path(tmp.name) / "gcs.toml"
        config.write_text(survey_config([vessel_id(n, k + 1) for n, k in vessels[:SURVEY_BOATS]]))
        extra = ["--config", str(config)]
    events.sort()
    plan = []
    depth_frames = depth_bytes = 0
    for offset_s, i, n in events:  # encoded in time order: each vessel's sequence numbers run on
        network, k = vessels[i]
        end_ms = int(round((offset_s + EPOCH_S) * 1000))
        if n < 0:
            frame = encs[i].encode(batch(i + 1, end_ms, args.batch, period_ms, noise))
        else:
            report = depth_report(lanes[i], n, args.cells_per_frame, end_ms, cell_m)
            frame = encs[i].encode(report)
            depth_frames += 1
            depth_bytes += len(frame)
        plan.append((offset_s, vessel_id(network, k + 1), end_ms, frame, network, n < 0))
    # The subscriber is a process of its own, as a console is: its Python never competes with
    # the load generator's for the interpreter lock, so the tail is the GCS's and Zenoh's.
    out_file = Path(tempfile.gettempdir()) / f"oceano-bench-{os.getpid()}.txt"
    sent_wall: dict[tuple[int, int], float] = {}
    sent_samples = 0
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 22)
    summary_file = Path(tmp.name) / "summary.json"
    gcs, ports, zport = start_gcs(args.vessels, [*extra, "--summary-out", str(summary_file)])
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
        for offset_s, vid, end_ms, frame, network, telemetry in plan:
            delay = start + offset_s - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            if telemetry:
                sent_wall[(vid, end_ms)] = time.time()
                sent_samples += args.batch
            sock.sendto(frame, ("127.0.0.1", ports[network]))
        gen_cpu = time.process_time() - gen0
        time.sleep(2.0)
        cpu, main_cpu = cpu_s(gcs.pid) - cpu0, cpu_s(gcs.pid, gcs.pid) - main0
        sub_cpu = cpu_s(sub.pid) - sub0
    finally:
        stop(*reversed(procs))
        sock.close()
    core_stats = (
        json.loads(summary_file.read_text()).get("core", {}) if summary_file.exists() else {}
    )
    tmp.cleanup()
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
    if args.summaries:
        print(
            f"depth summaries: {depth_frames} OCEANO_DEPTH_CELLS frames of {args.cells_per_frame} "
            f"cells, one a vessel every {args.frame_period:g} s "
            f"({depth_bytes / max(depth_frames, 1):.0f} B a frame on the air, "
            f"{depth_bytes / max(depth_frames, 1) / args.frame_period:.1f} B/s a vessel); "
            f"decoded by the GCS {core_stats.get('depth_frames', 0)}, "
            f"refused {core_stats.get('depth_refused', 0)}; "
            f"merged into the survey's grid: those of its {SURVEY_BOATS} boats"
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
        seconds = [
            (k, w)
            for k in range(int(np.ceil(sent_at.max())) + 1)
            if (w := (sent_at >= k) & (sent_at < k + 1)).any()
        ]
        print(
            "per second of the run (s: p50 / p99 ms):  "
            + "  ".join(
                f"{k}: {np.percentile(lat[w], 50):.1f} / {np.percentile(lat[w], 99):.1f}"
                for k, w in seconds
            )
        )
        for name, values in (("whole path", lat), ("in the GCS", gcs_lat)):
            p99 = {k: float(np.percentile(values[w], 99)) for k, w in seconds}
            steady = [v for k, v in p99.items() if k >= 2]
            if 0 in p99 and steady:
                median = float(np.median(steady))
                print(
                    f"{name}: first second p99 {p99[0]:.2f} ms, a steady second's "
                    f"(median of seconds 2-{max(p99)}) {median:.2f} ms: "
                    f"ratio {p99[0] / median:.2f}"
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
