"""MAVSDK's answer timeout, set through its C library, with a real MAVSDK on loopback."""

from __future__ import annotations

import asyncio
import math
import socket
import time

import pytest

from dialect._generated import oceano as mav
from dialect.stream import Encoder
from tests.procs import free_udp_port
from gcs.standard import MAVSDK_DEFAULT_TIMEOUT_S, StandardError, set_transfer_timeout, transfer_timeout_s


def test_the_timeout_is_the_protocols_in_link_time_and_never_below_mavsdks() -> None:
    assert transfer_timeout_s(1.0) == 1.5  # a real 9.6 kbps radio
    assert transfer_timeout_s(2.0) == 0.75
    assert transfer_timeout_s(10.0) == MAVSDK_DEFAULT_TIMEOUT_S  # the demo at 10x: as before
    with pytest.raises(StandardError, match="time_scale"):
        transfer_timeout_s(0.0)


async def _upload_to_a_boat_that_never_answers(timeout_s: float | None) -> float:
    """Wall seconds until MAVSDK gives up an upload to a vessel that only sends heartbeats."""
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.mission_raw import MissionItem, MissionRawAsync
    from mavsdk.exceptions import MavsdkError

    port = free_udp_port()
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    enc = Encoder(7, 1)

    async def heartbeats() -> None:  # the boat's side: alive, and deaf to the mission protocol
        while True:
            sock.sendto(enc.encode(mav.MAVLink_heartbeat_message(
                mav.MAV_TYPE_SURFACE_BOAT, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, mav.MAV_STATE_ACTIVE, 3)),
                ("127.0.0.1", port))
            await asyncio.sleep(0.1)

    beat = asyncio.ensure_future(heartbeats())
    try:
        await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        if timeout_s is not None:
            assert set_transfer_timeout(sdk, timeout_s)
        system = await sdk.first_autopilot(timeout_s=10.0)
        assert system is not None
        item = MissionItem(0, 6, 16, 1, 1, 0.0, 2.0, 0.0, math.nan, 570525000, 99270000, 0.0, 0)
        start = time.monotonic()
        with pytest.raises(MavsdkError, match="TIMEOUT"):
            await MissionRawAsync(system).upload_mission([item])
        return time.monotonic() - start
    finally:
        beat.cancel()
        sock.close()
        sdk.destroy()


@pytest.mark.timeout(60)
def test_mavsdk_waits_for_each_answer_as_long_as_it_is_told() -> None:
    short = asyncio.run(_upload_to_a_boat_that_never_answers(0.1))
    default = asyncio.run(_upload_to_a_boat_that_never_answers(None))
    longer = asyncio.run(_upload_to_a_boat_that_never_answers(2 * MAVSDK_DEFAULT_TIMEOUT_S))
    # MAVSDK resends MISSION_COUNT a few times, one timeout apart, then gives up.
    assert short < 0.5 * default, (short, default)
    assert longer > 1.5 * default, (longer, default)
