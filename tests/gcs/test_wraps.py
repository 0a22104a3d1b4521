"""The GCS over counters that wrap (issue 30), each at its exact edge.

A boat's ``time_boot_ms`` (uint32 ms) wraps 49.7 days after it booted: the GCS read 2**32 - 1 -> 0
as "clock went back: estimate restarted". Now the sample on each side of the wrap is fused into one
estimate, 1 ms apart; a real reboot still restarts it. Also at their edges: the MAVLink sequence
number (255 -> 0 loses nothing), the stock boats' ATTITUDE matched to GLOBAL_POSITION_INT over the
wrap, and path ids (a vessel that holds path 65535 is next given 1, not 65535 again; 1 after 65535
is a new path to the boat and to the GCS's uplink). Last, a SITL boat booted 49.7 days minus 10 s
ago streams across the wrap on the simulated clock.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder
from dialect.wrap import UINT32_RANGE
from gcs.core import CoreConfig, GcsCore, Notice, Publish
from gcs.core.channel import Channel
from gcs.core.registry import Registry
from gcs.sitl.harness import Harness
from gcs.standard.samples import SampleBuilder
from gcs.uplink import PathUplink
from planner import GeoOrigin
from simulator.fleet import SimFleet
from simulator.guidance import PathFollower
from simulator.radio import RadioChannel, RadioParams

TOP = UINT32_RANGE - 1  # the last millisecond before the boot clock wraps
ORIGIN = GeoOrigin(57.0525, 9.9270)


def _states(actions) -> list[dict]:
    return [a.payload for a in actions if isinstance(a, Publish) and a.what == "state"]


def _went_back(actions) -> list[Notice]:
    return [a for a in actions if isinstance(a, Notice) and "clock went back" in a.text]


def _stream(core: GcsCore, enc: Encoder, times_ms: list[int], t0_s: float) -> list:
    """One OCEANO_SAMPLE per time (the boat's own readings), heard 0.2 s apart from ``t0_s``."""
    actions: list = []
    for k, (t_ms, s) in enumerate(zip(times_ms, realistic_samples(len(times_ms)))):
        frame = enc.encode(dataclasses.replace(s, time_boot_ms=t_ms))
        actions += core.receive("l", ("127.0.0.1", 1), frame, t0_s + 0.2 * k)
    return actions


def test_samples_either_side_of_the_wrap_are_fused_into_one_estimate_1_ms_apart() -> None:
    core = GcsCore(CoreConfig(lost_after_s=30.0))
    times = [TOP - 2000 + 200 * k for k in range(10)] + [TOP, 0] + [200 * k for k in range(1, 11)]
    actions = _stream(core, Encoder(3, 1), times, 1.0)
    states = _states(actions)
    assert not _went_back(actions)
    assert core.fusion.restarts == 0 and core.fusion.gate_restarts == 0
    assert len(states) == len(times)  # every sample fused, none thrown away as late
    t = np.array([s["t_s"] for s in states])
    assert np.all(np.diff(t) > 0)
    assert round((t[11] - t[10]) * 1000) == 1  # 2**32 - 1 -> 0 ms: one millisecond on
    assert round((t[-1] - t[0]) * 1000) == 4001  # 2**32 - 2001 ms to 2**32 + 2000 ms
    assert states[-1]["sigma_pos_m"] < 0.5  # the one estimate converged on, not a fresh one


def test_a_reboot_after_the_wrap_still_restarts_the_estimate() -> None:
    core = GcsCore(CoreConfig(lost_after_s=30.0))
    enc = Encoder(3, 1)
    quiet = _stream(core, enc, [TOP - 200, TOP, 199, 60_000, 60_200], 1.0)  # a minute past the wrap
    assert not _went_back(quiet)
    actions = _stream(core, enc, [1500, 1700], 3.0)  # then rebooted, 1.5 s ago
    assert len(_went_back(actions)) == 1
    assert core.vessels[3].last_boot_ms == 1700  # its clock counts from the new boot, no wrap added


def test_sequence_255_then_0_loses_no_frame() -> None:
    reg = Registry()
    for k, seq in enumerate([250, 251, 252, 253, 254, 255, 0, 1, 2, 4]):
        reg.seen(3, 1, seq, "l", "a", 0.1 * k)
    rec = reg.vessels[3]
    assert rec.seq_lost == 1 and rec.seq_backwards == 0  # only 3 is missing
    reg.seen(3, 1, 2, "l", "a", 2.0)
    assert rec.seq_backwards == 1  # and one that goes back is still counted as such


def test_a_stock_boats_attitude_before_the_wrap_is_fresh_for_its_position_after_it() -> None:
    b = SampleBuilder(ORIGIN)
    b.on_message("ATTITUDE", {"time_boot_ms": TOP - 99, "yaw": 0.5, "yawspeed": 0.01})
    s = b.on_message(
        "GLOBAL_POSITION_INT",
        {"time_boot_ms": 100, "lat": 570525000, "lon": 99270000, "vx": 0, "vy": 0, "hdg": 65535},
    )
    assert b.counts["attitude_used"] == 1 and abs(s.heading_rad - (np.pi / 2 - 0.5)) < 1e-9


def test_a_vessel_holding_path_65535_is_next_given_path_1_not_65535_again() -> None:
    core = GcsCore(CoreConfig(origin=ORIGIN, lost_after_s=30.0))
    _stream(core, Encoder(3, 1), [1000 + 200 * k for k in range(10)], 1.0)
    v = core.vessels[3]
    v.next_path_id = 1  # it holds 65535 (a restored vessel whose ids have wrapped) ...
    core.path_id_floor(65535)  # ... and the store's mark stays at 65535 past the wrap
    wps = np.array([[0.0, 100.0], [100.0, 100.0]])
    first = next(
        a.payload for a in core.assign_path(3, wps) if isinstance(a, Publish) and a.what == "path"
    )
    second = next(
        a.payload for a in core.assign_path(3, wps) if isinstance(a, Publish) and a.what == "path"
    )
    assert (first["path_id"], second["path_id"]) == (1, 2)


def test_the_link_plan_after_65535_is_plan_1() -> None:
    ch = Channel(0, Encoder(255, 190))
    ch.plan_id = 65534
    assert [ch.next_plan_id(("a",)), ch.next_plan_id(("b",)), ch.next_plan_id(("c",))] == [
        65535,
        1,
        2,
    ]


def test_after_path_65535_path_1_is_a_new_path_at_both_ends_and_65535_is_stale() -> None:
    # The boat: holding path 65535 at its 30th sub-waypoint, a window of path 1 starts over.
    follower = PathFollower()
    xs = np.arange(40.0)
    follower.load_window(65535, 30, xs, np.zeros(40), 1.0)
    assert (
        follower.load_window(1, 0, xs[:10], np.ones(10), 1.0).first_index == 0
        and follower.path_id == 1
    )
    # The GCS: the uplink of path 1 takes no part of a late ack of path 65535 for its own.
    up = PathUplink(3, 1, np.column_stack((xs, np.ones(40), np.ones(40))))
    up.on_ack(dm.PathAck(65535, 30, 40, 35), 1.0)
    assert (up.held_end, up.current_index) == (0, 0)
    up.on_ack(dm.PathAck(1, 0, 10, 2), 1.1)
    assert (up.held_end, up.current_index) == (10, 2)


def test_a_sitl_boat_up_49_7_days_streams_across_the_wrap_into_one_estimate() -> None:
    core = GcsCore(CoreConfig(origin=ORIGIN))
    sim = SimFleet(1, ORIGIN, seed=5)
    sim.cores[0].telemetry.clock_at_boot_ms = (
        UINT32_RANGE - 10_000
    )  # its clock wraps 10 s into the run
    h = Harness(core, sim, RadioChannel(RadioParams(loss_p=0.0), seed=5))
    notices: list[Notice] = []
    h.on_action = lambda a, _t_s: notices.append(a) if isinstance(a, Notice) else None
    h.run(25.0)
    t = np.array([p["t_s"] for p in h.stats.published])
    assert not [n for n in notices if "clock went back" in n.text]
    assert (
        core.fusion.restarts == 0
        and core.fusion.gate_restarts == 0
        and core.fusion.samples_late == 0
    )
    assert (
        t.min() < (UINT32_RANGE - 5_000) * 1e-3 and t.max() > (UINT32_RANGE + 5_000) * 1e-3
    )  # both sides
    assert np.all(np.diff(t) > 0) and np.diff(t).max() < 2.0  # one clock, no step back, no gap
    assert core.vessels[1].last_boot_ms > UINT32_RANGE
