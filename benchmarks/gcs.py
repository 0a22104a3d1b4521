"""GCS under synthetic fleet load: frame arrival to Zenoh publication latency, CPU, loss.

    python benchmarks/gcs.py [--vessels 1000] [--rate 5] [--batch 5] [--seconds 20]
                             [--no-summaries] [--cells-per-frame 31] [--frame-period 12]
                             [--in-process [--profile DIR]]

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

``--in-process`` runs none of this: the same frames through an in-process service on a simulated
clock, for the work of each second rather than its latencies (:func:`in_process`); with
``--profile DIR`` it also writes each simulated second's cProfile of the loop's work alone
(``DIR/second-K.prof``: the frames and steps, not the benchmark's own encoding), to compare what
the found second runs with what a steady one does (``python -m pstats DIR/second-0.prof``).
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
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
    ap.add_argument(
        "--in-process",
        action="store_true",
        help="no processes, no wall clock: the GCS's work per simulated second (see in_process)",
    )
    ap.add_argument(
        "--profile",
        type=Path,
        metavar="DIR",
        help="with --in-process: DIR/second-K.prof, the loop's work of each simulated second",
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
    if args.in_process:
        in_process(args, plan, extra)
        tmp.cleanup()
        return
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


STEP_PHASES = ("alive", "tick", "mavlink_out", "persist", "plans", "survey", "words", "mesh")


def in_process(args: argparse.Namespace, plan: list, extra: list[str]) -> None:
    """The same frames through an in-process ``GcsService`` on a simulated clock: each frame at
    its planned time, the loop's steps every ``TICK_S`` between them, each frame's fuse run
    by the loop once its datagram is handled (as for a datagram alone). Per simulated second it
    prints the loop thread's CPU (ms) by phase (telemetry and depth frames, each step), what the
    bus declared (publishers, liveliness tokens) and put, and the longest single units of work
    (a frame or a step, ms of CPU): a unit of 20 ms delays every frame that arrives during it.
    No subscriber and no wall clock: these are work counts, not latencies, and they hold on a
    loaded machine far better than the latencies do (CPU time still swells under load)."""
    import asyncio
    import cProfile
    from collections import defaultdict

    from gcs.bus import BusConfig, FleetBus
    from gcs.cli.gcs import add_arguments, build_config
    from gcs.service.shell import TICK_S, GcsService

    networks = -(-args.vessels // PER_NETWORK)
    argv = [a for n in range(networks) for a in ("--link", f"udpin:127.0.0.1:0?network={n}")]
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    cfg = build_config(parser.parse_args([*argv, "--fleet", "bench", "--lost-after", "30", *extra]))
    now = [100.0]
    cpu: dict[int, dict[str, float]] = defaultdict(lambda: defaultdict(float))
    units: dict[int, list[tuple[float, str]]] = defaultdict(list)
    bus_at: dict[int, tuple] = {}

    walls: dict[int, list[tuple[float, str]]] = defaultdict(list)
    profiles: dict[int, cProfile.Profile] = defaultdict(cProfile.Profile)
    collections: dict[int, list[tuple[int, float, int]]] = defaultdict(list)  # (gen, ms, objects)
    gc_at = [0.0]

    def on_gc(phase: str, info: dict) -> None:  # the collector's own cost, by generation
        if phase == "start":
            gc_at[0] = time.perf_counter()
            return
        ms = 1000 * (time.perf_counter() - gc_at[0])
        objects = len(gc.get_objects(info["generation"])) if info["generation"] == 2 else 0
        collections[int(now[0] - 100.0)].append((info["generation"], ms, objects))

    def timed(second: int, name: str, f, *a) -> None:
        prof = profiles[second] if args.profile else None
        c0, w0 = time.thread_time(), time.perf_counter()
        if prof is None:
            f(*a)
        else:
            prof.runcall(f, *a)
        dt = 1000 * (time.thread_time() - c0)
        cpu[second][name] += dt
        units[second].append((dt, name))
        walls[second].append((1000 * (time.perf_counter() - w0), name))

    async def drive() -> None:
        with FleetBus(BusConfig(fleet="bench", listen=("tcp/127.0.0.1:0",))) as bus:
            service = GcsService(cfg, bus=bus, clock=lambda: now[0], wall=lambda: 1.7e9 + now[0])
            c0 = time.thread_time()
            await service.start()
            print(
                f"start: {1000 * (time.thread_time() - c0):.0f} ms of the loop thread's CPU, "
                f"{bus.stats().keys_reserved} vessel keys reserved on the bus"
            )
            gc.callbacks.append(on_gc)
            names = [f"link{n}" for n in range(networks)]
            steps = service.steps
            next_tick, second = 0.0, -1
            for offset_s, _vid, _end_ms, frame, network, telemetry in plan:
                while next_tick <= offset_s:
                    now[0] = 100.0 + next_tick
                    for name, step in steps:
                        timed(int(next_tick), name, step, now[0], False)
                    next_tick += TICK_S
                if int(offset_s) != second:
                    second = int(offset_s)
                    bus_at[second] = dataclasses.astuple(bus.stats())
                now[0] = 100.0 + offset_s
                addr = ("127.0.0.1", 40000 + network)
                kind = "telemetry" if telemetry else "depth"
                # the datagram, then the fuse the loop runs once it has read what had arrived
                prof = profiles[second] if args.profile else None
                c0 = time.thread_time()
                if prof is not None:
                    prof.enable()
                service.radio.on_data(names[network], frame, addr)
                await asyncio.sleep(0)  # the loop runs the fuse the datagram asked for
                if prof is not None:
                    prof.disable()
                dt = 1000 * (time.thread_time() - c0)
                cpu[second][kind] += dt
                units[second].append((dt, kind))
            bus_at[second + 1] = dataclasses.astuple(bus.stats())
            gc.callbacks.remove(on_gc)
            desk = service.survey.desk
            print(
                f"survey: {desk.stats.get('stale_plans', 0)} stale plans, "
                f"{desk.stats['reallocations']} booked; plans {service.plans.stats}"
            )
            fields = [f.name for f in dataclasses.fields(bus.stats())]
            service.close()
        totals = {}
        print(
            f"in process: {args.vessels} vessels, {len(plan)} frames over {args.seconds:g} s of "
            "simulated time; per second: the loop thread's CPU ms (frames, steps), what the bus "
            "declared and put, the longest units of work (ms CPU)"
        )
        for k in sorted(cpu):
            if k + 1 not in bus_at or k not in bus_at:
                continue
            c = cpu[k]
            d = {f: b - a for f, a, b in zip(fields, bus_at[k], bus_at[k + 1], strict=True)}
            totals[k] = sum(c.values())
            steps_ms = " ".join(f"{n} {c[n]:.0f}" for n in STEP_PHASES if c.get(n, 0) >= 0.5)
            longest = ", ".join(f"{n} {ms:.1f}" for ms, n in sorted(units[k], reverse=True)[:4])
            wall_ms, wall_name = max(walls[k], default=(0.0, "-"))
            longest += f"; longest step's wall time {wall_name} {wall_ms:.1f} ms"
            full = [(ms, n) for g, ms, n in collections[k] if g == 2]
            longest += (
                f"; collections {len(collections[k])}, "
                f"{sum(ms for _, ms, _ in collections[k]):.1f} ms"
                + "".join(f", a full one {ms:.1f} ms ({n} objects)" for ms, n in full)
            )
            print(
                f"  {k}: {totals[k]:.0f} ms (telemetry {c['telemetry']:.0f}, depth "
                f"{c['depth']:.0f}; {steps_ms}); declared {d['publishers']} publishers, "
                f"{d['alive_tokens']} tokens; {d['puts_state']} states put; longest {longest}"
            )
        steady = [v for k, v in totals.items() if k >= 2]
        if 0 in totals and steady:
            median = float(np.median(steady))
            print(
                f"found second: {totals[0]:.0f} ms of CPU, a steady second's (median of seconds "
                f"2-{max(totals)}) {median:.0f} ms: ratio {totals[0] / median:.2f}"
            )

    asyncio.run(drive())
    if args.profile:
        args.profile.mkdir(parents=True, exist_ok=True)
        for k, prof in profiles.items():
            prof.dump_stats(args.profile / f"second-{k}.prof")
        print(f"profiles: {args.profile}/second-K.prof, K = 0-{max(profiles)}")


if __name__ == "__main__":
    main()
