"""Soak: the GCS under a fleet's load for a long run; resident sizes, file sizes and latency over
it.

    python benchmarks/soak.py [--vessels 1000] [--rate 5] [--batch 5] [--minutes 30]
                              [--warmup-minutes 10] [--every-s 10] [--bound-mb 1.0] [--no-files]
    python benchmarks/soak.py --demo [--boats 12] [--speed 30] [--sim-hours 24]
                              [--warmup-sim-hours 2]

With ``--demo`` it is the demo soak instead (:mod:`soak_demo`): ``oceano demo``'s boats, radio and
GCS sped up over a simulated day, missions assigned again as they finish, every process sampled.

Starts ``oceano gcs`` (embedded Zenoh router, a tlog and a state DB in a temporary folder unless
``--no-files``) and a Zenoh subscriber, each a process of its own, and sends every vessel's
OCEANO_SAMPLE_BATCH frames over UDP from this process, built as the run goes (a 30-minute plan
built ahead would not fit in memory). Every ``--every-s`` it samples the resident size of every
process it started and of itself (the GCS's also as its anonymous and file-backed parts), and the
sizes of the state DB, its WAL and the tlog.

It reports the slope of each resident size after the warm-up (a least-squares line, MB per 10
minutes, with the residuals' spread) and exits 1 when the GCS's is above ``--bound-mb``; the
files' growth; and the latency from a batch's planned send time to the subscriber's arrival of
the state of its last sample, minute by minute: the first minute's p99 next to the last's. The
subscriber folds its figures into one line a minute as it goes (nothing is left to decode at the
end), and every process is stopped however the run ends. The peer of each figure is the same
figure at the start of the same run.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import shutil
import signal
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
from fleet_load import EPOCH_S, PER_NETWORK, batch, rss_mb, start_gcs, stop

from dialect.stream import Encoder
from gcs.vessel_id import vessel_id

# A batch's last sample is at its planned send time:
# t_ms = EPOCH + cycle * batch_ms + phase(vessel), so the subscriber knows it by its phase and its
# latency by the plan, with no table of sends.
SUBSCRIBER = """
import json, signal, sys, threading, time, zenoh
import numpy as np
from gcs.bus import BusConfig
zport, out_path, plan_path = sys.argv[1:4]
plan = json.load(open(plan_path))
start, epoch_ms, batch_ms, window_s = (
    plan["start_wall_s"], plan["epoch_ms"], plan["batch_ms"], plan["window_s"]
)
phase = {int(k): v for k, v in plan["phase_ms"].items()}
out, lock = open(out_path, "w"), threading.Lock()
window = {"k": 0, "states": 0, "lat": [], "gcs": []}
def flush():
    w = window
    lat, gcs = np.array(w["lat"]) * 1e3, np.array(w["gcs"]) * 1e3
    row = {"window": w["k"], "states": w["states"], "n": int(lat.size)}
    if lat.size:
        row |= {"p50_ms": float(np.percentile(lat, 50)), "p99_ms": float(np.percentile(lat, 99)),
                "max_ms": float(lat.max()), "gcs_p99_ms": float(np.percentile(gcs, 99))}
    out.write(json.dumps(row) + "\\n")
    out.flush()
def on_state(sample):
    recv = time.time()
    p = json.loads(sample.payload.to_bytes())
    t_ms = round(p["t_s"] * 1000)
    with lock:
        if out.closed:
            return
        k = int((recv - start) // window_s)
        if k > window["k"]:
            flush()
            window.update(k=k, states=0, lat=[], gcs=[])
        window["states"] += 1
        ph = phase.get(p["vessel"])
        if ph is not None and (t_ms - epoch_ms - ph) % batch_ms == 0:  # a batch's last sample
            planned = start + (t_ms - epoch_ms) / 1000
            window["lat"].append(recv - planned)
            window["gcs"].append(p["wall_s"] - planned)
def finish(*_):
    with lock:
        flush()
        out.close()
    sys.exit(0)
signal.signal(signal.SIGTERM, finish)
with zenoh.open(BusConfig.client((f"tcp/127.0.0.1:{zport}",), fleet="bench").to_zenoh()) as session:
    session.declare_subscriber("oceano/bench/vessel/*/state", on_state)
    while True:
        time.sleep(1)
"""
MB = 1e6


def _file_mb(path: Path | None) -> float:
    return path.stat().st_size / MB if path is not None and path.exists() else 0.0


def _slope(t_s: np.ndarray, mb: np.ndarray) -> tuple[float, float]:
    """Least-squares slope (MB per 10 min) and the residuals' standard deviation (MB)."""
    if t_s.size < 3:
        return float("nan"), float("nan")
    a, b = np.polyfit(t_s / 600.0, mb, 1)
    return float(a), float(np.std(mb - (a * t_s / 600.0 + b)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "--vessels", type=int, default=1000, help="250 per MAVLink network (one UDP link each)"
    )
    ap.add_argument("--rate", type=float, default=5.0, help="samples per second per vessel")
    ap.add_argument("--batch", type=int, default=5)
    ap.add_argument("--minutes", type=float, default=30.0)
    # 10 min: at 1 000 vessels the GCS's resident size steps up for ~10 min after the fleet is
    # found (the zenoh and numpy libraries' code paged in, RssFile; glibc's main arena settling,
    # RssAnon), then is flat; a slope from 3 or 5 min on measured that bend (benchmarks/README.md,
    # "A season at sea").
    ap.add_argument("--warmup-minutes", type=float, default=10.0, help="left out of the slope")
    ap.add_argument(
        "--every-s", type=float, default=10.0, help="resident sizes sampled this often (s)"
    )
    ap.add_argument(
        "--bound-mb", type=float, default=1.0, help="fail above this GCS slope, MB per 10 min"
    )
    ap.add_argument(
        "--no-files", action="store_true", help="no tlog and no state DB (as issue 30 measured)"
    )
    ap.add_argument(
        "--no-subscriber", action="store_true", help="nobody subscribes to the states (no latency)"
    )
    demo = ap.add_argument_group("the demo soak (--demo: benchmarks/soak_demo.py)")
    demo.add_argument(
        "--demo",
        action="store_true",
        help="a 12-boat oceano demo sped up over a simulated day instead",
    )
    demo.add_argument("--boats", type=int, default=12)
    demo.add_argument(
        "--speed",
        type=float,
        default=30.0,
        help=(
            "simulated seconds per wall second (at 100 the radio relay's wall-clock timing, a ms "
            "of jitter a tenth of a simulated second, collides nearly every frame)"
        ),
    )
    demo.add_argument("--sim-hours", type=float, default=24.0)
    demo.add_argument("--warmup-sim-hours", type=float, default=2.0, help="left out of the slopes")
    demo.add_argument(
        "--status-every-s",
        type=float,
        default=20.0,
        help="the GCS's status asked this often (wall s)",
    )
    demo.add_argument("--tlog-rotate-mb", type=float, default=20.0)
    demo.add_argument("--samples-out", default=None, metavar="FILE", help="every sample as JSON")
    demo.add_argument("--keep", action="store_true", help="keep the demo's folder")
    args = ap.parse_args()
    # SIGTERM (and SIGINT, which a shell's background job ignores) end the run as Ctrl-C does, so
    # that the processes it started are stopped too.
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    if args.demo:
        from soak_demo import run

        sys.exit(run(args))
    if not 1 <= args.vessels <= PER_NETWORK * 100:
        raise SystemExit(f"--vessels: 1 to {PER_NETWORK * 100}")
    if not 0 <= args.warmup_minutes < args.minutes:
        raise SystemExit("--warmup-minutes: 0 up to --minutes")
    period_ms = int(round(1000 / args.rate))
    batch_ms = period_ms * args.batch
    vessels = [
        divmod(i, PER_NETWORK) for i in range(args.vessels)
    ]  # vessel i: system (i % 250) + 1 on network i // 250
    vids = [vessel_id(n, k + 1) for n, k in vessels]
    phase_ms = [
        i * batch_ms // args.vessels for i in range(args.vessels)
    ]  # slots spread over the cycle
    encs = [Encoder(k + 1, 1) for _, k in vessels]
    noise = itertools.cycle(np.random.default_rng(0).normal(0, 0.5, (1 << 16, 2)).tolist())
    folder = Path(tempfile.mkdtemp(prefix="oceano-soak-"))
    tlog, db = (None, None) if args.no_files else (folder / "gcs.tlog", folder / "state.db")
    wal = None if db is None else Path(f"{db}-wal")
    extra = [] if args.no_files else ["--tlog", str(tlog), "--state-db", str(db), "--fresh-state"]
    sub_out, plan_file = folder / "subscriber.jsonl", folder / "plan.json"
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 22)
    # (s since start, GCS, subscriber, this process MB, state DB, WAL, tlog MB, the GCS's
    # anonymous and file-backed MB)
    samples: list[tuple] = []
    lateness: dict[int, float] = {}  # minute -> p99 of the generator's sends behind plan (ms)
    behind: list[float] = []  # this minute's (s)
    sent = 0
    gcs, ports, zport = start_gcs(args.vessels, extra)
    procs = [gcs]
    try:  # every process started is stopped, whatever happens
        start = time.time() + 3.0  # the subscriber's start-up fits in this
        plan_file.write_text(
            json.dumps(
                {
                    "start_wall_s": start,
                    "epoch_ms": int(EPOCH_S * 1000),
                    "batch_ms": batch_ms,
                    "window_s": 60.0,
                    "phase_ms": dict(zip(vids, phase_ms)),
                }
            )
        )
        sub_cmd = (
            [sys.executable, "-c", "import time; time.sleep(1e9)"]
            if args.no_subscriber
            else [sys.executable, "-c", SUBSCRIBER, str(zport), str(sub_out), str(plan_file)]
        )
        with open(folder / "subscriber.err", "w") as err:
            sub = subprocess.Popen(sub_cmd, stdout=subprocess.DEVNULL, stderr=err)
        procs.append(sub)
        next_sample, end = start, start + args.minutes * 60
        cycle = 0
        while start + cycle * batch_ms / 1000 < end:
            for i in range(args.vessels):
                planned = start + (cycle * batch_ms + phase_ms[i]) / 1000
                if (delay := planned - time.time()) > 0:
                    time.sleep(delay)
                end_ms = int(EPOCH_S * 1000) + cycle * batch_ms + phase_ms[i]
                frame = encs[i].encode(batch(i + 1, end_ms, args.batch, period_ms, noise))
                sock.sendto(frame, ("127.0.0.1", ports[vessels[i][0]]))
                now = time.time()
                if int((now - start) // 60) > len(lateness) and behind:
                    lateness[len(lateness)] = float(np.percentile(behind, 99)) * 1e3
                    behind = []
                behind.append(now - planned)
                sent += args.batch
                if now >= next_sample:
                    next_sample += args.every_s
                    samples.append(
                        (
                            now - start,
                            rss_mb(gcs.pid),
                            rss_mb(sub.pid),
                            rss_mb(os.getpid()),
                            _file_mb(db),
                            _file_mb(wal),
                            _file_mb(tlog),
                            rss_mb(gcs.pid, "RssAnon"),
                            rss_mb(gcs.pid, "RssFile"),
                        )
                    )
                    for name, p in (("GCS", gcs), ("subscriber", sub)):
                        if p.poll() is not None:
                            err = (
                                (folder / "subscriber.err").read_text()[-2000:] if p is sub else ""
                            )
                            raise SystemExit(
                                f"the {name} ended during the run (exit {p.returncode}) {err}"
                            )
            cycle += 1
        time.sleep(2.0)  # the last states reach the subscriber
    finally:
        stop(*reversed(procs))
        sock.close()
        rows = (
            [json.loads(line) for line in sub_out.read_text().splitlines()]
            if sub_out.exists()
            else []
        )
        shutil.rmtree(folder)
    _report(args, np.array(samples), rows, lateness, sent)
    gcs_slope = _slope(*_after_warmup(np.array(samples), args.warmup_minutes, 1))[0]
    if not gcs_slope <= args.bound_mb:
        print(
            f"FAIL: the GCS's resident size grows {gcs_slope:.2f} MB per 10 min "
            f"(bound {args.bound_mb:g})"
        )
        sys.exit(1)
    print(
        f"ok: the GCS's resident size grows {gcs_slope:.2f} MB per 10 min after the warm-up "
        f"(bound {args.bound_mb:g})"
    )


def _after_warmup(s: np.ndarray, warmup_min: float, col: int) -> tuple[np.ndarray, np.ndarray]:
    keep = s[:, 0] >= warmup_min * 60
    return s[keep, 0], s[keep, col]


def _report(args, s: np.ndarray, rows: list[dict], lateness: dict[int, float], sent: int) -> None:
    print(
        f"load: {args.vessels} vessels x {args.rate:g} Hz in batches of {args.batch} over UDP for "
        f"{args.minutes:g} min "
        f"({'no tlog, no state DB' if args.no_files else 'tlog and state DB on'}); "
        f"warm-up {args.warmup_minutes:g} min; samples sent {sent}, states received "
        f"{sum(r['states'] for r in rows)}"
    )
    print("minute | GCS MB | subscriber MB | generator MB | state DB MB | WAL MB | tlog MB")
    for m in range(int(s[:, 0].max() // 60) + 1):
        at = s[(s[:, 0] >= m * 60) & (s[:, 0] < (m + 1) * 60)]
        if at.size:
            print(f"{m:6d} | " + " | ".join(f"{v:.1f}" for v in at[-1, 1:7]))
    for name, col in (
        ("GCS", 1),
        ("GCS: anonymous", 7),
        ("GCS: file-backed", 8),
        ("subscriber", 2),
        ("generator", 3),
    ):
        slope, spread = _slope(*_after_warmup(s, args.warmup_minutes, col))
        print(
            f"resident size of the {name}: {s[0, col]:.1f} MB at the start, "
            f"{s[-1, col]:.1f} MB at the end; "
            f"after the warm-up {slope:+.2f} MB per 10 min (residuals' spread {spread:.2f} MB)"
        )
    span_min = (s[-1, 0] - s[0, 0]) / 60
    for name, col in (("state DB", 4), ("WAL", 5), ("tlog", 6)):
        print(
            f"{name}: {s[0, col]:.2f} -> {s[-1, col]:.2f} MB "
            f"({(s[-1, col] - s[0, col]) / max(span_min, 1e-9):.2f} MB/min)"
        )
    full = [
        r for r in rows if r.get("n") and (r["window"] + 1) * 60 <= args.minutes * 60
    ]  # not the drain's
    if len(full) >= 2:
        first, last = full[0], full[-1]
        print(
            "latency planned send -> subscriber, p99: "
            f"first minute {first['p99_ms']:.1f} ms (n={first['n']}), "
            f"last full minute {last['p99_ms']:.1f} ms (n={last['n']}); in the GCS (-> put) "
            f"{first['gcs_p99_ms']:.1f} / {last['gcs_p99_ms']:.1f} ms"
        )
        print(
            "per minute (p50 / p99 ms):  "
            + "  ".join(f"{r['window']}: {r['p50_ms']:.1f} / {r['p99_ms']:.1f}" for r in full)
        )
    print(
        "the generator's sends behind plan, p99 per minute (ms; the latency includes it):  "
        + "  ".join(f"{m}: {v:.1f}" for m, v in lateness.items())
    )


if __name__ == "__main__":
    main()
