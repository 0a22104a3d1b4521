"""Links that come back: a ``tcp:`` client that finds no server retries with backoff until one is
up (in a running ``oceano gcs`` too), a serial device that vanishes is reopened when its path
returns (real ptys), a UDP peer that goes away is counted, not fatal; and the ``xbee:`` link
over a real pty hands the core MAVLink from API frames."""

from __future__ import annotations

import asyncio
import logging
import os
import socket
from pathlib import Path

import pytest

import dialect as mav
from dialect.stream import Encoder, Frame, FrameParser
from gcs.link import SerialLink, TcpLink, UdpLink, XBeeLink, open_link
from gcs.link.pty import open_pty
from gcs.link.transports import Backoff
from simulator.radio.xbee import (
    BROADCAST,
    ApiDecoder,
    ReceivePacket,
    TransmitRequest,
    TransmitStatus,
    encode,
)
from tests.procs import ProcessGroup, free_tcp_port, read_states, wait_until, wait_until_async


def _heartbeat(enc: Encoder) -> bytes:
    return enc.encode(mav.mavlink_map[0](10, 3, 0, 0, 0, 3))


def _sysids(chunks: list[bytes]) -> list[int]:
    parser = FrameParser()
    return [e.sysid for c in chunks for e in parser.feed(c) if isinstance(e, Frame)]


def test_backoff_doubles_from_half_a_second_to_ten_and_resets():
    b = Backoff(TcpLink.RECONNECT_S, TcpLink.RECONNECT_MAX_S)
    assert [b.next() for _ in range(7)] == [0.5, 1.0, 2.0, 4.0, 8.0, 10.0, 10.0]
    b.reset()
    assert b.next() == 0.5


def test_tcp_client_started_before_its_server_retries_then_connects(monkeypatch, caplog):
    monkeypatch.setattr(TcpLink, "RECONNECT_S", 0.05)
    monkeypatch.setattr(TcpLink, "RECONNECT_MAX_S", 0.2)
    port = free_tcp_port()

    async def scenario():
        got: list[bytes] = []
        link = await open_link(f"tcp:127.0.0.1:{port}", lambda data, addr: got.append(data))
        assert isinstance(link, TcpLink)
        try:
            await wait_until_async(lambda: link.attempts >= 3, "three failed attempts")
            h = link.health()
            assert not h["connected"] and h["last_error"] and not link.send(b"x")
            accepted: list[asyncio.StreamWriter] = []

            async def on_client(reader, writer):
                accepted.append(writer)

            server = await asyncio.start_server(on_client, "127.0.0.1", port)
            try:
                await wait_until_async(lambda: accepted, "the link connected")
                accepted[0].write(_heartbeat(Encoder(4, 1)))
                await wait_until_async(lambda: got, "a frame through the link")
                assert _sysids(got) == [4] and link.connected and link.connections == 1
                accepted[0].close()  # a drop: the link comes back on its own
                await wait_until_async(lambda: len(accepted) == 2, "connected again")
                assert link.reconnects == 1 and link.health()["reconnects"] == 1
            finally:
                server.close()
                await server.wait_closed()
        finally:
            link.close()

    with caplog.at_level(logging.WARNING, logger="oceano.link"):
        asyncio.run(scenario())
    retries = [r.getMessage() for r in caplog.records if "retrying in" in r.getMessage()]
    assert len(retries) >= 3 and f"tcp:127.0.0.1:{port}" in retries[0]
    assert any("connected again" in r.getMessage() for r in caplog.records)


def _write_master(pair, data: bytes) -> None:
    assert os.write(pair.master, data) == len(data)


def test_a_pty_closed_and_reopened_is_reopened_by_the_serial_link(tmp_path: Path, monkeypatch):
    monkeypatch.setattr(SerialLink, "REOPEN_S", 0.05)
    monkeypatch.setattr(SerialLink, "REOPEN_MAX_S", 0.1)
    path = str(tmp_path / "radio")  # a stable name, as /dev/serial/by-id/... for a USB radio

    async def scenario():
        got: list[bytes] = []
        first = open_pty(path)
        link = await open_link(f"serial:{path}:57600", lambda data, addr: got.append(data))
        assert isinstance(link, SerialLink)
        second = None
        try:
            enc = Encoder(3, 1)
            _write_master(first, _heartbeat(enc))
            await wait_until_async(lambda: _sysids(got) == [3], "a frame from the first pty")
            first.close()  # unplugged: the device and its name go
            await wait_until_async(lambda: not link.connected, "the link saw the device go")
            assert link.errors >= 1 and link.last_error and not link.send(b"lost")
            # the path is polled, in vain, while nothing is there
            await wait_until_async(lambda: link.reopen_failures >= 3, "three polls in vain")
            assert not link.connected and link.reconnects == 0
            assert link.health()["reopen_failures"] >= 3
            second = open_pty(path)  # plugged in again (most likely another /dev/pts/N)
            await wait_until_async(lambda: link.connected, "the link reopened the device")
            _write_master(second, _heartbeat(enc))
            await wait_until_async(lambda: _sysids(got) == [3, 3], "a frame from the second")
            assert link.send(b"\xfe\x00up")
            await wait_until_async(lambda: second.read() == b"\xfe\x00up", "the uplink flows")
            assert link.reconnects == 1 and link.health()["connected"]
        finally:
            link.close()
            first.close()
            if second is not None:
                second.close()

    asyncio.run(scenario())


def test_a_udp_peer_that_goes_away_is_counted_not_fatal():
    async def scenario():
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            probe.bind(("127.0.0.1", 0))
            port = probe.getsockname()[1]
        # nobody listens on ``port`` now: the kernel answers port unreachable
        link = await open_link(f"udpout:127.0.0.1:{port}", lambda d, a: None)
        assert isinstance(link, UdpLink)
        try:
            link.send(b"hello")  # the kernel's port-unreachable answer comes back through the loop
            await wait_until_async(lambda: link.unreachable >= 1, "the unreachable peer counted")
            assert link.health()["unreachable"] == link.unreachable
            assert link.last_error and link.connected
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as peer:
                peer.bind(("127.0.0.1", port))  # the peer is back
                peer.settimeout(2.0)
                assert link.send(b"again")
                assert peer.recv(64) == b"again"
        finally:
            link.close()

    asyncio.run(scenario())


def test_xbee_link_over_a_pty_speaks_api_frames_and_hands_mavlink_up():
    async def scenario():
        pair = open_pty()
        got: list[tuple[bytes, object]] = []
        link = await open_link(f"xbee:{pair.device}:9600", lambda d, a: got.append((d, a)))
        assert isinstance(link, XBeeLink)
        try:
            enc = Encoder(2, 1)
            hb = _heartbeat(enc)
            src = 0x0013A20040B00001
            # a boat's frame split over two receive packets, and another's in between
            other = _heartbeat(Encoder(9, 1))
            wire = (
                encode(ReceivePacket(src, hb[:7]))
                + encode(ReceivePacket(src + 1, other))
                + encode(ReceivePacket(src, hb[7:]))
                + encode(TransmitStatus(1, 2, 0))
            )
            _write_master(pair, wire)
            await wait_until_async(lambda: len(got) == 2, "two whole frames")
            assert [a for _, a in got] == [f"{src + 1:016X}", f"{src:016X}"]
            assert _sysids([d for d, _ in got]) == [9, 2]
            assert link.delivered == 1 and link.retries == 2 and link.rx_packets == 3
            big = b"".join(_heartbeat(enc) for _ in range(20))  # 420 bytes: two requests
            assert link.send(big, f"{src:016X}") and link.send(hb)
            dec, frames = ApiDecoder(), []

            def read() -> bool:
                frames.extend(dec.feed(pair.read()))
                return len(frames) >= 3

            await wait_until_async(read, "three transmit requests")
            reqs = [f for f in frames if isinstance(f, TransmitRequest)]
            assert [r.dest64 for r in reqs] == [src, src, BROADCAST]
            assert all(len(r.data) <= 256 for r in reqs)
            assert b"".join(r.data for r in reqs[:2]) == big
            assert len(reqs[0].data) % len(hb) == 0  # cut between frames
            assert [r.frame_id for r in reqs] == [1, 2, 3]
        finally:
            link.close()
            pair.close()

    asyncio.run(scenario())


@pytest.mark.e2e
def test_oceano_gcs_on_tcp_before_its_server_keeps_retrying_then_hears_a_boat(tmp_path: Path):
    port = free_tcp_port()
    states, log = tmp_path / "states.jsonl", tmp_path / "gcs.log"
    with ProcessGroup() as group:
        gcs = group.start(
            "gcs",
            "--link",
            f"tcp:127.0.0.1:{port}",
            "--no-zenoh",
            "--states-out",
            str(states),
            log=log,
        )
        wait_until(lambda: log.read_text().count("retrying in") >= 2, "the GCS retrying", [gcs])
        assert gcs.poll() is None and "Connect call failed" in log.read_text()
        assert f"tcp:127.0.0.1:{port}" in log.read_text()
        sim = group.start(
            "sim", "--boats", "1", "--gcs", f"tcpin:127.0.0.1:{port}", log=tmp_path / "sim.log"
        )
        wait_until(lambda: read_states(states), "a state of the boat", [gcs, sim], timeout_s=60)
        assert "connected again" not in log.read_text()  # its first connection
