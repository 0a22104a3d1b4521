"""The demo soak of ``benchmarks/soak.py --demo``: a 12-boat demo sped up to cover a simulated day.

``oceano demo`` (:func:`gcs.demo.run_demo`) with its missions assigned again as each boat finishes
(:mod:`gcs.demo.reassign`, as an operator would), the boats keeping no true track (it grows with the
run by design), the tlog rotated and the state DB on, for ``--sim-hours`` simulated hours at
``--speed`` times the wall clock. Every ``--every-s`` wall seconds it samples the resident size of
every process the demo started (the GCS, the radio relay, the boats, the console) and of itself,
and the sizes of the state DB, its WAL, the tlog files and the states file; every
``--status-every-s`` it asks the GCS for its ``status`` (each vessel's sample age p99: a sample's
age when fused).

It reports each process's slope after the warm-up (``--warmup-sim-hours``), in MB per simulated
24 h and per wall 10 min (a least-squares line, with the residuals' spread), the files' growth per
simulated hour, and the sample age of the first simulated hour next to the last's; it exits 1 when
the GCS's slope is above ``--bound-mb`` per wall 10 min.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
from fleet_load import rss_mb

MB = 1e6
#: The demo's processes by the subcommand they run (``python -m gcs.cli <subcommand>``).
NAMES = ("gcs", "link", "sim", "console", "web")


def children() -> dict[str, int]:
    """This process's children that run ``gcs.cli``, by subcommand (numbered when there are
    several)."""
    me, found = os.getpid(), {}
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit():
            continue
        try:
            with open(f"/proc/{entry.name}/stat") as f:
                ppid = int(f.read().rsplit(")", 1)[1].split()[1])
            if ppid != me:
                continue
            with open(f"/proc/{entry.name}/cmdline", "rb") as f:
                argv = f.read().decode().split("\0")
        except (FileNotFoundError, ProcessLookupError, ValueError):
            continue
        if "gcs.cli" in argv and argv.index("gcs.cli") + 1 < len(argv):
            sub = argv[argv.index("gcs.cli") + 1]
            name, k = sub, 1
            while name in found:
                k += 1
                name = f"{sub}{k}"
            found[name] = int(entry.name)
    return dict(sorted(found.items()))


def _files_mb(out: Path) -> dict[str, float]:
    def size(paths) -> float:
        return sum(p.stat().st_size for p in paths if p.exists()) / MB

    return {
        "state DB": size([out / "gcs.db"]),
        "WAL": size([out / "gcs.db-wal"]),
        "tlog": size(out.glob("gcs*.tlog")),
        "states file": size([out / "states.jsonl"]),
    }


class Sampler:
    """The demo's ``on_progress``: resident sizes and file sizes every ``every_s`` wall seconds, the
    GCS's status every ``status_every_s``."""

    def __init__(self, out: Path, zenoh_port: int, every_s: float, status_every_s: float) -> None:
        self.out, self.zenoh_port = out, zenoh_port
        self.every_s, self.status_every_s = every_s, status_every_s
        self.rows: list[dict] = []  # {"wall_s", "sim_s", "rss": {name: MB}, "files": {name: MB}}
        self.ages: list[
            tuple[float, float]
        ] = []  # (simulated s, the fleet's median of sample age p99 s)
        self.t0 = time.monotonic()
        self._next, self._next_status = 0.0, status_every_s
        self._bus = None

    def __call__(self, progress) -> None:
        now = time.monotonic() - self.t0
        if now >= self._next and progress.boats:
            self._next = now + self.every_s
            rss = {name: rss_mb(pid) for name, pid in children().items()}
            rss["driver"] = rss_mb(os.getpid())
            self.rows.append(
                {
                    "wall_s": now,
                    "sim_s": progress.simulated_s,
                    "rss": rss,
                    "files": _files_mb(self.out),
                }
            )
        if now >= self._next_status and progress.boats:
            self._next_status = now + self.status_every_s
            self._status(progress.simulated_s)

    def _status(self, sim_s: float) -> None:
        from gcs.bus import BusConfig, BusError, FleetBus, send_command

        try:
            if self._bus is None:
                self._bus = FleetBus(
                    BusConfig.client((f"tcp/127.0.0.1:{self.zenoh_port}",), fleet="demo")
                ).open()
            reply = send_command(self._bus, None, {"verb": "status"}, 5.0)
        except BusError:
            return
        ages = [
            v["sample_age_p99_s"]
            for v in (reply.get("result") or {}).get("vessels", [])
            if v.get("sample_age_p99_s") is not None
        ]
        if ages:
            self.ages.append((sim_s, float(np.median(ages))))

    def close(self) -> None:
        if self._bus is not None:
            self._bus.close()


def _fit(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Least-squares slope (y per unit of x) and the residuals' standard deviation."""
    if x.size < 3:
        return float("nan"), float("nan")
    a, b = np.polyfit(x, y, 1)
    return float(a), float(np.std(y - (a * x + b)))


def run(args) -> int:
    from gcs.demo import DemoConfig, free_tcp_port, run_demo

    out = Path(tempfile.mkdtemp(prefix="oceano-soak-demo-"))
    cfg = DemoConfig(
        boats=args.boats,
        speed=args.speed,
        duration_s=args.sim_hours * 3600.0,
        out=out,
        consoles=1,
        late_console=False,
        web_port=None,
        mavlink_out=False,
        zenoh_port=free_tcp_port(),
        reassign=True,
        truth=False,
        state_db=True,
        tlog_rotate_mb=args.tlog_rotate_mb,
    )
    sampler = Sampler(out, cfg.zenoh_port, args.every_s, args.status_every_s)
    t0 = time.monotonic()
    try:
        summary = run_demo(
            cfg, log=lambda line: print(f"demo: {line}", flush=True), on_progress=sampler
        )
    finally:
        sampler.close()
        if args.samples_out:
            Path(args.samples_out).write_text(
                json.dumps({"rows": sampler.rows, "ages": sampler.ages})
            )
        wall_s = time.monotonic() - t0
        tlogs = sorted(out.glob("gcs*.tlog"))
        states = out / "states.jsonl"
        with open(states) if states.exists() else open(os.devnull) as f:
            kept = {"tlog files": len(tlogs), "states lines": sum(1 for _ in f)}
        if not args.keep:
            shutil.rmtree(out)
        else:
            print(f"kept {out}")
    return _report(args, cfg, sampler, summary, wall_s, kept)


def _report(args, cfg, sampler: Sampler, summary: dict, wall_s: float, kept: dict) -> int:
    rows = sampler.rows
    sim = np.array([r["sim_s"] for r in rows])
    wall = np.array([r["wall_s"] for r in rows])
    ran_h = summary.get("simulated_s", sim[-1] if sim.size else 0) / 3600
    print(
        f"load: oceano demo, {cfg.boats} boats at --speed {cfg.speed:g} "
        f"for {args.sim_hours:g} simulated h "
        f"(ran {ran_h:.2f} h in {wall_s / 60:.1f} wall min: "
        f"{ran_h * 3600 / max(wall_s, 1e-9):.1f}x); missions assigned again as each boat finished; "
        f"tlog rotated at {cfg.tlog_rotate_mb:g} MB, state DB on; warm-up "
        f"{args.warmup_sim_hours:g} simulated h; ended: {summary.get('ended')}"
    )
    names = list(dict.fromkeys(n for r in rows for n in r["rss"]))
    step_s = max(
        600.0, np.ceil(sim.max() / 12 / 600) * 600
    )  # about a dozen rows, whole 10 simulated minutes
    print(
        "sim h | "
        + " | ".join(f"{n} MB" for n in names)
        + " | "
        + " | ".join(f"{k} MB" for k in rows[0]["files"])
    )
    for k in range(int(sim.max() // step_s) + 1):
        at = [r for r in rows if k * step_s <= r["sim_s"] < (k + 1) * step_s]
        if at:
            r = at[-1]
            print(
                f"{r['sim_s'] / 3600:5.2f} | "
                + " | ".join(f"{r['rss'].get(n, float('nan')):.1f}" for n in names)
                + " | "
                + " | ".join(f"{v:.2f}" for v in r["files"].values())
            )
    keep = sim >= args.warmup_sim_hours * 3600
    gcs_per_10min = float("nan")
    for n in names:
        mb = np.array([r["rss"].get(n, np.nan) for r in rows])
        ok = keep & np.isfinite(mb)
        per_day, spread = _fit(sim[ok] / 86400.0, mb[ok])
        per_10min, _ = _fit(wall[ok] / 600.0, mb[ok])
        if n == "gcs":
            gcs_per_10min = per_10min
        print(
            f"resident size of {n}: "
            f"{mb[np.isfinite(mb)][0]:.1f} -> {mb[np.isfinite(mb)][-1]:.1f} MB; after the "
            f"warm-up {per_day:+.2f} MB per simulated 24 h, {per_10min:+.2f} MB per wall 10 min "
            f"(residuals' spread {spread:.2f} MB)"
        )
    for k in rows[0]["files"]:
        v = np.array([r["files"][k] for r in rows])
        print(
            f"{k}: {v[0]:.2f} -> {v[-1]:.2f} MB "
            f"({(v[-1] - v[0]) / max((sim[-1] - sim[0]) / 3600, 1e-9):.2f} "
            f"MB per simulated h)"
        )
    print(f"tlog files at the end: {kept['tlog files']}; states file lines: {kept['states lines']}")
    ages = np.array(sampler.ages) if sampler.ages else np.zeros((0, 2))
    first, last = (
        ages[ages[:, 0] < ages[0, 0] + 3600] if ages.size else ages,
        ages[ages[:, 0] >= ages[-1, 0] - 3600] if ages.size else ages,
    )
    if ages.size:
        print(
            f"sample age p99 when fused (the fleet's median, simulated s): first hour "
            f"{np.median(first[:, 1]):.2f} (n={len(first)}), "
            f"last hour {np.median(last[:, 1]):.2f} (n={len(last)})"
        )
    if not gcs_per_10min <= args.bound_mb:
        print(
            f"FAIL: the GCS's resident size grows {gcs_per_10min:.2f} MB per wall 10 min "
            f"(bound {args.bound_mb:g})"
        )
        return 1
    print(
        f"ok: the GCS's resident size grows {gcs_per_10min:.2f} MB per wall 10 min "
        f"after the warm-up (bound {args.bound_mb:g})"
    )
    return 0
