"""A restart that is quiet, without sockets: the restored plan, the boats' phase, the grace, the
records.

The sans-IO parts (:class:`gcs.core.channel.Channel`, :class:`gcs.core.registry.Registry`, the plan
and channel records of :mod:`gcs.core.linkplan` and :mod:`gcs.records.store`) each on their own,
then the whole core killed and restarted mid-mission against SITL boats on the simulated clock
(:mod:`gcs.sitl.harness`).
"""

from __future__ import annotations

import re
import sqlite3

import pytest

import dialect as mav
from dialect.modes import RoverMode
from dialect.stream import Encoder, FrameParser
from gcs.core import CoreConfig, GcsCore, Notice, Send
from gcs.core.channel import PHASE_LISTEN_CYCLES, Channel, boats_phase
from gcs.core.linkplan import VesselTraffic, plan_channel, plan_from_record, plan_record
from gcs.core.records import ChannelRecord
from gcs.core.registry import Registry, VesselFound, VesselLost
from gcs.errors import LinkPlanError, StoreError
from gcs.records.store import Store
from gcs.sitl.harness import Harness
from simulator.fleet import SimFleet
from simulator.radio import RadioChannel, RadioParams


def _plan(n: int = 3, plan_id: int = 7):
    return plan_channel(
        [VesselTraffic(s) for s in range(1, n + 1)], plan_id=plan_id, order=[3, 1, 2]
    )


def test_a_plan_record_gives_the_plan_back_exactly_and_a_bad_one_names_its_field():
    plan = _plan()
    assert plan_from_record(plan_record(plan)) == plan
    bad = plan_record(plan) | {"cycle_s": float("nan")}
    with pytest.raises(LinkPlanError, match="cycle_s = nan"):
        plan_from_record(bad)
    late = plan_record(plan)
    late["slots"] = [[1, 0.95, 0.2]]  # ends after the cycle
    with pytest.raises(LinkPlanError, match=r"slots\[0\]"):
        plan_from_record(late)
    twice = plan_record(plan)
    twice["slots"] = [[1, 0.1, 0.05], [1, 0.2, 0.05]]
    with pytest.raises(LinkPlanError, match=r"slots\[1\]"):
        plan_from_record(twice)
    with pytest.raises(LinkPlanError, match="schema"):
        plan_from_record({"plan_id": 1})


def test_the_boats_phase_is_the_earliest_of_the_largest_group_of_estimates():
    # three boats' frames, each late by its own delays, one a cycle later, and one far off (a boat
    # that gave its slot up sends freely): the earliest of the group
    assert boats_phase([10.30, 10.34, 11.31, 10.80, 10.32], 1.0) == 10.30
    # across the cycle's wrap: 0.98 and 2.01 are one phase, 0.98 the earlier
    assert boats_phase([2.01, 0.98, 3.99], 1.0) == 0.98
    assert boats_phase([5.0], 2.0) == 5.0


def test_a_restored_channel_listens_then_starts_its_cycle_at_the_phase_its_boats_keep():
    plan = _plan()
    ch = Channel(0, Encoder(255, 190))
    ch.restore(plan)
    assert ch.plan_id == plan.plan_id and not ch.cycle_due(
        100.0
    )  # the first tick starts the listen
    boats_cycle = 100.37  # the boats' cycle began here (their last beacon's phase)
    for sysid in (3, 1, 2):
        slot = plan.slot_of(sysid)
        end = (
            boats_cycle + (21 + 40) / plan.bytes_per_s + slot.start_s
        )  # a 40-byte frame in the slot
        ch.heard_in_slot(sysid, plan.plan_id, 40, end + 0.004 * sysid)  # each a few ms late
        assert not ch.cycle_due(end + 0.01)
    t = boats_cycle + plan.cycle_s
    while not ch.cycle_due(t):
        t = round(t + 0.001, 6)
    assert ch.phase_adopted
    assert ch.cycle_start_s == pytest.approx(
        boats_cycle + 2 * plan.cycle_s, abs=0.006
    )  # a cycle's listen
    # nobody heard in a slot: it starts on its own once the listen is over
    quiet = Channel(0, Encoder(255, 190))
    quiet.restore(plan)
    assert not quiet.cycle_due(50.0)
    assert not quiet.cycle_due(50.0 + PHASE_LISTEN_CYCLES * plan.cycle_s - 0.01)
    assert (
        quiet.cycle_due(50.0 + PHASE_LISTEN_CYCLES * plan.cycle_s) and quiet.phase_adopted is False
    )


def test_a_restored_vessel_is_not_yet_heard_then_found_or_lost_only_after_its_grace():
    reg = Registry(lost_after_s=3.0)
    reg.restore(1, "oceano", 5.0)
    reg.restore(2, "oceano", 5.0)
    assert (
        reg.tick(1000.0) == []
    )  # the grace starts at the first tick, whenever the process got there
    assert reg.seen(1, 1, 9, "link0", ("127.0.0.1", 1), 1000.5) == [VesselFound(1, again=False)]
    assert reg.seen(1, 1, 10, "link0", ("127.0.0.1", 1), 1004.0) == []
    assert reg.tick(1004.9) == []  # 2 silent for 4.9 s, but within its grace
    assert reg.tick(1005.1) == [VesselLost(2, pytest.approx(5.1))]
    assert not reg.vessels[1].lost and reg.vessels[2].lost
    assert reg.seen(2, 1, 3, "link0", ("127.0.0.1", 2), 1006.0) == [VesselFound(2, again=False)]


def test_channel_records_round_trip_through_the_store_and_a_bad_row_names_table_and_row(tmp_path):
    db = tmp_path / "gcs.db"
    plan = _plan()
    rec = ChannelRecord(0, plan, {1: 7, 2: 7, 3: 6}, (1, 3), (57.0525, 9.927))
    store = Store(db)
    store.save_channels([rec])
    store.close()
    again = Store(db)
    assert again.channels() == [rec]
    again.close()
    con = sqlite3.connect(db)
    con.execute('UPDATE channel SET doc = replace(doc, \'"acked":{"1":7\', \'"acked":{"1":70000\')')
    con.commit()
    con.close()
    with pytest.raises(StoreError, match=r"table channel, row 0 \(network 0\): acked\[1\] = 70000"):
        Store(db)
    fresh = Store(db, fresh=True)  # --fresh-state: set aside, started anew
    assert fresh.channels() == [] and fresh.set_aside is not None
    fresh.close()


def test_a_replan_before_the_first_tick_keeps_every_restored_slot():
    # (a signed frame asks for one at once, before the service's loop has ticked)
    plan = _plan()
    core = GcsCore(CoreConfig())
    core.restore([], [ChannelRecord(0, plan, {1: 7, 2: 7, 3: 7})])
    core.channel(0).ask_replan(5.0)
    core.flush()
    assert [s.sysid for s in core.plan.slots] == [3, 1, 2]
    assert all(
        core.vessels[vid].plan_id_acked == core.plan.plan_id for vid in (1, 2, 3)
    )  # nothing to resend


def _fleet(seed: int = 1, n: int = 4):
    cfg = CoreConfig()
    core = GcsCore(cfg)
    sim = SimFleet(n, cfg.origin, seed=seed)
    radio = RadioChannel(RadioParams(loss_p=0.05), seed=seed)
    return cfg, core, sim, radio, Harness(core, sim, radio, keep_states=False)


def test_a_core_killed_mid_mission_restarts_on_its_plan_at_the_boats_phase_on_the_sim_clock():
    """4 boats at 5 % loss: the GCS dies mid-mission (its records as the state DB last had them),
    the boats sail on for 8 s (their GCS-loss failsafe fires at 5 s: each finishes what it holds and
    keeps station, still in AUTO), a new core restores them: its first beacon lands at their phase,
    nothing collides, nobody is lost, no plan or origin is sent again, and every mission ends with
    nothing the boats held sent twice, without an operator command. Boat 4, which its operator put
    in HOLD before the kill, stays in HOLD: a failsafe's hold is the boat's (its mode stays AUTO,
    its windows resume it), an operator's is a mode, and a restart sends no mode. (A restore without
    the plan, as before, had 249 collisions in the minute after: benchmarks/restart.py.)"""
    cfg, core, sim, radio, h = _fleet()
    h.run(15.0)
    for s in range(1, 5):
        core.command(
            {
                "verb": "assign",
                "vessel": s,
                "start": True,
                "waypoints": [[0.0, 20.0 * s], [240.0, 20.0 * s], [240.0, 20.0 * s + 40.0]],
            },
            h.t_s,
        )
    # what the service's store holds: each network's latest record, saved when it changed
    saved = {}
    for _ in range(40):
        h.run(1.0)
        saved.update({r.network: r for r in core.take_dirty_channels()})
    assert radio.stats.collisions == 0
    plan = core.plan
    channels = list(saved.values())
    assert channels[0].plan == plan and channels[0].acked == dict.fromkeys(
        range(1, 5), plan.plan_id
    )
    core.command({"verb": "hold", "vessel": 4}, h.t_s)
    h.run(3.0)
    assert sim.cores[3].helm.mode == RoverMode.HOLD
    saved.update({r.network: r for r in core.take_dirty_channels()})
    vessels = core.snapshot(sorted(core.vessels))
    held = {r.vid: r.path.held_end for r in vessels}
    h.gcs_muted = True  # killed: the boats hear nothing
    h.run(8.0)
    assert all(c.follower.failsafe for c in sim.cores)
    assert [c.helm.mode for c in sim.cores] == [RoverMode.AUTO] * 3 + [RoverMode.HOLD]
    new = GcsCore(cfg)
    new.add_link("radio", datagram=True)
    notes = new.restore(vessels, channels)
    assert any(
        f"link plan {plan.plan_id} restored: 4 vessels" in a.text
        for a in notes
        if isinstance(a, Notice)
    )
    sent, events = [], []
    h.gcs, h.gcs_muted = new, False
    h.on_action = lambda a, t: (
        sent.append(a.data)
        if isinstance(a, Send)
        else events.append(a.text)
        if isinstance(a, Notice)
        else None
    )
    restarted = h.t_s
    while new.stats["beacons"] == 0:
        h.run(0.05)
    first_beacon = h.t_s
    assert first_beacon - restarted <= (PHASE_LISTEN_CYCLES + 1) * plan.cycle_s + 0.1
    assert new.channels[0].phase_adopted
    h.run(2 * plan.cycle_s)  # two cycles after its first beacon: every boat heard, in its slot
    assert all(
        new.registry.vessels[vid].heard and first_beacon <= new.registry.vessels[vid].last_seen_s
        for vid in range(1, 5)
    )
    while h.t_s < restarted + 200.0 and not all(
        new.vessels[vid].path.finished for vid in (1, 2, 3)
    ):
        h.run(1.0)
    assert radio.stats.collisions == 0
    assert not [
        e for e in events if " lost" in e or re.search(r"link plan \d+: \d+ vessels?", e)
    ], events
    assert new.plan == plan and new.stats.get("rejoins", 0) == 0
    parser = FrameParser(datagram=True)
    msgids = {e.msgid for d in sent for e in parser.feed(d) if hasattr(e, "msgid")}
    assert (
        mav.MAVLINK_MSG_ID_OCEANO_LINK_PLAN not in msgids
        and mav.MAVLINK_MSG_ID_OCEANO_ORIGIN not in msgids
    )
    for vid, v in new.vessels.items():
        assert v.path.finished == (vid != 4), (vid, v.path.current_index, v.path.total)
        assert v.path.lowest_index_sent is None or v.path.lowest_index_sent >= held[vid]
    assert [c.helm.mode for c in sim.cores] == [RoverMode.AUTO] * 3 + [RoverMode.HOLD]
    assert not any(c.follower.failsafe for c in sim.cores)
