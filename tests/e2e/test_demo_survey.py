"""``oceano demo --survey`` end to end, as real processes on loopback (issue 18's target).

The GCS (embedded router, state DB), the radio relay at 5 % loss and four SITL boats survey
the bundled Limfjord area; the last boat's process is stopped once half the area is covered,
and its lines go to the other three. Sped up 10x on every clock: about 150 s of wall time for
the 1 450 simulated s the survey takes.
"""

from __future__ import annotations

import numpy as np
import pytest

from gcs.demo import DemoConfig, run_demo
from gcs.demo.analysis import load_path_history, load_states
from gcs.demo.survey import read_book
from planner.survey_cover import ALONG_LINE_RAD
from tests.procs import free_tcp_port

pytestmark = pytest.mark.e2e
#: How far (m) the metres sailed along a line may stray from the metres the route builder planned
#: along it, over and above SPREAD of its length: mostly where a replanned path took over from the
#: one before (the GCS's states name the new path while the boat still sails the old one). One
#: run at load 20 on 2 cores: at most 25 m (a 206 m line), 15 lines within 0.1 % in all. Sailing a
#: line again that the plan did not (the shortest is 199 m) is far outside.
SLACK_M = 40.0
SPREAD = 0.03
TOTAL_SPREAD = 0.01  # of all the planned metres along lines, against all the sailed ones


def _sailed_along_m(line_xy_m, track, half_width_m: float) -> float:
    """Metres of ``track`` (local ENU points) sailed along the line: steps whose midpoint lies
    within ``half_width_m`` of it between its ends and that run within ALONG_LINE_RAD of it."""
    a, b = np.asarray(line_xy_m, float)
    length = float(np.hypot(*(b - a)))
    u = (b - a) / length
    n = np.array([-u[1], u[0]])
    t = np.asarray(track, float).reshape(-1, 2)
    if len(t) < 2:
        return 0.0
    step = np.diff(t, axis=0)
    mid = 0.5 * (t[1:] + t[:-1]) - a
    s, c = mid @ u, mid @ n
    norm = np.hypot(step[:, 0], step[:, 1])
    along = (
        (s >= 0)
        & (s <= length)
        & (np.abs(c) <= half_width_m)
        & (np.abs(step @ u) >= np.cos(ALONG_LINE_RAD) * np.maximum(norm, 1e-9))
    )
    return float(np.abs(step[along] @ u).sum())


def _project_m(pts: np.ndarray, p: np.ndarray) -> float:
    """Arc length (m) along the polyline ``pts`` of the point of it nearest ``p``."""
    a, d = pts[:-1], np.diff(pts, axis=0)
    seg = np.hypot(d[:, 0], d[:, 1])
    u = np.clip(np.einsum("ij,ij->i", p - a, d) / np.maximum(seg, 1e-9) ** 2, 0.0, 1.0)
    k = int(np.argmin(np.hypot(*(a + u[:, None] * d - p).T)))
    return float(np.concatenate([[0.0], np.cumsum(seg)])[k] + u[k] * seg[k])


def _cut(pts: np.ndarray, s0_m: float, s1_m: float) -> np.ndarray:
    """The stretch of the polyline ``pts`` between arc lengths ``s0_m`` and ``s1_m``."""
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    inner = pts[(s > s0_m) & (s < s1_m)]
    ends = [
        np.array([np.interp(v, s, pts[:, 0]), np.interp(v, s, pts[:, 1])]) for v in (s0_m, s1_m)
    ]
    return np.vstack([ends[0], inner, ends[1]])


def _planned_stretches(states_jsonl) -> list[np.ndarray]:
    """What the route builder planned that the boats were sent along: each path the GCS planned
    (in the order planned), from where its boat was when it took over to where the boat was when
    the next one replaced it (or the end), each point local ENU (m)."""
    states, paths = load_states(states_jsonl), load_path_history(states_jsonl)
    out = []
    for sysid, by_id in paths.items():
        st = states.get(sysid)
        for pid, path in by_id.items():
            on = st["path_id"] == pid if st is not None else np.zeros(0, bool)
            if not on.any():
                continue
            pts = np.column_stack([path["x_m"], path["y_m"]])
            xy = np.column_stack([st["x_m"][on], st["y_m"][on]])
            s0, s1 = _project_m(pts, xy[0]), _project_m(pts, xy[-1])
            if s1 > s0:
                out.append(_cut(pts, s0, s1))
    return out


def test_the_survey_demo_covers_the_area_with_one_boat_dropped_and_sails_no_line_twice(
    tmp_path,
) -> None:
    cfg = DemoConfig(
        boats=4,
        survey=True,
        sonar=False,  # judged by the tracks (issue 18); the soundings' survey: test_demo_bathymetry
        loss=0.05,
        speed=10.0,
        duration_s=2400.0,
        out=tmp_path,
        consoles=0,
        late_console=False,
        zenoh_port=free_tcp_port(),
        web_port=None,
    )
    # (no late console: test_demo_processes holds it; its 30 s ask timed out once at load 20)
    summary = run_demo(cfg, log=lambda m: None)
    survey = summary["survey"]
    assert summary["ended"] == "finished", summary["ended"]
    assert survey["complete"] and survey["coverage_pct"] >= 99.0, survey
    assert survey["reallocations"] >= 2  # the first allocation, and the dropped boat's lines moved
    book = read_book(cfg.out)
    assert book is not None and book.complete
    assert 4 not in book.boats  # dropped halfway
    assert not summary["boats"]["4"]["finished"]
    # said to be dropped on purpose, with its time and its route's progress then; drawn to there
    drop = summary["survey_drop"]
    assert drop["sysid"] == 4 and drop["reallocated"] and 0.2 < drop["progress"] < 0.9, drop
    assert summary["story"][0].startswith(f"boat 4: dropped at t={drop['t_s']:.0f} s on purpose")
    assert (cfg.out / "truth_drop.npz").exists() and "fused_rmse_m" in summary["boats"]["4"]
    # complete in the book's words; the radio's loss taken apart
    assert survey["completion"].startswith("complete: "), survey["completion"]
    assert any(line.startswith("radio, boats to GCS: ") for line in summary["story"])
    # Nothing sailed that the route builder did not plan: metres sailed along each line by every
    # boat against the metres its planned paths run along it (as far as each path was in force).
    # The tracks cannot tell surveying from a transit, and a planned transit may run along a
    # covered line to reach work further along its row, so the plan is the measure, not the
    # line's length (a fixed 1.1x of it failed once on a loaded machine at 1.125x). The plans
    # themselves sail no line three times over.
    half = 0.5 * book.lines.spacing_m
    stretches = _planned_stretches(cfg.out / "states.jsonl")
    totals = np.zeros(2)  # planned, sailed (m)
    for lid, ln in book.book.items():
        length = float(np.hypot(*(ln.xy_m[1] - ln.xy_m[0])))
        sailed = sum(_sailed_along_m(ln.xy_m, t, half) for t in book.tracks.values())
        planned = sum(_sailed_along_m(ln.xy_m, t, half) for t in stretches)
        assert planned <= 2.05 * length, (lid, planned, length)
        assert abs(sailed - planned) <= SPREAD * length + SLACK_M, (lid, sailed, planned, length)
        totals += (planned, sailed)
    assert abs(totals[1] - totals[0]) <= TOTAL_SPREAD * totals[0], totals
    # the routes replanned when the lines moved are followed from where the boats were
    for sysid in ("1", "2", "3"):
        b = summary["boats"][sysid]
        assert b["paths"] >= 2, b
        assert b["cross_track_max_m"] < 1.5 and b["cross_track_rms_m"] < 0.3, (sysid, b)
