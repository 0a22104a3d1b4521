"""MAVSDK's commands through the GCS proxy succeed at wall-clock speed over a lossy radio; a killed
fleet looks lost.

Two SITL boats behind ``oceano link --loss 0.05``, every clock at wall speed (a radio round trip
takes 2-3 s here, beyond MAVSDK's 2 s for a command without an answer): three rounds, on both
boats at once, of ``action.hold``, ``action.arm``, ``mission_raw.upload_mission`` and
``mission_raw.start_mission``; every call must succeed (a TIMEOUT, BUSY or DENIED raises).
Then the boats' process is killed: on the endpoint, a raw client hears their HEARTBEATs stop
within 5 s of the GCS logging them lost.
"""

from __future__ import annotations

import asyncio
import re
import socket
import time

import pytest

import dialect as mav
from dialect.stream import Encoder, Frame, FrameParser
from tests.e2e.proxy_fleet import proxy_fleet
from tests.e2e.test_mavsdk_proxy import _latlon, _system

pytestmark = pytest.mark.e2e

ROUNDS = 3
LEGS_M = {
    1: [(30.0, 10.0), (60.0, 30.0)],
    2: [(30.0, -20.0), (60.0, -40.0)],
}  # boat k starts at (0, -10(k-1))
_LOST = re.compile(r"vessel (\d+) lost: silent")


def _items(sysid: int):
    from mavsdk.asyncio.plugins.mission_raw import MissionItem

    out = []
    for seq, (x, y) in enumerate(
        [(0.0, 0.0)] + LEGS_M[sysid]
    ):  # item 0: home (ArduPilot's convention)
        lat, lon = _latlon(x, y)
        out.append(
            MissionItem(
                seq,
                6 if seq else 0,
                16,
                1 if seq == 1 else 0,
                1,
                0.0,
                0.0,
                0.0,
                float("nan"),
                round(lat * 1e7),
                round(lon * 1e7),
                0.0,
                0,
            )
        )
    return out


async def _rounds(system, sysid: int) -> list[tuple[int, str, float]]:
    """Every call of the rounds on ``system``, with its wall duration (s); raises on the first
    failure."""
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync

    action, mission = ActionAsync(system), MissionRawAsync(system)
    calls = [
        ("hold", action.hold),
        ("arm", action.arm),
        ("upload_mission", lambda: mission.upload_mission(_items(sysid))),
        ("start_mission", mission.start_mission),
    ]
    done = []
    for _ in range(ROUNDS):
        for name, call in calls:
            t0 = time.monotonic()
            await call()
            done.append((sysid, name, time.monotonic() - t0))
    return done


async def _drive(url: str) -> list[tuple[int, str, float]]:
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk

    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as sdk:
        await sdk.add_any_connection(url)
        keep: list = []
        systems = [await _system(sdk, sysid, keep, timeout_s=30.0) for sysid in (1, 2)]
        done = await asyncio.gather(*(_rounds(s, sysid) for s, sysid in zip(systems, (1, 2))))
    return [c for per in done for c in per]


def _heartbeats_after_kill(
    port: int, log, listen_s: float
) -> tuple[dict[int, float], dict[int, float]]:
    """Listen on the endpoint as a client: the wall time of each vessel's last HEARTBEAT, and when
    the GCS's log first said it lost (of what the log gained from now on)."""
    seen = len(log.read_text())
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.05)
    enc, parser = Encoder(250, 190), FrameParser(datagram=True)
    beat = enc.encode(
        mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    )
    last_hb: dict[int, float] = {}
    lost_at: dict[int, float] = {}
    end, next_beat = time.monotonic() + listen_s, 0.0
    try:
        while time.monotonic() < end or len(lost_at) < 2:
            now = time.monotonic()
            if now >= next_beat:  # a client beats, or the endpoint forgets it
                sock.sendto(beat, ("127.0.0.1", port))
                next_beat = now + 1.0
            for vid in map(int, _LOST.findall(log.read_text()[seen:])):
                lost_at.setdefault(vid, now)
            try:
                data = sock.recv(65536)
            except TimeoutError:
                continue
            for ev in parser.feed(data):
                if isinstance(ev, Frame) and ev.msgid == mav.MAVLINK_MSG_ID_HEARTBEAT:
                    last_hb[ev.sysid] = time.monotonic()
            if now > end + 30.0:
                break
    finally:
        sock.close()
    return last_hb, lost_at


@pytest.mark.timeout(150)
def test_mavsdk_commands_succeed_at_wall_speed_over_a_lossy_radio_and_a_killed_fleet_looks_lost(
    tmp_path,
) -> None:
    with proxy_fleet(tmp_path, speed=1.0, loss=0.05) as fleet:
        calls = asyncio.run(_drive(f"udpout://127.0.0.1:{fleet.proxy_port}"))
        fleet.procs.stop("sim")
        killed = time.monotonic()
        last_hb, lost_at = _heartbeats_after_kill(
            fleet.proxy_port, tmp_path / "gcs.log", listen_s=12.0
        )
    assert len(calls) == 2 * ROUNDS * 4  # every call returned (one that failed raised)
    slowest = max(calls, key=lambda c: c[2])
    print(f"calls: {len(calls)}, slowest {slowest[1]} of boat {slowest[0]}: {slowest[2]:.2f} s")
    assert sorted(lost_at) == [1, 2] and all(t > killed for t in lost_at.values())
    print(
        "last HEARTBEAT after the GCS's 'lost': "
        + ", ".join(
            f"vessel {k} {last_hb.get(k, float('nan')) - t:+.2f} s"
            for k, t in sorted(lost_at.items())
        )
    )
    for sysid in (1, 2):
        assert sysid in last_hb, f"no HEARTBEAT of {sysid} heard at all"
        assert last_hb[sysid] - lost_at[sysid] < 5.0, (sysid, last_hb[sysid] - lost_at[sysid])
