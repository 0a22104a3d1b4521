"""The depth slot lent to the GCS's uplink (gcs.core.channel.Channel.lend_depth, gcs.core.transmit):
the credit's bounds, and 12 sonar boats at 5 Hz in a 1 s cycle with their depth (the only reserve
that fits them, 5 %: 22 B of uplink a cycle, no path window) starting a survey at once, on one
simulated clock (gcs.sitl.harness): every boat's route goes out through lent turns, the depth
cells still reach the GCS, and every boat's telemetry keeps coming."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from dialect.stream import Encoder
from gcs.core import CoreConfig, GcsCore, Soundings
from gcs.core.channel import Channel
from gcs.core.linkplan import SURVEY_DEPTH_BYTES_PER_S, VesselTraffic, plan_channel
from gcs.sitl.harness import Harness
from gcs.survey import DeskConfig, SurveyDesk
from simulator.fleet import SimFleet
from simulator.radio import RadioChannel, RadioParams
from simulator.seabed import limfjord_seabed
from simulator.sonar import SonarSpec
from tests._areas import ORIGIN, box_area_file

BOATS, SURVEY_S = 12, 60.0


def _plan():
    return plan_channel(
        [VesselTraffic(i) for i in range(1, BOATS + 1)],
        uplink_reserve=0.05,
        max_cycle_s=1.0,
        min_rate_hz=5.0,
        depth_bytes_per_s=SURVEY_DEPTH_BYTES_PER_S,
    )


def test_the_credit_takes_every_other_turn_and_a_round_after_a_quiet_spell() -> None:
    plan, ch = _plan(), Channel(0, Encoder(255, 190))
    lent = [ch.lend_depth(plan, 0.5, True) for _ in range(100)]
    assert sum(lent) == 50 and not any(a and b for a, b in itertools.pairwise(lent))
    for _ in range(30):  # nothing waiting: the credit is kept to half a round of 12 turns
        assert not ch.lend_depth(plan, 0.5, False)
    assert ch.lend_credit == 6.0
    lent = [ch.lend_depth(plan, 0.5, True) for _ in range(100)]
    assert lent[:11] == [True] * 11 and lent[11] is False
    assert sum(lent) == 50 + 5  # over any run, share x cycles and a half round more at most
    assert not any(ch.lend_depth(plan, 0.0, True) for _ in range(10))  # 0: never


@pytest.fixture(scope="module")
def survey(tmp_path_factory) -> dict:
    core = GcsCore(
        CoreConfig(
            origin=ORIGIN,
            uplink_reserve=0.05,
            depth_bytes_per_s=SURVEY_DEPTH_BYTES_PER_S,
            depth_lend_share=0.5,
        )
    )
    x0 = np.zeros((BOATS, 5))
    x0[:, 0], x0[:, 1] = 20.0, np.arange(BOATS) * 40.0  # west of the area, spread across it
    sim = SimFleet(BOATS, ORIGIN, seed=3, x0=x0, seabed=limfjord_seabed(ORIGIN), sonar=SonarSpec())
    radio = RadioChannel(RadioParams(loss_p=0.02), seed=3)
    h = Harness(core, sim, radio, keep_states=False)
    desk = SurveyDesk(core, DeskConfig(policy="auto", update_period_s=2.0))
    core.verb_handlers["survey"] = desk.command
    cells: list[int] = [0]

    def on_action(a, t_s: float) -> None:
        desk.on_action(a, t_s)
        if isinstance(a, Soundings):
            cells[0] += len(a.report.cells)

    h.on_action = on_action
    h.run(15.0)  # found, planned, fused: the origin and the plans went through lent turns too
    found = sum(v.fused is not None for v in core.vessels.values())
    area = box_area_file(tmp_path_factory.mktemp("lend"), 50.0, -10.0, 450.0, 40.0 * BOATS + 10)
    core.command(
        {"verb": "survey", "id": "s1", "area": str(area), "vessels": list(range(1, BOATS + 1))},
        h.t_s,
    )
    t0, first, cycles0 = h.t_s, {}, core.stats["beacons"]
    lent0 = core.stats.get("depth_turns_lent", 0)
    while h.t_s < t0 + SURVEY_S:
        h.run(1.0)
        desk.tick(h.t_s)
        for v in core.vessels.values():
            if getattr(v.path, "windows_acked", 0) and v.sysid not in first:
                first[v.sysid] = h.t_s - t0
    return {
        "core": core,
        "sim": sim,
        "radio": radio,
        "found": found,
        "first": first,
        "cells": cells[0],
        "cycles": core.stats["beacons"] - cycles0,
        "lent": core.stats.get("depth_turns_lent", 0) - lent0,
        "t": h.t_s,
    }


def test_every_boat_s_route_goes_out_through_lent_turns(survey) -> None:
    core, first = survey["core"], survey["first"]
    print("lend:", sorted(first.items()), survey["lent"], survey["cycles"], core.stats)
    assert survey["found"] == BOATS  # without lending, one boat still had no origin at 90 s
    assert core.plan.uplink_bytes_per_cycle == 22 and core.plan.depth_slot_bytes == 96
    assert len(first) == BOATS and max(first.values()) <= 45.0, first
    # bounded: half the cycles and half a round of 12 more at most
    assert 0.3 * survey["cycles"] <= survey["lent"] <= 0.5 * survey["cycles"] + 6


def test_the_depth_still_drains_and_nobody_s_telemetry_starves(survey) -> None:
    core, sim, radio = survey["core"], survey["sim"], survey["radio"]
    sent = sum(c.depth.stats["depth_frames_out"] for c in sim.cores)
    assert sent >= 15 and core.stats["depth_frames"] >= 0.8 * sent, (sent, core.stats)
    assert survey["cells"] >= 300
    assert radio.stats.collisions <= 10  # (60 when a 45 B command ran into the depth slot)
    for v in core.vessels.values():
        rec = core.registry.vessels[v.vid]
        assert not rec.lost and survey["t"] - rec.last_seen_s <= 1.5, (v.sysid, rec)
