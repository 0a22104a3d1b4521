"""The GCS core turns a vessel's OCEANO_DEPTH_CELLS into a Soundings action, and refuses garbage."""

from __future__ import annotations

import math

import numpy as np

import dialect as mav
from dialect import messages as dm
from dialect.budget import realistic_depth_cells, realistic_samples
from dialect.soundings import DepthReport
from dialect.stream import Encoder
from gcs.core import GcsCore, Notice, Soundings
from gcs.core.downlink import SampleAges


def _report(t_ms: int, rows: int = 4) -> DepthReport:
    return DepthReport(t_ms, 5.0, 10.0, 120, tuple(c for _, c in realistic_depth_cells(rows=rows)))


def _telemetry(enc: Encoder, boot_ms0: int) -> list[bytes]:
    samples = realistic_samples(10)
    base = samples[0].time_boot_ms
    shifted = [
        dm.VesselSample(boot_ms0 + s.time_boot_ms - base, *s.values, valid=s.valid) for s in samples
    ]
    return [enc.encode(dm.Telemetry(tuple(shifted[k : k + 5]))) for k in (0, 5)]


def test_a_depth_frame_is_a_soundings_action_on_the_gcs_clock_with_the_fused_sigma() -> None:
    core = GcsCore()
    enc = Encoder(3, mav.MAV_COMP_ID_AUTOPILOT1)
    # The vessel's boot clock reads 50 s when the GCS's reads 1000 s: each frame's last sample
    # (boot 50.8 s, 51.8 s, a few ms of jitter) arrives the 60 ms airtime floor after it.
    first, second = _telemetry(enc, 50_000)
    core.receive("l", "a", first, 1000.86)
    core.receive("l", "a", second, 1001.86)
    v = core.vessels[3]
    assert v.fused is not None
    acts = core.receive("l", "a", enc.encode(dm.DepthCells(_report(50_500))), 1003.0)
    (s,) = [a for a in acts if isinstance(a, Soundings)]
    assert s.vid == 3 and len(s.report.cells) == 28
    assert abs(s.t_s - 1000.5) < 0.005  # 50.5 s on the boat's clock, not the arrival at 1003 s
    assert s.horizontal_sigma_m == max(v.fused.sigma_x_m, v.fused.sigma_y_m) > 0
    assert abs(s.report.cells[0].depth_m - realistic_depth_cells(rows=1)[0][1].depth_m) <= 0.005
    assert v.depth == {"frames": 1, "cells": 28, "refused": 0}
    link = core.payloads.link(v, core.registry.vessels[3], None, core.fusion.counts(3), 1003.0)
    assert link["depth"] == {"frames": 1, "cells": 28, "refused": 0}


def test_garbage_is_a_counted_refusal_never_an_exception() -> None:
    core = GcsCore()
    enc = Encoder(4, mav.MAV_COMP_ID_AUTOPILOT1)
    core.receive("l", "a", _telemetry(enc, 0)[0], 10.0)
    rng = np.random.default_rng(26)
    soundings = refusals = 0
    for _ in range(200):
        data = bytes(rng.integers(0, 256, int(rng.integers(1, 249)), dtype=np.uint8))
        msg = mav.MAVLink_oceano_depth_cells_message(5000, data.ljust(248, b"\0"))
        acts = core.receive("l", "a", enc.encode(msg), 11.0)
        soundings += sum(isinstance(a, Soundings) for a in acts)
        refusals += sum(isinstance(a, Notice) and "depth frame refused" in a.text for a in acts)
    v = core.vessels[4]
    assert refusals == v.depth["refused"] == core.stats["depth_refused"] >= 150
    assert soundings == v.depth["frames"] and soundings + refusals == 200


def test_before_any_sample_the_arrival_time_and_an_unknown_sigma() -> None:
    core = GcsCore()
    enc = Encoder(5, mav.MAV_COMP_ID_AUTOPILOT1)
    acts = core.receive("l", "a", enc.encode(dm.DepthCells(_report(7000, rows=1))), 42.0)
    (s,) = [a for a in acts if isinstance(a, Soundings)]
    assert s.t_s == 42.0 and math.isnan(s.horizontal_sigma_m) and len(s.report.cells) == 7


def test_sample_ages_align_the_boot_clock() -> None:
    ages = SampleAges(8, floor_s=0.06)
    assert ages.gcs_time_s(1.0) is None
    ages.add(100.56, [0.3, 0.4, 0.5])  # lags 100.26, 100.16, 100.06: the clock is 100 s behind
    assert abs(ages.gcs_time_s(2.0) - 102.0) < 1e-9
