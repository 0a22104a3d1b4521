"""MAVSDK (the embedded C++ library of the ``mavsdk`` 4.x package) drives a SITL boat process.

The client listens (``udpin://0.0.0.0:PORT``) and ``oceano sim --gcs udpout:127.0.0.1:PORT``
sends to it at ten times real time. The client must see an ArduPilot surface boat, read its
position and heading, upload a raw mission, arm, start it and see every waypoint reached.
"""

from __future__ import annotations

import asyncio
import json
import math
import time

import pytest

from tests.procs import first_value, free_udp_port, sim_process

ORIGIN = (57.0525, 9.9270)


def _offset(north_m: float, east_m: float) -> tuple[int, int]:
    lat = ORIGIN[0] + north_m / 111_320.0
    lon = ORIGIN[1] + east_m / (111_320.0 * math.cos(math.radians(ORIGIN[0])))
    return int(round(lat * 1e7)), int(round(lon * 1e7))


async def _drive(port: int) -> dict:
    from mavsdk.asyncio import Autopilot, ComponentType, Configuration, Mavsdk, Vehicle
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync
    from mavsdk.asyncio.plugins.mission_raw import MissionItem, MissionRawAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    out: dict = {}
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as sdk:
        await sdk.add_any_connection(f"udpin://0.0.0.0:{port}")
        system = await sdk.first_autopilot(timeout_s=20.0)
        assert system is not None, "no autopilot heard within 20 s"
        out["vehicle"] = await system.vehicle_type()
        out["autopilot"] = await system.autopilot_type()
        out["sysid"] = await system.get_system_id()
        direct = MavlinkDirectAsync(system)
        hb = await first_value(direct.subscribe_message("HEARTBEAT"), lambda m: m.system_id == 1)
        out["heartbeat"] = json.loads(hb.fields_json)
        telemetry = TelemetryAsync(system)
        position = await first_value(
            telemetry.subscribe_position(), lambda p: abs(p.latitude_deg) > 1.0
        )
        out["position"] = (position.latitude_deg, position.longitude_deg)
        heading = await first_value(telemetry.subscribe_heading())
        out["heading_deg"] = heading.heading_deg

        # ArduPilot convention: item 0 is home; items 1..4 are the waypoints, 40-50 m apart.
        legs = [(0.0, 0.0), (0.0, 45.0), (40.0, 45.0), (40.0, 0.0), (80.0, 0.0)]
        items = []
        for seq, (n, e) in enumerate(legs):
            x, y = _offset(n, e)
            items.append(
                MissionItem(
                    seq,
                    6 if seq else 0,
                    16,
                    1 if seq == 1 else 0,
                    1,
                    0.0,
                    2.0,
                    0.0,
                    float("nan"),
                    x,
                    y,
                    0.0,
                    0,
                )
            )
        mission = MissionRawAsync(system)
        await mission.upload_mission(items)
        downloaded = await mission.download_mission()
        out["downloaded"] = [(it.seq, it.command, it.x, it.y) for it in downloaded]
        out["uploaded"] = [(it.seq, it.command, it.x, it.y) for it in items]

        reached: list[int] = []

        async def watch_reached():
            async for msg in direct.subscribe_message("MISSION_ITEM_REACHED"):
                seq = json.loads(msg.fields_json)["seq"]
                if seq not in reached:
                    reached.append(seq)

        watcher = asyncio.ensure_future(watch_reached())
        try:
            action = ActionAsync(system)
            await action.arm()
            out["armed"] = await first_value(telemetry.subscribe_armed(), lambda a: a)
            await mission.start_mission()
            progress = await first_value(
                mission.subscribe_mission_progress(),
                lambda p: p.total > 0 and p.current >= p.total,
                timeout_s=60.0,
            )
            out["progress"] = (progress.current, progress.total)
            deadline = time.monotonic() + 10.0
            while len(reached) < len(legs) - 1 and time.monotonic() < deadline:
                await asyncio.sleep(0.05)
            out["reached"] = list(reached)
        finally:
            watcher.cancel()
        out["Vehicle"], out["Autopilot"] = Vehicle, Autopilot
    return out


@pytest.mark.e2e
@pytest.mark.timeout(120)
def test_mavsdk_flies_a_raw_mission_on_the_sitl_boat():
    port = free_udp_port()
    with sim_process(
        "--boats",
        "1",
        "--gcs",
        f"udpout:127.0.0.1:{port}",
        "--speed",
        "10",
        "--origin",
        f"{ORIGIN[0]},{ORIGIN[1]}",
        "--gcs-timeout",
        "60",
    ) as proc:  # MAVSDK beats at 1 Hz of wall time
        out = asyncio.run(_drive(port))
        assert proc.poll() is None, proc.stderr.read()
    assert out["sysid"] == 1
    assert out["autopilot"] == out["Autopilot"].ARDUPILOT
    # MAVSDK's Vehicle enum has no boat: it files MAV_TYPE_SURFACE_BOAT as GENERIC, so the
    # type is checked on the HEARTBEAT that MAVSDK received.
    assert out["heartbeat"]["type"] == 11  # MAV_TYPE_SURFACE_BOAT
    assert out["heartbeat"]["autopilot"] == 3  # MAV_AUTOPILOT_ARDUPILOTMEGA
    assert out["vehicle"] not in (out["Vehicle"].FIXED_WING, out["Vehicle"].MULTICOPTER)
    lat, lon = out["position"]
    assert abs(lat - ORIGIN[0]) < 1e-3 and abs(lon - ORIGIN[1]) < 1e-3
    assert 0.0 <= out["heading_deg"] < 360.0
    assert out["downloaded"] == out["uploaded"]
    assert out["armed"] is True
    assert out["reached"] == [1, 2, 3, 4]
    assert out["progress"][0] == out["progress"][1]
