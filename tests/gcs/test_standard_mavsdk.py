"""MAVSDK's answer timeout, set through its C library, with a real MAVSDK on loopback."""

from __future__ import annotations

import asyncio
import itertools
import math
import socket
import time

import pytest

import dialect as mav
from dialect.stream import Encoder, Frame, FrameParser
from gcs.standard import StandardError
from gcs.standard.mavsdk import MAVSDK_DEFAULT_TIMEOUT_S, set_transfer_timeout, transfer_timeout_s
from tests.procs import free_udp_port


def test_the_timeout_is_the_protocols_in_link_time_and_never_below_mavsdks() -> None:
    assert transfer_timeout_s(1.0) == 1.5  # a real 9.6 kbps radio
    assert transfer_timeout_s(2.0) == 0.75
    assert transfer_timeout_s(10.0) == MAVSDK_DEFAULT_TIMEOUT_S  # the demo at 10x: as before
    with pytest.raises(StandardError, match="time_scale"):
        transfer_timeout_s(0.0)


async def _upload_to_a_boat_that_never_answers(timeout_s: float | None) -> list[float]:
    """The wall seconds between MAVSDK's MISSION_COUNTs (its first and each resend, one answer
    timeout apart) as a vessel that only sends heartbeats receives them, until MAVSDK gives up."""
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.mission_raw import MissionItem, MissionRawAsync
    from mavsdk.exceptions import MavsdkError

    port = free_udp_port()
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.setblocking(False)
    enc = Encoder(7, 1)
    parser, counts = FrameParser(datagram=True), []

    def received() -> None:  # stamped as the loop sees the datagram, not when a poll came round
        now = time.monotonic()
        for e in parser.feed(sock.recv(4096)):
            if isinstance(e, Frame) and e.msgid == mav.MAVLINK_MSG_ID_MISSION_COUNT:
                counts.append(now)

    asyncio.get_running_loop().add_reader(sock.fileno(), received)

    async def heartbeats() -> None:  # the boat's side: alive, and deaf to the mission protocol
        while True:
            sock.sendto(
                enc.encode(
                    mav.MAVLink_heartbeat_message(
                        mav.MAV_TYPE_SURFACE_BOAT,
                        mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
                        0,
                        0,
                        mav.MAV_STATE_ACTIVE,
                        3,
                    )
                ),
                ("127.0.0.1", port),
            )
            await asyncio.sleep(0.1)

    beat = asyncio.ensure_future(heartbeats())
    try:
        await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        if timeout_s is not None:
            assert set_transfer_timeout(sdk, timeout_s)
        system = await sdk.first_autopilot(timeout_s=10.0)
        assert system is not None
        item = MissionItem(0, 6, 16, 1, 1, 0.0, 2.0, 0.0, math.nan, 570525000, 99270000, 0.0, 0)
        with pytest.raises(MavsdkError, match="TIMEOUT"):
            await MissionRawAsync(system).upload_mission([item])
        return [b - a for a, b in itertools.pairwise(counts)]
    finally:
        asyncio.get_running_loop().remove_reader(sock.fileno())
        beat.cancel()
        sock.close()
        sdk.destroy()


@pytest.mark.timeout(60)
def test_mavsdk_waits_for_each_answer_as_long_as_it_is_told() -> None:
    short = asyncio.run(_upload_to_a_boat_that_never_answers(0.1))
    default = asyncio.run(_upload_to_a_boat_that_never_answers(None))
    longer = asyncio.run(_upload_to_a_boat_that_never_answers(2 * MAVSDK_DEFAULT_TIMEOUT_S))
    # MAVSDK resends MISSION_COUNT a few times, one timeout apart, then gives up. A timer never
    # fires early, so each gap is at least the timeout it was told (less the stamps' jitter) however
    # loaded the machine; a load only stretches gaps, so the short timeout is judged by its
    # quickest resend, which must come well before the default one's could.
    assert len(short) >= 2 and len(default) >= 2 and len(longer) >= 2, (short, default, longer)
    assert min(default) >= 0.9 * MAVSDK_DEFAULT_TIMEOUT_S, default
    assert min(longer) >= 0.9 * 2 * MAVSDK_DEFAULT_TIMEOUT_S, longer
    assert 0.09 <= min(short) < 0.5 * min(default), (short, default)
