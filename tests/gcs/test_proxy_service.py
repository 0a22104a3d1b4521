"""The vehicle proxy in the real service: one endpoint per network, on udpin and on tcpin.

System 7 reports on network 0 and, another boat, on network 1 (vessels 7 and 1007). Each proxy
endpoint shows its own network's boat as system 7, at that boat's own position; a TCP client is
answered as a UDP one is. Config: ``[[mavlink_out]]`` tables, one per endpoint.
"""

from __future__ import annotations

import asyncio
import socket
import time
from dataclasses import replace
from pathlib import Path

import dialect as mav
from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder, Frame, FrameParser
from gcs.config import GcsConfig, LinkConfig, MavlinkOutConfig, load_config
from gcs.service.shell import GcsService


def _hb(enc: Encoder) -> bytes:
    return enc.encode(
        mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    )


def test_several_endpoints_are_read_from_the_config(tmp_path: Path) -> None:
    (tmp_path / "gcs.toml").write_text(
        '[[mavlink_out]]\nurl = "udpin:0.0.0.0:14551"\n'
        '[[mavlink_out]]\nurl = "tcpin:0.0.0.0:5761"\nnetwork = 1\n'
        "read_only_unsigned = true\n"
    )
    cfg = load_config(tmp_path / "gcs.toml")
    assert [(o.url, o.network, o.read_only_unsigned) for o in cfg.mavlink_outs] == [
        ("udpin:0.0.0.0:14551", 0, False),
        ("tcpin:0.0.0.0:5761", 1, True),
    ]
    assert GcsConfig(mavlink_out="udpout:127.0.0.1:1").mavlink_outs == (
        MavlinkOutConfig("udpout:127.0.0.1:1"),
    )


async def _run() -> dict:
    cfg = GcsConfig(
        fleet="p",
        links=(
            LinkConfig("udpin:127.0.0.1:0", network=0),
            LinkConfig("udpin:127.0.0.1:0", network=1),
        ),
        mavlink_out=(
            MavlinkOutConfig("udpin:127.0.0.1:0", network=0),
            MavlinkOutConfig("udpin:127.0.0.1:0", network=1),
            MavlinkOutConfig("tcpin:127.0.0.1:0", network=0),
        ),
    )
    stop = asyncio.Event()
    service = GcsService(cfg)
    task = asyncio.create_task(service.run(stop))
    await service.ready.wait()
    samples = realistic_samples(20)
    for n, shift_m in ((0, 0.0), (1, 500.0)):  # the network-1 boat is 500 m further east
        boat = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        moved = [replace(s, x_m=s.x_m + shift_m) for s in samples[:5]]
        boat.sendto(Encoder(7, 1).encode(dm.SampleBatch(tuple(moved))), service.local_address(n))
        boat.close()
    udp = {}
    for i in (0, 1):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        s.setblocking(False)
        udp[i] = s
    reader, writer = await asyncio.open_connection(*service.proxy_address(2))
    seen: dict[int, list] = {0: [], 1: [], 2: []}
    parsers = {i: FrameParser(datagram=i < 2) for i in seen}
    enc = Encoder(255, 190)
    end = time.monotonic() + 10.0
    while time.monotonic() < end and not all(
        any(f.msgid == mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT for f in seen[i]) for i in seen
    ):
        for i, s in udp.items():
            s.sendto(_hb(enc), service.proxy_address(i))
        writer.write(_hb(enc))
        await writer.drain()
        await asyncio.sleep(0.2)
        for i, s in udp.items():
            while True:
                try:
                    data = s.recv(4096)
                except BlockingIOError:
                    break
                seen[i] += [e for e in parsers[i].feed(data) if isinstance(e, Frame)]
        try:
            data = await asyncio.wait_for(reader.read(65536), 0.1)
        except TimeoutError:
            data = b""
        seen[2] += [e for e in parsers[2].feed(data) if isinstance(e, Frame)]
    writer.close()
    status = service.service_status()["mavlink_out"]
    stop.set()
    await task
    for s in udp.values():
        s.close()
    return {"seen": seen, "status": status}


def test_one_endpoint_per_network_on_udp_and_tcp() -> None:
    out = asyncio.run(_run())
    seen = out["seen"]
    for i in seen:
        assert {f.sysid for f in seen[i]} == {7}, i
    lon = {
        i: [f.message.lon for f in seen[i] if f.msgid == mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT][-1]
        for i in seen
    }
    assert lon[0] == lon[2] and lon[1] != lon[0]  # endpoint 1 shows network 1's boat, 7 there
    assert [s["clients"] for s in out["status"]] == [1, 1, 1]
