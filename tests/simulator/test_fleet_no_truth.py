"""A simulated fleet without its truth log (``SimFleet(log=False)``, ``oceano sim --no-truth``): a
run of days keeps nothing per tick, and asking for the truth it did not keep is a typed error."""

from __future__ import annotations

import subprocess
import sys

import pytest

from planner.geodesy import GeoOrigin
from simulator.errors import SimulatorParameterError
from simulator.fleet import SimFleet

ORIGIN = GeoOrigin(57.05, 9.93, 0.0)


def test_a_fleet_without_truth_log_keeps_nothing_per_tick():
    kept, bare = SimFleet(2, ORIGIN, seed=1), SimFleet(2, ORIGIN, seed=1, log=False)
    for sim in (kept, bare):
        sim.advance_to(sim.t_s + 2.0)
    assert len(kept.fleet.log) == 10  # 2 s of 5 Hz control ticks
    assert bare.fleet.log is None
    assert bare.fleet.t_s == pytest.approx(kept.fleet.t_s)
    with pytest.raises(SimulatorParameterError, match="no truth log"):
        bare.truth(0)


def test_sim_refuses_no_truth_with_the_outputs_that_need_it(tmp_path):
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "gcs.cli",
            "sim",
            "--no-truth",
            "--truth-out",
            str(tmp_path / "t.npz"),
            "--duration",
            "1",
        ],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert r.returncode == 2
    assert "--no-truth" in r.stderr and "--truth-out" in r.stderr
