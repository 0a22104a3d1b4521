"""The demo's results: what the GCS, the boats and the consoles wrote, read back and compared.

Reads the output folder of :func:`gcs.demo.run_demo` (``states.jsonl``, ``truth.npz``, the
GCS's tlog, the link and console logs) and makes the summary: per boat the fused position
RMSE against truth and against raw GNSS, the cross-track error of the true track from the
planned path (:func:`simulator.paths.cross_track_error`), mission progress, and the link
statistics. Every time and rate in the summary is in simulated seconds: the relays run on the
wall clock at ``speed`` times the baud, so their figures are converted back
(:func:`link_in_simulated_s`) and stand next to the real radio's capacity (960 B/s at 9600
baud). Pure reading and arithmetic: no process is started here.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from gcs.schemas import SCHEMA_GNSS, SCHEMA_PATH, SCHEMA_SAMPLE, SCHEMA_STATE
from simulator.paths import cross_track_error

if TYPE_CHECKING:
    from .config import DemoConfig


def _path_id(state: dict) -> int:
    pid = (state.get("mission") or {}).get("path_id")
    return pid if isinstance(pid, int) and pid >= 0 else -1


def load_states(path: Path) -> dict[int, dict[str, np.ndarray]]:
    """The fused states the GCS wrote (``oceano.state/1`` lines of states.jsonl), per vessel, as
    arrays.

    Per vessel: ``t_s``, ``x_m``, ``y_m``, ``sigma_pos_m``, ``wall_s``, ``path_id`` (the path the
    state was on, -1 before any) and ``finished`` (the state says that path is finished) arrays,
    ``last`` (the last payload) and ``finished_t_s``, the vessel's time of the first state that
    says its mission finished (NaN if none did).
    """
    rows: dict[int, list[dict]] = {}
    for line in path.read_text().splitlines():
        try:
            p = json.loads(line)
        except json.JSONDecodeError:
            continue
        if p.get("schema") == SCHEMA_STATE:
            rows.setdefault(p["sysid"], []).append(p)
    out = {}
    for sysid, ps in rows.items():
        out[sysid] = {
            k: np.array([p[k] for p in ps], dtype=float)
            for k in ("t_s", "x_m", "y_m", "sigma_pos_m")
        }
        out[sysid]["wall_s"] = np.array([p.get("wall_s", np.nan) for p in ps], dtype=float)
        out[sysid]["last"] = ps[-1]
        # The path each state was on (-1: none yet): a survey boat gets a new path when lines move.
        out[sysid]["path_id"] = np.array([_path_id(p) for p in ps], dtype=float)
        out[sysid]["finished"] = np.array(
            [bool((p.get("mission") or {}).get("finished")) for p in ps]
        )
        done = [p["t_s"] for p in ps if (p.get("mission") or {}).get("finished")]
        out[sysid]["finished_t_s"] = float(done[0]) if done else math.nan
    return out


def load_truth(path: Path) -> dict[int, dict[str, np.ndarray]]:
    """Truth written by ``oceano sim --truth-out FILE.npz`` (keys ``t_s_<sysid>``, ``x_m_<sysid>``,
    ...)."""
    data = np.load(path)
    out: dict[int, dict[str, np.ndarray]] = {}
    for sysid in data["sysids"]:
        s = int(sysid)
        out[s] = {name: data[f"{name}_{s}"] for name in ("t_s", "x_m", "y_m")}
    return out


def _tracks(rows: dict[int, list[tuple[float, float, float]]]) -> dict[int, dict[str, np.ndarray]]:
    """``(t_s, x_m, y_m)`` rows per vessel → arrays ``t_s``, ``x_m``, ``y_m`` per vessel."""
    return {
        k: {
            "t_s": np.array([r[0] for r in v]),
            "x_m": np.array([r[1] for r in v]),
            "y_m": np.array([r[2] for r in v]),
        }
        for k, v in rows.items()
    }


def load_raw_gnss(tlog: Path) -> dict[int, dict[str, np.ndarray]]:
    """The raw GNSS positions the GCS received (from its tlog), per vessel: t_s, x_m, y_m."""
    import dialect as mav
    from dialect.messages import (
        OCEANO_MESSAGE_IDS,
        LinkPlan,
        SampleBatch,
        Telemetry,
        Valid,
        VesselSample,
        from_mavlink,
    )
    from dialect.stream import Frame, FrameParser
    from gcs.core.linkplan import DEFAULT_STEPS
    from gcs.records.tlog import read_tlog

    rows: dict[int, list[tuple[float, float, float]]] = {}
    parser = FrameParser(datagram=True)
    steps = (
        DEFAULT_STEPS  # a telemetry frame is read at the steps of the link plan it was sent under
    )
    for _, raw in read_tlog(tlog):
        for ev in parser.feed(raw):
            if not isinstance(ev, Frame) or ev.msgid not in OCEANO_MESSAGE_IDS:
                continue
            if isinstance(ev.message, mav.MAVLink_oceano_telemetry_message):
                value = Telemetry.from_mavlink(ev.message, steps)
            else:
                value = from_mavlink(ev.message)
            if isinstance(value, LinkPlan):
                steps = value.step_mult
            samples = (
                value.samples
                if isinstance(value, (SampleBatch, Telemetry))
                else ((value,) if isinstance(value, VesselSample) else ())
            )
            for smp in samples:
                if smp.valid & Valid.X and smp.valid & Valid.Y:
                    rows.setdefault(ev.sysid, []).append((smp.t_s, smp.x_m, smp.y_m))
    return _tracks(rows)


def load_standard_samples(
    path: Path, schema: str = SCHEMA_GNSS
) -> dict[int, dict[str, np.ndarray]]:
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
    return _tracks(rows)


def _rmse(err: np.ndarray) -> float:
    err = err[np.isfinite(err)]
    return float(np.sqrt(np.mean(err**2))) if err.size else math.nan


def within_truth(track: dict[str, np.ndarray], truth: dict[str, np.ndarray]) -> dict:
    """The points of ``track`` inside the truth's time span: a boat stopped early (the survey
    demo's dropped boat) has no truth after its stop, where the GCS may still predict it."""
    t = np.asarray(track["t_s"], float)
    tt = np.asarray(truth["t_s"], float)
    if not tt.size:
        return {k: v[:0] for k, v in track.items() if isinstance(v, np.ndarray)}
    keep = (t >= tt[0]) & (t <= tt[-1])
    if keep.all():
        return track
    return {
        k: (v[keep] if isinstance(v, np.ndarray) and v.shape[:1] == t.shape else v)
        for k, v in track.items()
    }


def frame_loss(tlog: Path, sysids: set[int]) -> dict[int, float]:
    """Per boat (of ``sysids``), the share of its frames the GCS missed by sequence number, from
    the tlog of what the GCS received: what the GCS's link payload calls ``loss`` (the console's
    ``loss_%``), every cause together."""
    from dialect.stream import Frame, FrameParser
    from gcs.records.tlog import read_tlog

    last: dict[tuple[int, int], int] = {}
    got: dict[int, int] = {}
    missed: dict[int, int] = {}
    parser = FrameParser(datagram=True)
    for _, raw in read_tlog(tlog):
        for ev in parser.feed(raw):
            if not isinstance(ev, Frame) or ev.sysid not in sysids:
                continue
            key = (ev.sysid, ev.compid)
            gap = (ev.seq - last[key] - 1) % 256 if key in last else 0
            if key in last and ev.seq == last[key]:
                continue  # a duplicate
            last[key] = ev.seq
            got[ev.sysid] = got.get(ev.sysid, 0) + 1
            missed[ev.sysid] = missed.get(ev.sysid, 0) + gap
    return {s: missed[s] / (got[s] + missed[s]) for s in got if got[s] + missed[s]}


def position_error_m(track: dict[str, np.ndarray], truth: dict[str, np.ndarray]) -> np.ndarray:
    """Distance (m) of each point of ``track`` (``t_s``, ``x_m``, ``y_m``) from the truth at its
    time (points outside the truth's time span: see :func:`within_truth`)."""
    tx = np.interp(track["t_s"], truth["t_s"], truth["x_m"])
    ty = np.interp(track["t_s"], truth["t_s"], truth["y_m"])
    return np.hypot(track["x_m"] - tx, track["y_m"] - ty)


def mission_cross_track_m(
    truth: dict[str, np.ndarray], path: dict[str, np.ndarray], finished_t_s: float = math.nan
) -> np.ndarray:
    """Cross-track error (m) of the true track from the planned path over the whole mission:
    from the boat's first true sample (it lies at the path's start until it holds its first
    window) to ``finished_t_s`` (its own clock, s), when its mission ended. After that the boat
    holds station at the path's end, drifting inside its hold radius (3 m) while the others
    finish: that is not following the path, and it made up most of the "cross-track" error of
    the demo's whole run once the start was planned from the boats' poses (issue 15). NaN
    ``finished_t_s`` (never finished): the whole track.
    """
    t = np.asarray(truth["t_s"], float)
    keep = t <= finished_t_s if math.isfinite(finished_t_s) else np.ones(t.shape, bool)
    return cross_track_error(
        np.asarray(truth["x_m"])[keep], np.asarray(truth["y_m"])[keep], path["x_m"], path["y_m"]
    )


def cross_track_by_path_m(
    truth: dict[str, np.ndarray],
    paths: dict[int, dict[str, np.ndarray]],
    states: dict[str, np.ndarray],
    switch_s: float = 20.0,
) -> np.ndarray:
    """Cross-track error (m) of the true track, each true sample against the path in force at
    its time, while that path is being followed.

    The state in force at a true sample is the latest fused state at or before it (``states``:
    ``t_s``, ``path_id``, ``finished`` arrays, as :func:`load_states` gives them); before the
    first state that names a path, the first path planned (the boat lies at its start). Samples
    whose state in force says the path is finished are left out (station keeping at its end, as
    in :func:`mission_cross_track_m`). A survey boat's path is replaced whenever lines move (a
    boat dropped out, a holiday re-queued); measured against its last path alone, the lines it
    sailed before read as hundreds of metres "off". ``paths``: every path the vessel was sent,
    by path id.

    A state is stamped with its sample's time but names the path the GCS held when it fused it,
    which on a loaded machine is some simulated seconds later (at ``--speed 10``, a tenth of a
    wall second behind is a simulated second). So around a change of path, a true sample is
    judged against each path that the states within ``switch_s`` simulated seconds of it name,
    and the nearest counts: the boat follows one of them. Away from a change it is one path.
    """
    if not paths:
        return np.zeros(0)
    t = np.asarray(truth["t_s"], float)
    x, y = np.asarray(truth["x_m"], float), np.asarray(truth["y_m"], float)
    st, sp = np.asarray(states["t_s"], float), np.asarray(states["path_id"], float)
    done = np.asarray(states["finished"], bool)
    named = sp >= 0
    order = np.argsort(st[named], kind="stable")
    st, sp, done = st[named][order], sp[named][order].astype(int), done[named][order]
    first = min(paths)
    i = np.searchsorted(st, t, side="right") - 1
    if st.size:
        j = np.clip(i, 0, None)
        in_force = np.where(i >= 0, sp[j], first)
        keep = ~np.where(i >= 0, done[j], False)
    else:
        in_force, keep = np.full(t.shape, first), np.ones(t.shape, bool)
    # The paths named by the states within switch_s of each sample, the one in force among them.
    lo = np.searchsorted(st, t - switch_s, side="left")
    hi = np.searchsorted(st, t + switch_s, side="right")
    near = [
        tuple(sorted({int(in_force[k]), *(int(p) for p in sp[lo[k] : hi[k]])}))
        for k in range(t.size)
    ]
    xte = np.full(t.shape, np.nan)
    for group in {n for n, k in zip(near, keep, strict=True) if k}:
        sel = keep & np.array([n == group for n in near])
        errs = [
            cross_track_error(x[sel], y[sel], p["x_m"], p["y_m"])
            for p in (paths.get(pid, paths[first]) for pid in group)  # unkept record: the first
        ]
        xte[sel] = np.min(errs, axis=0)
    return xte[keep]


def lost_spans(
    t_s: np.ndarray, interval_s: float | None = None, tolerance: float = 1.5
) -> list[tuple[float, float]]:
    """Where a boat's samples went missing: ``(start_s, end_s)`` of each gap between consecutive
    samples longer than ``tolerance`` times the boat's own expected interval.

    ``interval_s`` is that interval (s): a stock boat's GLOBAL_POSITION_INT stream interval (one
    sample per report); by default the median spacing of the samples, an oceano boat's sample
    rate while most of them arrive. A boat that reports every 0.5 s is then not "lost" between
    reports.
    """
    t = np.asarray(t_s, float)
    if t.size < 3:
        return []
    d = np.diff(t)
    interval = float(np.median(d)) if interval_s is None else float(interval_s)
    if not interval > 0:
        return []
    gaps = np.flatnonzero(d > tolerance * interval)
    return [(float(t[g]), float(t[g + 1])) for g in gaps]


def expected_interval_s(cfg: DemoConfig, sysid: int) -> float | None:
    """A boat's expected sample interval (s): for a stock boat the GLOBAL_POSITION_INT interval the
    GCS sets (the demo keeps its default, :data:`dialect.budget.REDUCED_STREAM_HZ`); None for an
    oceano boat (its samples' own median spacing, see :func:`lost_spans`)."""
    if sysid <= cfg.boats:
        return None
    from dialect.budget import REDUCED_STREAM_HZ

    hz = dict(REDUCED_STREAM_HZ)["GLOBAL_POSITION_INT"]
    return 1.0 / hz if hz > 0 else None


def load_path_history(path: Path) -> dict[int, dict[int, dict[str, np.ndarray]]]:
    """Every path the GCS planned for each vessel (``oceano.path/1`` lines of states.jsonl), by
    vessel, then by path id in the order planned; each ``x_m``, ``y_m`` (local ENU, m)."""
    out: dict[int, dict[int, dict[str, np.ndarray]]] = {}
    if not path.exists():
        return out
    for line in path.read_text().splitlines():
        if f'"{SCHEMA_PATH}"' not in line:
            continue
        try:
            p = json.loads(line)
            rec = {"x_m": np.array(p["x_m"], float), "y_m": np.array(p["y_m"], float)}
            out.setdefault(int(p["sysid"]), {})[int(p.get("path_id", -1))] = rec
        except (json.JSONDecodeError, KeyError, TypeError, ValueError):
            continue  # a line cut by a killed writer
    return out


def load_paths(path: Path) -> dict[int, dict[str, np.ndarray]]:
    """The last path the GCS planned for each vessel (``oceano.path/1`` lines of states.jsonl)."""
    return {sysid: list(by_id.values())[-1] for sysid, by_id in load_path_history(path).items()}


#: Relay figures that are durations (wall s → simulated s: times the speed-up) and rates (divided by
#: it).
_LINK_DURATIONS = ("elapsed_s", "airtime_s", "busy_s")
_LINK_RATES = ("throughput_bytes_per_s", "capacity_bytes_per_s")


def link_in_simulated_s(report: dict, speed: float) -> dict:
    """A relay's statistics (``oceano link --stats-json``, run at ``speed`` times the baud on the
    wall clock) in simulated seconds: durations times ``speed``, rates divided by it. Counters
    and the utilisation (a ratio) are unchanged; ``baud`` is the radio's real one."""
    out = dict(report)
    if out.get("clock") == "simulated":
        speed = 1.0  # a relay run with --speed reports in simulated seconds already
    for key in _LINK_DURATIONS:
        if isinstance(out.get(key), (int, float)):
            out[key] = out[key] * speed
    for key in _LINK_RATES:
        if isinstance(out.get(key), (int, float)):
            out[key] = out[key] / speed
    if isinstance(out.get("capacity_bytes_per_s"), (int, float)):
        out["baud"] = round(out["capacity_bytes_per_s"] * 10)  # 8N1: ten bits a byte
    out["clock"] = "simulated"
    return out


def _read_json(path: Path) -> dict | None:
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError:
        return None


def summarise(
    cfg: DemoConfig,
    finished: dict[int, bool],
    *,
    ended: str = "finished",
    wall_s: float | None = None,
) -> dict:
    """The summary of a run in ``cfg.out``.

    ``ended`` says how the run ended (``finished``, ``time``, ``interrupted``, ``terminated``;
    a survey that nothing a boat can reach is left of, but not complete: ``settled``);
    ``simulated_s`` is the simulated time the boats actually ran (the longest true track),
    ``duration_s`` the limit.
    """
    out: dict = {
        "boats": {},
        "config": {
            "boats": cfg.boats,
            "standard_boats": cfg.standard_boats,
            "loss": cfg.loss,
            "speed": cfg.speed,
            "seed": cfg.seed,
            "duration_s": cfg.duration_s,
        },
    }
    states, truth, gnss = load_run(cfg)
    # The truth is written when the boats stop; without it, the GCS's states tell nearly as much.
    ran = [float(tr["t_s"][-1]) for tr in truth.values() if len(tr["t_s"])] or [
        float(s["t_s"][-1]) for s in states.values() if len(s["t_s"])
    ]
    out["ended"] = ended
    out["simulated_s"] = round(max(ran, default=0.0), 1)
    if wall_s is not None:
        out["wall_s"] = round(wall_s, 1)
    sim_boats = {}
    for name in ("sim_summary.json", "sim_std_summary.json"):
        sim = _read_json(cfg.out / name) or {}
        sim_boats.update({b["sysid"]: b for b in sim.get("boats", []) if "sysid" in b})
    reported = load_standard_samples(cfg.out / "states.jsonl", SCHEMA_SAMPLE)
    paths = load_path_history(cfg.out / "states.jsonl")
    gcs_summary = {}
    if (cfg.out / "gcs_summary.json").exists():
        try:
            gcs_summary = {
                v["sysid"]: v
                for v in json.loads((cfg.out / "gcs_summary.json").read_text())["vessels"]
            }
        except (json.JSONDecodeError, KeyError):
            pass
    tlog = cfg.out / "gcs.tlog"
    seq_loss = frame_loss(tlog, set(cfg.sysids[: cfg.boats])) if tlog.exists() else {}
    for sysid in cfg.sysids:
        b: dict = {
            "finished": bool(finished.get(sysid, False)),
            "kind": "standard" if sysid > cfg.boats else "oceano",
        }
        if sysid in gcs_summary and "uplink" in gcs_summary[sysid]:
            b["uplink"] = gcs_summary[sysid]["uplink"]
        for key in (
            "join_s",
            "sample_age_p99_s",
        ):  # first frame to slot; age of a sample when fused
            if sysid in gcs_summary and key in gcs_summary[sysid]:
                b[key] = gcs_summary[sysid][key]
        if sysid in sim_boats:
            sb = sim_boats[sysid]
            b["boat"] = {
                k: sb[k] for k in ("mission_complete", "frames_out", "frames_in") if k in sb
            }
        s, tr = states.get(sysid), truth.get(sysid)
        if s is not None:
            mission = s["last"].get("mission", {})
            b["mission_progress"] = mission.get("progress")
            b["states"] = int(len(s["t_s"]))
        if sysid in seq_loss:
            b["gcs_loss"] = round(seq_loss[sysid], 4)
        if s is not None and tr is not None and len(tr.get("t_s", [])):
            b["fused_rmse_m"] = _rmse(position_error_m(within_truth(s, tr), tr))
            for key, source in (("gnss_rmse_m", gnss), ("reported_rmse_m", reported)):
                g = source.get(sysid)
                if g is not None and len(g["t_s"]):
                    b[key] = _rmse(position_error_m(within_truth(g, tr), tr))
            if sysid in paths:
                xte = cross_track_by_path_m(tr, paths[sysid], s)
                b["paths"] = len(paths[sysid])
                b["cross_track_rms_m"] = _rmse(xte)
                b["cross_track_max_m"] = float(np.max(xte)) if xte.size else math.nan
                if math.isfinite(s["finished_t_s"]):
                    b["finished_t_s"] = round(s["finished_t_s"], 2)
        out["boats"][str(sysid)] = b
    for name in ("link.json", "link_std.json"):
        report = _read_json(cfg.out / name)
        if report is not None:
            out[name.removesuffix(".json")] = link_in_simulated_s(report, cfg.speed)
    gcs = _read_json(cfg.out / "gcs_summary.json")
    if gcs is not None:
        out["gcs_summary"] = gcs
        if gcs.get("link_plans", {}).get("0"):
            out["link_plan"] = gcs["link_plans"]["0"]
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


def load_run(cfg: DemoConfig) -> tuple[dict, dict, dict]:
    """States, truth and raw GNSS of every boat (oceano boats: from the tlog; standard boats: the
    receiver fixes of their GPS_RAW_INT)."""
    states = load_states(cfg.out / "states.jsonl") if (cfg.out / "states.jsonl").exists() else {}
    truth = load_truth(cfg.out / "truth.npz") if (cfg.out / "truth.npz").exists() else {}
    for name in ("truth_std.npz", "truth_drop.npz"):  # stock boats; the survey's dropped boat
        if (cfg.out / name).exists():
            truth.update(load_truth(cfg.out / name))
    gnss = load_raw_gnss(cfg.out / "gcs.tlog") if (cfg.out / "gcs.tlog").exists() else {}
    gnss.update(load_standard_samples(cfg.out / "states.jsonl"))
    return states, truth, gnss
