"""A boat joining a channel, as the boat sees it: switch-on, join windows, its request, its slot.

One simulated boat and a GCS that talks to it in bytes
(:class:`tests.simulator.test_vehicle_core.Bench`, on a simulated clock). The fleet-level figures
(12 boats in 5 cycles) are in ``tests/gcs/test_channel_join.py`` and ``benchmarks/channel.py``.
"""

from __future__ import annotations

import pytest

import dialect as mav
from dialect import messages as dm
from dialect.errors import DialectDecodeError, DialectRangeError
from dialect.stream import Encoder
from simulator.vehicle.config import VehicleConfig
from simulator.vehicle.join import Joining

from .test_vehicle_core import Bench, _air, _of

# The boat's join requests are its origin report (the GCS set no origin yet) or its HEARTBEAT.
REQUESTS = {"OCEANO_ORIGIN", "HEARTBEAT"}


def _names(frames) -> list[str]:
    return [f.message.get_type() for _, f in frames]


def _window(
    start_s: float = 0.3, minislots: int = 10, minislot_s: float = 0.03, joined=()
) -> dm.JoinWindow:
    return dm.JoinWindow(1, start_s, minislots, minislot_s, tuple(joined))


def test_a_boat_switched_on_sends_only_its_heartbeat_until_it_hears_a_beacon_or_listen_s_passes():
    b = Bench(config=VehicleConfig(free_jitter_s=0.0))  # listen_s 5 s, the default
    early = b.run(5.0)
    assert set(_names(early)) == {"HEARTBEAT"} and 4 <= len(early) <= 6  # 1 Hz, nothing else
    later = b.run(8.0)
    assert {"OCEANO_TELEMETRY", "GLOBAL_POSITION_INT"} <= set(
        _names(later)
    )  # no GCS beacons: streams
    quiet = Bench(config=VehicleConfig(free_jitter_s=0.0, listen_s=0.0)).run(2.0)
    assert "OCEANO_TELEMETRY" in _names(quiet)  # listen_s 0: a boat alone with a standard GCS


def test_the_request_goes_alone_in_the_minislot_its_system_id_picks() -> None:
    b = Bench(config=VehicleConfig(free_jitter_s=0.0))
    b.run(0.5)
    b.heartbeat()  # the beacon: the cycle starts as it ends
    cycle = b.t
    b.send(_window(start_s=0.3, minislots=10))
    frames = b.run(cycle + 0.9)
    assert len(frames) == 1 and _names(frames)[0] in REQUESTS, _names(frames)
    t, f = frames[0]
    start = cycle + 0.3 + (b.core.sysid % 10) * 0.03  # sysid 1: minislot 1 of 10
    assert start - 1e-9 <= t and t + _air(f) <= start + 0.03 + 1e-9


def test_a_window_whose_beacon_was_lost_still_places_the_request_in_this_cycle() -> None:
    b = Bench(config=VehicleConfig(free_jitter_s=0.0))
    b.run(0.5)
    b.heartbeat()  # the last beacon heard
    b.run(1.5)  # the next cycle's beacon is lost: its window alone arrives, as the frame after it
    frame = b.gcs.encode(_window(start_s=0.3, minislots=10))
    b.core.receive(frame, b.t)
    cycle = b.t - len(frame) * 10 / 9600.0
    frames = b.run(b.t + 0.9)
    assert [n for n in _names(frames) if n in REQUESTS] and len(frames) == 1
    t, _ = frames[0]
    assert t == pytest.approx(
        cycle + 0.3 + 0.03, abs=0.006
    )  # this cycle's minislot 1, not a past one


def test_a_listed_boat_stops_asking_and_a_plan_for_several_vessels_gives_it_its_slot() -> None:
    b = Bench(config=VehicleConfig(free_jitter_s=0.0))
    b.run(0.5)
    b.heartbeat()
    b.send(_window(joined=(1,)))  # heard and given a slot: its plan is on its way
    assert b.run(b.t + 0.9) == []
    b.heartbeat()
    cycle = b.t
    other = dm.LinkPlan(
        0, 3, 5.0, 5, 1.0, 0.128, 0.065, target_component=0, slot_step_s=0.07, slot_order=(2, 4)
    )
    b.send(other)  # not listed: not its plan, not its to refuse
    assert b.core.schedule.plan is None
    b.send(
        dm.LinkPlan(
            0,
            3,
            5.0,
            5,
            1.0,
            0.128,
            0.065,
            target_component=0,
            slot_step_s=0.07,
            slot_order=(2, 0, 1),
        )
    )
    plan = b.core.schedule.plan
    assert plan is not None and (plan.plan_id, plan.slot_start_s, plan.slot_len_s) == (
        3,
        pytest.approx(0.268),
        0.065,
    )
    frames = b.run(cycle + 1.0)
    acks = [
        m for _, m in _of(frames, "OCEANO_ACK") if m.msgid == mav.MAVLINK_MSG_ID_OCEANO_LINK_PLAN
    ]
    assert [a.ref for a in acks] == [3]  # each vessel acknowledges its own slot
    assert all(
        cycle + 0.268 - 1e-9 <= t and t + _air(f) <= cycle + 0.268 + 0.065 + 1e-9 for t, f in frames
    )


def test_a_plan_for_several_vessels_from_another_boat_is_ignored() -> None:
    b = Bench(config=VehicleConfig(free_jitter_s=0.0))
    b.run(0.5)
    b.heartbeat()
    spoof = dm.LinkPlan(
        0, 3, 5.0, 5, 1.0, 0.128, 0.065, target_component=0, slot_step_s=0.07, slot_order=(1,)
    )
    b.core.receive(Encoder(9, 1).encode(spoof), b.t)  # from system 9, a boat
    assert b.core.schedule.plan is None


def test_the_fixed_minislot_is_left_for_a_random_one_once_it_failed_in_a_window_of_that_size() -> (
    None
):
    # Two boats whose system ids share a residue modulo 4 meet once in minislot 1, then part.
    a, b = Joining(1, [1, 0]), Joining(5, [5, 0])
    w = _window(start_s=0.0, minislots=4, minislot_s=1.0)
    assert a.window(w, 0.0, 0.0) and b.window(w, 0.0, 0.0)
    assert a.attempt == b.attempt == (1.0, 2.0)
    picks = set()
    for k in range(1, 12):
        for j in (a, b):
            if j.window(w, 10.0 * k, 10.0 * k):
                picks.add((j.sysid, j.attempt[0] - 10.0 * k))
    assert (
        len({p for s, p in picks if s == 1}) > 1 and len({p for s, p in picks if s == 5}) > 1
    )  # drawn
    # A window of another size: sysid mod 3 again (1 and 2, apart).
    w3 = _window(start_s=0.0, minislots=3, minislot_s=1.0)
    a.backoff = b.backoff = 0
    assert a.window(w3, 200.0, 200.0) and b.window(w3, 200.0, 200.0)
    assert (a.attempt[0] - 200.0, b.attempt[0] - 200.0) == (1.0, 2.0)
    # Not in a window of a divisor of 4, where 1 and 5 share a residue again: drawn at random.
    c, d = Joining(1, [1, 0]), Joining(5, [5, 0])
    assert c.window(w, 0.0, 0.0) and d.window(w, 0.0, 0.0)  # both in minislot 1 of 4
    w2 = _window(start_s=0.0, minislots=2, minislot_s=1.0)
    picks = []
    for k in range(1, 9):
        c.backoff = d.backoff = 0
        c.window(w2, 10.0 * k, 10.0 * k)
        d.window(w2, 10.0 * k, 10.0 * k)
        picks.append((c.attempt[0] - 10.0 * k, d.attempt[0] - 10.0 * k))
    assert any(p != (1.0, 1.0) for p in picks)


def test_a_plan_for_several_vessels_round_trips_and_refuses_what_it_cannot_say() -> None:
    plan = dm.LinkPlan(
        0, 12, 5.0, 5, 1.0, 0.128, 0.065, target_component=0, slot_step_s=0.07, slot_order=(4, 0, 7)
    )
    back = dm.LinkPlan.from_mavlink(plan.to_mavlink())
    assert back.slot_order == (4, 0, 7) and back.slot_step_s == pytest.approx(0.07)
    assert (
        back.for_vessel(7).slot_start_s == pytest.approx(0.268)
        and back.for_vessel(7).target_system == 7
    )
    assert back.for_vessel(5) is None and back.for_vessel(0) is None
    own = dm.LinkPlan(4, 12, 5.0, 5, 1.0, 0.128, 0.065)
    assert own.for_vessel(4) is own and own.for_vessel(7) is None
    with pytest.raises(DialectRangeError, match="slot_order"):
        dm.LinkPlan(0, 12, 5.0, 5, 1.0, 0.128, 0.065).to_mavlink()  # for several, and names none
    with pytest.raises(DialectRangeError, match="slot_order"):
        dm.LinkPlan(4, 12, 5.0, 5, 1.0, 0.128, 0.065, slot_order=(4,)).to_mavlink()
    with pytest.raises(DialectRangeError, match="within the cycle"):
        dm.LinkPlan(
            0,
            12,
            5.0,
            5,
            1.0,
            0.8,
            0.065,
            target_component=0,
            slot_step_s=0.07,
            slot_order=(1, 2, 3, 4),
        ).to_mavlink()  # the last slot would end at 1.075 s
    bad = plan.to_mavlink()
    bad.slot_step_ms = 10  # slots closer than a slot is long
    with pytest.raises(DialectDecodeError):
        dm.LinkPlan.from_mavlink(bad)


def test_a_beacon_that_says_another_cycle_is_in_force_makes_the_boat_drop_its_slot() -> None:
    b = Bench(config=VehicleConfig(free_jitter_s=0.0))
    b.run(0.5)

    def beacon(cycle_ms: int) -> None:
        b.send(
            mav.MAVLink_heartbeat_message(
                mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, cycle_ms, mav.MAV_STATE_ACTIVE, 3
            )
        )

    beacon(1000)
    b.send(dm.LinkPlan(1, 4, 5.0, 5, 1.0, 0.128, 0.065))
    b.run(b.t + 1.0)
    beacon(1000)  # the cycle of its plan: kept
    assert b.core.schedule.plan is not None and b.core.schedule.plans_dropped == {}
    b.run(b.t + 1.0)
    beacon(2000)  # the GCS went to a 2 s cycle: every slot moved, this one's too
    assert b.core.schedule.plan is None and b.core.schedule.plans_dropped == {"cycle": 1}
    cycle = b.t
    frames = b.run(cycle + 2.0)
    assert not [
        t for t, _ in frames if cycle + 0.128 <= t < cycle + 0.193 + 1e-9
    ]  # silent in its old slot
