"""A pymavlink client (the generated dialect's ``MAVLink`` object on a plain UDP socket, no
``mavutil``) runs the standard protocols against a SITL boat process at ten times real time:
heartbeat, mission upload and download, arming, AUTO, MISSION_START, MISSION_ITEM_REACHED for
every waypoint, commands and parameters.
"""

from __future__ import annotations

import math
import socket
import time

import pytest

import dialect as mav
from tests.procs import free_udp_port, sim_process

ORIGIN = (57.0525, 9.9270)


class Client:
    """A GCS on a UDP socket: sends as system 255, parses with the dialect's MAVLink object."""

    def __init__(self, port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))
        self.sock.settimeout(0.05)
        self.mav = mav.MAVLink(None, 255, mav.MAV_COMP_ID_MISSIONPLANNER)
        self.peer: tuple[str, int] | None = None
        self.last_hb = 0.0
        self.seen: list = []

    def close(self) -> None:
        self.sock.close()

    def send(self, msg) -> None:
        assert self.peer is not None
        self.sock.sendto(msg.pack(self.mav), self.peer)
        self.mav.seq = (self.mav.seq + 1) % 256

    def heartbeat(self) -> None:
        self.send(
            mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
        )
        self.last_hb = time.monotonic()

    def wait(self, predicate, timeout_s: float = 10.0):
        """Next message (after any already seen) for which ``predicate`` is true."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.peer is not None and time.monotonic() - self.last_hb > 0.1:
                self.heartbeat()
            try:
                data, addr = self.sock.recvfrom(4096)
            except TimeoutError:
                continue
            self.peer = addr
            msgs = self.mav.parse_buffer(data) or []
            for m in msgs:
                self.seen.append(m)
            for m in msgs:
                if predicate(m):
                    return m
        raise AssertionError(f"nothing matched within {timeout_s} s")

    def wait_type(self, name: str, timeout_s: float = 10.0, **fields):
        return self.wait(
            lambda m: m.get_type() == name and all(getattr(m, k) == v for k, v in fields.items()),
            timeout_s,
        )

    def command(self, command: int, *params: float):
        p = list(params) + [0.0] * (7 - len(params))
        self.send(mav.MAVLink_command_long_message(1, 1, command, 0, *p))
        return self.wait_type("COMMAND_ACK", command=command)


def _point(north_m: float, east_m: float) -> tuple[int, int]:
    lat = ORIGIN[0] + north_m / 111_320.0
    lon = ORIGIN[1] + east_m / (111_320.0 * math.cos(math.radians(ORIGIN[0])))
    return int(round(lat * 1e7)), int(round(lon * 1e7))


def _items() -> list:
    legs = [(0.0, 0.0), (-10.0, 50.0), (30.0, 60.0), (40.0, 20.0)]  # home, then three waypoints
    out = []
    for seq, (n, e) in enumerate(legs):
        x, y = _point(n, e)
        out.append(
            mav.MAVLink_mission_item_int_message(
                1,
                1,
                seq,
                mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT if seq else mav.MAV_FRAME_GLOBAL_INT,
                mav.MAV_CMD_NAV_WAYPOINT,
                0,
                1,
                0.0,
                2.0,
                0.0,
                0.0,
                x,
                y,
                0.0,
            )
        )
    return out


@pytest.mark.e2e
@pytest.mark.timeout(120)
def test_pymavlink_client_uploads_flies_and_downloads_a_mission():
    port = free_udp_port()
    client = Client(port)
    try:
        with sim_process(
            "--boats",
            "1",
            "--gcs",
            f"udpout:127.0.0.1:{port}",
            "--speed",
            "10",
            "--origin",
            f"{ORIGIN[0]},{ORIGIN[1]}",
        ) as proc:
            hb = client.wait_type("HEARTBEAT", timeout_s=20.0)
            assert (hb.type, hb.autopilot) == (
                mav.MAV_TYPE_SURFACE_BOAT,
                mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
            )
            assert hb.custom_mode == 4 and not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
            assert hb.get_srcSystem() == 1

            # Upload: COUNT → REQUEST_INT(seq) ... → ACK.
            items = _items()
            client.send(mav.MAVLink_mission_count_message(1, 1, len(items)))
            for _ in items:
                req = client.wait_type("MISSION_REQUEST_INT")
                client.send(items[req.seq])
            ack = client.wait_type("MISSION_ACK")
            assert ack.type == mav.MAV_MISSION_ACCEPTED

            # Download round trip.
            client.send(mav.MAVLink_mission_request_list_message(1, 1))
            count = client.wait_type("MISSION_COUNT")
            assert count.count == len(items)
            got = []
            for seq in range(count.count):
                client.send(mav.MAVLink_mission_request_int_message(1, 1, seq))
                got.append(client.wait_type("MISSION_ITEM_INT", seq=seq))
            client.send(mav.MAVLink_mission_ack_message(1, 1, mav.MAV_MISSION_ACCEPTED))
            fields = ("seq", "frame", "command", "x", "y", "param2")
            assert [[getattr(m, f) for f in fields] for m in got] == [
                [getattr(m, f) for f in fields] for m in items
            ]

            # Commands: an unknown one is refused out loud; REQUEST_MESSAGE is answered.
            assert client.command(31010).result == mav.MAV_RESULT_UNSUPPORTED
            assert (
                client.command(mav.MAV_CMD_REQUEST_MESSAGE, 242).result == mav.MAV_RESULT_ACCEPTED
            )
            home = client.wait_type("HOME_POSITION")
            assert abs(home.latitude * 1e-7 - ORIGIN[0]) < 1e-4
            client.send(mav.MAVLink_param_request_list_message(1, 1))
            pv = client.wait_type("PARAM_VALUE")
            assert pv.param_count >= 5

            assert (
                client.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1).result
                == mav.MAV_RESULT_ACCEPTED
            )
            assert (
                client.command(
                    mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 10
                ).result
                == mav.MAV_RESULT_ACCEPTED
            )
            assert client.command(mav.MAV_CMD_MISSION_START, 0, 0).result == mav.MAV_RESULT_ACCEPTED
            hb = client.wait(lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == 10)
            assert hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED

            reached = []
            for _ in range(len(items) - 1):
                reached.append(client.wait_type("MISSION_ITEM_REACHED", timeout_s=40.0).seq)
            assert reached == [1, 2, 3]
            current = client.wait(
                lambda m: (
                    m.get_type() == "MISSION_CURRENT"
                    and m.mission_state == mav.MISSION_STATE_COMPLETE
                )
            )
            assert current.total == len(items) - 1
            pos = client.wait_type("GLOBAL_POSITION_INT")
            last_lat, last_lon = items[-1].x * 1e-7, items[-1].y * 1e-7
            north = (pos.lat * 1e-7 - last_lat) * 111_320.0
            east = (pos.lon * 1e-7 - last_lon) * 111_320.0 * math.cos(math.radians(ORIGIN[0]))
            assert math.hypot(north, east) < 5.0  # holding station at the last waypoint
            assert proc.poll() is None
    finally:
        client.close()
