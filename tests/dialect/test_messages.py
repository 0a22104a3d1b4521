"""Round trips of every oceano message over its whole range, at its resolution."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dialect import codec
from dialect.errors import BatchOverflowError, DialectDecodeError, DialectRangeError
from dialect.messages import (
    WINDOW_LAST,
    WINDOW_NEW_PATH,
    Guidance,
    GuidanceMode,
    LinkPlan,
    Origin,
    PathAck,
    PathWindow,
    Result,
    SampleBatch,
    UplinkAck,
    Valid,
    VesselSample,
    from_mavlink,
    split_batches,
)
from dialect.stream import Encoder, Frame, FrameParser

FIELDS = codec.SAMPLE_FIELDS


def _field_value(f: codec.FixedField) -> st.SearchStrategy[float]:
    if f.wrap:
        return st.floats(-math.pi, math.pi, allow_nan=False)
    # Stay half a step inside the representable range: the ends themselves are tested below.
    return st.floats(f.lo * f.step + f.step / 2, f.hi * f.step - f.step / 2, allow_nan=False)


samples = st.builds(
    lambda t, vals, valid: VesselSample(t, *vals, valid=valid),
    st.integers(0, codec.UINT32_MAX),
    st.tuples(*(_field_value(f) for f in FIELDS)),
    st.integers(0, 255),
)


def _roundtrip(value):
    """Through real frame bytes and the parser, as on the link."""
    frame = Encoder(7, 1).encode(value)
    events = FrameParser().feed(frame)
    assert len(events) == 1 and isinstance(events[0], Frame)
    return from_mavlink(events[0].message), frame


def _assert_close_sample(a: VesselSample, b: VesselSample) -> None:
    assert a.time_boot_ms == b.time_boot_ms and a.valid == b.valid
    for i, f in enumerate(FIELDS):
        va, vb = a.values[i], b.values[i]
        if not a.valid >> i & 1:
            assert math.isnan(vb)
            continue
        err = abs(math.remainder(vb - va, 2 * math.pi)) if f.wrap else abs(vb - va)
        assert err <= f.step / 2 + 1e-9 * max(1.0, abs(va)), (f.name, va, vb)


@settings(max_examples=300, deadline=None)
@given(samples)
def test_sample_roundtrip_within_half_a_step(s: VesselSample) -> None:
    back, frame = _roundtrip(s)
    _assert_close_sample(s, back)
    assert len(frame) <= 32


@settings(max_examples=150, deadline=None)
@given(st.lists(samples, min_size=1, max_size=10))
def test_batch_roundtrip_is_exact_in_counts(items: list[VesselSample]) -> None:
    items.sort(key=lambda s: s.time_boot_ms)
    t0 = items[0].time_boot_ms
    items = [
        VesselSample(
            min(codec.UINT32_MAX, t0 + (s.time_boot_ms - t0) % 100_000), *s.values, valid=s.valid
        )
        for s in items
    ]
    items.sort(key=lambda s: s.time_boot_ms)
    try:
        batch = SampleBatch(tuple(items))
        back, _ = _roundtrip(batch)
    except BatchOverflowError:
        assert len(items) > 8  # only batches of wildly jumping samples overflow 240 bytes
        return
    assert len(back.samples) == len(items)
    for a, b in zip(items, back.samples):
        _assert_close_sample(a, b)
        # Same counts as a single sample: the batch loses nothing beyond the resolution.
        assert b.counts() == a.counts() if a.valid == 255 else True


def test_sample_extremes_and_just_beyond() -> None:
    for i, f in enumerate(FIELDS):
        if f.wrap:
            continue
        for value in (f.lo * f.step, f.hi * f.step):
            vals = [0.0] * 8
            vals[i] = value
            back, _ = _roundtrip(VesselSample(1, *vals, valid=Valid.ALL))
            assert back.values[i] == pytest.approx(value, abs=f.step / 2)
        for value in (f.lo * f.step - f.step, f.hi * f.step + f.step):
            vals = [0.0] * 8
            vals[i] = value
            with pytest.raises(DialectRangeError) as info:
                VesselSample(1, *vals, valid=Valid.ALL).to_mavlink()
            assert info.value.field == f.name and info.value.value == value
            assert f.name in str(info.value) and "allowed" in str(info.value)


def test_heading_wraps_instead_of_failing() -> None:
    back, _ = _roundtrip(VesselSample(1, 0, 0, 0, 0, 0, 0, 3 * math.pi + 0.1, 0, valid=Valid.ALL))
    assert back.heading_rad == pytest.approx(-math.pi + 0.1, abs=codec.HEADING_STEP_RAD)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_is_refused_when_valid_and_cleared_by_from_readings(bad: float) -> None:
    with pytest.raises(DialectRangeError, match="vx_mps"):
        VesselSample(1, 0, 0, bad, 0, 0, 0, 0, 0, valid=Valid.ALL).to_mavlink()
    s = VesselSample.from_readings(1, [0, 0, bad, 0, 0, 0, 0, 0])
    assert s.valid == Valid.ALL & ~Valid.VX
    back, _ = _roundtrip(s)
    assert math.isnan(back.vx_mps) and back.valid == s.valid


def test_invalid_fields_cost_nothing_and_decode_as_nan() -> None:
    s = VesselSample(1, 1e9, -1e9, 0, 0, 0, 0, 0, 0, valid=Valid.ALL & ~Valid.X & ~Valid.Y)
    back, _ = _roundtrip(s)  # out-of-range values are fine while their bits are clear
    assert math.isnan(back.x_m) and math.isnan(back.y_m) and back.vx_mps == 0


def test_time_out_of_range_names_the_field() -> None:
    with pytest.raises(DialectRangeError, match="time_boot_ms"):
        VesselSample(2**32, valid=Valid.NONE).to_mavlink()
    s0, s1 = VesselSample(1000, valid=Valid.NONE), VesselSample(999, valid=Valid.NONE)
    with pytest.raises(DialectRangeError, match=r"samples\[1\].time_boot_ms"):
        SampleBatch((s0, s1)).to_mavlink()


def test_split_batches_respects_frame_size() -> None:
    wild = [
        VesselSample(
            k * 1_000_000,
            (-1) ** k * 20000.0,
            (-1) ** k * 20000.0,
            20.0 * (-1) ** k,
            -20.0,
            20.0,
            -20.0,
            k,
            4.0 * (-1) ** k,
            valid=Valid.ALL,
        )
        for k in range(40)
    ]
    with pytest.raises(BatchOverflowError):
        SampleBatch(tuple(wild)).to_mavlink()
    batches = split_batches(wild, 40)
    assert sum(len(b.samples) for b in batches) == 40 and len(batches) > 1
    for b in batches:
        back, _ = _roundtrip(b)
        assert [s.time_boot_ms for s in back.samples] == [s.time_boot_ms for s in b.samples]


@settings(max_examples=150, deadline=None)
@given(
    st.integers(1, 255),
    st.integers(1, 65535),
    st.integers(0, 60000),
    st.lists(
        st.tuples(st.floats(-327, 327), st.floats(-327, 327), st.floats(0, 12.75)),
        min_size=1,
        max_size=40,
    ),
    st.tuples(st.floats(-20000, 20000), st.floats(-20000, 20000)),
    st.sampled_from([0, WINDOW_LAST, WINDOW_NEW_PATH]),
)
def test_window_roundtrip(target, path_id, first, steps, start, flags) -> None:
    pts = np.array(
        [[start[0], start[1], steps[0][2]]] + [[0, 0, v] for _, _, v in steps[1:]], dtype=float
    )
    for i in range(1, len(steps)):
        pts[i, :2] = pts[i - 1, :2] + steps[i][:2]
    w = PathWindow(target, path_id, first, pts, flags)
    back, frame = _roundtrip(w)
    assert (back.path_id, back.first_index, back.flags, back.target_system) == (
        path_id,
        first,
        flags,
        target,
    )
    assert back.end_index == first + len(pts)
    # Positions are chained on centimetre counts, so error does not accumulate along the window.
    assert np.max(np.abs(back.points[:, :2] - pts[:, :2])) <= 0.005 + 1e-9
    assert np.max(np.abs(back.points[:, 2] - pts[:, 2])) <= 0.025 + 1e-9
    assert len(frame) <= 12 + 16 + 5 * len(pts)  # header fields, then 5 bytes a point


def test_window_errors_name_the_point() -> None:
    pts = np.array([[0, 0, 1], [400, 0, 1]], dtype=float)
    with pytest.raises(DialectRangeError, match=r"points\[1\].dx_m"):
        PathWindow(1, 1, 0, pts).to_mavlink()
    with pytest.raises(DialectRangeError, match=r"points\[0\].speed_mps"):
        PathWindow(1, 1, 0, np.array([[0, 0, 13.0]])).to_mavlink()
    with pytest.raises(DialectRangeError, match="points"):
        PathWindow(1, 1, 0, np.zeros((41, 3))).to_mavlink()
    with pytest.raises(DialectRangeError, match="path_id"):
        PathWindow(1, 0, 0, np.zeros((1, 3))).to_mavlink()


@settings(max_examples=100, deadline=None)
@given(st.floats(-90, 90), st.floats(-180, 180), st.floats(-1000, 9000), st.integers(0, 255))
def test_origin_roundtrip(lat, lon, alt, target) -> None:
    back, _ = _roundtrip(Origin(lat, lon, alt, target, 1))
    assert abs(back.lat_deg - lat) <= 0.5e-7 + 1e-12 and abs(back.lon_deg - lon) <= 0.5e-7 + 1e-12
    assert abs(back.alt_m - alt) <= 0.0005 + 1e-9 and back.target_system == target


@settings(max_examples=100, deadline=None)
@given(
    st.integers(1, 255),
    st.sampled_from(list(GuidanceMode)),
    st.floats(-327.68, 327.67),
    st.floats(-math.pi, math.pi),
    st.floats(0, 65.535),
)
def test_guidance_roundtrip(target, mode, speed, heading, valid_s) -> None:
    back, _ = _roundtrip(Guidance(target, mode, speed, heading, valid_s))
    assert back.mode == mode and abs(back.speed_mps - speed) <= 0.005 + 1e-9
    assert (
        abs(math.remainder(back.heading_rad - heading, 2 * math.pi))
        <= codec.HEADING_STEP_RAD / 2 + 1e-12
    )
    assert abs(back.valid_s - valid_s) <= 0.0005 + 1e-9


@settings(max_examples=100, deadline=None)
@given(
    st.integers(1, 255),
    st.integers(0, 65535),
    st.floats(0.01, 655.35),
    st.integers(1, 255),
    st.integers(1, 65535),
    st.data(),
)
def test_link_plan_roundtrip(target, plan_id, rate, batch, cycle_ms, data) -> None:
    start = data.draw(st.integers(0, cycle_ms - 1))
    length = data.draw(st.integers(1, cycle_ms - start))
    plan = LinkPlan(target, plan_id, rate, batch, cycle_ms / 1000, start / 1000, length / 1000, 0.5)
    back, _ = _roundtrip(plan)
    assert (back.plan_id, back.batch_len) == (plan_id, batch)
    assert abs(back.sample_rate_hz - rate) <= 0.005 + 1e-9
    assert (back.cycle_s, back.slot_start_s, back.slot_len_s) == pytest.approx(
        (cycle_ms / 1e3, start / 1e3, length / 1e3)
    )


def test_link_plan_slot_must_end_within_cycle() -> None:
    with pytest.raises(DialectRangeError, match="slot_start_s"):
        LinkPlan(1, 1, 5, 5, 1.0, 0.95, 0.1).to_mavlink()


@settings(max_examples=100, deadline=None)
@given(
    st.integers(0, 65535),
    st.integers(0, 65535),
    st.integers(0, 65535),
    st.integers(0, 65535),
    st.sampled_from(list(Result)),
    st.integers(0, 2**24 - 1),
)
def test_acks_roundtrip(path_id, first, end, current, result, msgid) -> None:
    back, _ = _roundtrip(PathAck(path_id, first, end, current, result, WINDOW_LAST))
    assert (back.path_id, back.held_first, back.held_end, back.current_index, back.result) == (
        path_id,
        first,
        end,
        current,
        result,
    )
    back, _ = _roundtrip(UplinkAck(msgid, path_id, result))
    assert (back.msgid, back.ref, back.result) == (msgid, path_id, result)


def test_inconsistent_payload_is_a_decode_error() -> None:
    msg = PathAck(1, 0, 1, 0).to_mavlink()
    msg.result = 99
    with pytest.raises(DialectDecodeError, match="result"):
        from_mavlink(msg)
    state = bytearray(16)
    state[11:14] = b"\xff\xff\xff"  # heading occupies bits 90-105: a count beyond 35999
    sample = VesselSample(1, 0, 0, 0, 0, 0, 0, 0, 0, valid=Valid.ALL).to_mavlink()
    sample.state = bytes(state)
    with pytest.raises(DialectDecodeError, match="heading"):
        from_mavlink(sample)
