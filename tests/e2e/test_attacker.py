"""An attacker on the link cannot command a signed boat; the GCS with the key still can.

Two versions: a real ``oceano sim --signing-key FILE`` process on loopback UDP, attacked from
its own socket with unsigned, wrongly signed and replayed frames; and the whole system in one
process (:mod:`gcs.sitl.harness`) where a signing GCS sails a signed boat through a mission
while forged frames go on the radio.
"""

from __future__ import annotations

import json
import select
import socket
import time

import numpy as np
import pytest

import dialect as mav
from dialect.messages import WINDOW_LAST, WINDOW_NEW_PATH, PathAck, PathWindow, Result
from dialect.signing import create_key_file
from dialect.stream import Encoder, Frame, FrameParser
from simulator.vehicle import RoverMode
from tests.procs import free_udp_port, nth_frame, sim_process, wait_until

OTHER_KEY = bytes(range(7, 39))
HOLD, AUTO = int(RoverMode.HOLD), int(RoverMode.AUTO)


def _cmd(command: int, *params: float):
    p = list(params) + [0.0] * (7 - len(params))
    return mav.MAVLink_command_long_message(1, 1, command, 0, *p)


def _forged(enc: Encoder) -> list[bytes]:
    pts = np.column_stack([np.arange(0.0, 50.0, 5.0), np.full(10, 30.0), np.full(10, 2.0)])
    msgs = [
        mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3),
        _cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1),
        _cmd(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, AUTO),
        mav.MAVLink_set_mode_message(1, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, AUTO),
        mav.MAVLink_mission_clear_all_message(1, 1, mav.MAV_MISSION_TYPE_MISSION),
        mav.MAVLink_mission_count_message(1, 1, 2, mav.MAV_MISSION_TYPE_MISSION),
        _cmd(mav.MAV_CMD_MISSION_START, 0, 0),
        PathWindow(1, 77, 0, pts, WINDOW_NEW_PATH | WINDOW_LAST).to_mavlink(),
    ]
    return [enc.encode(m) for m in msgs]


class Peer:
    """A UDP socket that talks to the boat and parses what comes back."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.parser = FrameParser(datagram=True)

    def close(self) -> None:
        self.sock.close()


class Link:
    def __init__(self, boat_port: int) -> None:
        self.boat = ("127.0.0.1", boat_port)
        self.gcs, self.attacker = Peer(), Peer()
        self.frames: list[Frame] = []

    def send(self, peer: Peer, frames: list[bytes]) -> None:
        for f in frames:
            peer.sock.sendto(f, self.boat)

    def collect(self, wall_s: float, until=None) -> list[Frame]:
        """Frames from the boat (to either socket) for up to ``wall_s``, or until
        ``until(frame)``."""
        got: list[Frame] = []
        end = time.monotonic() + wall_s
        while time.monotonic() < end:
            ready, _, _ = select.select([self.gcs.sock, self.attacker.sock], [], [], 0.05)
            for s in ready:
                peer = self.gcs if s is self.gcs.sock else self.attacker
                data = s.recv(4096)
                for ev in peer.parser.feed(data):
                    if isinstance(ev, Frame):
                        got.append(ev)
                        if until is not None and until(ev):
                            self.frames += got
                            return got
        self.frames += got
        return got

    def heartbeats(self, n: int, wall_s: float = 30.0) -> list[Frame]:
        """Frames from the boat until its ``n``-th HEARTBEAT (at 1 Hz of its clock): judged by
        count, not by how many a wall-clock window held on a loaded machine."""
        return self.collect(wall_s, until=nth_frame(n, mav.MAVLINK_MSG_ID_HEARTBEAT))

    def heard(self, wall_s: float, until) -> bool:
        """Whether a frame for which ``until(frame)`` holds comes within ``wall_s``."""
        got = self.collect(wall_s, until)
        return bool(got) and bool(until(got[-1]))

    def close(self) -> None:
        self.gcs.close()
        self.attacker.close()


def _heartbeats(frames: list[Frame]) -> list[tuple[bool, int]]:
    return [
        (bool(f.message.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED), f.message.custom_mode)
        for f in frames
        if f.msgid == mav.MAVLINK_MSG_ID_HEARTBEAT
    ]


def _is_ack(command: int, result: int):
    return lambda f: (
        f.msgid == mav.MAVLINK_MSG_ID_COMMAND_ACK
        and f.message.command == command
        and f.message.result == result
    )


@pytest.mark.e2e
def test_attacker_process_cannot_command_a_signed_sitl_boat(tmp_path) -> None:
    key_file = tmp_path / "fleet.key"
    key = create_key_file(key_file)
    port = free_udp_port()
    with sim_process(
        "--boats",
        "1",
        "--gcs",
        f"udpin:127.0.0.1:{port}",
        "--speed",
        "5",
        "--signing-key",
        str(key_file),
        "--duration",
        "3000",
        "--json",
    ) as proc:
        out, err = _attack(
            proc, port, key, sent := {"unsigned": 0, "bad_signature": 0, "replay": 0}
        )
    assert proc.returncode == 0, err
    summary = json.loads(out.strip().splitlines()[-1])
    (boat,) = summary["boats"]
    assert boat["rejected_unsigned"] == sent["unsigned"]
    assert boat["rejected_bad_signature"] == sent["bad_signature"]
    assert boat["rejected_replay"] == sent["replay"]


def _attack(proc, port: int, key: bytes, sent: dict[str, int]) -> tuple[str, str]:
    """The attack and the genuine GCS's commands on the boat at ``port``; the sim's output after it
    stops."""
    link = Link(port)
    gcs = Encoder(255, mav.MAV_COMP_ID_MISSIONPLANNER, signing_key=key)
    hb = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    try:
        # Reach the boat: it answers whoever spoke last, once it has been spoken to (its streams at
        # once; its HEARTBEAT 5 simulated s after the first beacon of a GCS that offers no join
        # window).
        def answered() -> bool:
            link.send(link.gcs, [gcs.encode(hb)])
            return link.heard(0.1, lambda f: f.msgid == mav.MAVLINK_MSG_ID_HEARTBEAT)

        wait_until(
            answered, "the SITL boat's first HEARTBEAT", [proc], timeout_s=40.0
        )  # the sim imports for seconds
        assert _heartbeats(link.frames), "the SITL boat never answered"

        # The attack: unsigned, then signed with another key.
        unsigned = _forged(Encoder(255, mav.MAV_COMP_ID_MISSIONPLANNER))
        foreign = _forged(Encoder(255, mav.MAV_COMP_ID_MISSIONPLANNER, signing_key=OTHER_KEY))
        link.send(link.attacker, unsigned + foreign)
        sent["unsigned"] += len(unsigned)
        sent["bad_signature"] += len(foreign)
        link.send(link.gcs, [gcs.encode(hb)])
        after = link.heartbeats(6)  # 5 s of the boat's clock
        assert len(_heartbeats(after)) == 6
        assert all(state == (False, HOLD) for state in _heartbeats(after))
        assert not any(
            f.msgid
            in (
                mav.MAVLINK_MSG_ID_OCEANO_PATH_ACK,
                mav.MAVLINK_MSG_ID_MISSION_REQUEST_INT,
                mav.MAVLINK_MSG_ID_MISSION_ACK,
                mav.MAVLINK_MSG_ID_COMMAND_ACK,
            )
            for f in after
        )

        # The genuine GCS: arm, window, disarm; each takes effect.
        arm = gcs.encode(_cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1))
        link.send(link.gcs, [arm])
        assert link.heard(5.0, _is_ack(mav.MAV_CMD_COMPONENT_ARM_DISARM, mav.MAV_RESULT_ACCEPTED))
        assert link.heard(3.0, lambda f: _heartbeats([f]) == [(True, HOLD)])
        pts = np.column_stack([np.arange(0.0, 50.0, 5.0), np.zeros(10), np.full(10, 2.0)])
        link.send(
            link.gcs,
            [gcs.encode(PathWindow(1, 78, 0, pts, WINDOW_NEW_PATH | WINDOW_LAST).to_mavlink())],
        )
        acks = link.collect(5.0, until=lambda f: f.msgid == mav.MAVLINK_MSG_ID_OCEANO_PATH_ACK)
        ack = PathAck.from_mavlink(acks[-1].message)
        assert (ack.path_id, ack.result, ack.held_end) == (78, Result.ACCEPTED, 10)
        disarm = gcs.encode(_cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0))
        link.send(link.gcs, [disarm])
        assert link.heard(3.0, lambda f: _heartbeats([f]) == [(False, HOLD)])

        # Replays of the genuine arm command, from the attacker's socket and from the GCS's.
        link.send(link.attacker, [arm, arm])
        link.send(link.gcs, [arm])
        sent["replay"] += 3
        link.send(link.gcs, [gcs.encode(hb)])
        after = link.heartbeats(6)  # 5 s of the boat's clock
        assert len(_heartbeats(after)) == 6 and all(s == (False, HOLD) for s in _heartbeats(after))
        assert not any(
            _is_ack(mav.MAV_CMD_COMPONENT_ARM_DISARM, mav.MAV_RESULT_ACCEPTED)(f) for f in after
        )
        forged_acks = [
            PathAck.from_mavlink(f.message).path_id
            for f in link.frames
            if f.msgid == mav.MAVLINK_MSG_ID_OCEANO_PATH_ACK
        ]
        assert 77 not in forged_acks
    finally:
        link.close()
        proc.terminate()
    return proc.communicate(timeout=30)


def test_signed_gcs_completes_a_mission_while_an_attacker_injects_forged_frames() -> None:
    from gcs.core import CoreConfig, GcsCore, Send
    from gcs.sitl.harness import Harness
    from planner import GeoOrigin
    from simulator.fleet import SimFleet
    from simulator.radio import RadioChannel, RadioParams

    key = bytes(range(64, 96))
    origin = GeoOrigin(57.0525, 9.9270)
    core = GcsCore(CoreConfig(origin=origin), signing_key=key)  # what --signing-key wires up
    sim = SimFleet(
        1, origin, seed=4, signing_key=key, sign_telemetry=True
    )  # a GCS with a key takes only signed
    h = Harness(core, sim, RadioChannel(RadioParams(loss_p=0.05), seed=4), keep_states=False)
    captured: list[bytes] = []
    h.on_action = lambda a, t: captured.append(a.data) if isinstance(a, Send) else None
    h.run(10.0)
    boat = sim.cores[0]
    core.command(
        {"verb": "assign", "sysid": 1, "waypoints": [[0, 0], [120, 0], [120, 60]], "start": True},
        h.t_s,
    )
    attack = Encoder(255, mav.MAV_COMP_ID_MISSIONPLANNER)
    foreign = Encoder(255, mav.MAV_COMP_ID_MISSIONPLANNER, signing_key=OTHER_KEY)
    disarm = _cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    hold = _cmd(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, HOLD)
    direct = 0
    states = []
    started = False
    for k in range(240):
        if k >= 10 and k % 5 == 0:
            # Every 5 s: forged disarm, HOLD and a detour window, on the radio and straight
            # into the boat (where they cannot be lost), plus replays of recorded genuine uplink.
            frames = (
                _forged(attack)[:1]
                + [attack.encode(disarm), foreign.encode(hold)]
                + _forged(foreign)[-1:]
            )
            for f in frames:
                h.inject(f)
            for f in frames + captured[:3]:
                h.inject(f, via_radio=False)
                direct += 1
        h.run(0.5)
        started = started or boat.guidance.mode is RoverMode.AUTO
        if started:  # from the genuine arm and AUTO on, nothing forged may disarm or stop it
            states.append((boat.guidance.armed, boat.guidance.mode))
        if core.vessels[1].path.finished:
            break
    assert core.vessels[1].path.finished, "the mission did not complete under attack"
    assert len(states) > 100 and all(s == (True, RoverMode.AUTO) for s in states), sorted(
        set(states)
    )
    st = boat.stats
    rejected = st["rejected_unsigned"] + st["rejected_bad_signature"] + st["rejected_replay"]
    assert rejected >= direct and st["rejected_unsigned"] > 0 and st["rejected_bad_signature"] > 0
    assert st["rejected_replay"] > 0
    # No forged point was ever followed: the boat's reference stays on the assigned route.
    ref = boat.reference_xy - boat.frame.offset
    on_route = (
        (np.abs(ref[:, 1]) < 3)
        | (np.abs(ref[:, 0] - 120) < 3)
        | (np.hypot(ref[:, 0], ref[:, 1] + 10) < 30)
    )
    assert ref.size and on_route.all()
    assert not np.any(np.abs(ref[:, 1] - 30.0) < 1e-6)
