"""MAVSDK (the embedded library of the ``mavsdk`` 4.x package) operates a SITL boat through the GCS
proxy.

Two boats behind the emulated radio, the GCS's proxy on ``udpin``, MAVSDK connects with
``udpout://`` and picks system 2: its battery, GPS info and home position; a raw mission
uploaded, downloaded, started and followed to its end; ``action.hold``; ``goto_location``.
"""

from __future__ import annotations

import asyncio
import json
import time

import numpy as np
import pytest

from planner import GeoOrigin, to_geodetic
from tests.e2e.proxy_fleet import proxy_fleet
from tests.procs import first_value

pytestmark = pytest.mark.e2e

ORIGIN = GeoOrigin(57.0525, 9.9270, 0.0)
LEGS_M = [(30.0, -10.0), (60.0, -30.0)]  # vessel 2 starts at (0, -10), heading east
GOAL_M = (30.0, -40.0)


def _latlon(x_m: float, y_m: float) -> tuple[float, float]:
    lat, lon = to_geodetic(np.array([x_m]), np.array([y_m]), ORIGIN)
    return float(lat[0]), float(lon[0])


async def _system(sdk, sysid: int, keep: list, timeout_s: float = 20.0):
    """System ``sysid``; every System wrapper MAVSDK handed out stays referenced in ``keep``
    (a collected wrapper of another system has crashed the embedded library)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        systems = await sdk.get_systems()
        keep.append(systems)
        for s in systems:
            if await s.get_system_id() == sysid:
                return s
        await asyncio.sleep(0.1)
    raise AssertionError(f"MAVSDK never saw system {sysid}")


def _states(out) -> list[dict]:
    return [
        p
        for p in (
            json.loads(line)
            for line in (out / "states.jsonl").read_text().splitlines()
            if line.endswith("}")
        )
        if p["schema"] == "oceano.state/1" and p["sysid"] == 2
    ]


async def _drive(url: str, out_dir) -> dict:
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.mission_raw import MissionItem, MissionRawAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    out: dict = {}
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as sdk:
        await sdk.add_any_connection(url)
        keep: list = []
        system = await _system(sdk, 2, keep)
        telemetry = TelemetryAsync(system)
        # NO_FIX until the GCS has fused the boat's first samples, then a 3D fix.
        out["gps"] = await first_value(
            telemetry.subscribe_gps_info(), lambda g: g.fix_type.name == "FIX_3D"
        )
        out["home"] = await first_value(telemetry.subscribe_home())
        out["battery"] = await first_value(telemetry.subscribe_battery())

        items = []
        for seq, (x, y) in enumerate(
            [(0.0, 0.0)] + LEGS_M
        ):  # item 0: home (ArduPilot's convention)
            lat, lon = _latlon(x, y)
            items.append(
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
        mission = MissionRawAsync(system)
        await mission.upload_mission(items)
        out["uploaded"] = [(it.seq, it.command, it.x, it.y) for it in items]
        out["downloaded"] = [
            (it.seq, it.command, it.x, it.y) for it in await mission.download_mission()
        ]
        action = ActionAsync(system)
        await action.arm()
        await mission.start_mission()
        out["progress"] = await first_value(
            mission.subscribe_mission_progress(),
            lambda p: p.total > 0 and p.current >= p.total,
            timeout_s=60.0,
        )
        out["finished"] = _states(out_dir)[-1]["mission"]  # MAVSDK heard the last item reached
        await action.hold()  # answered after the boat's COMMAND_ACK; its heartbeat then says HOLD
        end = time.monotonic() + 10.0
        while _states(out_dir)[-1]["mode"] != "HOLD" and time.monotonic() < end:
            await asyncio.sleep(0.1)
        out["held"] = _states(out_dir)[-1]["mode"]
        lat, lon = _latlon(*GOAL_M)
        await action.goto_location(lat, lon, 0.0, float("nan"))
        end = time.monotonic() + 60.0
        while time.monotonic() < end:
            last = _states(out_dir)[-1]
            m = last.get("mission", {})
            if m.get("path_id", 0) >= 2 and m["finished"] and last["speed_mps"] < 0.3:
                break
            await asyncio.sleep(0.2)
        out["goal"] = _states(out_dir)[-1]
    return out


@pytest.mark.timeout(150)
def test_mavsdk_operates_a_boat_through_the_gcs(tmp_path) -> None:
    with proxy_fleet(tmp_path) as fleet:
        out = asyncio.run(_drive(f"udpout://127.0.0.1:{fleet.proxy_port}", tmp_path))
    assert (
        out["gps"].num_satellites == 255
    )  # MAVLink's "unknown": the GCS fuses a position, it counts no satellites
    assert (
        abs(out["home"].latitude_deg - ORIGIN.lat_deg) < 1e-6
        and abs(out["home"].longitude_deg - ORIGIN.lon_deg) < 1e-6
    )
    # The GCS knows no battery: SYS_STATUS says so in MAVLink's words (voltage UINT16_MAX mV,
    # remaining -1), which MAVSDK passes on as 65.535 V and an unknown remaining charge.
    battery = out["battery"]
    assert battery.voltage_v == pytest.approx(65.535) and not battery.remaining_percent >= 0
    assert out["downloaded"] == out["uploaded"]
    assert out["progress"].total == 3 and out["finished"]["path_id"] == 1
    assert out["held"] == "HOLD"
    goal = out["goal"]
    assert np.hypot(goal["x_m"] - GOAL_M[0], goal["y_m"] - GOAL_M[1]) < 2.0, goal
