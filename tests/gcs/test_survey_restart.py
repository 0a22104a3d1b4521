"""A fleet survey across ``kill -9`` of the GCS (real processes on loopback): the restarted GCS
takes the survey back from its state DB and completes it without sailing the done lines again,
and keeps the live grid of the boats' soundings: every cell the killed GCS had stored, with its
depth, and more after. The sim's boats sound the bundled Limfjord seabed with single-beam
echosounders (a multibeam's 640 soundings/s a boat, ten times faster than real time, is more than
a shared core holds: its boats go silent); three lines, so a whole line is sounded after the
kill."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from gcs.survey import from_record
from planner.survey_cover import cross_track_stats
from tests._areas import box_area_file
from tests.procs import PY, free_tcp_port, free_udp_port, wait_until

pytestmark = pytest.mark.e2e
SPEED = 10.0
# Planning the survey holds the GCS's loop for a fraction of a wall second; ten times faster, that
# is seconds of GCS time, which would read as the boats' silence: the lost timeout is longer here.
LOST_AFTER_S = 20.0


def _book(db: Path):
    if not db.exists():
        return None
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=1.0)
        row = con.execute("SELECT doc FROM survey WHERE id = 's1'").fetchone()
        con.close()
    except sqlite3.Error:
        return None
    return None if row is None else from_record(json.loads(row[0]))


def _cells(book) -> dict[tuple[int, int], tuple[float, int]]:
    """The live grid's cells with data: ``(i, j)`` → (depth m, hits)."""
    if book is None or book.grid is None:
        return {}
    lay = book.grid.layers()
    r, c = np.nonzero(lay.hits > 0)
    return {
        (int(lay.i0 + ci), int(lay.j0 + ri)): (float(lay.depth_m[ri, ci]), int(lay.hits[ri, ci]))
        for ri, ci in zip(r, c)
    }


def _in_cell(book, lid: str) -> int:
    ln = book.book[lid]
    return sum(
        cross_track_stats(ln.xy_m, np.asarray(t), 0.5 * book.lines.spacing_m)["n"]
        for t in book.tracks.values()
        if len(t)
    )


def test_a_survey_survives_kill_9_of_the_gcs_without_resailing_done_lines(tmp_path: Path) -> None:
    port = free_udp_port()
    db = tmp_path / "gcs.db"
    cfg = tmp_path / "gcs.toml"
    area = box_area_file(tmp_path, 40.0, -10.0, 200.0, 98.0)  # three lines of 160 m, 36 m apart
    cfg.write_text(
        f'[survey]\narea = "{area}"\nvessels = [1, 2]\nid = "s1"\nswath_m = 40.0\n'
        "overlap = 0.1\nupdate_period_s = 0.5\n"
        # 1b asks for no full coverage: the lines decide when the survey is done, as without sonar
        'order = "1b"\n'
    )

    def gcs(name: str) -> subprocess.Popen:
        with open(tmp_path / f"{name}.log", "w") as log:  # the child's copy stays open
            return subprocess.Popen(
                PY
                + [
                    "gcs",
                    "--config",
                    str(cfg),
                    "--link",
                    f"udpin:127.0.0.1:{port}",
                    "--zenoh-listen",
                    f"tcp/127.0.0.1:{free_tcp_port()}",
                    "--state-db",
                    str(db),
                    "--time-scale",
                    str(SPEED),
                    "--lost-after",
                    str(LOST_AFTER_S),
                    "-v",
                ],
                stdout=log,
                stderr=subprocess.STDOUT,
            )

    first = gcs("run1")
    with open(tmp_path / "sim.log", "w") as log:
        sim = subprocess.Popen(
            PY
            + [
                "sim",
                "--boats",
                "2",
                "--gcs",
                f"udpout:127.0.0.1:{port}",
                "--speed",
                str(SPEED),
                "--gcs-timeout",
                "30",
                "--duration",
                "3000",
                "--seabed",
                "limfjord",
                "--sonar",
                "single",
            ],
            stdout=log,
            stderr=subprocess.STDOUT,
        )
    second = None
    try:

        def some_done():
            b = _book(db)
            done = b is not None and 1 <= b.counts()["done"] < len(b.lines)
            return b if done and len(_cells(b)) >= 20 else None

        before = wait_until(some_done, "done lines before the kill", [first, sim], 200)
        done_before = [lid for lid, ln in before.book.items() if ln.state == "done"]
        sailed_before = {lid: _in_cell(before, lid) for lid in done_before}
        os.kill(first.pid, signal.SIGKILL)
        first.wait()
        stored = _cells(_book(db))  # what the killed GCS had written last
        assert len(stored) >= 20
        time.sleep(0.5)
        second = gcs("run2")

        def grown():
            cells = _cells(_book(db))
            return cells if len(cells) > len(stored) else None

        grid = wait_until(grown, "the live grid growing after the restart", [second, sim], 200)
        assert set(stored) <= set(grid)
        # a cell no boat sounded again since is the stored one; one sounded again only gained hits
        same = [k for k in stored if grid[k][1] == stored[k][1]]
        assert all(grid[k][1] >= stored[k][1] for k in stored)
        assert len(same) >= 0.5 * len(stored)
        assert [grid[k][0] for k in same] == pytest.approx([stored[k][0] for k in same], abs=1e-9)

        def complete():
            b = _book(db)
            return b if b is not None and b.complete else None

        after = wait_until(complete, "the survey complete after the restart", [second, sim], 300)
        assert after.coverage() >= 0.99
        for lid in done_before:
            # the track inside a done line's cell grew by no more than crossing it, not sailing it
            assert (
                _in_cell(after, lid) - sailed_before[lid]
                < 0.25 * before.lines.length_m[before.lines.ids.index(lid)]
            )
        assert "resumed 1 survey" in (tmp_path / "run2.log").read_text()
    finally:
        for p in (second, first, sim):
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.wait(15)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
