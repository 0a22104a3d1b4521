"""TCP links on real sockets on 127.0.0.1: ``tcpin`` (server) and ``tcp`` (client) URLs.

MAVProxy and ArduPilot SITL speak MAVLink over TCP (``tcp:127.0.0.1:5760``); a TCP link is a
byte stream, so its frames may arrive in pieces and the core parses it in stream mode.
"""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest

import dialect as mav
from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder, Frame, FrameParser
from gcs.config import GcsConfig, LinkConfig
from gcs.link import LinkUrlError, TcpLink, is_datagram, open_link, parse_url
from gcs.link.transports import frame_boundary
from gcs.service.shell import GcsService


def _heartbeat(enc: Encoder) -> bytes:
    return enc.encode(
        mav.MAVLink_heartbeat_message(
            mav.MAV_TYPE_SURFACE_BOAT, mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE, 3
        )
    )


def _frames(chunks: list[bytes]) -> list[Frame]:
    parser = FrameParser(datagram=False)
    return [e for c in chunks for e in parser.feed(c) if isinstance(e, Frame)]


async def _until(cond, timeout_s: float = 5.0) -> None:
    for _ in range(int(timeout_s / 0.01)):
        if cond():
            return
        await asyncio.sleep(0.01)
    raise AssertionError("timed out")


def test_urls():
    assert parse_url("tcp:127.0.0.1:5760") == parse_url("tcp://127.0.0.1:5760")
    u = parse_url("tcpin:0.0.0.0:5760")
    assert (u.scheme, u.host, u.port, str(u)) == ("tcpin", "0.0.0.0", 5760, "tcpin:0.0.0.0:5760")
    assert parse_url("tcpin::0").host == "0.0.0.0"
    assert parse_url("tcp::5760").host == "127.0.0.1"
    with pytest.raises(LinkUrlError, match=r"outside \[1, 65535\]"):
        parse_url("tcp:127.0.0.1:0")  # a client needs a port to connect to
    for typo in ("tpc:127.0.0.1:5760", "tcp-in:0.0.0.0:5760", "127.0.0.1"):
        with pytest.raises(LinkUrlError) as err:
            parse_url(typo)
        for form in (
            "udpin:HOST:PORT",
            "udpout:HOST:PORT",
            "tcp:HOST:PORT",
            "tcpin:HOST:PORT",
            "serial:DEVICE:BAUD",
        ):
            assert form in str(err.value)
    with pytest.raises(LinkUrlError, match="expected tcp:HOST:PORT"):
        parse_url("tcp:5760")


def test_frame_boundary_cuts_after_the_last_whole_frame():
    enc = Encoder(3, 1)
    a, b = _heartbeat(enc), _heartbeat(enc)
    assert frame_boundary(a + b) == len(a) + len(b)
    for k in range(1, len(b)):
        assert frame_boundary(a + b[:k]) == len(a)
    assert frame_boundary(b"noise" + a) == 5 + len(a)
    assert frame_boundary(b"noise") == 5
    signed = Encoder(3, 1, signing_key=bytes(32)).encode(
        mav.MAVLink_heartbeat_message(0, 0, 0, 0, 0, 3)
    )
    assert frame_boundary(signed[:-1]) == 0 and frame_boundary(signed) == len(signed)


def test_tcpin_receives_from_two_clients_and_answers_each():
    async def scenario():
        got: list[tuple[bytes, object]] = []
        link = await open_link("tcpin:127.0.0.1:0", lambda data, addr: got.append((data, addr)))
        try:
            assert isinstance(link, TcpLink) and not is_datagram(link)
            host, port = link.local_address
            clients = [await asyncio.open_connection(host, port) for _ in range(2)]
            encs = [Encoder(1, 1), Encoder(2, 1)]
            # Each client writes its frames a few bytes at a time, the two interleaved: the link
            # must hand on whole frames per client, never a mixture.
            streams = [b"".join(_heartbeat(e) for _ in range(5)) for e in encs]
            for i in range(0, max(map(len, streams)), 7):
                for (_, w), data in zip(clients, streams):
                    w.write(data[i : i + 7])
                    await w.drain()
                await asyncio.sleep(0.002)
            await _until(lambda: sum(len(d) for d, _ in got) == sum(map(len, streams)))
            frames = _frames([d for d, _ in got])
            assert sorted(f.sysid for f in frames) == [1] * 5 + [2] * 5
            names = [w.get_extra_info("sockname")[:2] for _, w in clients]
            assert {a for _, a in got} == set(names) == set(link.peers)
            for data, addr in got:  # each read from one client, all its frames
                assert {f.sysid for f in _frames([data])} == {names.index(addr) + 1}

            # Answer one client, then every client.
            reply = _heartbeat(Encoder(255, 190))
            assert link.send(reply, names[1])
            assert await asyncio.wait_for(clients[1][0].readexactly(len(reply)), 2) == reply
            assert link.send(reply + reply)
            for r, _ in clients:
                assert await asyncio.wait_for(r.readexactly(2 * len(reply)), 2) == reply + reply
            with pytest.raises(asyncio.TimeoutError):  # client 0 got nothing more
                await asyncio.wait_for(clients[0][0].read(1), 0.1)

            # A client that leaves is forgotten; sending to it is refused.
            clients[0][1].close()
            await _until(lambda: names[0] not in link.peers)
            assert not link.send(reply, names[0])
            assert link.tx_bytes == 5 * len(reply)
            clients[1][1].close()
        finally:
            link.close()

    asyncio.run(scenario())


def test_tcp_client_connects_to_a_server_and_reconnects():
    async def scenario():
        accepted: list[tuple[asyncio.StreamReader, asyncio.StreamWriter]] = []

        async def on_client(reader, writer):
            accepted.append((reader, writer))

        server = await asyncio.start_server(on_client, "127.0.0.1", 0)
        port = server.sockets[0].getsockname()[1]
        got: list[bytes] = []
        link = await open_link(f"tcp:127.0.0.1:{port}", lambda data, addr: got.append(data))
        link.RECONNECT_S = 0.05
        try:
            assert isinstance(link, TcpLink) and not is_datagram(link)
            await _until(lambda: accepted)
            reader, writer = accepted[0]
            assert link.peers == [("127.0.0.1", port)]
            frame = _heartbeat(Encoder(7, 1))
            writer.write(frame[:4])
            await writer.drain()
            await asyncio.sleep(0.05)
            assert got == []  # half a frame is held back
            writer.write(frame[4:] + frame)
            await _until(lambda: sum(map(len, got)) == 2 * len(frame))
            assert [f.sysid for f in _frames(got)] == [7, 7]
            assert link.send(b"up")
            assert await asyncio.wait_for(reader.readexactly(2), 2) == b"up"

            writer.close()  # the server drops us: the link connects again
            await _until(lambda: len(accepted) == 2)
            assert link.send(b"again")
            assert await asyncio.wait_for(accepted[1][0].readexactly(5), 2) == b"again"
            assert link.connections == 2
        finally:
            link.close()
            server.close()
            await server.wait_closed()

    asyncio.run(scenario())


def test_tcp_client_without_a_server_waits_and_a_server_that_cannot_bind_is_an_error():
    from gcs.link import TransportError

    async def scenario():
        server = await asyncio.start_server(lambda r, w: None, "127.0.0.1", 0)
        port = server.sockets[0].getsockname()[1]
        # A port taken: a tcpin link there cannot listen, and says where.
        with pytest.raises(TransportError, match=f"tcpin:127.0.0.1:{port}"):
            await open_link(f"tcpin:127.0.0.1:{port}", lambda d, a: None)
        server.close()
        await server.wait_closed()
        # No server: a client link opens anyway and retries (tests/gcs/test_link_reconnect.py).
        link = await open_link(f"tcp:127.0.0.1:{port}", lambda d, a: None)
        try:
            assert isinstance(link, TcpLink) and not link.connected and link.attempts == 1
        finally:
            link.close()

    asyncio.run(scenario())


def test_gcs_service_on_a_tcpin_link(tmp_path: Path):
    """``oceano gcs --link tcpin:...``: a boat on TCP is fused, and hears the GCS's beacon."""
    states = tmp_path / "states.jsonl"

    async def scenario():
        cfg = GcsConfig(fleet="t", links=(LinkConfig("tcpin:127.0.0.1:0"),), states_out=str(states))
        stop = asyncio.Event()
        service = GcsService(cfg, bus=None)
        task = asyncio.create_task(service.run(stop))
        try:
            await asyncio.wait_for(service.ready.wait(), 5)
            host, port = service.radio.links["link0"].local_address
            reader, writer = await asyncio.open_connection(host, port)
            enc = Encoder(4, 1)
            samples = realistic_samples(40)
            for k in range(0, 40, 5):
                data = enc.encode(dm.SampleBatch(tuple(samples[k : k + 5])))
                writer.write(data[:9])  # in two pieces
                await writer.drain()
                await asyncio.sleep(0.01)
                writer.write(data[9:])
                await writer.drain()
                await asyncio.sleep(0.1)
            heard = await asyncio.wait_for(reader.read(4096), 3)
            assert any(
                f.msgid == mav.MAVLINK_MSG_ID_HEARTBEAT and f.sysid == 255 for f in _frames([heard])
            )
            writer.close()
        finally:
            stop.set()
            await asyncio.wait_for(task, 10)

    asyncio.run(scenario())
    rows = [json.loads(line) for line in states.read_text().splitlines()]
    assert sum(1 for r in rows if r.get("sysid") == 4) >= 30
