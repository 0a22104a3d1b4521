"""OCEANO_TELEMETRY: the samples come back within half a step, the status exactly; bad input is
refused."""

from __future__ import annotations

import math

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from dialect import telemetry_codec as tc
from dialect.budget import realistic_samples
from dialect.codec import SAMPLE_FIELDS
from dialect.errors import BatchOverflowError, DialectDecodeError, DialectRangeError
from dialect.messages import Telemetry, Valid, VesselSample
from dialect.stream import Encoder, Frame, FrameParser

STEPS = tc.steps_for_sigma((0.5, 0.5, 0.05, 0.05, 0.05, 0.05, 0.02, 0.005))


def test_steps_are_a_quarter_of_the_noise_and_the_heading_step_divides_a_turn() -> None:
    assert STEPS == (12, 12, 1, 1, 1, 1, 25, 2)  # 12 cm, 1 cm/s, 2 cm/s^2, 0.25 deg, 1 mrad/s
    assert all(
        m * f.step <= 0.25 * s + 1e-12
        for m, f, s in zip(STEPS[:6], SAMPLE_FIELDS, (0.5, 0.5, 0.05, 0.05))
    )
    assert 36000 % STEPS[6] == 0
    assert tc.steps_for_sigma((0.0,) * 8) == tc.FULL_STEPS
    with pytest.raises(DialectRangeError):
        tc.check_steps((12, 12, 1, 1, 1, 1, 28, 2))  # 28 cdeg does not divide a turn


_value = {
    0: st.floats(-2000, 2000),
    1: st.floats(-2000, 2000),
    2: st.floats(-20, 20),
    3: st.floats(-20, 20),
    4: st.floats(-20, 20),
    5: st.floats(-20, 20),
    6: st.floats(-math.pi, math.pi),
    7: st.floats(-4, 4),
}
_sample = st.tuples(*(_value[i] for i in range(8)), st.integers(0, 255))


@settings(max_examples=150, deadline=None)
@given(
    st.lists(_sample, min_size=1, max_size=12),
    st.booleans(),
    st.lists(st.integers(0, 400), min_size=12, max_size=12),
    st.integers(0, 31),
    st.booleans(),
    st.one_of(
        st.none(),
        st.tuples(
            st.integers(0, 65535), st.integers(0, 65535), st.integers(0, 65535), st.booleans()
        ),
    ),
)
def test_round_trip_within_half_a_step(rows, coarse, dts, mode, armed, path) -> None:
    t = 1000
    samples = []
    for k, row in enumerate(rows):
        t += dts[k]
        samples.append(VesselSample(t, *row[:8], valid=row[8]))
    status = tc.Status(mode, armed, not armed, path)
    try:
        msg = Telemetry(tuple(samples), status, STEPS, coarse).to_mavlink()
    except BatchOverflowError:
        assume(
            False
        )  # random walks of 12 samples may not fit one frame: refused, as they should be
    frame = next(
        f
        for f in FrameParser(datagram=True).feed(Encoder(3, 1).encode(msg))
        if isinstance(f, Frame)
    )
    back = Telemetry.from_mavlink(frame.message, STEPS)
    assert back.status == status and back.coarse == coarse
    assert [s.time_boot_ms for s in back.samples] == [s.time_boot_ms for s in samples]
    mults = STEPS if coarse else tc.FULL_STEPS
    for a, b in zip(samples, back.samples):
        assert b.valid == a.valid
        for i, (x, y) in enumerate(zip(a.values, b.values)):
            if not a.valid >> i & 1:
                assert math.isnan(y)
                continue
            d = x - y
            if i == 6:
                d = (d + math.pi) % (2 * math.pi) - math.pi
            assert abs(d) <= SAMPLE_FIELDS[i].step * mults[i] / 2 + 1e-9, (i, x, y)


def test_a_realistic_frame_of_five_costs_under_sixty_bytes_with_progress() -> None:
    run = realistic_samples(50)
    enc = Encoder(1, 1)
    status = tc.Status(10, True, False, (1, 350, 320, False))
    sizes = [
        len(enc.encode(Telemetry(tuple(run[i : i + 5]), status, STEPS, True)))
        for i in range(0, 50, 5)
    ]
    assert max(sizes) <= 60
    full = [
        len(enc.encode(Telemetry(tuple(run[i : i + 5]), status, STEPS, False)))
        for i in range(0, 50, 5)
    ]
    assert sum(sizes) < sum(full)  # the noise-tied steps pay


def test_truncated_or_garbled_data_is_a_decode_error() -> None:
    run = realistic_samples(10)
    msg = Telemetry(
        tuple(run[:5]), tc.Status(10, True, False, (1, 30, 20, True)), STEPS, True
    ).to_mavlink()
    data = bytes(msg.data).rstrip(b"\0")
    with pytest.raises(DialectDecodeError):
        tc.unpack(msg.time_boot_ms, data[: len(data) // 2], STEPS)
    for k in range(len(data)):  # any flipped byte: decoded or refused, never another exception
        bad = bytearray(data)
        bad[k] ^= 0xA5
        try:
            tc.unpack(msg.time_boot_ms, bytes(bad), STEPS)
        except DialectDecodeError:
            pass


def test_invalid_fields_cost_nothing_and_out_of_range_is_refused() -> None:
    s = realistic_samples(5)
    partial = tuple(
        VesselSample(x.time_boot_ms, *x.values, valid=Valid.ALL & ~Valid.AX & ~Valid.AY) for x in s
    )
    full = Telemetry(tuple(s), steps=STEPS, coarse=True).to_mavlink()
    less = Telemetry(partial, steps=STEPS, coarse=True).to_mavlink()
    assert len(bytes(less.data).rstrip(b"\0")) < len(bytes(full.data).rstrip(b"\0"))
    with pytest.raises(DialectRangeError):
        Telemetry(
            (VesselSample(0, 40_000.0, 0, 0, 0, 0, 0, 0, 0, Valid.ALL),), steps=STEPS, coarse=True
        ).to_mavlink()
