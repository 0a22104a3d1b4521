"""The SITL boat with a signing key: only signed, fresh uplink takes effect; rejections counted."""

from __future__ import annotations

import numpy as np
import pytest

from dialect._generated import oceano as mav
from dialect.messages import WINDOW_LAST, WINDOW_NEW_PATH, Guidance, GuidanceMode, LinkPlan, Origin, PathWindow
from dialect.signing import SignatureVerifier
from dialect.stream import Encoder, Frame, FrameParser
from planner import GeoOrigin
from simulator.errors import SimulatorParameterError
from simulator.guidance import GuidanceParams
from simulator.vehicle import RoverMode, VehicleConfig
from simulator.vehicle_io import SimFleet

ORIGIN = GeoOrigin(57.0525, 9.9270)
FLEET = bytes(range(32))
OTHER = bytes(range(50, 82))
OWN = bytes(range(200, 232))
CFG = VehicleConfig(free_jitter_s=0.0, free_batch_len=5, std_interval_s=1.0)


def _state_changing(sysid: int = 1) -> list:
    """One of every uplink message that changes the boat's state."""
    pts = np.column_stack([np.arange(5.0), np.zeros(5), np.full(5, 2.0)])
    return [
        mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3),
        mav.MAVLink_command_long_message(sysid, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0),
        mav.MAVLink_command_long_message(sysid, 1, mav.MAV_CMD_DO_SET_MODE, 0, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                         RoverMode.GUIDED, 0, 0, 0, 0, 0),
        mav.MAVLink_command_int_message(sysid, 1, 0, mav.MAV_CMD_DO_SET_MODE, 0, 0,
                                        mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, RoverMode.GUIDED, 0, 0, 0, 0, 0),
        mav.MAVLink_set_mode_message(sysid, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, RoverMode.GUIDED),
        mav.MAVLink_param_set_message(sysid, 1, b"WP_RADIUS", 7.0, mav.MAV_PARAM_TYPE_REAL32),
        mav.MAVLink_mission_count_message(sysid, 1, 3, mav.MAV_MISSION_TYPE_MISSION),
        Origin(57.06, 9.93, 0.0, sysid, 1).to_mavlink(),
        LinkPlan(sysid, 8, 5.0, 5, cycle_s=1.0, slot_start_s=0.4, slot_len_s=0.15).to_mavlink(),
        PathWindow(sysid, 77, 0, pts, WINDOW_NEW_PATH | WINDOW_LAST).to_mavlink(),
        Guidance(sysid, GuidanceMode.DIRECT, speed_mps=1.5, heading_rad=0.0, valid_s=8.0).to_mavlink(),
    ]


class Boat:
    def __init__(self, **signing) -> None:
        self.sim = SimFleet(1, ORIGIN, config=CFG, guidance=GuidanceParams(gcs_timeout_s=5.0), seed=3, **signing)
        self.core = self.sim.cores[0]
        self.t = 0.0
        self.out: list[bytes] = []

    def feed(self, frames: list[bytes]) -> None:
        for f in frames:
            self.core.receive(f, self.t)

    def run(self, dt: float) -> None:
        end = self.t + dt
        while self.t < end - 1e-9:
            self.sim.advance_to(self.t)
            self.out += self.core.poll(self.t)
            self.t = round(self.t + 0.01, 9)

    def snapshot(self) -> dict:
        c = self.core
        return {"armed": c.guidance.armed, "mode": c.guidance.mode, "active": c.active, "plan": c.plan,
                "origin_from_gcs": c.origin_from_gcs, "wp_radius": c.params["WP_RADIUS"].value,
                "beacons": c.beacons, "last_hb": c.follower._last_hb_s, "upload": c._upload,
                "direct": c.guidance.direct}


def test_without_a_key_the_boat_accepts_unsigned_uplink() -> None:
    b = Boat()
    b.feed([Encoder(255, 190).encode(m) for m in _state_changing()])
    b.run(0.5)
    s = b.snapshot()
    assert s["armed"] and s["mode"] is RoverMode.GUIDED and s["origin_from_gcs"] and s["wp_radius"] == 7.0
    assert b.core.verifier is None and b.core.stats["rejected_unsigned"] == 0


def test_unsigned_foreign_and_replayed_uplink_takes_no_effect_and_is_counted() -> None:
    b = Boat(signing_key=FLEET)
    b.run(0.5)
    before = b.snapshot()
    assert not before["armed"] and before["mode"] is RoverMode.HOLD and before["active"] is None
    msgs = _state_changing()
    n = len(msgs)
    b.feed([Encoder(255, 190).encode(m) for m in msgs])
    b.feed([Encoder(255, 190, signing_key=OTHER).encode(m) for m in msgs])
    b.run(1.0)
    assert b.snapshot() == before
    st = b.core.stats
    assert (st["rejected_unsigned"], st["rejected_bad_signature"], st["rejected_replay"]) == (n, n, 0)
    assert st["frames_in"] == 0

    # Genuine frames with the fleet key do take effect ...
    genuine = Encoder(255, 190, signing_key=FLEET)
    signed = [genuine.encode(m) for m in msgs]
    b.feed(signed)
    b.run(0.5)
    s = b.snapshot()
    assert s["armed"] and s["mode"] is RoverMode.GUIDED and s["origin_from_gcs"] and s["wp_radius"] == 7.0
    assert s["plan"] is not None and s["plan"].plan_id == 8 and s["beacons"] == 1 and s["direct"] is not None
    assert st["frames_in"] == n
    # ... once: the same frames again (a recording played back) are refused.
    b.feed([Encoder(255, 190).encode(mav.MAVLink_command_long_message(
        1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0))])  # unsigned disarm
    b.feed([genuine.encode(mav.MAVLink_command_long_message(
        1, 1, mav.MAV_CMD_DO_SET_MODE, 0, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, RoverMode.HOLD, 0, 0, 0, 0, 0))])
    b.run(0.2)
    assert b.core.guidance.mode is RoverMode.HOLD and b.core.guidance.armed
    b.feed(signed)
    b.run(0.5)
    assert b.core.guidance.mode is RoverMode.HOLD  # the replayed SET_MODE GUIDED did nothing
    assert st["rejected_replay"] == n and st["rejected_unsigned"] == n + 1


def test_unsigned_gcs_heartbeats_do_not_feed_the_failsafe() -> None:
    b = Boat(signing_key=FLEET)
    hb = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    plain = Encoder(255, 190)
    for _ in range(5):
        b.feed([plain.encode(hb)])
        b.run(1.0)
    assert b.core.follower._last_hb_s is None and b.core.beacons == 0
    assert b.core.stats["rejected_unsigned"] == 5
    b.feed([Encoder(255, 190, signing_key=FLEET).encode(hb)])
    assert b.core.follower._last_hb_s == pytest.approx(b.t) and b.core.beacons == 1


def test_per_boat_keys_and_the_fleet_key() -> None:
    sim = SimFleet(2, ORIGIN, config=CFG, signing_key=FLEET, boat_keys={2: OWN})
    one, two = sim.cores
    arm = [mav.MAVLink_command_long_message(s, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
           for s in (1, 2)]
    own = Encoder(255, 190, signing_key=OWN)
    for core, m in zip(sim.cores, arm):
        core.receive(own.encode(m), 0.0)
    assert not one.guidance.armed and one.stats["rejected_bad_signature"] == 1  # boat 2's key is not boat 1's
    assert two.guidance.armed
    sim2 = SimFleet(2, ORIGIN, config=CFG, signing_key=FLEET, boat_keys={2: OWN})
    fleet = Encoder(255, 190, signing_key=FLEET)
    frames = [fleet.encode(m) for m in arm]
    for core in sim2.cores:
        for f in frames:
            core.receive(f, 0.0)
    assert all(c.guidance.armed for c in sim2.cores)


def test_signed_telemetry_verifies_with_the_boats_key() -> None:
    b = Boat(signing_key=FLEET, boat_keys={1: OWN}, sign_telemetry=True)
    b.run(2.5)
    assert b.out
    parser = FrameParser(datagram=True, verifier=SignatureVerifier(OWN))
    events = [e for raw in b.out for e in parser.feed(raw)]
    assert events and all(isinstance(e, Frame) and e.authenticated for e in events)
    assert any(e.msgid == mav.MAVLINK_MSG_ID_HEARTBEAT for e in events)
    from simulator.vehicle import VehicleCore

    with pytest.raises(SimulatorParameterError, match="sign_telemetry"):
        VehicleCore(1, SimFleet(1, ORIGIN).fleet.followers[0], ORIGIN, sign_telemetry=True)
