"""Counters that wrap (issue 30), each at its exact edge: serial arithmetic, the boot clock, the
codecs.

``time_boot_ms`` is a uint32 of milliseconds: 2**32 - 1 -> 0 after 49.7 days is a step of 1 ms,
not a reboot; a clock that really goes back is still a reboot. Batches and telemetry frames carry
their samples' times as steps from the frame's ``time_boot_ms``, so a batch that spans the wrap
must pack and decode to the wrapped times.
"""

from __future__ import annotations

import dataclasses

import pytest

from dialect import telemetry_codec as tc
from dialect.budget import realistic_samples
from dialect.errors import DialectDecodeError, DialectRangeError
from dialect.messages import SampleBatch, Telemetry, from_mavlink
from dialect.stream import Encoder, Frame, FrameParser
from dialect.wrap import (
    BOOT_WRAP_WINDOW_MS,
    UINT8_RANGE,
    UINT32_RANGE,
    next_id,
    serial_delta,
    unwrap_boot_ms,
)

TOP = UINT32_RANGE - 1  # the last millisecond before the boot clock wraps


def test_serial_delta_steps_over_the_top_of_uint8_and_uint32() -> None:
    assert serial_delta(0, 255, UINT8_RANGE) == 1  # seq 255 -> 0: the next frame, none lost
    assert serial_delta(255, 0, UINT8_RANGE) == -1
    assert serial_delta(5, 250, UINT8_RANGE) == 11
    assert serial_delta(127, 0, UINT8_RANGE) == 127 and serial_delta(128, 0, UINT8_RANGE) == -128
    assert serial_delta(0, TOP, UINT32_RANGE) == 1
    assert serial_delta(TOP, 0, UINT32_RANGE) == -1


def test_the_id_after_65535_is_1_never_0() -> None:
    assert next_id(65534) == 65535 and next_id(65535) == 1 and next_id(1) == 2


def test_boot_clock_over_the_wrap_is_one_millisecond_on() -> None:
    times, last, rebooted = unwrap_boot_ms([TOP, 0], -1)
    assert times == [TOP, UINT32_RANGE] and times[1] - times[0] == 1
    assert last == UINT32_RANGE and not rebooted
    # And on from there, one wrap counted.
    assert unwrap_boot_ms([200], last) == ([UINT32_RANGE + 200], UINT32_RANGE + 200, False)
    # A whole second over the wrap between two runs (the frames in between lost).
    assert unwrap_boot_ms([600], UINT32_RANGE - 400) == (
        [UINT32_RANGE + 600],
        UINT32_RANGE + 600,
        False,
    )


def test_a_late_sample_from_before_the_wrap_stays_before_it() -> None:
    times, last, rebooted = unwrap_boot_ms([TOP - 50], UINT32_RANGE + 100)
    assert times == [TOP - 50] and last == UINT32_RANGE + 100 and not rebooted


def test_a_reboot_still_restarts_the_clock_from_anywhere() -> None:
    # Far from the wrap: 35 days up, then 2 s since a new boot.
    assert unwrap_boot_ms([2000, 2200], 3_000_000_000) == ([2000, 2200], 2200, True)
    # Just after a wrap (17 min past it), rebooted: back to the raw clock, not one wrap on.
    assert unwrap_boot_ms([500], UINT32_RANGE + 1_000_000) == ([500], 500, True)
    # From near the top but outside the wrap window to near zero: a reboot, not a wrap.
    assert unwrap_boot_ms([0], UINT32_RANGE - BOOT_WRAP_WINDOW_MS - 1).rebooted
    # Back by less than 10 s: a late sample, not a reboot.
    assert unwrap_boot_ms([50_000], 59_000) == ([50_000], 59_000, False)


def _across_the_wrap(n: int = 6) -> list:
    """``n`` samples 200 ms apart whose clock wraps after the second."""
    return [
        dataclasses.replace(s, time_boot_ms=(UINT32_RANGE - 400 + 200 * k) % UINT32_RANGE)
        for k, s in enumerate(realistic_samples(n))
    ]


def _frame(msg):
    return next(
        f
        for f in FrameParser(datagram=True).feed(Encoder(3, 1).encode(msg))
        if isinstance(f, Frame)
    )


def test_a_sample_batch_across_the_wrap_packs_and_decodes_to_the_wrapped_times() -> None:
    samples = _across_the_wrap()
    assert [s.time_boot_ms for s in samples] == [
        UINT32_RANGE - 400,
        UINT32_RANGE - 200,
        0,
        200,
        400,
        600,
    ]
    back = from_mavlink(_frame(SampleBatch(tuple(samples)).to_mavlink()).message)
    assert [s.time_boot_ms for s in back.samples] == [s.time_boot_ms for s in samples]


def test_a_telemetry_frame_across_the_wrap_packs_and_decodes_to_the_wrapped_times() -> None:
    samples = _across_the_wrap(5)
    steps = tc.steps_for_sigma((0.5, 0.5, 0.05, 0.05, 0.05, 0.05, 0.02, 0.005))
    back = Telemetry.from_mavlink(
        _frame(Telemetry(tuple(samples), steps=steps, coarse=True).to_mavlink()).message, steps
    )
    assert [s.time_boot_ms for s in back.samples] == [s.time_boot_ms for s in samples]


def test_a_batch_whose_clock_goes_back_is_still_refused() -> None:
    samples = realistic_samples(3)
    back = (
        samples[0],
        samples[1],
        dataclasses.replace(samples[2], time_boot_ms=samples[1].time_boot_ms - 1),
    )
    with pytest.raises(DialectRangeError, match="time_boot_ms"):
        SampleBatch(back).to_mavlink()


def test_a_telemetry_frame_stepping_half_the_clock_or_more_is_refused(monkeypatch) -> None:
    # A packer that does not step modulo 2**32 (main's did not) makes a step of 2**31 ms:
    # that reads as back.
    steps = tc.steps_for_sigma((0.5, 0.5, 0.05, 0.05, 0.05, 0.05, 0.02, 0.005))
    samples = realistic_samples(2)
    far = (
        samples[0],
        dataclasses.replace(samples[1], time_boot_ms=samples[0].time_boot_ms + 2**31),
    )
    monkeypatch.setattr(tc, "serial_delta", lambda new, old, _modulus: new - old)
    msg = _frame(Telemetry(far, steps=steps, coarse=True).to_mavlink()).message
    with pytest.raises(DialectDecodeError, match="time step 2147483648 ms"):
        Telemetry.from_mavlink(msg, steps)
