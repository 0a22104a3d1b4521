"""The sans-IO GCS core on a simulated clock, with frames built by the dialect's encoder."""

from __future__ import annotations

import numpy as np
import pytest

import dialect as mav
from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder, Frame, FrameParser
from gcs.core import Alive, CommandError, CoreConfig, GcsCore, Notice, Publish, Send


def _boat_frames(sysid: int, samples, batch: int = 5) -> list[bytes]:
    enc = Encoder(sysid, 1)
    return [enc.encode(b) for b in dm.split_batches(samples, batch)]


def _setup(core: GcsCore, sysid: int, enc: Encoder, t: float) -> None:
    """The vessel acknowledges the origin and the current link plan (as a SITL boat does)."""
    core.receive(
        "l",
        "b",
        enc.encode(dm.UplinkAck(mav.MAVLINK_MSG_ID_OCEANO_ORIGIN, 0, dm.Result.ACCEPTED)),
        t,
    )
    core.receive(
        "l",
        "b",
        enc.encode(
            dm.UplinkAck(mav.MAVLINK_MSG_ID_OCEANO_LINK_PLAN, core.plan.plan_id, dm.Result.ACCEPTED)
        ),
        t,
    )


def _decode(actions) -> list:
    out = []
    for a in actions:
        if isinstance(a, Send):
            out += [e for e in FrameParser(datagram=True).feed(a.data) if isinstance(e, Frame)]
    return out


def test_samples_are_fused_and_published_per_estimate() -> None:
    core = GcsCore(CoreConfig(lost_after_s=3.0))
    samples = realistic_samples(50)
    published = []
    for k, f in enumerate(_boat_frames(3, samples)):
        published += [
            a for a in core.receive("l", ("127.0.0.1", 1), f, 1.0 * k) if isinstance(a, Publish)
        ]
    states = [p.payload for p in published if p.what == "state"]
    assert len(states) == 50  # one estimate per sample
    last, truth = states[-1], samples[-1]
    assert last["schema"] == "oceano.state/1" and last["sysid"] == 3
    assert abs(last["x_m"] - truth.x_m) < 2.0 and last["sigma_pos_m"] < 0.5
    assert core.stats["samples"] == 50


def test_found_then_lost_then_found_again() -> None:
    core = GcsCore(CoreConfig(lost_after_s=3.0))
    frames = _boat_frames(2, realistic_samples(10))
    acts = core.receive("l", "a", frames[0], 0.0)
    assert Alive(2, True) in acts
    # Joining: it waits in silence for its slot, and is not declared lost meanwhile.
    assert not [a for a in core.tick(0.0) + core.tick(5.0) if isinstance(a, Alive)]
    ack = dm.UplinkAck(
        mav.MAVLINK_MSG_ID_OCEANO_LINK_PLAN, core.plans[0].plan_id, dm.Result.ACCEPTED
    )
    core.receive("l", "a", Encoder(2, 1).encode(ack), 5.0)
    assert not [a for a in core.tick(7.9) if isinstance(a, Alive)]
    assert Alive(2, False) in core.tick(8.1)  # it holds its slot: 3 s of silence is loss
    assert Alive(2, True) in core.receive("l", "a", frames[1], 10.0)


def test_beacon_origin_and_link_plan_then_retry_until_acked() -> None:
    core = GcsCore(CoreConfig(cycle_s=1.0))
    core.receive("l", "boat", _boat_frames(1, realistic_samples(5))[0], 0.0)
    first = _decode(core.tick(0.0))
    names = [f.message.msgname for f in first]
    assert names[0] == "HEARTBEAT" and first[0].sysid == 255  # the cycle's beacon leads
    assert "OCEANO_ORIGIN" in names and "OCEANO_LINK_PLAN" in names
    plan = next(f.message for f in first if f.message.msgname == "OCEANO_LINK_PLAN")
    # Not acknowledged in its cycle (a vessel acknowledges its plan in the slot that follows):
    # the plan goes again the next cycle, FAST_PLAN_TRIES times in all; the origin waits for the
    # uplink's timeout. Then the plan waits for the timeout too (a vessel that may not hear us).
    sent = {
        t: [f.message.msgname for f in _decode(core.tick(t))]
        for t in (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    }
    assert [t for t, names in sent.items() if "OCEANO_LINK_PLAN" in names] == [1.0, 2.0, 5.0]
    assert [t for t, names in sent.items() if "OCEANO_ORIGIN" in names] == [3.0, 6.0]
    enc = Encoder(1, 1)
    for msgid, ref in (
        (mav.MAVLINK_MSG_ID_OCEANO_ORIGIN, 0),
        (mav.MAVLINK_MSG_ID_OCEANO_LINK_PLAN, plan.plan_id),
    ):
        core.receive("l", "boat", enc.encode(dm.UplinkAck(msgid, ref, dm.Result.ACCEPTED)), 6.1)
    later = [f.message.msgname for t in (7.0, 9.0, 12.0) for f in _decode(core.tick(t))]
    assert "OCEANO_LINK_PLAN" not in later and "OCEANO_ORIGIN" not in later


def test_uplink_stays_within_the_gcs_slot() -> None:
    core = GcsCore(CoreConfig(cycle_s=1.0, window_points=20))
    for sysid in (1, 2, 3):
        core.receive("l", ("h", sysid), _boat_frames(sysid, realistic_samples(5))[0], 0.0)
    for sysid in (1, 2, 3):
        _setup(core, sysid, Encoder(sysid, 1), 0.0)
        core.command(
            {"verb": "assign", "sysid": sysid, "waypoints": [[0, 0], [200, 0], [200, 100]]}, 0.0
        )
    budget = core.plan.uplink_bytes_per_cycle + 21  # plus the beacon
    for t in np.arange(0.0, 30.0, 1.0):
        sent = sum(
            len(a.data) for a in core.tick(float(t)) if isinstance(a, Send) and a.addr == ("h", 1)
        )
        # Frames to one vessel never exceed the slot (the beacon goes to each address).
        assert sent <= budget


def test_windows_follow_progress_and_acks() -> None:
    core = GcsCore(CoreConfig(cycle_s=1.0, window_points=20, lookahead_points=30))
    enc = Encoder(1, 1)
    core.receive("l", "b", _boat_frames(1, realistic_samples(5))[0], 0.0)
    _setup(core, 1, enc, 0.0)
    core.command({"verb": "assign", "sysid": 1, "waypoints": [[0, 0], [300, 0]]}, 0.0)
    windows = []
    held_end, t = 0, 0.0
    path = core.vessels[1].path
    while held_end < path.total and t < 500:
        t += 1.0
        for f in _decode(core.tick(t)):
            if f.message.msgname == "OCEANO_PATH_WINDOW":
                w = dm.PathWindow.from_mavlink(f.message)
                assert w.first_index == held_end  # contiguous, no gaps, nothing resent once acked
                windows.append(w)
                held_end = w.end_index
                current = max(0, held_end - 25)  # the boat sails on
                core.receive(
                    "l", "b", enc.encode(dm.PathAck(w.path_id, 0, held_end, current)), t + 0.3
                )
    assert held_end == path.total and windows[0].flags & dm.WINDOW_NEW_PATH and windows[-1].last
    assert path.retries_total == 0


def test_unacknowledged_window_is_retried_then_reported() -> None:
    core = GcsCore(CoreConfig(cycle_s=1.0))
    enc = Encoder(1, 1)
    core.receive("l", "b", _boat_frames(1, realistic_samples(5))[0], 0.0)
    _setup(core, 1, enc, 0.0)
    core.command({"verb": "assign", "sysid": 1, "waypoints": [[0, 0], [100, 0]]}, 0.0)
    sent, notices = 0, []
    for t in np.arange(0.0, 40.0, 1.0):
        core.receive("l", "b", _boat_frames(1, realistic_samples(5))[0], float(t))  # still alive
        acts = core.tick(float(t))
        sent += sum(f.message.msgname == "OCEANO_PATH_WINDOW" for f in _decode(acts))
        notices += [a.text for a in acts if isinstance(a, Notice) and "unacknowledged" in a.text]
    assert sent >= 6 and notices  # first send + 5 retries, then a typed notice, then backoff


def test_commands_are_typed_errors() -> None:
    core = GcsCore()
    with pytest.raises(CommandError, match="unknown verb"):
        core.command({"verb": "fly"}, 0.0)
    with pytest.raises(CommandError, match="not known"):
        core.command({"verb": "hold", "sysid": 9}, 0.0)
    core.receive("l", "b", _boat_frames(1, realistic_samples(5))[0], 0.0)
    with pytest.raises(CommandError, match="cannot be flown"):
        core.command({"verb": "assign", "sysid": 1, "waypoints": [[0, 0], [0, 0]]}, 0.0)
    status, _ = core.command({"verb": "status"}, 1.0)
    assert status["vessels"][0]["sysid"] == 1


def test_garbage_and_bad_frames_are_counted_and_lose_nothing() -> None:
    core = GcsCore()
    frames = _boat_frames(4, realistic_samples(20))
    corrupt = bytearray(frames[1])
    corrupt[12] ^= 0x10
    n = 0
    for k, data in enumerate(
        [b"\x00\xfd\xfd", frames[0], bytes(corrupt), b"junk" + frames[2], frames[3]]
    ):
        n += sum(
            isinstance(a, Publish) and a.what == "state"
            for a in core.receive("l", "b", data, float(k))
        )
    assert n == 15 and core.stats["bad_frames"] >= 1


def test_snapshot_and_restore_resume_without_resending_acknowledged_points(tmp_path) -> None:
    from gcs.records.store import Store

    core = GcsCore(CoreConfig(cycle_s=1.0, window_points=20, lookahead_points=30))
    enc = Encoder(1, 1)
    core.receive("l", "b", _boat_frames(1, realistic_samples(5))[0], 0.0)
    _setup(core, 1, enc, 0.0)
    core.command({"verb": "assign", "sysid": 1, "waypoints": [[0, 0], [300, 0]]}, 0.0)
    w = next(
        dm.PathWindow.from_mavlink(f.message)
        for f in _decode(core.tick(1.0))
        if f.message.msgname == "OCEANO_PATH_WINDOW"
    )
    core.receive("l", "b", enc.encode(dm.PathAck(w.path_id, 0, w.end_index, 7)), 1.2)
    store = Store(tmp_path / "gcs.db")
    store.save(core.snapshot(sorted(core.dirty)))
    store.close()
    # A new process: restore, the vessel speaks again, the next window starts after what it holds.
    again = GcsCore(CoreConfig(cycle_s=1.0, window_points=20, lookahead_points=30))
    store = Store(tmp_path / "gcs.db")
    again.restore(store.load())
    assert (
        again.vessels[1].path.held_end == w.end_index and again.vessels[1].path.current_index == 7
    )
    again.receive("l", "b", _boat_frames(1, realistic_samples(5))[0], 10.0)
    _setup(again, 1, enc, 10.0)
    firsts = [
        dm.PathWindow.from_mavlink(f.message).first_index
        for t in (11.0, 12.0, 13.0)
        for f in _decode(again.tick(t))
        if f.message.msgname == "OCEANO_PATH_WINDOW"
    ]
    assert firsts and min(firsts) >= w.end_index


def test_a_path_ending_in_a_tiny_step_is_uplinked_without_coincident_points() -> None:
    core = GcsCore(CoreConfig(spacing_m=2.0))
    core.receive("l", "b", _boat_frames(1, realistic_samples(5))[0], 0.0)
    core.command(
        {"verb": "assign", "sysid": 1, "waypoints": [[0, 0], [100.003, 0]]}, 0.0
    )  # 3 mm last step
    pts = core.vessels[1].path.points
    steps = np.hypot(np.diff(pts[:, 0]), np.diff(pts[:, 1]))
    assert steps.min() >= 1.0 and pts[-1, 0] == pytest.approx(100.003)


def test_a_refused_window_is_retried_on_the_timeout_not_in_a_loop() -> None:
    core = GcsCore(CoreConfig(cycle_s=1.0))
    enc = Encoder(1, 1)
    core.receive("l", "b", _boat_frames(1, realistic_samples(5))[0], 0.0)
    _setup(core, 1, enc, 0.0)
    core.command({"verb": "assign", "sysid": 1, "waypoints": [[0, 0], [100, 0]]}, 0.0)
    sent = 0
    for t in np.arange(1.0, 13.0, 1.0):
        core.receive("l", "b", _boat_frames(1, realistic_samples(5))[0], float(t))
        for f in _decode(core.tick(float(t))):
            if f.message.msgname == "OCEANO_PATH_WINDOW":
                sent += 1
                w = dm.PathWindow.from_mavlink(f.message)
                core.receive(
                    "l", "b", enc.encode(dm.PathAck(w.path_id, 0, 0, 0, dm.Result.INVALID)), t + 0.2
                )
    path = core.vessels[1].path
    assert path.refusals == sent and 3 <= sent <= 7  # one try per ack timeout, not one per cycle


def test_state_positions_agree_with_the_geodetic_conversion_of_paths() -> None:
    from gcs.core import Vessel
    from gcs.core.fusion import FusedState
    from planner import to_geodetic

    core = GcsCore()
    points = ((1000.0, 1000.0), (-2500.0, 400.0), (300.0, -4000.0))
    vessels = [Vessel(k + 1) for k in range(len(points))]
    states = [FusedState(v.vid, 0.0, x, y, *([0.0] * 10)) for v, (x, y) in zip(vessels, points)]
    for (x, y), p in zip(points, core.payloads.states(vessels, states)):
        ref_lat, ref_lon = to_geodetic(x, y, core.config.origin)
        assert abs(p["lat_deg"] - float(ref_lat)) * 111_000 < 0.02
        assert abs(p["lon_deg"] - float(ref_lon)) * 60_000 < 0.02


def test_link_plans_due_together_go_as_one_frame_and_each_vessel_acknowledges_its_own() -> None:
    core = GcsCore(CoreConfig(cycle_s=1.0))
    for sysid in (1, 2, 3):
        core.receive("l", "radio", _boat_frames(sysid, realistic_samples(5))[0], 0.0)
    plans = [f.message for f in _decode(core.tick(0.0)) if f.message.msgname == "OCEANO_LINK_PLAN"]
    assert len(plans) == 1 and plans[0].target_system == 0  # one frame, not three
    many = dm.LinkPlan.from_mavlink(plans[0])
    assert many.slot_order == (1, 2, 3)
    for sysid in (1, 2, 3):  # each reads the slot its own plan would have given it
        own = core.plan.message_for(sysid)
        assert (
            many.for_vessel(sysid).slot_start_s,
            many.for_vessel(sysid).slot_len_s,
        ) == pytest.approx((own.slot_start_s, own.slot_len_s))
    # Vessel 2 acknowledges; the next cycle's plan names only the two still silent.
    core.receive(
        "l",
        "radio",
        Encoder(2, 1).encode(
            dm.UplinkAck(mav.MAVLINK_MSG_ID_OCEANO_LINK_PLAN, many.plan_id, dm.Result.ACCEPTED)
        ),
        0.5,
    )
    again = [
        dm.LinkPlan.from_mavlink(f.message)
        for f in _decode(core.tick(1.0))
        if f.message.msgname == "OCEANO_LINK_PLAN"
    ]
    assert [p.slot_order for p in again] == [(1, 0, 3)]
    assert core.stats["plans_for_many"] == 2


def test_a_plan_that_changes_the_cycle_at_a_cycle_start_times_the_next_beacon_by_its_own_cycle():
    core = GcsCore(CoreConfig(cycle_s=1.0))

    def heard(sysid: int, t: float) -> None:
        core.receive("l", "radio", _boat_frames(sysid, realistic_samples(5))[0], t)

    for sysid in range(1, 12):
        heard(sysid, 0.0)
    for t in (0.0, 1.0, 2.0):
        core.tick(t)
    heard(12, 2.8)  # replanned at once: 12 still fit a 1 s cycle
    core.tick(2.8)
    heard(13, 2.9)  # within REPLAN_MIN_INTERVAL_S: replanned when the next cycle starts
    beacons = []
    for t in np.arange(2.9, 7.5, 0.05):
        for f in _decode(core.tick(round(float(t), 2))):
            if f.message.msgname == "HEARTBEAT" and f.sysid == 255:
                beacons.append((round(float(t), 2), f.message.custom_mode))
    assert core.plan.cycle_s == 2.0 and len(core.plan.slots) == 13
    # The cycle that starts at 3.0 runs on the 2 s plan it carries: the next beacons at 5.0 and
    # 7.0 (they were at 4.0, the old cycle's, and every other boat's phase was 1 s off).
    assert beacons == [(3.0, 2000), (5.0, 2000), (7.0, 2000)]
