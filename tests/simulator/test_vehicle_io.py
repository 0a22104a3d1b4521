"""The vehicle over real transports: a serial pseudo-terminal in process, and the ``oceano sim``
command as a process with UDP, stand-alone on a mission file, with plots and truth output."""

from __future__ import annotations

import asyncio
import os
import socket
import time
import tty

import numpy as np
import pytest

import dialect as mav
from dialect.stream import Encoder, Frame, FrameParser
from gcs.sitl.vehicle_io import serve
from planner import GeoOrigin, bundled_mission_path, load_mission, plan_mission
from simulator.clock import PacedClock
from simulator.fleet import SimFleet
from simulator.paths import cross_track_error
from tests.procs import free_udp_port, sim_process


@pytest.mark.timeout(30)
def test_heartbeats_and_a_command_over_a_serial_pty():
    master, slave = os.openpty()
    tty.setraw(slave)
    os.set_blocking(master, False)
    path = os.ttyname(slave)
    sim = SimFleet(1, GeoOrigin(57.0525, 9.927), datagram=False)
    core = sim.cores[0]
    gcs = Encoder(255, mav.MAV_COMP_ID_MISSIONPLANNER)
    parser = FrameParser()

    async def scenario() -> list[Frame]:
        stop = asyncio.Event()
        task = asyncio.ensure_future(serve(sim, f"serial:{path}:57600", PacedClock(5.0), stop))
        got: list[Frame] = []
        deadline = time.monotonic() + 15.0
        sent_cmd = False
        try:
            while time.monotonic() < deadline:
                os.write(
                    master,
                    gcs.encode(
                        mav.MAVLink_heartbeat_message(
                            mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3
                        )
                    ),
                )
                if not sent_cmd and got:
                    # Split across two writes: the serial parser must join the pieces.
                    frame = gcs.encode(
                        mav.MAVLink_command_long_message(
                            1,
                            1,
                            mav.MAV_CMD_REQUEST_MESSAGE,
                            0,
                            mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                            0,
                            0,
                            0,
                            0,
                            0,
                            0,
                        )
                    )
                    os.write(master, frame[:7])
                    await asyncio.sleep(0.02)
                    os.write(master, frame[7:])
                    sent_cmd = True
                try:
                    data = os.read(master, 4096)
                except BlockingIOError:
                    data = b""
                got += [ev for ev in parser.feed(data) if isinstance(ev, Frame) and ev.sysid == 1]
                names = {f.message.get_type() for f in got}
                if {"HEARTBEAT", "COMMAND_ACK", "AUTOPILOT_VERSION"} <= names and core.beacons >= 2:
                    break
                await asyncio.sleep(0.02)
        finally:
            stop.set()
            await asyncio.wait_for(task, 5.0)
        return got

    try:
        frames = asyncio.run(scenario())
    finally:
        os.close(master)
        os.close(slave)
    names = [f.message.get_type() for f in frames]
    hb = next(f.message for f in frames if f.msgid == mav.MAVLINK_MSG_ID_HEARTBEAT)
    assert hb.type == mav.MAV_TYPE_SURFACE_BOAT
    assert "AUTOPILOT_VERSION" in names
    ack = next(f.message for f in frames if f.msgid == mav.MAVLINK_MSG_ID_COMMAND_ACK)
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    assert core.beacons >= 2 and core.stats["bad_in"] == 0


@pytest.mark.timeout(30)
def test_udpin_boats_listen_on_consecutive_ports_and_answer_their_peer():
    base = free_udp_port()
    sim = SimFleet(2, GeoOrigin(57.0525, 9.927))
    gcs = Encoder(255, mav.MAV_COMP_ID_MISSIONPLANNER)

    async def scenario() -> dict:
        stop = asyncio.Event()
        ready = asyncio.Event()
        task = asyncio.ensure_future(
            serve(
                sim,
                f"udpin:127.0.0.1:{base}",
                PacedClock(5.0),
                stop,
                on_ready=lambda links: ready.set(),
            )
        )
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind(("127.0.0.1", 0))
        sock.setblocking(False)
        seen: dict = {}
        try:
            await asyncio.wait_for(ready.wait(), 5.0)
            deadline = time.monotonic() + 10.0
            parser = FrameParser(datagram=True)
            while time.monotonic() < deadline and len(seen) < 2:
                for k in range(2):
                    sock.sendto(
                        gcs.encode(
                            mav.MAVLink_heartbeat_message(
                                mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3
                            )
                        ),
                        ("127.0.0.1", base + k),
                    )
                await asyncio.sleep(0.02)
                while True:
                    try:
                        data, addr = sock.recvfrom(4096)
                    except BlockingIOError:
                        break
                    for ev in parser.feed(data):
                        if isinstance(ev, Frame) and ev.msgid == mav.MAVLINK_MSG_ID_HEARTBEAT:
                            seen[ev.sysid] = addr[1]
        finally:
            sock.close()
            stop.set()
            await asyncio.wait_for(task, 5.0)
        return seen

    assert asyncio.run(scenario()) == {1: base, 2: base + 1}


@pytest.mark.e2e
@pytest.mark.timeout(90)
def test_oceano_sim_two_boats_on_the_limfjord_mission_with_truth_and_plots(tmp_path):
    port = free_udp_port()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", port))
    sock.settimeout(0.1)
    truth = tmp_path / "truth.npz"
    plots = tmp_path / "plots"
    sources: dict[int, set] = {}
    parser_by_addr: dict = {}
    try:
        with sim_process(
            "--boats",
            "2",
            "--gcs",
            f"udpout:127.0.0.1:{port}",
            "--speed",
            "20",
            "--mission",
            str(bundled_mission_path()),
            "--duration",
            "80",
            "--seed",
            "4",
            "--truth-out",
            str(truth),
            "--plot",
            str(plots),
        ) as proc:
            deadline = time.monotonic() + 60.0
            while proc.poll() is None and time.monotonic() < deadline:
                try:
                    data, addr = sock.recvfrom(4096)
                except TimeoutError:
                    continue
                parser = parser_by_addr.setdefault(addr, FrameParser(datagram=True))
                for ev in parser.feed(data):
                    if isinstance(ev, Frame):
                        sources.setdefault(ev.sysid, set()).add(addr)
            assert proc.wait(timeout=30) == 0, proc.stderr.read()
    finally:
        sock.close()
    # Two boats, ids 1 and 2, each from its own socket.
    assert set(sources) == {1, 2}
    assert len(sources[1]) == 1 and len(sources[2]) == 1 and sources[1] != sources[2]
    data = np.load(truth)
    assert list(data["sysids"]) == [1, 2]
    path = plan_mission(load_mission(bundled_mission_path()))
    th = path.heading_rad[0]
    for s in (1, 2):
        t, x, y = data[f"t_s_{s}"], data[f"x_m_{s}"], data[f"y_m_{s}"]
        assert t[-1] >= 79.0
        travelled = np.sum(np.hypot(np.diff(x), np.diff(y)))
        assert 120.0 < travelled < 170.0  # started on its own at about 2 m/s
        late = t > 40.0
        # boat s on its lane: the mission moved (s - 1) * 10 m left of the first leg
        dx, dy = (s - 1) * 10.0 * -np.sin(th), (s - 1) * 10.0 * np.cos(th)
        lane = cross_track_error(x[late], y[late], path.x_m + dx, path.y_m + dy)
        assert np.max(lane) < 2.0
        if s == 2:  # and not on boat 1's path
            assert np.min(cross_track_error(x[late], y[late], path.x_m, path.y_m)) > 7.0
    for s in (1, 2):
        assert sorted(p.name for p in (plots / f"boat{s}").iterdir()) == [
            "heading.png",
            "speed.png",
            "track.png",
        ]
