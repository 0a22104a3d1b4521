"""The SITL boat with a signing key: only signed, fresh uplink takes effect; rejections counted.

The boat's clock in the timestamp tests is its simulated UTC (``utc_at_boot_s`` plus simulated
time), and the GCS signs on the same clock, so nothing here waits for the wall clock.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import dialect as mav
from dialect.messages import (
    WINDOW_LAST,
    WINDOW_NEW_PATH,
    Guidance,
    GuidanceMode,
    LinkPlan,
    Origin,
    PathWindow,
)
from dialect.signing import SignatureVerifier
from dialect.stream import Encoder, Frame, FrameParser
from planner import GeoOrigin
from simulator.errors import SimulatorParameterError
from simulator.fleet import SimFleet
from simulator.guidance import GuidanceParams
from simulator.vehicle import RoverMode, VehicleConfig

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
        mav.MAVLink_command_long_message(
            sysid, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
        ),
        mav.MAVLink_command_long_message(
            sysid,
            1,
            mav.MAV_CMD_DO_SET_MODE,
            0,
            mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            RoverMode.GUIDED,
            0,
            0,
            0,
            0,
            0,
        ),
        mav.MAVLink_command_int_message(
            sysid,
            1,
            0,
            mav.MAV_CMD_DO_SET_MODE,
            0,
            0,
            mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            RoverMode.GUIDED,
            0,
            0,
            0,
            0,
            0,
        ),
        mav.MAVLink_set_mode_message(
            sysid, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, RoverMode.GUIDED
        ),
        mav.MAVLink_param_set_message(sysid, 1, b"WP_RADIUS", 7.0, mav.MAV_PARAM_TYPE_REAL32),
        mav.MAVLink_mission_count_message(sysid, 1, 3, mav.MAV_MISSION_TYPE_MISSION),
        Origin(57.06, 9.93, 0.0, sysid, 1).to_mavlink(),
        LinkPlan(sysid, 8, 5.0, 5, cycle_s=1.0, slot_start_s=0.4, slot_len_s=0.15).to_mavlink(),
        PathWindow(sysid, 77, 0, pts, WINDOW_NEW_PATH | WINDOW_LAST).to_mavlink(),
        Guidance(
            sysid, GuidanceMode.DIRECT, speed_mps=1.5, heading_rad=0.0, valid_s=8.0
        ).to_mavlink(),
    ]


class Boat:
    def __init__(self, config: VehicleConfig = CFG, **signing) -> None:
        self.sim = SimFleet(
            1, ORIGIN, config=config, guidance=GuidanceParams(gcs_timeout_s=5.0), seed=3, **signing
        )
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
        return {
            "armed": c.guidance.armed,
            "mode": c.guidance.mode,
            "active": c.active,
            "plan": c.plan,
            "origin_from_gcs": c.frame.from_gcs,
            "wp_radius": c.params["WP_RADIUS"].value,
            "beacons": c.beacons,
            "last_hb": c.follower._last_hb_s,
            "upload": c.missions.upload,
            "direct": c.guidance.direct,
        }


def test_without_a_key_the_boat_accepts_unsigned_uplink() -> None:
    b = Boat()
    b.feed([Encoder(255, 190).encode(m) for m in _state_changing()])
    b.run(0.5)
    s = b.snapshot()
    assert (
        s["armed"]
        and s["mode"] is RoverMode.GUIDED
        and s["origin_from_gcs"]
        and s["wp_radius"] == 7.0
    )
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
    assert (st["rejected_unsigned"], st["rejected_bad_signature"], st["rejected_replay"]) == (
        n,
        n,
        0,
    )
    assert st["frames_in"] == 0

    # Genuine frames with the fleet key do take effect ...
    genuine = Encoder(255, 190, signing_key=FLEET)
    signed = [genuine.encode(m) for m in msgs]
    b.feed(signed)
    b.run(0.5)
    s = b.snapshot()
    assert (
        s["armed"]
        and s["mode"] is RoverMode.GUIDED
        and s["origin_from_gcs"]
        and s["wp_radius"] == 7.0
    )
    assert (
        s["plan"] is not None
        and s["plan"].plan_id == 8
        and s["beacons"] == 1
        and s["direct"] is not None
    )
    assert st["frames_in"] == n
    # ... once: the same frames again (a recording played back) are refused.
    b.feed(
        [
            Encoder(255, 190).encode(
                mav.MAVLink_command_long_message(
                    1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0
                )
            )
        ]
    )  # unsigned disarm
    b.feed(
        [
            genuine.encode(
                mav.MAVLink_command_long_message(
                    1,
                    1,
                    mav.MAV_CMD_DO_SET_MODE,
                    0,
                    mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                    RoverMode.HOLD,
                    0,
                    0,
                    0,
                    0,
                    0,
                )
            )
        ]
    )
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
    arm = [
        mav.MAVLink_command_long_message(
            s, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
        )
        for s in (1, 2)
    ]
    own = Encoder(255, 190, signing_key=OWN)
    for core, m in zip(sim.cores, arm):
        core.receive(own.encode(m), 0.0)
    assert (
        not one.guidance.armed and one.stats["rejected_bad_signature"] == 1
    )  # boat 2's key is not boat 1's
    assert two.guidance.armed
    sim2 = SimFleet(2, ORIGIN, config=CFG, signing_key=FLEET, boat_keys={2: OWN})
    fleet = Encoder(255, 190, signing_key=FLEET)
    frames = [fleet.encode(m) for m in arm]
    for core in sim2.cores:
        for f in frames:
            core.receive(f, 0.0)
    one, two = sim2.cores
    # The fleet key commands a boat without a key of its own, not one with: any boat holds it.
    assert (
        one.guidance.armed and not two.guidance.armed and two.stats["rejected_bad_signature"] == 2
    )
    hb = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    two.receive(fleet.encode(hb), 0.1)  # but it still hears the fleet-key beacon
    assert two.stats["frames_in"] == 1 and two.beacons == 1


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


# -- timestamps against the boat's clock ------------------------------------------------------
EPOCH = 1_800_000_000.0  # Unix time (s) of the first boat's boot, 2027-01-15
YEAR_S = 365 * 86400.0
HB = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)


def _set_mode(mode: RoverMode) -> mav.MAVLink_command_long_message:
    return mav.MAVLink_command_long_message(
        1,
        1,
        mav.MAV_CMD_DO_SET_MODE,
        0,
        mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
        int(mode),
        0,
        0,
        0,
        0,
        0,
    )


def _arm(on: bool) -> mav.MAVLink_command_long_message:
    return mav.MAVLink_command_long_message(
        1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, float(on), 0, 0, 0, 0, 0, 0
    )


def _signer(utc, lead_s: float = 0.0, key: bytes = FLEET) -> Encoder:
    """The GCS's stream (255, 190, link 0), signed on ``utc() + lead_s``."""
    return Encoder(255, 190, signing_key=key, clock=lambda: utc() + lead_s)


def _acks(b: Boat, command: int) -> list[int]:
    parser = FrameParser(datagram=True)
    return [
        e.message.result
        for raw in b.out
        for e in parser.feed(raw)
        if isinstance(e, Frame)
        and e.msgid == mav.MAVLINK_MSG_ID_COMMAND_ACK
        and e.message.command == command
    ]


def _beat(b: Boat, enc: Encoder, seconds: float) -> None:
    """The GCS's 1 Hz heartbeat for ``seconds`` of simulated time."""
    for _ in range(int(round(seconds))):
        b.feed([enc.encode(HB)])
        b.run(1.0)


def test_a_key_holder_a_year_ahead_is_refused_and_the_gcs_keeps_control() -> None:
    b = Boat(signing_key=FLEET, utc_at_boot_s=EPOCH)
    gcs = _signer(lambda: EPOCH + b.t)
    _beat(b, gcs, 2)
    b.feed([gcs.encode(_arm(True))])
    b.run(0.5)
    assert b.core.guidance.armed
    # One frame of the GCS's own stream, from a key holder whose clock is a year ahead: had it
    # been taken, every genuine frame for a year would be a replay.
    rogue = _signer(lambda: EPOCH + b.t, lead_s=YEAR_S)
    b.feed([rogue.encode(_set_mode(RoverMode.HOLD)), rogue.encode(_arm(False))])
    # Just beyond the bound is refused too; the bound is the boat's clock, not the sender's.
    b.feed([_signer(lambda: EPOCH + b.t, lead_s=CFG.signing_max_lead_s + 0.01).encode(_arm(False))])
    b.run(0.2)
    st = b.core.stats
    assert st["rejected_future"] == 3 and b.core.verifier.counts["future"] == 3
    assert b.core.guidance.armed and b.core.guidance.mode is RoverMode.HOLD
    _beat(b, gcs, 3)
    b.feed([gcs.encode(_set_mode(RoverMode.GUIDED))])
    b.run(0.5)
    assert b.core.guidance.mode is RoverMode.GUIDED and b.core.guidance.armed
    assert _acks(b, mav.MAV_CMD_DO_SET_MODE) == [mav.MAV_RESULT_ACCEPTED]
    assert st["rejected_replay"] == 0 and st["frames_in"] == 2 + 1 + 3 + 1
    assert not b.core.follower.failsafe and st["signing_unlocks"] == 0


@pytest.mark.parametrize("max_lead_s, lead_s", [(10.0, 9.5), (None, YEAR_S)])
def test_a_key_holders_frame_dated_ahead_locks_the_gcs_out_of_nothing(max_lead_s, lead_s) -> None:
    # Within the bound (or with no bound) a key holder's frame is taken, but it moves the stream
    # only to the boat's clock: the genuine GCS's very next frames go in (they locked it out for
    # the whole lead, until the failsafe forgot the stream, before).
    cfg = replace(CFG, signing_max_lead_s=max_lead_s)
    b = Boat(cfg, signing_key=FLEET, utc_at_boot_s=EPOCH)
    gcs = _signer(lambda: EPOCH + b.t)
    _beat(b, gcs, 2)
    recorded = gcs.encode(_arm(False))  # a genuine frame an eavesdropper keeps, never delivered
    b.feed([_signer(lambda: EPOCH + b.t, lead_s=lead_s).encode(HB)])
    st = b.core.stats
    taken = st["frames_in"]
    for _ in range(8):  # past the failsafe's 5 s: it must not fire
        b.run(0.5)
        b.feed([gcs.encode(HB)])
        b.run(0.5)
    assert st["frames_in"] == taken + 8 and st["rejected_replay"] == 0
    assert not b.core.follower.failsafe and st["signing_unlocks"] == 0
    b.feed([gcs.encode(_set_mode(RoverMode.GUIDED))])
    b.run(0.5)
    assert b.core.guidance.mode is RoverMode.GUIDED
    assert _acks(b, mav.MAV_CMD_DO_SET_MODE) == [mav.MAV_RESULT_ACCEPTED]
    b.feed([recorded])  # older than what the stream has taken since: still a replay
    b.run(0.2)
    assert st["rejected_replay"] == 1


def test_a_quiet_gcs_is_not_forgotten_by_the_failsafe() -> None:
    # No lock-out (the stream is behind the clock): the failsafe forgets nothing, so a frame the
    # GCS sent before it went quiet cannot be replayed once it has gone.
    b = Boat(signing_key=FLEET, utc_at_boot_s=EPOCH)
    gcs = _signer(lambda: EPOCH + b.t)
    _beat(b, gcs, 1)
    arm = gcs.encode(_arm(True))
    b.feed([arm])
    b.feed([gcs.encode(_arm(False))])
    b.run(6.5)
    assert b.core.follower.failsafe and b.core.stats["signing_unlocks"] == 0
    b.feed([arm])
    b.run(0.2)
    assert not b.core.guidance.armed and b.core.stats["rejected_replay"] == 1


@pytest.mark.parametrize("clock", ["utc_at_boot_s", "signing_clock"])
def test_a_rebooted_boat_refuses_replays_of_its_previous_boot(clock) -> None:
    # The boat's UTC runs on through the reboot (GNSS): boot 1 at EPOCH, boot 2 at EPOCH + 75.
    boot2_s = 75.0

    def boat(boot_utc: float) -> Boat:
        if clock == "utc_at_boot_s":
            return Boat(signing_key=FLEET, utc_at_boot_s=boot_utc)
        box: list[Boat] = []
        b = Boat(signing_key=FLEET, signing_clock=lambda: boot_utc + box[0].t)
        box.append(b)
        return b

    first = boat(EPOCH)
    gcs = _signer(lambda: EPOCH + first.t)
    _beat(first, gcs, 14)
    old_arm = gcs.encode(_arm(True))  # at EPOCH + 14: 61 s before boot 2
    first.feed([old_arm])
    first.run(1.0)
    _beat(first, gcs, 49)  # the stream goes on to EPOCH + 64
    late_mode = gcs.encode(_set_mode(RoverMode.GUIDED))  # the previous boot's last command
    first.feed([late_mode])
    first.run(0.5)
    assert first.core.guidance.armed and first.core.guidance.mode is RoverMode.GUIDED
    assert first.core.stats["rejected_replay"] == 0

    second = boat(EPOCH + boot2_s)  # a new VehicleCore, same key, the clock runs on
    second.run(0.2)
    assert second.core.verifier.streams == {}
    second.feed([old_arm, late_mode])  # recorded 61 s and 11 s before this boot
    second.run(0.5)
    st = second.core.stats
    assert st["rejected_replay"] == 2 and st["frames_in"] == 0
    assert not second.core.guidance.armed and second.core.guidance.mode is RoverMode.HOLD
    # The genuine GCS, signing on the same UTC, starts a new stream at once.
    gcs2 = _signer(lambda: EPOCH + boot2_s + second.t)
    second.feed([gcs2.encode(_arm(True))])
    second.run(0.5)
    assert second.core.guidance.armed and st["frames_in"] == 1


def test_with_pymavlinks_60_s_window_a_reboot_still_refuses_a_frame_61_s_old() -> None:
    b = Boat(replace(CFG, signing_window_s=60.0), signing_key=FLEET, utc_at_boot_s=EPOCH + 61.0)
    old = Encoder(255, 190, signing_key=FLEET, clock=lambda: EPOCH)
    b.feed([old.encode(_arm(True))])
    assert b.core.stats["rejected_replay"] == 1 and not b.core.guidance.armed
    recent = Encoder(255, 191, signing_key=FLEET, clock=lambda: EPOCH + 2.0)  # 59 s old: inside
    b.feed([recent.encode(_arm(True))])
    assert b.core.guidance.armed


def test_signing_settings_are_checked() -> None:
    with pytest.raises(SimulatorParameterError, match="signing_max_lead_s"):
        VehicleConfig(signing_max_lead_s=-1.0)
    with pytest.raises(SimulatorParameterError, match="signing_window_s"):
        VehicleConfig(signing_window_s=float("nan"))
    with pytest.raises(SimulatorParameterError, match="one clock"):
        SimFleet(1, ORIGIN, signing_key=FLEET, signing_clock=lambda: EPOCH, utc_at_boot_s=EPOCH)
    # Without a clock the verifier is pymavlink's: 60 s from the newest, no lead bound.
    v = SimFleet(1, ORIGIN, signing_key=FLEET).cores[0].verifier
    assert v.clock is None and v.lead_ticks is None and v.window_ticks == 60 * 100_000
    v = SimFleet(1, ORIGIN, signing_key=FLEET, utc_at_boot_s=EPOCH).cores[0].verifier
    assert v.lead_ticks == 10 * 100_000 and v.window_ticks == 10 * 100_000
