"""Regenerate ``frames.json``: the test vectors that Python and C must pack identically.

    python tests/vectors/make_vectors.py

The vectors are inputs (typed values) and the frame bytes the Python encoder produced when
they were made. ``tests/dialect/test_vectors.py`` checks that Python still packs the same
bytes and that a C program built on the mavgen C headers packs them too.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from dialect import codec
from dialect import telemetry_codec as tc
from dialect.budget import realistic_samples
from dialect.messages import (
    WINDOW_LAST,
    Guidance,
    GuidanceMode,
    JoinWindow,
    LinkPlan,
    Origin,
    PathAck,
    PathWindow,
    Result,
    SampleBatch,
    Telemetry,
    UplinkAck,
    Valid,
    VesselSample,
)
from dialect.stream import Encoder

HERE = Path(__file__).resolve().parent

SAMPLES = [
    VesselSample(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, Valid.ALL),
    VesselSample(123456, 351.27, -120.04, 1.87, 0.71, 0.05, -0.12, 0.3612, 0.021, Valid.ALL),
    VesselSample(
        4294967295, 20971.51, -20971.52, 20.47, -20.48, 20.46, -20.48, math.pi, 4.0955, Valid.ALL
    ),
    VesselSample(
        77, -0.005, 0.005, -0.005, 0.004999, 0.01, -0.01, -math.pi / 2, -0.00025, Valid.ALL
    ),
    VesselSample(
        5000, 12.5, math.nan, 0.4, math.nan, 0.0, 0.0, -3.0, 0.3, Valid.ALL & ~Valid.Y & ~Valid.VY
    ),
    VesselSample(
        9000,
        math.nan,
        math.nan,
        math.nan,
        math.nan,
        math.nan,
        math.nan,
        math.nan,
        math.nan,
        Valid.NONE,
    ),
]


def _batch_samples() -> list[VesselSample]:
    out = []
    for k in range(5):
        out.append(
            VesselSample(
                200_000 + 200 * k + (k % 2),
                100.0 + 0.41 * k,
                -50.0 + 0.13 * k,
                2.0 - 0.01 * k,
                0.65,
                0.02 * k,
                -0.04,
                3.1 + 0.03 * k,
                0.15,
                Valid.ALL if k != 3 else Valid.ALL & ~Valid.X,
            )
        )
    return out


STEPS = tc.steps_for_sigma((0.5, 0.5, 0.05, 0.05, 0.05, 0.05, 0.02, 0.005))


def telemetry_cases():
    """OCEANO_TELEMETRY frames: coarse and full, with and without a path, gaps in validity,
    glitches."""
    run = realistic_samples(n=12)
    yield (
        "telemetry_coarse",
        Telemetry(tuple(run[:5]), tc.Status(10, True, False, (7, 48, 40, True)), STEPS, True),
    )
    yield (
        "telemetry_full",
        Telemetry(tuple(run[5:10]), tc.Status(4, False, True, None), STEPS, False),
    )
    yield (
        "telemetry_partial",
        Telemetry(
            tuple(_batch_samples()), tc.Status(15, True, False, (65535, 3, 9, False)), STEPS, True
        ),
    )
    yield "telemetry_one", Telemetry((SAMPLES[4],), tc.Status(0, False, False, None), STEPS, True)
    glitch = [
        VesselSample(
            10 + 2000 * k * k,
            -500.0 * k,
            300.0,
            -20.0 + 8 * k,
            5.0,
            -20.0 + 10 * k,
            -3.1 + 1.5 * k,
            3.0 * (-1) ** k,
            4.0 * (-1) ** k,
            Valid.ALL,
        )
        for k in range(4)
    ]
    yield (
        "telemetry_glitch",
        Telemetry(tuple(glitch), tc.Status(10, True, True, (1, 0, 0, False)), STEPS, True),
    )
    # The longest step a frame can take (2^31 - 1 ms: longer reads as back, time_boot_ms wrapping)
    longest = dataclasses.replace(SAMPLES[2], time_boot_ms=SAMPLES[3].time_boot_ms + 2**31 - 1)
    yield (
        "telemetry_extreme",
        Telemetry((SAMPLES[3], longest), tc.Status(31, True, True, None), STEPS, False),
    )
    # Over the wrap: 2^32 - 1 ms, then 77 ms (a boat up 49.7 days)
    yield (
        "telemetry_wrap",
        Telemetry((SAMPLES[2], SAMPLES[3]), tc.Status(31, True, True, None), STEPS, False),
    )


def messages():
    yield "sample", SAMPLES[1]
    yield "sample_extreme", SAMPLES[2]
    yield "sample_partial", SAMPLES[4]
    yield "batch", SampleBatch(tuple(_batch_samples()))
    yield "origin", Origin(57.0488, 9.9217, 1.25, 3, 1)
    pts = np.column_stack((np.linspace(100, 130, 16), np.linspace(-20, -5, 16), np.full(16, 2.0)))
    yield "window", PathWindow(3, 7, 32, pts, WINDOW_LAST)
    yield "path_ack", PathAck(7, 32, 48, 40, Result.ACCEPTED, WINDOW_LAST)
    yield "guidance", Guidance(2, GuidanceMode.DIRECT, 1.5, -2.0, 3.0)
    yield "link_plan", LinkPlan(2, 11, 5.0, 5, 1.0, 0.3, 0.1, 0.0, step_mult=STEPS)
    yield from telemetry_cases()
    yield "ack", UplinkAck(54006, 11, Result.ACCEPTED)
    yield (
        "link_plan_for_many",
        LinkPlan(
            0,
            12,
            5.0,
            5,
            1.0,
            0.128,
            0.065,
            0.0,
            target_component=0,
            step_mult=STEPS,
            slot_step_s=0.07,
            slot_order=(4, 0, 7, 9),
        ),
    )
    yield "join_window", JoinWindow(12, 0.823, 3, 0.03, (4, 9))
    yield "join_window_released", JoinWindow(12, 0.823, 3, 0.03, (4, 9), (7,))


def build() -> dict:
    enc = Encoder(1, 1)
    frames = []
    for seq, (name, value) in enumerate(messages()):
        msg = value.to_mavlink()
        enc._mav.seq = seq
        frames.append(
            {
                "name": name,
                "message": msg.msgname,
                "sysid": 1,
                "compid": 1,
                "seq": seq,
                "fields": {
                    f: (
                        list(bytes(getattr(msg, f)))
                        if isinstance(getattr(msg, f), (bytes, bytearray, list))
                        else getattr(msg, f)
                    )
                    for f in msg.fieldnames
                },
                "hex": enc.encode(msg).hex(),
            }
        )
    states = []
    for s in SAMPLES:
        states.append(
            {
                "values": [None if math.isnan(v) else v for v in s.values],
                "valid": int(s.valid),
                "hex": codec.pack_state(s.counts(), int(s.valid)).hex(),
            }
        )
    telemetry = []
    for name, t in telemetry_cases():
        telemetry.append(
            {
                "name": name,
                "mode": t.status.mode,
                "armed": t.status.armed,
                "failsafe": t.status.failsafe,
                "path": list(t.status.path) if t.status.path is not None else None,
                "times": [s.time_boot_ms for s in t.samples],
                "values": [[None if math.isnan(v) else v for v in s.values] for s in t.samples],
                "valids": [int(s.valid) for s in t.samples],
                "steps": list(t.steps),
                "coarse": t.coarse,
                "hex": bytes(t.to_mavlink().data).rstrip(b"\0").hex(),
            }
        )
    return {"frames": frames, "states": states, "telemetry": telemetry}


if __name__ == "__main__":
    (HERE / "frames.json").write_text(json.dumps(build(), indent=1) + "\n")
    print(HERE / "frames.json")
