"""The radio profiles' sans-IO cores against their vendors' numbers: SiK's TDM (``tdm_init``),
packets of 252/118 bytes, the 1 850-byte buffer, RADIO_STATUS after each HEARTBEAT; RFD's
multipoint node ids; XBee API frames (checksum, escaping, a 0x8B per 0x10). No sockets, no
wall clock: every time is an argument."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import dialect as mav
from dialect.stream import BadFrame, Encoder, Frame, FrameParser
from simulator.errors import SimulatorParameterError
from simulator.radio import BOATS, GCS, RadioChannel, RadioParams, make_radio
from simulator.radio.sik import (
    AIR_RATES_KBPS,
    MAX_PACKET_LENGTH,
    SERIAL_BUFFER_BYTES,
    SikLink,
    SikParams,
    SikTiming,
    dbm_to_sik,
    sik_to_dbm,
    take_packet,
)
from simulator.radio.xbee import (
    BROADCAST,
    GCS_ADDR,
    ApiDecoder,
    ApiFrame,
    BadApiFrame,
    ReceivePacket,
    TransmitRequest,
    TransmitStatus,
    XBeeNetwork,
    XBeeParams,
    encode,
)
from simulator.radio_relay import RelayCore

BOAT = (BOATS, ("127.0.0.1", 5001))
HOST = (GCS, ("127.0.0.1", 6001))


def _heartbeat(enc: Encoder) -> bytes:
    return enc.encode(mav.mavlink_map[0](10, 3, 0, 0, 0, 3))


def _statustext(enc: Encoder, n: int) -> bytes:
    """A frame of about ``n`` bytes: STATUSTEXT (max 50 chars: 62 B) or a PARAM_VALUE train."""
    return enc.encode(mav.mavlink_map[253](6, ("x" * min(n, 50)).encode()))


def _frames(data: bytes) -> tuple[list[Frame], list[BadFrame]]:
    events = FrameParser().feed(data)
    good = [e for e in events if isinstance(e, Frame)]
    return good, [e for e in events if isinstance(e, BadFrame)]


def _run(link, writes, until_s):
    """Feed ``writes`` ``[(t_s, side, data, station)]`` in order and collect every delivery."""
    out = []
    for t, side, data, station in writes:
        out += link.deliveries(t)
        link.transmit(t, side, data, station)
    out += link.deliveries(until_s)
    return out


# -- SiK ----------------------------------------------------------------------------------------


def test_sik_timing_is_tdm_init_s():
    t = SikTiming.of(SikParams(air_rate_kbps=64))
    # ticks of 16 µs: (8 + 8e6 / 64e3) // 16 + 1 = 9 a byte; latency 13 · 9 + 13
    assert (t.ticks_per_byte, t.packet_latency_ticks) == (9, 130)
    assert (t.max_data, t.max_xmit, t.silence_ticks) == (250, 250, 260)
    assert t.window_ticks == 3 * (130 + 250 * 9) == 7140
    assert t.window_s == pytest.approx(0.11424)
    ecc = SikTiming.of(SikParams(air_rate_kbps=64, ecc=True))
    assert ecc.max_data == 118 and ecc.ticks_per_byte == 18  # twice the airtime a byte
    assert ecc.packet_latency_ticks == 130 + 4 * 18
    for rate in AIR_RATES_KBPS:
        for e in (False, True):
            tm = SikTiming.of(SikParams(air_rate_kbps=rate, ecc=e))
            assert tm.window_s <= 0.131072 + 1e-12  # 0x1fff ticks at most
            assert tm.silence_ticks == 2 * tm.packet_latency_ticks
            assert tm.max_xmit <= (118 if e else MAX_PACKET_LENGTH - 2)
    slow = SikTiming.of(SikParams(air_rate_kbps=8))
    # MAX_WINDOW = 131 ms in the firmware's integer ticks: 131 · (1000 // 16)
    assert slow.window_ticks == 131 * 62 == 8122 and slow.max_xmit == (8122 - 845) // 64 == 113
    with pytest.raises(SimulatorParameterError, match="air_rate_kbps"):
        SikParams(air_rate_kbps=9)


def test_sik_packs_whole_frames_in_packets_of_at_most_250_or_118_bytes():
    enc = Encoder(1, 1)
    frames = [_statustext(enc, 50) for _ in range(40)]
    size = len(frames[0])  # 63 bytes: 10 of header, 51 of payload, 2 of checksum
    for ecc, limit in ((False, 250), (True, 118)):
        link = SikLink(SikParams(air_rate_kbps=64, ecc=ecc))
        writes = [(0.01 * k, BOATS, f, BOAT) for k, f in enumerate(frames)]
        out = [d for d in _run(link, writes, 5.0) if d.side == GCS]
        sizes = [len(d.data) for d in out]
        assert max(sizes) <= limit and len(sizes) >= 40 * size // limit
        # whole frames per packet: each packet parses on its own, nothing cut
        for d in out:
            good, bad = _frames(d.data)
            assert bad == [] and len(good) * size == len(d.data)
        assert sum(sizes) == 40 * size
    # A frame longer than a packet goes in pieces of the packet's size.
    assert take_packet(bytes([0xFD, 200]) + bytes(210), 118, True) == 118


def test_sik_serial_baud_is_apart_from_the_air_rate():
    def arrival(baud: int) -> float:
        link = SikLink(SikParams(air_rate_kbps=64, serial_baud=baud))
        (d,) = _run(link, [(0.0, BOATS, bytes(200), BOAT)], 1.0)
        return d.t_s

    # the same packet on the air, then 200 bytes on the host's line at 10 bits a byte
    assert arrival(9600) - arrival(115200) == pytest.approx(200 * 10 / 9600 - 200 * 10 / 115200)


def test_sik_serial_buffer_overflows_at_1850_bytes_and_counts_the_drop():
    link = SikLink(SikParams(air_rate_kbps=16))
    link.transmit(0.0, BOATS, bytes(1000), BOAT)
    link.transmit(0.0, BOATS, bytes(1000), BOAT)  # faster than any air rate
    radio = link.radios[1]
    assert radio.high_water == SERIAL_BUFFER_BYTES == 1850
    assert radio.overflow_bytes == 150 and link.stats.serial_overflows == 1
    out = link.flush()
    assert sum(len(d.data) for d in out) == 1850  # what the buffer held, and no more
    assert link.flush() == [] and not radio.buf
    assert link.stats.serial_overflow_bytes == 150


def test_sik_radio_status_after_each_heartbeat_with_txbuf_falling_as_the_buffer_fills():
    enc = Encoder(1, 1)
    link = SikLink(SikParams(air_rate_kbps=16, signal_dbm=-80.0, noise_dbm=-110.0))
    hb = _heartbeat(enc)
    writes = []
    for k in range(40):  # 1 360 B/s into a radio that carries ~ 1 000 B/s one way
        t = 0.1 * k
        writes.append((t, GCS, hb, HOST))  # the GCS beats too: the boat radio hears its radio
        writes.append((t, BOATS, hb + _statustext(enc, 50), BOAT))
        writes.append((t + 0.05, BOATS, _statustext(enc, 50) * 2, BOAT))
    writes.sort(key=lambda w: w[0])
    out = _run(link, writes, 20.0)
    to_boats = [d for d in out if d.side == BOATS]
    statuses = [
        f for d in to_boats for f in _frames(d.data)[0] if f.msgid == mav.mavlink_map[109].id
    ]
    heartbeats_forwarded = sum(
        1 for d in out if d.side == GCS for f in _frames(d.data)[0] if f.msgid == 0
    )
    # one after each HEARTBEAT forwarded; those the full buffer dropped got none
    assert len(statuses) == heartbeats_forwarded < 40 and link.stats.serial_overflow_bytes > 0
    assert {(f.sysid, f.compid) for f in statuses} == {(51, 68)}
    txbuf = [f.message.txbuf for f in statuses]
    full = txbuf.index(0)  # % free falls as the buffer fills, down to none
    assert txbuf[0] >= 90 and full >= 5
    assert all(b <= a for a, b in itertools.pairwise(txbuf[: full + 1]))
    assert txbuf[-1] > 50  # and rises again once the host stops writing
    rssi = statuses[-1].message.rssi
    assert sik_to_dbm(rssi) == pytest.approx(-80.0, abs=3.0)  # the channel's signal, SiK units
    assert statuses[-1].message.noise == pytest.approx(dbm_to_sik(-110.0), abs=6)
    assert statuses[-1].message.remrssi > 0  # the GCS radio's average of the boat radio
    # The GCS's radio answers the GCS's own heartbeats, to the GCS's side.
    to_gcs = [f for d in out if d.side == GCS for f in _frames(d.data)[0] if f.sysid == 51]
    assert len(to_gcs) == 40


def test_sik_tdm_windows_and_the_silence_between_them():
    link = SikLink(SikParams(air_rate_kbps=64))
    tm = link.timing
    writes = [(0.0, BOATS, bytes(1800), BOAT), (0.0, GCS, bytes(1800), HOST)]
    out = _run(link, writes, 5.0)
    spans = sorted((d.t_s - tm.airtime_s(len(d.data)), d.t_s, d.station) for d in out)
    windows: list[list] = []  # runs of packets of one radio
    for span in spans:
        if windows and windows[-1][-1][2] == span[2]:
            windows[-1].append(span)
        else:
            windows.append([span])
    assert len(windows) >= 6 and {w[0][2] for w in windows} == {"gcs", "boats"}
    for w in windows:
        assert w[-1][1] - w[0][0] <= tm.window_s + 1e-9 <= 0.131073  # a window at most
        assert len(w) <= 3  # of three full packets
    for a, b in itertools.pairwise(windows):
        assert b[0][0] - a[-1][1] >= tm.silence_s - 1e-9  # the gap: twice a packet's latency
    assert tm.silence_s == pytest.approx(2 * tm.latency_s)


def test_sik_ecc_fixes_bit_errors_that_fail_the_crc_without_it():
    enc = Encoder(1, 1)
    frames = [(0.02 * k, BOATS, _statustext(enc, 50), BOAT) for k in range(200)]
    plain = SikLink(SikParams(air_rate_kbps=64), RadioParams(ber=1e-3), seed=4)
    _run(plain, frames, 10.0)
    ecc = SikLink(SikParams(air_rate_kbps=64, ecc=True), RadioParams(ber=1e-3), seed=4)
    _run(ecc, frames, 10.0)
    assert plain.stats.corrupted > 20 and plain.master.rxerrors >= plain.stats.corrupted
    assert ecc.stats.fixed > 20 and ecc.stats.corrupted < plain.stats.corrupted / 4


def test_sik_duty_cycle_holds_a_radio_to_its_share_of_the_time():
    link = SikLink(SikParams(air_rate_kbps=64, duty_cycle_pct=10))
    for k in range(100):
        link.transmit(0.05 * k, BOATS, bytes(200), BOAT)
        link.deliveries(0.05 * k)
    assert link.radios[1].airtime_s <= 0.10 * 5.0 + 0.03


def test_sik_multipoint_master_hands_out_node_ids_in_the_order_heard():
    link = SikLink(SikParams(air_rate_kbps=64, node_count=3), multipoint=True)
    boats = [(BOATS, ("127.0.0.1", 5000 + k)) for k in range(3)]
    writes = [(0.001 * k, BOATS, bytes([k + 1]) * 20, b) for k, b in enumerate(boats)]
    writes.append((0.5, GCS, b"up" * 10, HOST))
    out = _run(link, writes, 2.0)
    assert [r.node for r in link.radios] == [0, 1, 2] and link.stats.unassigned == 1
    assert [r.hosts for r in link.radios[1:]] == [[boats[0]], [boats[1]]]
    heard = sorted(d.data[0] for d in out if d.side == GCS)
    assert heard == [1, 2]  # the third station found every id taken
    down = [d for d in out if d.side == BOATS]
    assert sorted(d.to for d in down) == sorted(boats[:2])  # the master's packet: every node
    # a slot each, in turn: master, node 1, node 2
    assert len(link.radios) == 3 and link.stats.windows >= 3


def test_make_radio_transparent_is_the_channel_with_the_same_draws():
    params = RadioParams(loss_p=0.2, ber=1e-4)
    a, b = make_radio("transparent", params, seed=7), RadioChannel(params, seed=7)
    assert isinstance(a, RadioChannel)
    rng = np.random.default_rng(1)
    for k in range(200):
        t = 0.05 * k
        side = BOATS if rng.random() < 0.7 else GCS
        data = bytes(rng.integers(0, 256, int(rng.integers(10, 60)), dtype=np.uint8))
        a.transmit(t, side, data)
        b.transmit(t, side, data)
    assert a.flush() == b.flush()
    with pytest.raises(SimulatorParameterError, match="radio profile"):
        make_radio("lora")


def test_relay_core_sends_a_station_s_own_delivery_to_that_station_alone():
    link = SikLink(SikParams(air_rate_kbps=64), multipoint=True)
    core = RelayCore(link)
    enc = Encoder(1, 1)
    core.datagram_received(0.0, BOATS, ("127.0.0.1", 5001), _heartbeat(enc))
    core.datagram_received(0.0, BOATS, ("127.0.0.1", 5002), b"\x00" * 8)
    out = core.poll(2.0)
    status = [(side, addr) for side, addr, data in out if side == BOATS]
    assert status == [(BOATS, ("127.0.0.1", 5001))]  # its RADIO_STATUS, to its host alone


# -- XBee ---------------------------------------------------------------------------------------


def test_xbee_frames_round_trip_with_their_checksum():
    frames: list[ApiFrame] = [
        TransmitRequest(1, 0x0013A20040A01234, b"\xfd\x09hello~}\x11\x13"),
        TransmitStatus(1, 2, 0x00),
        ReceivePacket(0x0013A20040B00001, bytes(range(256))),
    ]
    for escaped in (False, True):
        wire = b"".join(encode(f, escaped) for f in frames)
        dec = ApiDecoder(escaped)
        got = []
        for i in range(len(wire)):  # one byte at a time: the decoder waits for the rest
            got += dec.feed(wire[i : i + 1])
        assert got == frames and dec.bytes_good == len(wire) and dec.pending == 0
        if escaped:
            for f in frames:
                body = encode(f, True)[1:]
                assert not any(b in body for b in (0x11, 0x13, 0x7E))
    raw = encode(TransmitStatus(7, 0, 0))
    check = 0xFF - ((0x8B + 7 + 0xFF + 0xFE) & 0xFF)
    assert raw == bytes.fromhex("7e00078b07fffe000000") + bytes([check])
    assert (sum(raw[3:-1]) + raw[-1]) & 0xFF == 0xFF
    # A bad checksum is dropped and counted; the next frame is still found.
    bad = bytearray(raw)
    bad[-1] ^= 0x55
    dec = ApiDecoder()
    got = dec.feed(b"junk" + bytes(bad) + raw)
    assert [g for g in got if not isinstance(g, BadApiFrame)] == [TransmitStatus(7, 0, 0)]
    assert dec.bad_checksums == 1 and dec.bytes_in == dec.bytes_good + dec.bytes_bad


def _xbee_run(link: XBeeNetwork, writes, until_s):
    out = _run(link, writes, until_s)
    dec = ApiDecoder(link.params.escaped)
    to_gcs = [f for d in out if d.side == GCS for f in dec.feed(d.data)]
    return out, to_gcs


def test_xbee_a_transmit_status_for_each_transmit_request_with_retries_under_loss():
    link = XBeeNetwork(XBeeParams(retries=10), RadioParams(loss_p=0.3), seed=3)
    boat = BOAT
    writes = [(0.0, BOATS, b"\xfe" * 40, boat)]  # the boat is heard: its address is known
    addr = 0x0013A20040B00001
    for k in range(30):
        req = TransmitRequest(k + 1, addr, bytes([k]) * 30)
        writes.append((1.0 + 0.2 * k, GCS, encode(req), HOST))
    writes.append((8.0, GCS, encode(TransmitRequest(99, BROADCAST, b"all")), HOST))
    writes.append((8.5, GCS, encode(TransmitRequest(100, 0x1234, b"nobody")), HOST))
    writes.append((9.0, GCS, encode(TransmitRequest(101, addr, bytes(300))), HOST))
    writes.append((9.5, GCS, encode(TransmitRequest(0, addr, b"quiet")), HOST))
    out, to_gcs = _xbee_run(link, writes, 30.0)
    status = {f.frame_id: f for f in to_gcs if isinstance(f, TransmitStatus)}
    assert sorted(status) == [*range(1, 31), 99, 100, 101]  # frame id 0 asks for none
    unicast = [status[k] for k in range(1, 31)]
    assert sum(s.retries for s in unicast) > 0 and all(s.delivery == 0 for s in unicast)
    assert status[99].delivery == 0 and status[100].delivery == 0x21
    assert status[101].delivery == 0x74  # more than 256 bytes of payload
    got = [d.data for d in out if d.side == BOATS]
    assert sorted(got)[: len(got)] == sorted(got) and len(got) == 32  # 30 + broadcast + quiet
    assert all(d.to == boat for d in out if d.side == BOATS)
    rx = [f for f in to_gcs if isinstance(f, ReceivePacket)]
    assert rx and rx[0].src64 == addr and rx[0].data == b"\xfe" * 40
    assert addr != GCS_ADDR


def test_xbee_boat_bytes_reach_the_gcs_in_packets_of_at_most_256_bytes():
    link = XBeeNetwork(XBeeParams(escaped=True))
    _, to_gcs = _xbee_run(link, [(0.0, BOATS, bytes(range(256)) * 3, BOAT)], 10.0)
    rx = [f for f in to_gcs if isinstance(f, ReceivePacket)]
    assert [len(f.data) for f in rx] == [256, 256, 256]
    assert b"".join(f.data for f in rx) == bytes(range(256)) * 3
