"""A real ``oceano sim --signing-key FILE`` on loopback UDP against a key holder whose clock is a
year ahead: its frame is refused and counted, and the genuine GCS keeps control of the boat."""

from __future__ import annotations

import json
import select
import socket
import time

import pytest

import dialect as mav
from dialect.signing import create_key_file
from dialect.stream import Encoder, Frame, FrameParser
from simulator.vehicle import RoverMode
from tests.procs import free_udp_port, nth_frame, sim_process, wait_until

pytestmark = pytest.mark.e2e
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


class Peer:
    """One UDP socket on loopback that talks to the boat and parses its answers."""

    def __init__(self, boat_port: int) -> None:
        self.boat = ("127.0.0.1", boat_port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.parser = FrameParser(datagram=True)

    def send(self, *frames: bytes) -> None:
        for f in frames:
            self.sock.sendto(f, self.boat)

    def collect(self, wall_s: float, until=None) -> list[Frame]:
        """The boat's frames for up to ``wall_s``, or up to the first for which ``until`` holds."""
        got: list[Frame] = []
        end = time.monotonic() + wall_s
        while time.monotonic() < end:
            if not select.select([self.sock], [], [], 0.05)[0]:
                continue
            for ev in self.parser.feed(self.sock.recv(4096)):
                if isinstance(ev, Frame):
                    got.append(ev)
                    if until is not None and until(ev):
                        return got
        return got

    def close(self) -> None:
        self.sock.close()


def _mode_ack(f: Frame) -> bool:
    return (
        f.msgid == mav.MAVLINK_MSG_ID_COMMAND_ACK and f.message.command == mav.MAV_CMD_DO_SET_MODE
    )


@pytest.mark.timeout(90)
def test_a_key_holder_a_year_ahead_cannot_lock_the_gcs_out_of_a_sitl_boat(tmp_path) -> None:
    key_file = tmp_path / "fleet.key"
    key = create_key_file(key_file)
    port = free_udp_port()
    # The key holder signs the GCS's own stream (255, 190, link 0), a year ahead.
    gcs = Encoder(255, mav.MAV_COMP_ID_MISSIONPLANNER, signing_key=key)
    rogue = Encoder(
        255, mav.MAV_COMP_ID_MISSIONPLANNER, signing_key=key, clock=lambda: time.time() + YEAR_S
    )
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
        peer, holder = Peer(port), Peer(port)
        try:

            def answered() -> bool:  # the boat answers whoever spoke last, once spoken to
                peer.send(gcs.encode(HB))
                return bool(
                    peer.collect(0.1, until=lambda f: f.msgid == mav.MAVLINK_MSG_ID_HEARTBEAT)
                )

            # (10 s were once too few for a loaded machine to start the sim)
            wait_until(answered, "the SITL boat's first HEARTBEAT", [proc], timeout_s=60.0)
            contact = gcs.frames  # the heartbeats before it, the boat may not have been up to hear
            holder.send(rogue.encode(_set_mode(RoverMode.MANUAL)))
            holder.collect(0.5)
            # The genuine GCS goes on: heartbeats, then a mode command, then heartbeats.
            peer.send(gcs.encode(HB))
            peer.collect(0.3)
            peer.send(gcs.encode(_set_mode(RoverMode.GUIDED)))
            got = peer.collect(5.0, until=_mode_ack)
            # Five of the boat's heartbeats after the ack (its clock's beats, not a wall window).
            peer.send(*[gcs.encode(HB) for _ in range(5)])
            got += peer.collect(30.0, until=nth_frame(5, mav.MAVLINK_MSG_ID_HEARTBEAT))
        finally:
            peer.close()
            holder.close()
            proc.terminate()
            out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    acks = [f.message.result for f in got if _mode_ack(f)]
    assert acks == [mav.MAV_RESULT_ACCEPTED]
    modes = [
        f.message.custom_mode
        for f in got
        if f.msgid == mav.MAVLINK_MSG_ID_HEARTBEAT and f.sysid == 1
    ]
    assert modes and modes[-1] == RoverMode.GUIDED and RoverMode.MANUAL not in modes
    (boat,) = json.loads(out.strip().splitlines()[-1])["boats"]
    assert boat["rejected_future"] == 1
    assert (
        boat["rejected_replay"] == 0
        and boat["rejected_unsigned"] == 0
        and boat["rejected_bad_signature"] == 0
    )
    # Every genuine frame from the one it answered on was taken, before and after the attack.
    assert gcs.frames - contact + 1 <= boat["frames_in"] <= gcs.frames


class _Stderr:
    """What a running process has written to its stderr pipe so far (read without blocking)."""

    def __init__(self, proc) -> None:
        import os

        self.fd, self.text = proc.stderr.fileno(), ""
        os.set_blocking(self.fd, False)

    def read(self) -> str:
        import os

        try:
            while chunk := os.read(self.fd, 65536):
                self.text += chunk.decode(errors="replace")
        except BlockingIOError:
            pass
        return self.text


def _command_until_acked(peer: Peer, enc: Encoder, mode: RoverMode) -> bool:
    """Send ``mode`` signed by ``enc`` until the boat acknowledges it (accepted), up to 60 s."""

    def acked() -> bool:
        peer.send(enc.encode(_set_mode(mode)))
        got = peer.collect(0.5, until=_mode_ack)
        return any(_mode_ack(f) and f.message.result == mav.MAV_RESULT_ACCEPTED for f in got)

    try:
        return wait_until(acked, f"an accepted {mode.name}", timeout_s=60.0)
    except AssertionError:
        return False


@pytest.mark.timeout(120)
def test_a_sitl_boat_with_its_own_key_refuses_the_fleet_key_and_rotates_its_key_on_sighup(
    tmp_path,
) -> None:
    import signal
    import subprocess

    from dialect.signing import load_key
    from tests.procs import PY, wait_until

    fleet_file, boats = tmp_path / "fleet.key", tmp_path / "boats"
    boats.mkdir()
    fleet, old = create_key_file(fleet_file), create_key_file(boats / "1.key")
    port = free_udp_port()
    gcs = Encoder(255, mav.MAV_COMP_ID_MISSIONPLANNER, signing_key=old)
    holder = Encoder(255, mav.MAV_COMP_ID_MISSIONPLANNER, signing_key=fleet)  # boat 2, say
    with sim_process(
        "--boats",
        "1",
        "--gcs",
        f"udpin:127.0.0.1:{port}",
        "--speed",
        "5",
        "--signing-key",
        str(fleet_file),
        "--signing-key-dir",
        str(boats),
        "--duration",
        "3000",
        "--json",
    ) as proc:
        peer, errors = Peer(port), _Stderr(proc)
        try:
            assert _command_until_acked(peer, gcs, RoverMode.GUIDED), (
                "the SITL boat never took its own key"
            )
            peer.send(
                holder.encode(_set_mode(RoverMode.MANUAL))
            )  # the fleet key, to a boat with its own
            holder_got = peer.collect(1.0, until=_mode_ack)
            # Rotation: the new key and the previous one both command the boat ...
            assert (
                subprocess.run(
                    PY + ["keys", "rotate", str(boats / "1.key")], capture_output=True, timeout=60
                ).returncode
                == 0
            )
            new = Encoder(
                255, mav.MAV_COMP_ID_MISSIONPLANNER, signing_key=load_key(boats / "1.key")
            )
            proc.send_signal(signal.SIGHUP)
            wait_until(
                lambda: errors.read().count("signing keys loaded") >= 2, "the reload", [proc], 30
            )
            assert _command_until_acked(peer, new, RoverMode.HOLD)
            assert _command_until_acked(peer, gcs, RoverMode.GUIDED)  # the overlap
            # ... until it is retired: then only the new one.
            assert (
                subprocess.run(
                    PY + ["keys", "retire", str(boats / "1.key")], capture_output=True, timeout=60
                ).returncode
                == 0
            )
            proc.send_signal(signal.SIGHUP)
            wait_until(
                lambda: errors.read().count("signing keys loaded") >= 3,
                "the second reload",
                [proc],
                30,
            )
            peer.send(gcs.encode(_set_mode(RoverMode.MANUAL)))
            old_got = peer.collect(1.0, until=_mode_ack)
            assert _command_until_acked(peer, new, RoverMode.HOLD)
        finally:
            peer.close()
            proc.terminate()
            out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert not any(
        _mode_ack(f) for f in holder_got + old_got
    )  # neither was answered, let alone obeyed
    (boat,) = json.loads(out.strip().splitlines()[-1])["boats"]
    assert boat["rejected_bad_signature"] == 2 and boat["rejected_replay"] == 0
