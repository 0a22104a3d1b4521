"""The demo: the GCS, a simulated fleet behind the radio link, and consoles, as real processes.

``oceano demo`` starts ``oceano gcs`` (embedded Zenoh router, tlog, MAVLink out), ``oceano link``
(the 9.6 kbps half-duplex radio with loss), ``oceano sim`` (N SITL boats) and consoles, runs
the Limfjord mission on every boat until each finishes (or the time runs out), stops
everything, and writes ``summary.json`` and plots to the output folder: per boat the fused
position RMSE against truth and against raw GNSS, cross-track error, mission progress, and
the link statistics.

With ``standard_boats = M`` the fleet is mixed: M more boats run as stock ArduPilot boats
(``oceano sim --standard-only``, system ids after the oceano boats) behind a second
``oceano link`` relay with the same baud and loss, and the GCS drives them through MAVSDK on a
second link of kind ``standard``. The second relay is a second radio channel: MAVSDK needs
its own UDP endpoint and the relay serves one GCS endpoint, so the standard boats' airtime
is measured on their own channel (``link_std.json``) while the link plan still reserves it
as contention on the shared one. That channel listens before talking (``--csma``, as SiK
radios' LBT does): a stock boat keeps to no slot, and on a pure-ALOHA channel its streams
collided with about half of the GCS's frames (154 of 331 in a trial), so that commands and
mission uploads through MAVSDK never got through.

Everything runs on one clock scale: with ``--speed X`` the boats, the GCS and the radio all run
X times faster than the wall clock (the radio's baud rate is scaled with them), so airtime,
slots and timeouts keep their meaning in simulated seconds.
"""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from planner import bundled_mission_path

from .errors import GcsError

PY = [sys.executable, "-m", "gcs.cli"]


class DemoError(GcsError, RuntimeError):
    """A demo process failed to start or died; names it and shows its last output."""


@dataclass(frozen=True)
class DemoConfig:
    boats: int = 3
    loss: float = 0.05
    speed: float = 5.0
    duration_s: float = 900.0  # simulated seconds at most
    out: Path = Path("demo-out")
    seed: int = 1
    consoles: int = 1  # recording consoles (JSON lines to files)
    table_console: bool = False  # a live table on this terminal
    late_console: bool = True  # one more console started late, asked once (latest state at once)
    zenoh_port: int = 7447
    mavlink_out: bool = True
    mavlink_out_port: int | None = None  # where MAVLink out goes (udpout); None: a free port
    spacing_m: float = 2.0
    offsets_m: tuple[tuple[float, float], ...] = field(default=())
    standard_boats: int = 0  # stock ArduPilot boats (oceano sim --standard-only) driven through MAVSDK

    @property
    def sysids(self) -> list[int]:
        return list(range(1, self.boats + self.standard_boats + 1))


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def boat_offset(i: int) -> tuple[float, float]:
    """Boat i (0-based) sails the mission shifted north by 8 m per boat, so tracks stay apart."""
    return (0.0, 8.0 * i)


def _write_gcs_config(cfg: DemoConfig, gcs_port: int, mav_out_port: int | None, std_port: int | None = None) -> Path:
    mission = bundled_mission_path()
    lines = ['fleet = "demo"', 'tlog = "gcs.tlog"', 'states_out = "states.jsonl"', "",
             "[[link]]", f'url = "udpin:127.0.0.1:{gcs_port}"', ""]
    if std_port is not None:
        lines += ["[[link]]", f'url = "udpin:127.0.0.1:{std_port}"', 'kind = "standard"', ""]
    lines += [
             "[zenoh]", 'mode = "router"', f'listen = ["tcp/127.0.0.1:{cfg.zenoh_port}"]', "",
             "[planner]", f"spacing_m = {cfg.spacing_m}", ""]
    if mav_out_port is not None:
        lines += ["[mavlink_out]", f'url = "udpout:127.0.0.1:{mav_out_port}"', ""]
    for i in range(cfg.boats + cfg.standard_boats):
        off = cfg.offsets_m[i] if i < len(cfg.offsets_m) else boat_offset(i)
        lines += ["[[mission]]", f"sysid = {i + 1}", f"file = {json.dumps(str(mission))}",
                  f"offset_m = [{off[0]}, {off[1]}]", "start = true", ""]
    path = cfg.out / "gcs.toml"
    path.write_text("\n".join(lines))
    return path


class Processes:
    """Child processes, stopped (SIGINT, then SIGKILL) in reverse order of start."""

    def __init__(self, out: Path) -> None:
        self.out = out
        self.procs: list[tuple[str, subprocess.Popen, object]] = []

    def start(self, name: str, args: list[str], stdout_to_file: bool = True) -> subprocess.Popen:
        log = open(self.out / f"{name}.log", "w") if stdout_to_file else None
        proc = subprocess.Popen(args, stdout=log if log else None, stderr=subprocess.STDOUT if log else None,
                                stdin=subprocess.DEVNULL, start_new_session=True)
        self.procs.append((name, proc, log))
        return proc

    def check(self) -> None:
        for name, proc, _ in self.procs:
            if proc.poll() is not None and proc.returncode not in (0, -signal.SIGINT):
                tail = (self.out / f"{name}.log").read_text()[-2000:] if (self.out / f"{name}.log").exists() else ""
                raise DemoError(f"{name} exited with {proc.returncode}:\n{tail}")

    def stop(self, name: str | None = None, timeout_s: float = 15.0) -> None:
        for n, proc, log in reversed(self.procs):
            if name is not None and n != name:
                continue
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGINT)
                except ProcessLookupError:
                    pass
                try:
                    proc.wait(timeout_s)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, signal.SIGKILL)
                    proc.wait()
            if log:
                log.close()

    def stop_all(self) -> None:
        self.stop()


def _last_states(path: Path, offset: int) -> tuple[dict[int, dict], int]:
    latest: dict[int, dict] = {}
    if not path.exists():
        return latest, offset
    with open(path) as f:
        f.seek(offset)
        for line in f:
            if not line.endswith("\n"):
                break
            offset += len(line)
            try:
                p = json.loads(line)
            except json.JSONDecodeError:
                continue
            if p.get("schema") == "oceano.state/1":
                latest[p["sysid"]] = p
    return latest, offset


def run_demo(cfg: DemoConfig, log=print) -> dict:
    """Run the whole demo; return the summary (also written to ``cfg.out/summary.json``)."""
    cfg.out.mkdir(parents=True, exist_ok=True)
    for stale in ("states.jsonl", "gcs.tlog", "truth_std.npz", "link_std.json"):
        (cfg.out / stale).unlink(missing_ok=True)
    gcs_port, boats_port = free_udp_port(), free_udp_port()
    mav_out_port = (cfg.mavlink_out_port or free_udp_port()) if cfg.mavlink_out else None
    std_gcs_port, std_boats_port = (free_udp_port(), free_udp_port()) if cfg.standard_boats else (None, None)
    gcs_toml = _write_gcs_config(cfg, gcs_port, mav_out_port, std_gcs_port)
    n_all = cfg.boats + cfg.standard_boats
    zenoh_ep = f"tcp/127.0.0.1:{cfg.zenoh_port}"
    procs = Processes(cfg.out)
    wall_limit = cfg.duration_s / cfg.speed + 60.0
    t0 = time.monotonic()
    finished: dict[int, bool] = {}
    try:
        procs.start("gcs", PY + ["gcs", "--config", str(gcs_toml), "--time-scale", str(cfg.speed),
                                 "--summary-out", str(cfg.out / "gcs_summary.json"), "-v"])
        procs.start("link", PY + ["link", "--boats-side", f"udpin:127.0.0.1:{boats_port}", "--gcs-side",
                                  f"udpout:127.0.0.1:{gcs_port}", "--baud", str(9600 * cfg.speed), "--loss",
                                  str(cfg.loss), "--seed", str(cfg.seed), "--stats-json",
                                  str(cfg.out / "link.json")])
        if cfg.standard_boats:
            procs.start("link_std", PY + ["link", "--boats-side", f"udpin:127.0.0.1:{std_boats_port}", "--gcs-side",
                                          f"udpout:127.0.0.1:{std_gcs_port}", "--baud", str(9600 * cfg.speed),
                                          "--loss", str(cfg.loss), "--seed", str(cfg.seed + 1), "--stats-json",
                                          str(cfg.out / "link_std.json"), "--csma"])
        time.sleep(0.5)  # the router and the relay bind before the boats talk
        for k in range(cfg.consoles):
            procs.start(f"console{k + 1}", PY + ["console", "--connect", zenoh_ep, "--fleet", "demo", "--json"])
        if cfg.table_console:
            procs.start("console", PY + ["console", "--connect", zenoh_ep, "--fleet", "demo"], stdout_to_file=False)
        procs.start("sim", PY + ["sim", "--boats", str(cfg.boats), "--gcs", f"udpout:127.0.0.1:{boats_port}",
                                 "--speed", str(cfg.speed), "--seed", str(cfg.seed), "--truth-out",
                                 str(cfg.out / "truth.npz")])
        if cfg.standard_boats:
            # MAVSDK beats at 1 Hz of wall time: the boat's GCS failsafe must allow for the speed-up.
            procs.start("sim_std", PY + ["sim", "--standard-only", "--boats", str(cfg.standard_boats),
                                         "--sysid-base", str(cfg.boats + 1), "--gcs",
                                         f"udpout:127.0.0.1:{std_boats_port}", "--speed", str(cfg.speed),
                                         "--seed", str(cfg.seed + 1), "--gcs-timeout", str(max(5.0, 6 * cfg.speed)),
                                         "--truth-out", str(cfg.out / "truth_std.npz")])
        offset = 0
        latest: dict[int, dict] = {}
        late_done = False
        while time.monotonic() - t0 < wall_limit:
            procs.check()
            new, offset = _last_states(cfg.out / "states.jsonl", offset)
            latest.update(new)
            finished = {s: bool(p.get("mission", {}).get("finished")) for s, p in latest.items()}
            sim_t = (time.monotonic() - t0) * cfg.speed
            if cfg.late_console and not late_done and sim_t > 60 and len(latest) == n_all:
                late_done = True
                with open(cfg.out / "late_console.txt", "w") as f:
                    subprocess.run(PY + ["console", "--connect", zenoh_ep, "--fleet", "demo", "--once", "--json"],
                                   stdout=f, stderr=subprocess.STDOUT, timeout=30)
            if len(finished) == n_all and all(finished.values()):
                log(f"all {n_all} boats finished their missions after {sim_t:.0f} simulated s")
                break
            time.sleep(0.5)
        else:
            log(f"time ran out ({cfg.duration_s:g} simulated s); finished: {finished}")
    finally:
        procs.stop("sim")
        procs.stop("sim_std")
        procs.stop_all()
    summary = summarise(cfg, finished)
    (cfg.out / "summary.json").write_text(json.dumps(summary, indent=2))
    try:
        plot_demo(cfg, summary)
    except Exception as exc:  # plots are a convenience; the summary stands without them
        log(f"plots failed: {exc}")
    return summary


# ------------------------------------------------------------------ analysis
def load_states(path: Path) -> dict[int, dict[str, np.ndarray]]:
    rows: dict[int, list[dict]] = {}
    for line in path.read_text().splitlines():
        try:
            p = json.loads(line)
        except json.JSONDecodeError:
            continue
        if p.get("schema") == "oceano.state/1":
            rows.setdefault(p["sysid"], []).append(p)
    out = {}
    for sysid, ps in rows.items():
        out[sysid] = {k: np.array([p[k] for p in ps], dtype=float) for k in ("t_s", "x_m", "y_m", "sigma_pos_m")}
        out[sysid]["wall_s"] = np.array([p.get("wall_s", np.nan) for p in ps], dtype=float)
        out[sysid]["last"] = ps[-1]
    return out


def load_truth(path: Path) -> dict[int, dict[str, np.ndarray]]:
    """Truth written by ``oceano sim --truth-out FILE.npz`` (keys ``t_s_<sysid>``, ``x_m_<sysid>``, ...)."""
    data = np.load(path)
    out: dict[int, dict[str, np.ndarray]] = {}
    for sysid in data["sysids"]:
        s = int(sysid)
        out[s] = {name: data[f"{name}_{s}"] for name in ("t_s", "x_m", "y_m")}
    return out


def load_raw_gnss(tlog: Path) -> dict[int, dict[str, np.ndarray]]:
    """The raw GNSS positions the GCS received (from its tlog), per vessel: t_s, x_m, y_m."""
    from dialect.messages import OCEANO_MESSAGE_IDS, SampleBatch, Valid, VesselSample, from_mavlink
    from dialect.stream import Frame, FrameParser

    from .tlog import read_tlog

    rows: dict[int, list[tuple[float, float, float]]] = {}
    parser = FrameParser(datagram=True)
    for _, raw in read_tlog(tlog):
        for ev in parser.feed(raw):
            if not isinstance(ev, Frame) or ev.msgid not in OCEANO_MESSAGE_IDS:
                continue
            value = from_mavlink(ev.message)
            samples = value.samples if isinstance(value, SampleBatch) else (
                (value,) if isinstance(value, VesselSample) else ())
            for smp in samples:
                if smp.valid & Valid.X and smp.valid & Valid.Y:
                    rows.setdefault(ev.sysid, []).append((smp.t_s, smp.x_m, smp.y_m))
    return {k: {"t_s": np.array([r[0] for r in v]), "x_m": np.array([r[1] for r in v]),
                "y_m": np.array([r[2] for r in v])} for k, v in rows.items()}


def load_standard_samples(path: Path, schema: str = "oceano.gnss/1") -> dict[int, dict[str, np.ndarray]]:
    """What standard boats sent, from states.jsonl: their receivers' raw fixes (``oceano.gnss/1``,
    from GPS_RAW_INT) by default, or the positions they reported (``oceano.sample/1``)."""
    rows: dict[int, list[tuple[float, float, float]]] = {}
    if not path.exists():
        return {}
    for line in path.read_text().splitlines():
        if f'"{schema}"' not in line:
            continue
        p = json.loads(line)
        if p["x_m"] is not None and p["y_m"] is not None and math.isfinite(p["x_m"]):
            rows.setdefault(p["sysid"], []).append((p["t_s"], p["x_m"], p["y_m"]))
    return {k: {"t_s": np.array([r[0] for r in v]), "x_m": np.array([r[1] for r in v]),
                "y_m": np.array([r[2] for r in v])} for k, v in rows.items()}


def _rmse(err: np.ndarray) -> float:
    err = err[np.isfinite(err)]
    return float(np.sqrt(np.mean(err ** 2))) if err.size else math.nan


def cross_track(x: np.ndarray, y: np.ndarray, px: np.ndarray, py: np.ndarray) -> np.ndarray:
    """Distance from each (x, y) to the polyline (px, py), m."""
    ax, ay, bx, by = px[:-1], py[:-1], px[1:], py[1:]
    dx, dy = bx - ax, by - ay
    L2 = np.maximum(dx * dx + dy * dy, 1e-12)
    out = np.empty(len(x))
    for i in range(0, len(x), 256):
        xs, ys = x[i:i + 256, None], y[i:i + 256, None]
        t = np.clip(((xs - ax) * dx + (ys - ay) * dy) / L2, 0, 1)
        d = np.hypot(ax + t * dx - xs, ay + t * dy - ys)
        out[i:i + 256] = d.min(axis=1)
    return out


def load_paths(path: Path) -> dict[int, dict[str, np.ndarray]]:
    """The last path the GCS planned for each vessel (``oceano.path/1`` lines of states.jsonl)."""
    out: dict[int, dict[str, np.ndarray]] = {}
    if not path.exists():
        return out
    for line in path.read_text().splitlines():
        if '"oceano.path/1"' not in line:
            continue
        p = json.loads(line)
        out[p["sysid"]] = {"x_m": np.array(p["x_m"]), "y_m": np.array(p["y_m"])}
    return out


def summarise(cfg: DemoConfig, finished: dict[int, bool]) -> dict:
    out: dict = {"boats": {}, "config": {"boats": cfg.boats, "standard_boats": cfg.standard_boats, "loss": cfg.loss,
                                         "speed": cfg.speed, "seed": cfg.seed}}
    states, truth, gnss = _load_run(cfg)
    reported = load_standard_samples(cfg.out / "states.jsonl", "oceano.sample/1")
    paths = load_paths(cfg.out / "states.jsonl")
    gcs_summary = {}
    if (cfg.out / "gcs_summary.json").exists():
        try:
            gcs_summary = {v["sysid"]: v for v in json.loads((cfg.out / "gcs_summary.json").read_text())["vessels"]}
        except (json.JSONDecodeError, KeyError):
            pass
    for sysid in cfg.sysids:
        b: dict = {"finished": bool(finished.get(sysid, False)),
                   "kind": "standard" if sysid > cfg.boats else "oceano"}
        if sysid in gcs_summary and "uplink" in gcs_summary[sysid]:
            b["uplink"] = gcs_summary[sysid]["uplink"]
        s, tr = states.get(sysid), truth.get(sysid)
        if s is not None:
            mission = s["last"].get("mission", {})
            b["mission_progress"] = mission.get("progress")
            b["states"] = int(len(s["t_s"]))
        if s is not None and tr is not None and len(tr.get("t_s", [])):
            tx = np.interp(s["t_s"], tr["t_s"], tr["x_m"])
            ty = np.interp(s["t_s"], tr["t_s"], tr["y_m"])
            b["fused_rmse_m"] = _rmse(np.hypot(s["x_m"] - tx, s["y_m"] - ty))
            for key, source in (("gnss_rmse_m", gnss), ("reported_rmse_m", reported)):
                g = source.get(sysid)
                if g is not None and len(g["t_s"]):
                    gx, gy = np.interp(g["t_s"], tr["t_s"], tr["x_m"]), np.interp(g["t_s"], tr["t_s"], tr["y_m"])
                    b[key] = _rmse(np.hypot(g["x_m"] - gx, g["y_m"] - gy))
            path = paths.get(sysid)
            if path is not None:
                xte = cross_track(tr["x_m"], tr["y_m"], path["x_m"], path["y_m"])
                b["cross_track_rms_m"] = _rmse(xte)
                b["cross_track_max_m"] = float(np.max(xte)) if xte.size else math.nan
        out["boats"][str(sysid)] = b
    for name in ("link.json", "link_std.json", "gcs_summary.json"):
        p = cfg.out / name
        if p.exists():
            try:
                out[name.removesuffix(".json")] = json.loads(p.read_text())
            except json.JSONDecodeError:
                pass
    consoles = {}
    for k in range(cfg.consoles):
        p = cfg.out / f"console{k + 1}.log"
        if p.exists():
            counts: dict[str, int] = {}
            for line in p.read_text().splitlines():
                try:
                    rec = json.loads(line)
                except json.JSONDecodeError:
                    continue
                key = rec.get("key", "")
                if key.endswith("/state"):
                    counts[key] = counts.get(key, 0) + 1
            consoles[f"console{k + 1}"] = counts
    out["consoles"] = consoles
    out["published_states"] = {str(k): int(len(v["t_s"])) for k, v in states.items()}
    return out


def _load_run(cfg: DemoConfig) -> tuple[dict, dict, dict]:
    """States, truth and raw GNSS of every boat (oceano boats: from the tlog; standard boats: the
    receiver fixes of their GPS_RAW_INT)."""
    states = load_states(cfg.out / "states.jsonl") if (cfg.out / "states.jsonl").exists() else {}
    truth = load_truth(cfg.out / "truth.npz") if (cfg.out / "truth.npz").exists() else {}
    if (cfg.out / "truth_std.npz").exists():
        truth.update(load_truth(cfg.out / "truth_std.npz"))
    gnss = load_raw_gnss(cfg.out / "gcs.tlog") if (cfg.out / "gcs.tlog").exists() else {}
    gnss.update(load_standard_samples(cfg.out / "states.jsonl"))
    return states, truth, gnss


def plot_demo(cfg: DemoConfig, summary: dict) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    states, truth, gnss = _load_run(cfg)
    files = []
    fig, ax = plt.subplots(figsize=(8, 7))
    paths = load_paths(cfg.out / "states.jsonl")
    for i, sysid in enumerate(cfg.sysids):
        if sysid in paths:
            ax.plot(paths[sysid]["x_m"], paths[sysid]["y_m"], "k--", lw=0.8, label="planned path" if i == 0 else None)
        if sysid in truth:
            ax.plot(truth[sysid]["x_m"], truth[sysid]["y_m"], lw=1.2, label=f"boat {sysid} truth")
        if sysid in states:
            ax.plot(states[sysid]["x_m"], states[sysid]["y_m"], ".", ms=1.5, label=f"boat {sysid} fused")
    ax.set_aspect("equal")
    ax.set_xlabel("east x (m)")
    ax.set_ylabel("north y (m)")
    ax.set_title("Limfjord demo: tracks (local ENU)")
    ax.legend(fontsize=7)
    files.append(cfg.out / "tracks.png")
    fig.savefig(files[-1], dpi=120)
    plt.close(fig)

    n = len(cfg.sysids)
    fig, axes = plt.subplots(n, 1, figsize=(9, 2.6 * n), squeeze=False, sharex=True)
    for i, sysid in enumerate(cfg.sysids):
        ax = axes[i, 0]
        if sysid not in states or sysid not in truth:
            continue
        s, tr = states[sysid], truth[sysid]
        tx, ty = np.interp(s["t_s"], tr["t_s"], tr["x_m"]), np.interp(s["t_s"], tr["t_s"], tr["y_m"])
        g = gnss.get(sysid)
        if g is not None and len(g["t_s"]):
            gx, gy = np.interp(g["t_s"], tr["t_s"], tr["x_m"]), np.interp(g["t_s"], tr["t_s"], tr["y_m"])
            ax.plot(g["t_s"], np.hypot(g["x_m"] - gx, g["y_m"] - gy), lw=0.5, color="0.7", label="raw GNSS")
        ax.plot(s["t_s"], np.hypot(s["x_m"] - tx, s["y_m"] - ty), lw=0.9, label="fused (GCS)")
        ax.plot(s["t_s"], s["sigma_pos_m"], "--", lw=0.8, label="fused 1-sigma")
        gaps = np.flatnonzero(np.diff(s["t_s"]) > 0.3)
        for g in gaps:
            ax.axvspan(s["t_s"][g], s["t_s"][g + 1], color="red", alpha=0.15, lw=0)
        ax.set_ylabel(f"boat {sysid} |e| (m)")
        ax.legend(fontsize=7, loc="upper right")
    axes[-1, 0].set_xlabel("boat time (s); red: samples lost on the link")
    fig.suptitle(f"Position error with {cfg.loss:.0%} packet loss (paper §5.5)")
    files.append(cfg.out / "estimation_error.png")
    fig.savefig(files[-1], dpi=120)
    plt.close(fig)
    return files
