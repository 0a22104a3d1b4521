"""The sans-IO parser: bad input becomes counted events, and no good frame is lost."""

from __future__ import annotations

import random

from hypothesis import given, settings
from hypothesis import strategies as st

import dialect as mav
from dialect.messages import Valid, VesselSample
from dialect.signing import SignatureVerifier
from dialect.stream import BadFrame, BadKind, Encoder, Frame, FrameParser


def _frames(n: int, seed: int = 0) -> list[bytes]:
    rng = random.Random(seed)
    enc = Encoder(3, 1)
    out = []
    for k in range(n):
        if k % 3 == 2:
            out.append(enc.encode(mav.MAVLink_heartbeat_message(11, 3, 0, 4, 3, 3)))
        else:
            out.append(
                enc.encode(
                    VesselSample(
                        1000 * k,
                        rng.uniform(-100, 100),
                        rng.uniform(-100, 100),
                        1.0,
                        0.5,
                        0.0,
                        0.1,
                        0.5,
                        0.01,
                        valid=Valid.ALL,
                    )
                )
            )
    return out


def _good(events) -> list[bytes]:
    return [e.raw for e in events if isinstance(e, Frame)]


def _accounted(p: FrameParser) -> bool:
    s = p.stats
    return s.bytes_in == s.bytes_good + s.bytes_discarded + p.pending


@settings(max_examples=200, deadline=None)
@given(st.lists(st.binary(max_size=40), min_size=6, max_size=6), st.integers(1, 7))
def test_good_frames_survive_garbage_in_any_chunking(garbage: list[bytes], chunk: int) -> None:
    frames = _frames(6)
    stream = b"".join(g + f for g, f in zip(garbage, frames))
    p = FrameParser()
    events = []
    for i in range(0, len(stream), chunk):
        events += p.feed(stream[i : i + chunk])
        assert _accounted(p)
    events += p.flush()
    got = _good(events)
    # Garbage may by chance contain a valid frame, never lose one of ours.
    it = iter(got)
    assert all(any(g == f for g in it) for f in frames)
    assert p.pending == 0 and _accounted(p)


def test_false_start_marker_with_long_length_hides_nothing_in_a_datagram() -> None:
    frames = _frames(2)
    fake = bytes(
        [0xFD, 250, 0, 0, 0, 1, 1, 0xF0, 0xD2, 0x00]
    )  # OCEANO_SAMPLE header claiming 250 bytes
    p = FrameParser(datagram=True)
    events = p.feed(fake + frames[0] + frames[1])
    assert _good(events) == frames
    assert p.stats.truncated + p.stats.decode >= 1 and p.pending == 0 and _accounted(p)


def test_bit_errors_are_crc_failures_and_the_next_frame_is_kept() -> None:
    frames = _frames(40, seed=4)
    rng = random.Random(9)
    corrupted = set()
    stream = bytearray()
    for k, f in enumerate(frames):
        b = bytearray(f)
        if k % 4 == 1:
            i = rng.randrange(1, len(b))
            b[i] ^= 1 << rng.randrange(8)
            corrupted.add(k)
        stream += b
    p = FrameParser()
    events = p.feed(bytes(stream)) + p.flush()
    got = _good(events)
    assert got == [f for k, f in enumerate(frames) if k not in corrupted]
    bad = [e for e in events if isinstance(e, BadFrame) and e.kind is not BadKind.GARBAGE]
    assert len(bad) >= len(corrupted)
    assert p.stats.crc + p.stats.bad_flags + p.stats.unknown_id + p.stats.truncated >= len(
        corrupted
    )
    assert _accounted(p)


def test_false_marker_with_a_plausible_length_waits_then_hides_nothing() -> None:
    frames = _frames(2)
    fake = bytes([0xFD, 20, 0, 0, 0, 1, 1, 0xF0, 0xD2, 0x00])  # a plausible OCEANO_SAMPLE header
    p = FrameParser(datagram=True)
    events = p.feed(fake + frames[0][:5])
    assert p.pending == 0 and p.stats.truncated >= 1
    p2 = FrameParser(datagram=True)
    events = p2.feed(fake + frames[0] + frames[1])
    assert frames[1] in _good(events) and _accounted(p2)


def test_unknown_message_id_is_reported() -> None:
    frame = bytearray(_frames(1)[0])
    frame[7:10] = (70000).to_bytes(3, "little")
    p = FrameParser(datagram=True)
    events = p.feed(bytes(frame))
    assert events[0] == BadFrame(BadKind.UNKNOWN_ID, 1, 0, "message id 70000")
    assert p.stats.unknown_id == 1 and _accounted(p)


def test_truncated_datagram_is_reported_and_dropped() -> None:
    f = _frames(1)[0]
    p = FrameParser(datagram=True)
    events = p.feed(f[:-3])
    assert events and events[0].kind is BadKind.TRUNCATED
    assert p.stats.truncated == 1 and p.pending == 0 and p.stats.frames == 0
    assert _good(p.feed(f)) == [f]


def test_stream_mode_waits_for_the_rest() -> None:
    f = _frames(1)[0]
    p = FrameParser()
    assert p.feed(f[:5]) == [] and p.pending == 5
    assert _good(p.feed(f[5:])) == [f]


def test_signed_frames_and_mavlink1_frames_parse() -> None:
    signed = Encoder(4, 1, signing_key=bytes(32)).encode(
        mav.MAVLink_heartbeat_message(11, 3, 0, 4, 3, 3)
    )
    m1 = mav.MAVLink(None, 5, 1)
    v1 = bytes(mav.MAVLink_heartbeat_message(11, 3, 0, 4, 3, 3).pack(m1, force_mavlink1=True))
    assert v1[0] == 0xFE
    events = FrameParser().feed(b"\x01" + signed + v1)
    frames = [e for e in events if isinstance(e, Frame)]
    assert [(f.sysid, f.signed, len(f.raw)) for f in frames] == [
        (4, True, len(signed)),
        (5, False, len(v1)),
    ]


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=600))
def test_random_bytes_never_raise_and_are_accounted(data: bytes) -> None:
    p = FrameParser()
    p.feed(data)
    p.flush()
    assert p.pending == 0 and _accounted(p)


# ---------------------------------------------------------------- bounded work per datagram
_MAX_DATAGRAM = 65_507  # the largest UDP payload over IPv4


def _flood_shapes() -> dict[str, bytes]:
    """The datagrams that cost most per byte: every byte or every tenth a candidate frame."""
    rng = random.Random(5)
    sample = bytes(
        [0xFD, 255 - 0x40, 0, 0, 0, 1, 1, 0xF0, 0xD2, 0x00]
    )  # a header that passes the cheap checks
    return {
        "random": bytes(rng.randrange(256) for _ in range(_MAX_DATAGRAM)),
        "all_fd": b"\xfd" * _MAX_DATAGRAM,
        "fd_header": (sample * (_MAX_DATAGRAM // len(sample) + 1))[:_MAX_DATAGRAM],
        "valid": b"".join(_frames(3000))[:_MAX_DATAGRAM],
    }


def test_a_datagram_of_any_shape_is_dropped_after_a_bounded_number_of_events() -> None:
    for name, data in _flood_shapes().items():
        p = FrameParser(datagram=True)
        events = p.feed(data)
        floods = [e for e in events if isinstance(e, BadFrame) and e.kind is BadKind.FLOOD]
        # At most max_rejects candidates (plus the garbage runs between them) or max_frames frames.
        assert len(events) <= 2 * p.max_rejects + 2 or p.stats.frames == p.max_frames, name
        assert len(floods) == p.stats.flood == 1, name
        assert floods[0].offset + floods[0].nbytes == len(data), name  # the whole rest of it
        assert p.pending == 0 and _accounted(p), name
        assert p.stats.bad_frames >= 1, name
    # The next datagram starts with a fresh budget.
    f = _frames(1)[0]
    assert _good(p.feed(f)) == [f]


def test_a_frame_flood_stops_at_max_frames_and_keeps_the_first_ones() -> None:
    frames = _frames(20)
    p = FrameParser(datagram=True, max_frames=8)
    events = p.feed(b"".join(frames))
    assert _good(events) == frames[:8]
    assert events[-1].kind is BadKind.FLOOD and events[-1].nbytes == sum(map(len, frames[8:]))
    assert _accounted(p)


def test_a_good_frame_first_does_not_disarm_the_bound() -> None:
    frame = _frames(1)[0]
    p = FrameParser(datagram=True, max_rejects=16)
    events = p.feed(frame + b"\xfd" * 10_000 + frame)
    assert _good(events) == [frame]  # the frame behind the flood is dropped with it
    assert p.stats.bad_flags == 16 and p.stats.flood == 1 and _accounted(p)


def test_genuine_datagrams_with_bit_errors_stay_under_the_bound() -> None:
    frames = _frames(60, seed=2)
    stream = bytearray(b"".join(frames))
    rng = random.Random(3)
    for _ in range(12):  # a dozen bit errors in one 3 KB datagram: far worse than any real link
        stream[rng.randrange(len(stream))] ^= 1 << rng.randrange(8)
    p = FrameParser(datagram=True)
    events = p.feed(bytes(stream))
    assert p.stats.flood == 0 and len(_good(events)) >= 60 - 12 and _accounted(p)


def test_stream_mode_is_not_bounded() -> None:
    p = FrameParser(max_rejects=4)
    frame = _frames(1)[0]
    events = p.feed(b"\xfd" * 100 + frame) + p.flush()
    assert _good(events) == [frame] and p.stats.flood == 0 and _accounted(p)


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.one_of(
            st.binary(max_size=60),
            st.sampled_from(_frames(8)),
            st.just(b"\xfd" * 20),
            st.just(b"\xfe" * 20),
        ),
        max_size=30,
    ),
    st.integers(1, 12),
    st.integers(1, 6),
)
def test_bounded_datagrams_account_for_every_byte(
    parts: list[bytes], max_rejects: int, max_frames: int
) -> None:
    p = FrameParser(datagram=True, max_rejects=max_rejects, max_frames=max_frames)
    data = b"".join(parts)
    events = p.feed(data)
    assert p.pending == 0 and _accounted(p)
    # Every byte of the datagram is in exactly one event, in order.
    spans = [(e.offset, e.nbytes) if isinstance(e, BadFrame) else None for e in events]
    pos = 0
    for e, span in zip(events, spans):
        n = len(e.raw) if isinstance(e, Frame) else span[1]
        if span is not None:
            assert span[0] == pos
        pos += n
    assert pos == len(data)
    assert sum(isinstance(e, Frame) for e in events) <= max_frames
    assert p.stats.flood <= 1


# ------------------------------------------------------------ frames the verifier refuses
FLEET_KEY, WRONG_KEY = bytes(range(32)), bytes(range(100, 132))


def _signed(n: int, key: bytes, sysid: int = 3) -> list[bytes]:
    enc = Encoder(sysid, 1, signing_key=key)
    return [
        enc.encode(VesselSample(1000 * k, 1.0, 2.0, 0.5, 0.1, 0.0, 0.0, 0.3, 0.01, Valid.ALL))
        for k in range(n)
    ]


def _checks(v: SignatureVerifier) -> int:
    """Signature checks the verifier made (one key here: one SHA-256 each)."""
    return sum(v.counts.values())


def test_a_datagram_of_wrong_key_frames_costs_a_few_checks_and_keeps_the_genuine_ones() -> None:
    v = SignatureVerifier(FLEET_KEY)
    p = FrameParser(datagram=True, verifier=v)
    genuine = _signed(3, FLEET_KEY)
    flood = _signed(256, WRONG_KEY)  # valid CRCs, fresh timestamps, the boat's own id
    events = p.feed(genuine[0] + b"".join(flood) + genuine[1])
    assert _good(events) == [genuine[0]]  # the one before the budget ran out is kept
    assert _checks(v) == 1 + 3 and p.stats.bad_signature == 3  # not 256
    assert p.stats.flood == p.stats.flood_refused == 1 and _accounted(p)
    assert events[-1].kind is BadKind.FLOOD and events[-1].nbytes == sum(map(len, flood[3:])) + len(
        genuine[1]
    )
    assert _good(p.feed(genuine[2])) == [genuine[2]]  # the next datagram is judged afresh


def test_a_source_repeating_refused_frames_gets_one_check_a_datagram_and_its_good_frames_pass():
    v = SignatureVerifier(FLEET_KEY)
    p = FrameParser(datagram=True, verifier=v, refused_per_s=10.0, refused_burst=30.0)
    radio, other = ("127.0.0.1", 14550), ("127.0.0.1", 14551)
    flood = b"".join(_signed(256, WRONG_KEY))
    genuine = iter(_signed(20, FLEET_KEY))
    for _ in range(10):  # 30 refusals at once: the radio's bucket is spent
        p.feed(flood, radio, 0.0)
    assert p.stats.bad_signature == 30 and p.stats.source_spent == 0
    before = _checks(v)
    for k in range(10):
        p.feed(flood, radio, 0.01 + 0.001 * k)  # 0.2 refusals refilled in all
    assert _checks(v) - before == 10 and p.stats.source_spent == 10  # one check a datagram
    # Genuine frames through the same address are still judged, ahead of the flood too.
    g1, g2 = next(genuine), next(genuine)
    assert _good(p.feed(g1, radio, 0.2)) == [g1]
    assert _good(p.feed(g2 + flood, radio, 0.2)) == [g2]
    # Another source has its own bucket, and the radio's refills with time.
    before = _checks(v)
    p.feed(flood, other, 0.2)
    assert _checks(v) - before == 3
    before = _checks(v)
    p.feed(flood, radio, 10.0)
    assert _checks(v) - before == 3 and _accounted(p)


def test_buckets_are_bounded_and_a_forgotten_source_starts_full() -> None:
    v = SignatureVerifier(FLEET_KEY)
    p = FrameParser(datagram=True, verifier=v, max_sources=8, refused_burst=3.0, refused_per_s=0.0)
    flood = b"".join(_signed(4, WRONG_KEY))
    for port in range(100):  # an attacker that makes up source addresses
        p.feed(flood, ("10.0.0.1", port), 0.0)
    assert p.sources == 8 and p.stats.bad_signature == 300 and p.stats.source_spent == 0
    p.feed(flood, ("10.0.0.1", 99), 1.0)  # the most recent one is kept, and spent
    assert p.stats.source_spent == 1


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.sampled_from(
            _signed(4, FLEET_KEY, sysid=5) + _signed(4, WRONG_KEY) + [b"\xfd" * 7, b"x"]
        ),
        max_size=40,
    ),
    st.integers(1, 5),
)
def test_refusal_budgets_account_for_every_byte(parts: list[bytes], max_refused: int) -> None:
    v = SignatureVerifier(FLEET_KEY, replay_window_s=1e6)
    p = FrameParser(datagram=True, verifier=v, max_refused=max_refused, refused_burst=2.0)
    for k in range(3):
        p.feed(b"".join(parts), "radio", float(k))
        assert p.pending == 0 and _accounted(p)
        assert p.stats.bad_signature + p.stats.replay <= (k + 1) * max_refused
        assert p.stats.flood_refused <= p.stats.flood <= k + 1
