"""ArduPilot Rover's habits through the GCS proxy, with real MAVSDK and real MAVProxy.

Two SITL boats behind the emulated radio (``tests/e2e/proxy_fleet.py``, 5x sped up). MAVSDK sets a
read-only parameter (``CRUISE_SPEED``) and is told READ_ONLY (a PARAM_ERROR), not TIMEOUT after its
retries; then MAVProxy loads a two-waypoint mission to vessel 2, switches to AUTO, arms and asks
for a lower speed (``setspeed``, DO_CHANGE_SPEED: the mission is re-planned at it); at the
mission's end the GCS puts the boat in HOLD, still armed, and it keeps station at the last
waypoint (ArduPilot Rover's MIS_DONE_BEHAVE 0), and MAVProxy never says "fence enabled".
"""

from __future__ import annotations

import asyncio
from pathlib import Path

import numpy as np
import pytest

from planner import to_geodetic
from tests.e2e.mavproxy_session import MavproxySession
from tests.e2e.proxy_fleet import proxy_fleet
from tests.e2e.test_mavproxy_proxy import ORIGIN, _states, _wait_for
from tests.e2e.test_mavsdk_proxy import _system

pytestmark = pytest.mark.e2e

WAYPOINTS_M = np.array([[25.0, -10.0], [45.0, -10.0]])  # vessel 2 starts at (0, -10) heading east
SLOW_MPS = 1.2  # DO_CHANGE_SPEED's speed: under the 2 m/s cruise limit


def _mission_file(path: Path) -> None:
    """QGC WPL 110: home, then the waypoints (frame 3: relative altitude)."""
    lat, lon = to_geodetic(WAYPOINTS_M[:, 0], WAYPOINTS_M[:, 1], ORIGIN)
    pts = [(ORIGIN.lat_deg, ORIGIN.lon_deg)] + list(zip(lat.tolist(), lon.tolist()))
    lines = ["QGC WPL 110"] + [
        f"{k}\t{int(k == 0)}\t{0 if k == 0 else 3}\t16\t0\t0\t0\t0\t{a:.7f}\t{b:.7f}\t0\t1"
        for k, (a, b) in enumerate(pts)
    ]
    path.write_text("\n".join(lines) + "\n")


async def _set_read_only(url: str) -> dict:
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.param import ParamAsync, ParamError

    out: dict = {}
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as sdk:
        await sdk.add_any_connection(url)
        keep: list = []
        param = ParamAsync(await _system(sdk, 2, keep, timeout_s=60.0))  # a loaded machine
        out["frame_class"] = await param.get_param_int("FRAME_CLASS")
        try:
            await param.set_param_float("CRUISE_SPEED", 3.0)
            out["set"] = "SUCCESS"
        except ParamError as exc:
            out["set"] = exc.result.name
        out["cruise_mps"] = await param.get_param_float("CRUISE_SPEED")
    return out


@pytest.mark.timeout(150)
def test_a_read_only_set_is_refused_and_a_mission_ends_in_hold(tmp_path) -> None:
    _mission_file(tmp_path / "mission.txt")
    with proxy_fleet(tmp_path) as fleet:
        sdk = asyncio.run(_set_read_only(f"udpout://127.0.0.1:{fleet.proxy_port}"))
        mp = MavproxySession(fleet.url, tmp_path, target_system=2)
        try:
            mp.expect(r"Received 15 parameters")
            mp.send(f"wp load {tmp_path / 'mission.txt'}")
            mp.expect(r"Got MISSION_ACK: TYPE_MISSION: ACCEPTED")
            mp.send("mode AUTO")
            mp.expect(r"DO_SET_MODE: ACCEPTED")
            mp.send("arm throttle")
            mp.expect(r"COMPONENT_ARM_DISARM: ACCEPTED")
            mp.send(f"setspeed {SLOW_MPS}")
            mp.expect(r"DO_CHANGE_SPEED: ACCEPTED")
            mp.expect(r"Mode HOLD", 90)  # nobody asked for it: the mission's end
            ended = _wait_for(
                tmp_path, lambda p: p["mode"] == "HOLD" and p.get("mission", {}).get("finished")
            )
            settled = _wait_for(
                tmp_path, lambda p: p["t_s"] >= ended["t_s"] + 10.0
            )  # 10 s of the boat's clock
        finally:
            mp.close()
    assert sdk == {"frame_class": 2, "set": "READ_ONLY", "cruise_mps": 2.0}
    assert ended["armed"] and ended["mission"]["path_id"] == 2  # the mission re-planned at SLOW_MPS
    # Judged once the boat follows the re-planned path (its progress on it reported) and has had
    # 5 s (its clock) to slow from the cruise speed it had on the first path.
    on_2 = [
        p
        for p in _states(tmp_path)
        if p["schema"] == "oceano.state/1"
        and p["sysid"] == 2
        and p.get("mission", {}).get("path_id") == 2
        and p["mission"]["current_index"] > 0
        and not p["mission"]["finished"]
    ]
    sailed = [p["speed_mps"] for p in on_2 if p["t_s"] >= on_2[0]["t_s"] + 5.0]
    assert (
        len(sailed) > 10 and max(sailed) < SLOW_MPS + 0.2 and np.median(sailed) > SLOW_MPS - 0.3
    ), sailed
    assert settled["mode"] == "HOLD" and settled["armed"] and settled["speed_mps"] < 0.3
    assert (
        np.hypot(settled["x_m"] - WAYPOINTS_M[-1, 0], settled["y_m"] - WAYPOINTS_M[-1, 1]) < 3.0
    ), settled
    assert "fence enabled" not in mp.text() and "fence breach" not in mp.text()
