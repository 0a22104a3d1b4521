"""The channel as a fleet sees it, in process on the simulated clock (GCS core, SITL boats, radio).

Boats switched on together join through the join windows without anything declared lost or any
retry spent; the status folded into the telemetry reaches the GCS as a HEARTBEAT and a
PATH_ACK would have; and the noise-tied steps cost the fusion (almost) nothing.
"""

from __future__ import annotations

import numpy as np
import pytest

from dialect import messages as dm
from dialect import telemetry_codec as tc
from dialect.budget import realistic_samples
from dialect.stream import Encoder
from gcs.core import CoreConfig, GcsCore, Notice
from gcs.core.linkplan import DEFAULT_STEPS
from gcs.sitl.harness import Harness, truth_at
from planner import bundled_mission_path, load_mission
from simulator.fleet import SimFleet
from simulator.radio import RadioChannel, RadioParams

MISSION = load_mission(bundled_mission_path())


def _join(
    seed: int, spread_s: float = 0.0
) -> tuple[GcsCore, SimFleet, RadioChannel, Harness, dict, list]:
    """12 boats switched on together (at seeded random times within ``spread_s``), 5 % loss, run
    until all hold a slot (at most 20 s): the time each got it, and the GCS's warnings."""
    on = np.random.default_rng([seed, 0x50]).uniform(0.0, spread_s, 12) if spread_s else None
    core = GcsCore(CoreConfig(origin=MISSION.origin))
    sim = SimFleet(
        12, MISSION.origin, seed=seed, switch_on_s=None if on is None else list(on - on.min())
    )
    radio = RadioChannel(RadioParams(loss_p=0.05), seed=seed)
    h = Harness(core, sim, radio, keep_states=False)
    warnings: list[str] = []
    h.on_action = lambda a, t: (
        warnings.append(a.text) if isinstance(a, Notice) and a.level != "info" else None
    )
    slot_at: dict[int, float] = {}
    while h.t_s < 20.0 and len(slot_at) < 12:
        h.run(0.1)
        slot_at.update(
            {
                c.sysid: h.t_s
                for c in sim.cores
                if c.schedule.plan is not None and c.sysid not in slot_at
            }
        )
    return core, sim, radio, h, slot_at, warnings


@pytest.mark.parametrize("seed", range(1, 21))
def test_twelve_boats_switched_on_together_hold_slots_within_5_cycles_at_5_percent_loss(
    seed: int,
) -> None:
    core, _sim, radio, h, slot_at, warnings = _join(seed)
    assert len(slot_at) == 12, sorted(slot_at)
    plan = core.plan
    assert (len(plan.slots), plan.rate_hz, plan.cycle_s) == (12, 5.0, 1.0)
    # The target: 5 cycles (measured 1.3-4.3 s over 40 seeds, benchmarks/channel.py).
    assert max(slot_at.values()) <= 5 * plan.cycle_s
    h.run(5.0)  # the last plans acknowledged
    assert not [
        w for w in warnings if "retries" in w
    ]  # no command or window out of retries while joining
    assert not [w for w in warnings if "lost" in w], warnings
    assert all(v.plan_id_acked == plan.plan_id for v in core.vessels.values())
    before = radio.stats.collisions
    h.run(10.0)
    assert radio.stats.collisions == before  # once joined the slots hold


@pytest.mark.parametrize("seed", range(1, 11))
def test_twelve_boats_switched_on_within_a_second_join_without_loss_or_retries_run_out(
    seed: int,
) -> None:
    core, _, _, h, slot_at, warnings = _join(seed, spread_s=1.0)
    assert len(slot_at) == 12, sorted(slot_at)
    # From the first switch-on: 2.2-5.3 s in seeds 1-40 but one, 7.3 s (benchmarks/channel.py).
    assert max(slot_at.values()) <= 8.0 * core.plan.cycle_s
    h.run(5.0)
    assert not [w for w in warnings if "retries" in w or "lost" in w], warnings


def test_the_folded_status_reaches_the_gcs_and_its_mavlink_out() -> None:
    core = GcsCore(CoreConfig(origin=MISSION.origin))
    core.add_link("radio")
    samples = tuple(realistic_samples(5))
    frame = dm.Telemetry(samples, tc.Status(10, True, False, None), DEFAULT_STEPS, True)
    core.receive("radio", "a", Encoder(4, 1).encode(frame), 0.0)
    v = core.vessels[4]
    assert (v.mode, v.armed, v.system_status, v.samples) == (
        10,
        True,
        4,
        5,
    )  # AUTO, armed, MAV_STATE_ACTIVE
    status = core.command({"verb": "status"}, 0.1)[0]
    assert {"mode": "AUTO", "armed": True}.items() <= status["vessels"][0].items()
    frame = dm.Telemetry(samples, tc.Status(4, False, True, None), DEFAULT_STEPS, True)
    core.receive("radio", "a", Encoder(4, 1).encode(frame), 1.0)
    assert (v.mode, v.armed, v.system_status) == (
        4,
        False,
        5,
    )  # HOLD, disarmed, MAV_STATE_CRITICAL (failsafe)


def _fused_rmse(step_fraction: float) -> float:
    core = GcsCore(CoreConfig(origin=MISSION.origin, step_fraction=step_fraction))
    sim = SimFleet(2, MISSION.origin, seed=5)
    h = Harness(core, sim, RadioChannel(RadioParams(loss_p=0.0), seed=5))
    h.run(10.0)
    for s in (1, 2):
        core.command(
            {
                "verb": "assign",
                "sysid": s,
                "mission": str(bundled_mission_path()),
                "offset_m": [0, 8 * (s - 1)],
                "start": True,
            },
            h.t_s,
        )
    h.run(90.0)
    errs = []
    for i in range(2):
        st = [p for p in h.stats.published if p["sysid"] == i + 1 and p["t_s"] > 30.0]
        t = np.array([p["t_s"] for p in st])
        tx, ty = truth_at(sim, i, t)
        errs.append(
            np.hypot(np.array([p["x_m"] for p in st]) - tx, np.array([p["y_m"] for p in st]) - ty)
        )
    return float(np.sqrt(np.mean(np.concatenate(errs) ** 2)))


def test_noise_tied_steps_keep_the_fused_position_within_5_percent_of_full_resolution() -> None:
    coarse, full = _fused_rmse(0.25), _fused_rmse(0.0)
    assert full < 0.5
    assert coarse <= 1.05 * full, (coarse, full)


def test_a_signed_fleet_s_uplink_keeps_inside_the_gcs_slot_and_its_windows_are_held() -> None:
    # Signed frames are 13 B longer, the beacon too: priced as unsigned, the last window of each
    # cycle ran into the first boat's slot and collided there, every cycle, so no window was held.
    key = bytes(range(64, 96))
    core = GcsCore(CoreConfig(origin=MISSION.origin), signing_key=key)
    sim = SimFleet(2, MISSION.origin, seed=4, signing_key=key, sign_telemetry=True)
    radio = RadioChannel(RadioParams(loss_p=0.0), seed=4)
    h = Harness(core, sim, radio, keep_states=False)
    h.run(10.0)  # joined
    for s in (1, 2):
        core.command(
            {
                "verb": "assign",
                "sysid": s,
                "waypoints": [[0, 8 * s], [120, 8 * s], [120, 60 + 8 * s]],
                "start": True,
            },
            h.t_s,
        )
    h.run(15.0)  # both boats hold their slots by now (seed 4: the second at 20 s)
    before = dict(radio.stats.per_side["gcs"])
    h.run(30.0)
    after = radio.stats.per_side["gcs"]
    assert after["sent"] - before["sent"] > 50 and after["collided"] == before["collided"]
    for s in (1, 2):
        up = core.status(h.t_s, s)["vessels"][0]["uplink"]
        assert up["windows_acked"] == up["windows_sent"] >= 2 and up["failures"] == 0, up


def test_a_lost_vessel_still_gets_its_moved_slot_so_a_fleet_does_not_cascade_into_loss() -> None:
    """12 boats on a 2 s cycle (a 20 ms guard, as the sped-up demo has): a vessel lost while the
    plan moved its slot kept sending in its old one, into another vessel's, and got nothing more
    from the GCS while lost; the two were lost for good, their slots released, the plan shrank
    and moved more slots, and the fleet fell to 3 vessels with 784 collisions in 150 s (seed 2).
    The new plan now goes to a lost vessel too."""
    core = GcsCore(CoreConfig(origin=MISSION.origin, guard_s=0.02))
    sim = SimFleet(12, MISSION.origin, seed=2)
    radio = RadioChannel(RadioParams(loss_p=0.05), seed=2)
    h = Harness(core, sim, radio, keep_states=False)
    h.run(40.0)
    plan_id, collisions = core.plan.plan_id, radio.stats.collisions
    h.run(60.0)  # before the fix: plan 11 of 10 vessels at 85 s, 385 collisions by 100 s
    assert len(core.plan.slots) == 12 and core.plan.cycle_s == 2.0
    assert core.plan.plan_id - plan_id <= 2, (plan_id, core.plan.plan_id)
    assert not any(r.lost for r in core.registry.vessels.values())
    assert all(
        (c.schedule.plan is not None and c.schedule.plan.plan_id == core.plan.plan_id)
        or core.vessels[c.sysid].plan_id_acked == core.plan.plan_id
        for c in sim.cores
    )
    assert radio.stats.collisions - collisions < 60, radio.stats.collisions - collisions


def test_a_vessel_whose_slot_was_released_drops_it_and_joins_again_without_sending_into_another():
    """Boat 2 hears the GCS but is not heard for longer than ``release_slot_after_s``: its slot is
    released and boat 3 moves into it. Named in the join windows, boat 2 drops its old slot and
    asks again, instead of sending into boat 3's when it is heard again (every cycle, both lost)."""
    core = GcsCore(CoreConfig(origin=MISSION.origin))
    sim = SimFleet(3, MISSION.origin, seed=3)
    radio = RadioChannel(RadioParams(loss_p=0.0), seed=3)
    h = Harness(core, sim, radio, keep_states=False)
    h.run(10.0)
    first, mid, last = (s.sysid for s in core.plan.slots)  # in the order they joined
    boat = sim.cores[mid - 1].schedule
    old = boat.plan
    assert old is not None and old.plan_id == core.plan.plan_id
    h.muted_boats.add(mid)
    h.run(35.0)  # not heard for 35 s: lost, then its slot released (30 s)
    assert [s.sysid for s in core.plan.slots] == [first, last]
    assert core.plan.slot_of(last).start_s == pytest.approx(
        old.slot_start_s
    )  # the last boat moved into it
    assert boat.plans_dropped == {"released": 1} and boat.plan is None
    h.muted_boats.clear()
    collisions = radio.stats.collisions
    h.run(10.0)
    assert [s.sysid for s in core.plan.slots] == [
        first,
        last,
        mid,
    ]  # asked again, got the next slot
    assert boat.plan.slot_start_s == pytest.approx(core.plan.slot_of(mid).start_s)
    assert radio.stats.collisions == collisions
    assert not any(r.lost for r in core.registry.vessels.values())


def test_a_boat_that_hears_no_beacon_for_plan_timeout_s_gives_its_slot_up() -> None:
    core = GcsCore(CoreConfig(origin=MISSION.origin))
    sim = SimFleet(1, MISSION.origin, seed=1)
    h = Harness(core, sim, RadioChannel(RadioParams(loss_p=0.0), seed=1), keep_states=False)
    h.run(5.0)
    schedule = sim.cores[0].schedule
    assert schedule.plan is not None
    h.gcs_muted = True  # the GCS off the air: no beacon
    h.run(29.0)
    assert schedule.plan is not None  # within plan_timeout_s (30 s) the slot is kept
    h.run(2.0)
    assert schedule.plan is None and schedule.plans_dropped == {"silence": 1}
    h.gcs_muted = False
    h.run(5.0)
    assert schedule.plan is not None and schedule.plan.plan_id == core.plan.plan_id  # joined again
