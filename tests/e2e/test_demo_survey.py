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
from tests.procs import free_tcp_port
from gcs.demo.survey import read_book
from planner.survey_cover import ALONG_LINE_RAD

pytestmark = pytest.mark.e2e
#: Lines a transit may run along again. The dropped boat goes at half coverage (DROP_AT) with about
#: two of its four lines (15 lines, 4 boats) left; the boat that takes each may reach it along one
#: covered line of its row.
TRANSITS = 2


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
    along = (s >= 0) & (s <= length) & (np.abs(c) <= half_width_m) & (
        np.abs(step @ u) >= np.cos(ALONG_LINE_RAD) * np.maximum(norm, 1e-9))
    return float(np.abs(step[along] @ u).sum())


def test_the_survey_demo_covers_the_area_with_one_boat_dropped_and_sails_no_line_twice(tmp_path) -> None:
    cfg = DemoConfig(boats=4, survey=True, loss=0.05, speed=10.0, duration_s=2400.0, out=tmp_path,
                     consoles=0, zenoh_port=free_tcp_port(), web_port=None)
    summary = run_demo(cfg, log=lambda m: None)
    survey = summary["survey"]
    assert summary["ended"] == "finished", summary["ended"]
    assert survey["complete"] and survey["coverage_pct"] >= 99.0, survey
    assert survey["reallocations"] >= 2  # the first allocation, and the dropped boat's lines moved
    book = read_book(cfg.out)
    assert book is not None and book.complete
    assert 4 not in book.boats  # dropped halfway
    assert not summary["boats"]["4"]["finished"]
    # Nothing sailed twice: metres sailed along each line by every boat, against its length. The
    # tracks cannot tell surveying from a transit, and a transit may run along a covered line to
    # reach work further along its row (the boat that takes the dropped boat's holiday reaches it
    # along the covered part; four runs: one line 1.56-2.0x, every other 0.99-1.005x; a fifth, on
    # a loaded CI machine, 1.12x in all). So: no line three times over, at
    # most TRANSITS lines sailed again by a transit, and every other line together within 3 % of
    # sailing each once (the tracking's own spread).
    half = 0.5 * book.lines.spacing_m
    excess = {}  # line id -> (metres sailed along it beyond its length, its length)
    for lid, ln in book.book.items():
        length = float(np.hypot(*(ln.xy_m[1] - ln.xy_m[0])))
        sailed = sum(_sailed_along_m(ln.xy_m, t, half) for t in book.tracks.values())
        assert 0.95 * length <= sailed <= 2.05 * length, (lid, sailed, length)
        excess[lid] = (sailed - length, length)
    transited = sorted(excess, key=lambda lid: excess[lid][0], reverse=True)[:TRANSITS]
    rest = [excess[lid] for lid in excess if lid not in transited]
    assert sum(e for e, _ in rest) <= 0.03 * sum(n for _, n in rest), (transited, excess)
    # the routes replanned when the lines moved are followed from where the boats were
    for sysid in ("1", "2", "3"):
        b = summary["boats"][sysid]
        assert b["paths"] >= 2, b
        assert b["cross_track_max_m"] < 1.5 and b["cross_track_rms_m"] < 0.3, (sysid, b)
