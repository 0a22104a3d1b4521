"""A survey boat replanned mid-line continues its old path (a splice), sans-IO on one clock.

The desk on a GCS core, SITL boats and the radio model (:class:`gcs.sitl.harness.Harness`):
three boats on their lines, the survey reallocated by the operator; each moving boat's new
path must start on its old path ahead of it by the first window's expected latency times its
speed, and the boats' true tracks must stay on their paths across the splice.
"""

from __future__ import annotations

import numpy as np
import pytest

from gcs.core import CoreConfig, GcsCore
from gcs.core.paths import SPLICE_TOLERANCE_M, ahead_on_path
from gcs.sitl.harness import Harness
from gcs.survey import DeskConfig, SurveyDesk
from gcs.survey.desk import COMMAND_FRAME_BYTES
from gcs.survey.splice import RETRY_CYCLES
from gcs.uplink import first_window_latency_s
from simulator.fleet import SimFleet
from simulator.paths import cross_track_error
from simulator.radio import RadioChannel, RadioParams
from tests._areas import ORIGIN, box_area_file

#: The boats' cross-track on a straight line under the harness's guidance and 2 % loss: the
#: survey demo's lines measure RMS 0.15-0.29 m and at most 0.92 m (summary lines' cross_track).
LINE_XTE_MAX_M = 1.0


def _on_polyline_m(pts: np.ndarray, p: np.ndarray) -> tuple[float, float]:
    """Distance (m) of ``p`` from the polyline ``pts`` and the arc length (m) of its foot."""
    a, d = pts[:-1], np.diff(pts, axis=0)
    seg = np.hypot(d[:, 0], d[:, 1])
    u = np.clip(np.einsum("ij,ij->i", p - a, d) / np.maximum(seg, 1e-9) ** 2, 0.0, 1.0)
    off = np.hypot(*(a + u[:, None] * d - p).T)
    k = int(np.argmin(off))
    return float(off[k]), float(np.concatenate([[0.0], np.cumsum(seg)])[k] + u[k] * seg[k])


@pytest.mark.e2e
def test_a_boat_replanned_mid_line_starts_its_new_path_ahead_on_its_old_one(tmp_path):
    core = GcsCore(CoreConfig(origin=ORIGIN))
    x0 = np.zeros((3, 5))
    x0[:, 0], x0[:, 1] = 20.0, [0.0, 45.0, 90.0]
    sim = SimFleet(3, ORIGIN, seed=3, x0=x0)
    h = Harness(core, sim, RadioChannel(RadioParams(loss_p=0.02), seed=3), keep_states=False)
    desk = SurveyDesk(core, DeskConfig(policy="manual", update_period_s=2.0))
    core.verb_handlers["survey"] = desk.command
    h.on_action = lambda a, t: desk.on_action(a, t)
    h.run(15.0)
    area = box_area_file(tmp_path, 50.0, -10.0, 250.0, 98.0)
    core.command(
        {"verb": "survey", "id": "s1", "area": str(area), "vessels": [1, 2, 3], "swath_m": 40.0},
        h.t_s,
    )
    h.run(70.0)  # on their first lines, at cruise speed
    old = {}
    for vid in (1, 2, 3):
        v = core.vessels[vid]
        assert not v.path.finished and np.hypot(v.fused.vx_mps, v.fused.vy_mps) > 1.5
        old[vid] = (
            v.path.points.copy(),
            v.path.current_index,
            v.path.held_end,
            np.array([v.fused.x_m, v.fused.y_m]),
        )
    t_plan = h.t_s
    desk.command({"action": "reallocate", "id": "s1"}, t_plan)
    plan = core.channels[0].plan
    window = min(28 + 5 * core.config.window_points, plan.uplink_bytes_per_cycle)
    latency_s = (
        first_window_latency_s(
            plan.cycle_s,
            plan.uplink_bytes_per_cycle,
            plan.gcs_slot_s,
            window + COMMAND_FRAME_BYTES,
            3.0,
        )
        + RETRY_CYCLES * plan.cycle_s
    )
    # 1 s cycle, 0.15 s GCS slot (122 B): half a cycle, then the 3 boats' windows and commands
    # (3 x 210 B: the 6th slot), and one lost window's retry (two cycles)
    assert latency_s == pytest.approx(0.5 + 7 * plan.cycle_s + plan.gcs_slot_s), latency_s
    assert desk.stats["splices"] == 3
    walked = 0.0
    for vid, (pts, cur, held, here) in old.items():
        new = core.vessels[vid].path.points
        off, s_new = _on_polyline_m(pts[:, :2], new[0, :2])
        _, s_here = _on_polyline_m(pts[:, :2], here)
        assert off <= SPLICE_TOLERANCE_M, (vid, off)  # on the old path
        expected = ahead_on_path(pts, cur, tuple(here), latency_s, held).ahead_m
        # ahead of the boat by the expected latency at its speed reference (2 m/s on a line)
        assert abs((s_new - s_here) - expected) < 0.5, (vid, s_new - s_here, expected)
        assert abs(expected - 2.0 * latency_s) < 0.5, (vid, expected, latency_s)
        # the new path leaves along the old one: its first leg within 3 degrees of it
        u_new = np.diff(new[:2, :2], axis=0)[0]
        k = (
            int(
                np.searchsorted(
                    np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts[:, :2], axis=0).T))]),
                    s_new,
                )
            )
            - 1
        )
        u_old = pts[k + 1, :2] - pts[k, :2]
        cos = float(u_new @ u_old) / (np.hypot(*u_new) * np.hypot(*u_old))
        assert cos > np.cos(np.radians(3.0)), (vid, cos)
        walked += s_new - s_here
    assert desk.stats["spliced_m"] == pytest.approx(walked, abs=1.0)
    h.run(60.0)
    # The true tracks across the splice: each sample within the line-following error of the old
    # path (before the new one's start) or the new one, plus the splice's tolerance.
    truth = sim.truth_arrays()
    for vid, (pts, _cur, _held, _here) in old.items():
        t = truth[f"t_s_{vid}"]
        sel = t >= t[-1] - 60.0
        x, y = truth[f"x_m_{vid}"][sel], truth[f"y_m_{vid}"][sel]
        new = core.vessels[vid].path.points
        xte = np.minimum(
            cross_track_error(x, y, pts[:, 0], pts[:, 1]),
            cross_track_error(x, y, new[:, 0], new[:, 1]),
        )
        assert xte.max() < LINE_XTE_MAX_M + SPLICE_TOLERANCE_M, (vid, float(xte.max()))
        # planned for the last window of the three: no boat is past its new path's start when
        # its first window goes (it would start where the boat is, points skipped)
        assert core.vessels[vid].path.points_skipped == 0, vid
