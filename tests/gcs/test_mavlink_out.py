"""MAVLink out on ``udpin``: only peers that speak MAVLink are answered, a bounded number, not
forever."""

from __future__ import annotations

import asyncio
import socket
import time

import pytest

import dialect as mav
from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder, Frame, FrameParser
from gcs.config import GcsConfig, LinkConfig
from gcs.proxy.mavlink_out import PeerAdmitted, PeerEvicted, PeerForgotten, PeerRefused, PeerTable
from gcs.service.shell import GcsService
from tests.procs import free_udp_port, wait_until_async


def _gcs_heartbeat(enc: Encoder | None = None) -> bytes:
    enc = enc or Encoder(255, 190)
    return enc.encode(
        mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    )


# ------------------------------------------------------------------------------ sans-IO
def test_only_a_valid_frame_admits_a_peer() -> None:
    t = PeerTable()
    assert t.receive(("h", 1), b"\x00", 0.0) == [PeerRefused(("h", 1), "no valid MAVLink frame")]
    assert (
        t.receive(("h", 2), _gcs_heartbeat()[:-1], 0.0)[0].reason == "no valid MAVLink frame"
    )  # CRC cut
    assert t.receive(("h", 3), b"junk" + _gcs_heartbeat(), 0.0) == [PeerAdmitted(("h", 3))]
    assert t.peers == [("h", 3)] and (t.stats.refused, t.stats.admitted) == (2, 1)
    assert t.receive(("h", 3), b"\x00", 0.1) == []  # a known peer's odd datagram changes nothing


def test_a_silent_peer_is_forgotten_and_a_talking_one_is_kept() -> None:
    t = PeerTable(silence_s=5.0)
    hb = _gcs_heartbeat()
    t.receive(("a", 1), hb, 0.0)
    t.receive(("b", 1), hb, 0.0)
    for k in range(1, 9):
        t.receive(("a", 1), hb, float(k))  # a: every second
        gone = t.expire(k + 0.5)
        if k == 5:
            assert gone == [PeerForgotten(("b", 1), 5.5)]
        else:
            assert gone == []
    assert t.peers == [("a", 1)] and t.stats.forgotten == 1
    t.receive(("a", 1), b"\x00", 9.0)  # garbage does not keep a peer alive
    assert t.expire(13.0) == [PeerForgotten(("a", 1), 5.0)]


def test_a_full_table_evicts_the_quietest_unless_all_are_active() -> None:
    t = PeerTable(max_peers=3, silence_s=10.0, active_s=1.5)
    hb = _gcs_heartbeat()
    for port, at in ((1, 1.0), (2, 1.5), (3, 2.0)):
        t.receive(("p", port), hb, at)
    # All heard within 1.5 s at 2.4: the newcomer is refused, nobody is pushed out.
    assert t.receive(("p", 4), hb, 2.4) == [PeerRefused(("p", 4), "3 active peers")]
    # At 3.0 peer 1 has been silent 2 s: it makes room.
    assert t.receive(("p", 4), hb, 3.0) == [PeerEvicted(("p", 1), 2.0), PeerAdmitted(("p", 4))]
    assert sorted(t.peers) == [("p", 2), ("p", 3), ("p", 4)]
    assert (t.stats.admitted, t.stats.refused, t.stats.evicted) == (4, 1, 1)


def test_many_ports_with_valid_frames_never_hold_more_than_max_peers() -> None:
    t = PeerTable(max_peers=16)
    hb = _gcs_heartbeat()
    for port in range(300):
        t.receive((f"x{port % 30}", port), hb, port * 0.01)  # 30 hosts, 10 ports each
    assert len(t) == 16
    assert t.stats.admitted + t.stats.refused == 300


def test_one_host_holds_at_most_max_per_host_ports_so_others_get_in() -> None:
    t = PeerTable(max_peers=16, max_per_host=4, active_s=1.5)
    hb = _gcs_heartbeat()
    for port in range(300):  # one host, every port chattering within 0.3 s
        t.receive(("x", port), hb, port * 0.001)
    assert len(t) == 4 and (t.stats.admitted, t.stats.refused_host) == (4, 296)
    assert t.receive(("y", 1), hb, 0.4) == [PeerAdmitted(("y", 1))]  # another host: room for it
    # A quiet port of the host makes room for the host's own newcomer, never another host's peer.
    assert t.receive(("x", 999), hb, 2.0) == [PeerEvicted(("x", 0), 2.0), PeerAdmitted(("x", 999))]
    assert ("y", 1) in t.peers


def test_a_signing_table_admits_clients_by_an_authenticated_frame_and_caps_the_unsigned() -> None:
    t = PeerTable(max_peers=16, signed=True, max_unsigned=8, max_per_host=4, active_s=1.5)
    for host in range(20):  # 20 hosts' unsigned sockets, all active
        for port in range(4):
            t.offer((f"u{host}", port), False, 0.0)
    assert (
        len(t) == 8 and t.stats.refused_unsigned == 72 and not any(t.is_signed(p) for p in t.peers)
    )
    for k in range(16):  # sixteen operators, signed: every one gets in, the unsigned make room
        assert t.offer(("op", k), True, 0.1)[-1] == PeerAdmitted(("op", k))
    assert len(t) == 16 and all(t.is_signed(p) for p in t.peers) and t.stats.evicted == 8
    assert t.offer(("u0", 9), False, 0.2) == [
        PeerRefused(("u0", 9), "16 active peers")
    ]  # none pushed out
    assert t.offer(("op", 99), True, 0.2) == [PeerRefused(("op", 99), "16 active signed peers")]
    assert t.offer(("op", 99), True, 2.0)[-1] == PeerAdmitted(("op", 99))  # once one is quiet
    assert t.offer(("z", 1), None, 2.0) == [PeerRefused(("z", 1), "no valid MAVLink frame")]


def test_an_unsigned_newcomer_never_pushes_out_a_signed_peer_even_a_quiet_one() -> None:
    t = PeerTable(max_peers=4, signed=True, max_unsigned=2, active_s=1.5)
    for k in range(4):
        t.offer(("op", k), True, 0.0)  # four signed clients, then all quiet
    assert t.offer(("u", 1), False, 3.0) == [PeerRefused(("u", 1), "4 active peers")]
    assert len(t) == 4 and all(t.is_signed(p) for p in t.peers)
    t.expire(5.0)  # all forgotten at last: room for readers, up to their share
    assert [t.offer(("u", k), False, 5.1)[-1] for k in range(3)] == [
        PeerAdmitted(("u", 0)),
        PeerAdmitted(("u", 1)),
        PeerRefused(("u", 2), "2 active unsigned peers"),
    ]


def test_a_signing_table_without_readers_refuses_every_unsigned_peer() -> None:
    t = PeerTable(signed=True, max_unsigned=0)
    assert t.offer(("h", 1), False, 0.0) == [PeerRefused(("h", 1), "not signed")]
    assert t.offer(("h", 1), True, 0.1) == [PeerAdmitted(("h", 1))]
    assert (
        t.offer(("h", 1), False, 3.0) == [] and t.expire(4.0) == []
    )  # a known client's unsigned beat keeps it
    assert (t.stats.refused, t.stats.refused_unsigned) == (1, 1)


def test_max_peers_must_be_positive() -> None:
    with pytest.raises(ValueError, match="max_peers"):
        PeerTable(max_peers=0)


# ------------------------------------------------------------------------- real sockets
def test_udpin_answers_a_ground_station_only_and_stops_after_silence() -> None:
    offset = [0.0]  # the service's clock runs on, plus what the test skips

    def clock() -> float:
        return time.monotonic() + offset[0]

    out_port = free_udp_port()
    cfg = GcsConfig(
        fleet="t",
        links=(LinkConfig("udpin:127.0.0.1:0"),),
        mavlink_out=f"udpin:127.0.0.1:{out_port}",
    )

    def drain(s: socket.socket) -> list[bytes]:
        got = []
        while True:
            try:
                got.append(s.recv(2048))
            except BlockingIOError:
                return got

    async def main():
        stop = asyncio.Event()
        service = GcsService(cfg, clock=clock)
        task = asyncio.create_task(service.run(stop))
        await service.ready.wait()
        boat = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        enc = Encoder(7, 1)
        samples = realistic_samples(10)
        boat.sendto(enc.encode(dm.SampleBatch(tuple(samples[:5]))), service.local_address())
        scanners = []
        for _ in range(300):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", 0))
            s.setblocking(False)
            s.sendto(b"\x00", ("127.0.0.1", out_port))
            scanners.append(s)

        def client() -> tuple[socket.socket, FrameParser, list[Frame]]:
            c = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            c.bind(("127.0.0.1", 0))
            c.setblocking(False)
            return c, FrameParser(datagram=True), []

        def heard(c) -> list[Frame]:
            sock, parser, frames = c
            frames += [e for d in drain(sock) for e in parser.feed(d) if isinstance(e, Frame)]
            return frames

        def heartbeats(c) -> int:
            return sum(f.message.msgname == "HEARTBEAT" for f in heard(c))

        # Judged by what an admitted client hears, not by sleeping: two of its HEARTBEATs (two
        # MAVLink-out periods) while nothing reached the refused scanners.
        peers = service.mavlink_out.endpoints[0].peers
        await wait_until_async(lambda: peers.stats.refused == 300, "300 refusals")
        gcs = client()
        gcs[0].sendto(_gcs_heartbeat(), ("127.0.0.1", out_port))
        await wait_until_async(
            lambda: heartbeats(gcs) >= 2, "two MAVLink-out periods to the ground station"
        )
        assert sum(len(drain(s)) for s in scanners) == 0
        assert peers.stats.refused == 300 and len(peers) == 1
        assert {f.sysid for f in heard(gcs)} == {7}

        offset[0] += 6.0  # silent past SILENCE_S: forgotten at the next period
        await wait_until_async(lambda: peers.stats.forgotten == 1, "the silent station forgotten")
        heard(gcs).clear()  # what was on its way before
        other = client()  # a station that speaks now: what it hears counts the periods that pass
        other[0].sendto(_gcs_heartbeat(Encoder(254, 190)), ("127.0.0.1", out_port))
        await wait_until_async(
            lambda: heartbeats(other) >= 2, "two MAVLink-out periods after the forgetting"
        )
        assert heard(gcs) == []
        assert peers.stats.forgotten == 1 and len(peers) == 1
        assert sum(len(drain(s)) for s in scanners) == 0
        stop.set()
        await task
        for s in scanners + [gcs[0], other[0], boat]:
            s.close()

    asyncio.run(main())
