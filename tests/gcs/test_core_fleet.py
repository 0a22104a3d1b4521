"""The core with a large fleet on one network: how often it plans, what it sends, what it frees."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import dialect as mav
from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder, Frame, FrameParser
from gcs.bus import encode_payload
from gcs.core import REPLAN_MIN_INTERVAL_S, CoreConfig, GcsCore, Notice, Send, Vessel
from gcs.core.fusion import FusedState
from planner import to_geodetic

N = 100  # what a 115 200 baud radio holds at 1 Hz


def _first_frame(sysid: int, t_ms: int = 0) -> bytes:
    samples = [
        dm.VesselSample(t_ms + 200 * k, *s.values, s.valid)
        for k, s in enumerate(realistic_samples(5))
    ]
    return Encoder(sysid, 1).encode(dm.SampleBatch(tuple(samples)))


def _fleet_found_within_half_a_second(core: GcsCore) -> list:
    actions = []
    for k in range(N):  # one vessel every 2.5 ms, each flushed on its own as the service does
        actions += core.receive(
            "radio", ("127.0.0.1", 10_000 + k), _first_frame(k + 1), 0.5 * k / N
        )
    return actions


def _plan_notices(actions) -> list[str]:
    return [a.text for a in actions if isinstance(a, Notice) and a.text.startswith("link plan")]


def test_a_fleet_found_at_once_is_planned_a_few_times_and_the_cycle_sends_the_latest() -> None:
    core = GcsCore(CoreConfig(cycle_s=1.0, rate_hz=1.0, baud=115_200))
    core.add_link("radio")
    actions = _fleet_found_within_half_a_second(core)
    # The first vessel is planned at once; the rest at most every REPLAN_MIN_INTERVAL_S.
    assert 1 <= len(_plan_notices(actions)) <= 0.5 / REPLAN_MIN_INTERVAL_S + 1
    assert len(core.plans[0].slots) < N
    actions = core.tick(0.5)
    assert len(core.plans[0].slots) == N  # planned before the cycle that sends the plan
    for t in (1.5, 2.5):  # the origins go first: a 1 s cycle's uplink slot holds ~65 of them
        actions += core.tick(t)
    sent = [
        f
        for a in actions
        if isinstance(a, Send)
        for f in FrameParser(datagram=True).feed(a.data)
        if isinstance(f, Frame)
    ]
    plans = {f.message.plan_id for f in sent if f.msgid == mav.MAVLINK_MSG_ID_OCEANO_LINK_PLAN}
    assert plans == {core.plans[0].plan_id}


def test_the_gcs_frames_carry_consecutive_sequence_numbers_when_its_slot_is_full() -> None:
    # Each boat counts gaps in the GCS's sequence as lost uplink frames: a frame that did not
    # fit the slot must not have taken a number. A 4 % uplink reserve (17 bytes after the beacon)
    # holds no setup frame: only the beacon goes.
    core = GcsCore(CoreConfig(cycle_s=1.0, rate_hz=1.0, uplink_reserve=0.04, join_minislot_s=0.0))
    core.add_link("radio")
    actions = []
    for sysid in (1, 2, 3):
        actions += core.receive("radio", ("127.0.0.1", sysid), _first_frame(sysid), 0.0)
    assert 12 <= core.plans[0].uplink_bytes_per_cycle < 26
    for k in range(12):
        for sysid in (1, 2, 3):  # the boats keep talking (a lost boat is sent no beacon)
            core.receive(
                "radio", ("127.0.0.1", sysid), _first_frame(sysid, 1000 * k + 1000), float(k)
            )
        actions += core.tick(float(k))
    frames = list(
        dict.fromkeys(a.data for a in actions if isinstance(a, Send))
    )  # a beacon goes to every boat
    sent = [
        f for data in frames for f in FrameParser(datagram=True).feed(data) if isinstance(f, Frame)
    ]
    assert len(sent) >= 6 and {f.msgid for f in sent} == {mav.MAVLINK_MSG_ID_HEARTBEAT}
    seqs = [f.seq for f in sent]
    assert all((b - a) % 256 == 1 for a, b in itertools.pairwise(seqs)), seqs


def test_a_vessel_silent_for_long_gives_its_slot_back() -> None:
    core = GcsCore(
        CoreConfig(cycle_s=1.0, rate_hz=1.0, release_slot_after_s=10.0, lost_after_s=3.0)
    )
    core.add_link("radio")
    for sysid in (1, 2, 3):
        core.receive("radio", ("127.0.0.1", sysid), _first_frame(sysid), 0.0)
    core.tick(0.0)
    assert [s.sysid for s in core.plans[0].slots] == [1, 2, 3]
    for k in range(1, 15):  # vessels 1 and 3 keep talking, 2 falls silent
        t = float(k)
        for sysid in (1, 3):
            core.receive("radio", ("127.0.0.1", sysid), _first_frame(sysid, 1000 * k), t)
        core.tick(t)
        if k < 10:
            assert [s.sysid for s in core.plans[0].slots] == [1, 2, 3], k  # lost is not yet gone
    assert [s.sysid for s in core.plans[0].slots] == [1, 3]


def test_the_encoders_frame_bound_holds_for_every_message_and_is_exact_without_trailing_zeros() -> (
    None
):
    enc = Encoder(1, 1)
    signed = Encoder(1, 1, signing_key=bytes(range(32)), clock=lambda: 1.7e9)
    for msgid, cls in mav.mavlink_map.items():
        assert enc.max_frame_len(msgid) == 12 + cls.unpacker.size
        assert signed.max_frame_len(msgid) == 25 + cls.unpacker.size
    full = mav.MAVLink_oceano_origin_message(
        7, 1, 570525000, 99270000, 12345
    )  # its last byte is not zero
    assert len(enc.encode(full)) == enc.max_frame_len(mav.MAVLINK_MSG_ID_OCEANO_ORIGIN)
    short = mav.MAVLink_oceano_origin_message(0, 0, 570525000, 99270000, 0)
    assert len(enc.encode(short)) < enc.max_frame_len(mav.MAVLINK_MSG_ID_OCEANO_ORIGIN)


def test_state_payload_numbers_are_the_fused_state_rounded_and_placed_and_nan_stays_nan() -> None:
    core = GcsCore()
    rng = np.random.default_rng(7)
    vessels, states = [], []
    for k in range(50):
        v = Vessel(k + 1)
        vals = rng.normal(0, 1, 12) * np.array([100, 800, 800, 2, 2, 0.5, 0.5, 3, 0.3, 1, 1, 0.1])
        states.append(FusedState(v.vid, abs(vals[0]), *vals[1:], 0))
        vessels.append(v)
    for v, s, p in zip(vessels, states, core.payloads.states(vessels, states)):
        assert p["vessel"] == v.vid and p["sysid"] == v.sysid and p["schema"] == "oceano.state/1"
        # to the shown digit (numpy's rint: an exact half may go the other way than round's)
        assert abs(p["x_m"] - s.x_m) <= 5.01e-4 and abs(p["y_m"] - s.y_m) <= 5.01e-4
        assert abs(p["t_s"] - s.t_s) <= 5.01e-4 and abs(p["vy_mps"] - s.vy_mps) <= 5.01e-4
        assert abs(p["speed_mps"] - math.hypot(s.vx_mps, s.vy_mps)) <= 5.01e-4
        assert abs(p["sigma_pos_m"] - math.hypot(s.sigma_x_m, s.sigma_y_m)) <= 5.01e-4
        assert abs(p["heading_rad"] - s.heading_rad) <= 5.01e-5
        lat, lon = to_geodetic(s.x_m, s.y_m, core.config.origin)
        assert (
            abs(p["lat_deg"] - float(lat)) * 111_000 < 0.01
            and abs(p["lon_deg"] - float(lon)) * 60_000 < 0.01
        )
    bad = states[0]._replace(y_m=math.nan, sigma_heading_rad=math.inf)
    p = core.payloads.states(vessels[:1], [bad])[0]
    assert math.isnan(p["y_m"]) and math.isnan(p["lat_deg"]) and p["sigma_heading_rad"] == math.inf
    data, replaced = encode_payload("state", p)
    assert replaced and b'"y_m":null' in data and b'"sigma_heading_rad":null' in data


def test_a_vessel_that_signs_its_telemetry_gets_a_slot_that_holds_the_signatures() -> None:
    batch = dm.SampleBatch(tuple(realistic_samples(5)))

    def plan(sign: bool):
        core = GcsCore(CoreConfig(cycle_s=1.0, rate_hz=5.0))
        core.add_link("radio")
        for sysid in (1, 2):
            key = bytes(range(32)) if sign and sysid == 2 else None
            enc = Encoder(sysid, 1, signing_key=key, clock=lambda: 1.7e9)
            core.receive("radio", ("127.0.0.1", sysid), enc.encode(batch), 0.0)
        core.tick(0.5)  # the cycle: a pending replan goes first
        return core.plans[0]

    plain, signed = plan(False), plan(True)
    assert [s.sysid for s in signed.slots] == [1, 2] and signed.plan_id == plain.plan_id
    # per cycle one telemetry frame (status folded in), 13 signature bytes (+5 % margin)
    for s, p in zip(signed.slots, plain.slots):
        assert s.len_s - p.len_s == pytest.approx(13 * 1.05 / 960, abs=1.5e-3)
