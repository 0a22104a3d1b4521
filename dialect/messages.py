"""Typed, immutable vessel samples and uplink commands, and their MAVLink messages.

These are what the rest of Oceano handles; MAVLink message objects appear only at the edge
(:meth:`to_mavlink` / :func:`from_mavlink`). Units are SI and frames explicit: positions local
ENU metres from the mission origin, headings ENU yaw in radians (counter-clockwise from east),
accelerations in the body frame (x forward, y to port).

NaN and validity: a measurement whose validity bit is clear is not encoded (it costs nothing
in a batch) and decodes as NaN. A set bit with a non-finite or out-of-range value is refused
with :class:`~dialect.errors.DialectRangeError`; :meth:`VesselSample.from_readings` clears the
bit of every non-finite reading for a caller that has NaN for "no reading".

The typed layer is split by who sends a message. This module holds what a vessel sends (its
samples and batches, telemetry, path and uplink acks, depth cells) and :func:`from_mavlink`,
which decodes any oceano message by its id and so needs every class; the GCS's commands
(origin, path windows, guidance, link plan, join window) are in :mod:`dialect.uplink`, and the
ids, enums and range checks both sides share in :mod:`dialect.fields`. Every name of the three
is re-exported here, so ``dialect.messages`` stays the one import for a caller.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from . import codec
from . import depth_codec as dc
from . import telemetry_codec as tc
from ._generated import oceano as mav
from .errors import BatchOverflowError, DialectDecodeError, DialectRangeError
from .fields import (
    GCS_COMPONENT_ID,
    GCS_SYSTEM_ID,
    VESSEL_COMPONENT_ID,
    WINDOW_LAST,
    WINDOW_NEW_PATH,
    GuidanceMode,
    Result,
    Valid,
    check_int,
)
from .soundings import DepthReport
from .uplink import Guidance, JoinWindow, LinkPlan, Origin, PathWindow


@dataclass(frozen=True, slots=True)
class VesselSample:
    """One measurement set of a vessel.

    Attributes
    ----------
    time_boot_ms : int
        Sample time, ms since the vessel booted (uint32).
    x_m, y_m : float
        Position, local ENU, metres from the mission origin.
    vx_mps, vy_mps : float
        Velocity over ground, local ENU, m/s.
    ax_body_mps2, ay_body_mps2 : float
        Acceleration in the body frame (forward, to port), m/s^2.
    heading_rad : float
        ENU yaw, radians in (-pi, pi].
    yaw_rate_radps : float
        Yaw rate, rad/s, counter-clockwise positive.
    valid : int
        :class:`Valid` bits: which measurements are real readings.
    """

    time_boot_ms: int
    x_m: float = math.nan
    y_m: float = math.nan
    vx_mps: float = math.nan
    vy_mps: float = math.nan
    ax_body_mps2: float = math.nan
    ay_body_mps2: float = math.nan
    heading_rad: float = math.nan
    yaw_rate_radps: float = math.nan
    valid: int = Valid.NONE

    @classmethod
    def from_readings(
        cls, time_boot_ms: int, values: Sequence[float], valid: int = Valid.ALL
    ) -> VesselSample:
        """Sample from eight readings in :data:`codec.FIELD_NAMES` order; NaN/inf clear their
        bit."""
        if len(values) != len(codec.SAMPLE_FIELDS):
            raise DialectRangeError(
                "values", len(values), f"exactly {len(codec.SAMPLE_FIELDS)} readings"
            )
        bits = int(valid)
        for i, v in enumerate(values):
            if not math.isfinite(v):
                bits &= ~(1 << i)
        return cls.from_values(time_boot_ms, [float(v) for v in values], bits)

    @classmethod
    def from_values(cls, time_boot_ms: int, values: Sequence[float], valid: int) -> VesselSample:
        """Sample from eight values in :data:`codec.SAMPLE_FIELDS` order, taken as they are."""
        x, y, vx, vy, ax, ay, heading, yaw_rate = values
        return cls(time_boot_ms, x, y, vx, vy, ax, ay, heading, yaw_rate, valid=valid)

    @property
    def t_s(self) -> float:
        """Sample time, seconds since the vessel booted."""
        return self.time_boot_ms * 1e-3

    @property
    def values(self) -> tuple[float, ...]:
        """The eight measurements in wire order (NaN where invalid after decoding)."""
        return (
            self.x_m,
            self.y_m,
            self.vx_mps,
            self.vy_mps,
            self.ax_body_mps2,
            self.ay_body_mps2,
            self.heading_rad,
            self.yaw_rate_radps,
        )

    def counts(self) -> tuple[int, ...]:
        """Fixed-point counts; raises :class:`DialectRangeError` for a bad valid value."""
        check_int("time_boot_ms", self.time_boot_ms, 0, codec.UINT32_MAX)
        return codec.quantize_sample(self.values, int(self.valid))

    def to_mavlink(self) -> mav.MAVLink_oceano_sample_message:
        return mav.MAVLink_oceano_sample_message(
            self.time_boot_ms, codec.pack_state(self.counts(), int(self.valid))
        )

    @classmethod
    def from_counts(cls, time_boot_ms: int, counts: tuple[int, ...], valid: int) -> VesselSample:
        return cls.from_values(time_boot_ms, codec.dequantize_sample(counts, valid), valid)

    @classmethod
    def from_mavlink(cls, msg: mav.MAVLink_oceano_sample_message) -> VesselSample:
        counts, valid = codec.unpack_state(bytes(msg.state))
        return cls.from_counts(msg.time_boot_ms, counts, valid)


@dataclass(frozen=True, slots=True)
class SampleBatch:
    """Consecutive samples of one vessel, sent in one ``OCEANO_SAMPLE_BATCH`` frame."""

    samples: tuple[VesselSample, ...]

    def to_mavlink(self) -> mav.MAVLink_oceano_sample_batch_message:
        n = len(self.samples)
        if not 1 <= n <= 255:
            raise DialectRangeError("samples", n, "1 to 255 samples per batch")
        counts = [s.counts() for s in self.samples]
        data = codec.pack_batch(
            [s.time_boot_ms for s in self.samples], counts, [int(s.valid) for s in self.samples]
        )
        return mav.MAVLink_oceano_sample_batch_message(
            self.samples[0].time_boot_ms, n, data.ljust(codec.BATCH_DATA_BYTES, b"\0")
        )

    @classmethod
    def from_mavlink(cls, msg: mav.MAVLink_oceano_sample_batch_message) -> SampleBatch:
        times, counts, valids = codec.unpack_batch(msg.time_boot_ms, msg.count, bytes(msg.data))
        return cls(
            tuple(VesselSample.from_counts(t, c, v) for t, c, v in zip(times, counts, valids))
        )


def split_batches(samples: Sequence[VesselSample], batch_len: int) -> list[SampleBatch]:
    """Cut ``samples`` into batches of at most ``batch_len``, fewer where a batch overflows a
    frame."""
    check_int("batch_len", batch_len, 1, 255)
    out: list[SampleBatch] = []
    i = 0
    while i < len(samples):
        n = min(batch_len, len(samples) - i)
        while True:
            batch = SampleBatch(tuple(samples[i : i + n]))
            try:
                batch.to_mavlink()
            except BatchOverflowError:
                if n == 1:
                    raise
                n = max(1, n // 2)
                continue
            break
        out.append(batch)
        i += n
    return out


@dataclass(frozen=True, slots=True)
class Telemetry:
    """A vessel's cycle of telemetry in one ``OCEANO_TELEMETRY`` frame: status and samples.

    ``steps`` are the multiples of full resolution the samples are quantised at (the link
    plan's when ``coarse``; :data:`~dialect.telemetry_codec.FULL_STEPS` otherwise); decoded
    samples are the values at those steps.
    """

    samples: tuple[VesselSample, ...]
    status: tc.Status = tc.Status()
    steps: tuple[int, ...] = tc.FULL_STEPS
    coarse: bool = False

    def to_mavlink(self) -> mav.MAVLink_oceano_telemetry_message:
        if not self.samples:
            raise DialectRangeError("samples", 0, "1 to 255 samples per frame")
        mults = tc.check_steps(self.steps) if self.coarse else tc.FULL_STEPS
        for s in self.samples:
            check_int("time_boot_ms", s.time_boot_ms, 0, codec.UINT32_MAX)
            check_int("valid", int(s.valid), 0, codec.ALL_VALID)
        counts = [tc.quantize(s.values, int(s.valid), mults) for s in self.samples]
        data = tc.pack(
            self.status,
            [s.time_boot_ms for s in self.samples],
            counts,
            [int(s.valid) for s in self.samples],
            mults,
            self.coarse,
        )
        return mav.MAVLink_oceano_telemetry_message(
            self.samples[0].time_boot_ms, data.ljust(tc.TELEMETRY_DATA_BYTES, b"\0")
        )

    @classmethod
    def from_mavlink(
        cls, msg: mav.MAVLink_oceano_telemetry_message, steps: Sequence[int] = tc.FULL_STEPS
    ) -> Telemetry:
        """Decode with the step multiples the vessel's link plan gave it (``steps``)."""
        status, coarse, times, counts, valids = tc.unpack(msg.time_boot_ms, bytes(msg.data), steps)
        mults = tuple(steps) if coarse else tc.FULL_STEPS
        samples = tuple(
            VesselSample.from_values(t, tc.dequantize(c, v, mults), v)
            for t, c, v in zip(times, counts, valids)
        )
        return cls(samples, status, mults, coarse)

    def path_ack(
        self, target_system: int = GCS_SYSTEM_ID, target_component: int = GCS_COMPONENT_ID
    ) -> PathAck | None:
        """The progress report the status holds (None when the vessel holds no path)."""
        if self.status.path is None:
            return None
        path_id, end, current, last = self.status.path
        return PathAck(
            path_id,
            current,
            end,
            current,
            Result.ACCEPTED,
            WINDOW_LAST if last else 0,
            target_system,
            target_component,
        )


@dataclass(frozen=True, slots=True)
class PathAck:
    """What a vessel holds of a path and where it is along it."""

    path_id: int
    held_first: int
    held_end: int
    current_index: int
    result: Result = Result.ACCEPTED
    flags: int = 0
    target_system: int = GCS_SYSTEM_ID
    target_component: int = GCS_COMPONENT_ID

    def to_mavlink(self) -> mav.MAVLink_oceano_path_ack_message:
        return mav.MAVLink_oceano_path_ack_message(
            check_int("target_system", self.target_system, 0, 255),
            check_int("target_component", self.target_component, 0, 255),
            check_int("path_id", self.path_id, 0, 65535),
            check_int("held_first", self.held_first, 0, 65535),
            check_int("held_end", self.held_end, 0, 65535),
            check_int("current_index", self.current_index, 0, 65535),
            check_int("result", int(self.result), 0, 255),
            check_int("flags", self.flags, 0, 255),
        )

    @classmethod
    def from_mavlink(cls, msg: mav.MAVLink_oceano_path_ack_message) -> PathAck:
        try:
            result = Result(msg.result)
        except ValueError:
            raise DialectDecodeError("OCEANO_PATH_ACK", f"unknown result {msg.result}") from None
        return cls(
            msg.path_id,
            msg.held_first,
            msg.held_end,
            msg.current_index,
            result,
            msg.flags,
            msg.target_system,
            msg.target_component,
        )


@dataclass(frozen=True, slots=True)
class DepthCells:
    """A boat's closed survey cells and nadir depth in one ``OCEANO_DEPTH_CELLS`` frame.

    ``report.time_boot_ms`` is the message's; depths are coded at ``depth_step_m`` and the
    min / max spread at ``spread_step_m`` (:mod:`dialect.depth_codec`). :meth:`to_mavlink` packs
    every cell or raises; :func:`dialect.depth_codec.pack` with ``max_bytes`` packs as many as fit.
    Decoded, ``report`` holds the values at the frame's steps (σ with the step's rounding in).
    """

    report: DepthReport
    depth_step_m: float = dc.DEFAULT_DEPTH_STEP_M
    spread_step_m: float = dc.DEFAULT_SPREAD_STEP_M

    def to_mavlink(self) -> mav.MAVLink_oceano_depth_cells_message:
        check_int("time_boot_ms", self.report.time_boot_ms, 0, codec.UINT32_MAX)
        data, n = dc.pack(self.report, self.depth_step_m, self.spread_step_m)
        if n < len(self.report.cells):
            raise BatchOverflowError(
                "cells",
                f"{len(self.report.cells)} cells ({n} fit)",
                f"at most {dc.DEPTH_DATA_BYTES} bytes per frame",
            )
        return mav.MAVLink_oceano_depth_cells_message(
            self.report.time_boot_ms, data.ljust(dc.DEPTH_DATA_BYTES, b"\0")
        )

    @classmethod
    def from_mavlink(cls, msg: mav.MAVLink_oceano_depth_cells_message) -> DepthCells:
        return cls(dc.unpack(msg.time_boot_ms, bytes(msg.data)))


@dataclass(frozen=True, slots=True)
class UplinkAck:
    """A vessel's answer to an origin, guidance or link-plan message."""

    msgid: int
    ref: int
    result: Result
    target_system: int = GCS_SYSTEM_ID
    target_component: int = GCS_COMPONENT_ID

    def to_mavlink(self) -> mav.MAVLink_oceano_ack_message:
        return mav.MAVLink_oceano_ack_message(
            check_int("target_system", self.target_system, 0, 255),
            check_int("target_component", self.target_component, 0, 255),
            check_int("msgid", self.msgid, 0, 2**24 - 1),
            check_int("ref", self.ref, 0, 65535),
            check_int("result", int(self.result), 0, 255),
        )

    @classmethod
    def from_mavlink(cls, msg: mav.MAVLink_oceano_ack_message) -> UplinkAck:
        try:
            result = Result(msg.result)
        except ValueError:
            raise DialectDecodeError("OCEANO_ACK", f"unknown result {msg.result}") from None
        return cls(msg.msgid, msg.ref, result, msg.target_system, msg.target_component)


_FROM_MAVLINK: dict[int, Callable[[Any], OceanoMessage]] = {
    mav.MAVLINK_MSG_ID_OCEANO_SAMPLE: VesselSample.from_mavlink,
    mav.MAVLINK_MSG_ID_OCEANO_SAMPLE_BATCH: SampleBatch.from_mavlink,
    mav.MAVLINK_MSG_ID_OCEANO_ORIGIN: Origin.from_mavlink,
    mav.MAVLINK_MSG_ID_OCEANO_PATH_WINDOW: PathWindow.from_mavlink,
    mav.MAVLINK_MSG_ID_OCEANO_PATH_ACK: PathAck.from_mavlink,
    mav.MAVLINK_MSG_ID_OCEANO_GUIDANCE: Guidance.from_mavlink,
    mav.MAVLINK_MSG_ID_OCEANO_LINK_PLAN: LinkPlan.from_mavlink,
    mav.MAVLINK_MSG_ID_OCEANO_ACK: UplinkAck.from_mavlink,
    mav.MAVLINK_MSG_ID_OCEANO_TELEMETRY: Telemetry.from_mavlink,
    mav.MAVLINK_MSG_ID_OCEANO_JOIN_WINDOW: JoinWindow.from_mavlink,
    mav.MAVLINK_MSG_ID_OCEANO_DEPTH_CELLS: DepthCells.from_mavlink,
}

OCEANO_MESSAGE_IDS = frozenset(_FROM_MAVLINK)
"""Message ids of the oceano dialect (everything else is ``common.xml``)."""

OceanoMessage = (
    VesselSample
    | SampleBatch
    | Telemetry
    | Origin
    | PathWindow
    | PathAck
    | Guidance
    | LinkPlan
    | JoinWindow
    | UplinkAck
    | DepthCells
)


def from_mavlink(msg: mav.MAVLink_message) -> OceanoMessage | None:
    """Typed value of an oceano MAVLink message; ``None`` for a standard message.

    Raises
    ------
    DialectDecodeError
        If the message's packed contents are inconsistent.
    """
    decode = _FROM_MAVLINK.get(msg.get_msgId())
    return decode(msg) if decode is not None else None


__all__ = [
    "GCS_COMPONENT_ID",
    "GCS_SYSTEM_ID",
    "OCEANO_MESSAGE_IDS",
    "VESSEL_COMPONENT_ID",
    "WINDOW_LAST",
    "WINDOW_NEW_PATH",
    "DepthCells",
    "Guidance",
    "GuidanceMode",
    "JoinWindow",
    "LinkPlan",
    "OceanoMessage",
    "Origin",
    "PathAck",
    "PathWindow",
    "Result",
    "SampleBatch",
    "Telemetry",
    "UplinkAck",
    "Valid",
    "VesselSample",
    "from_mavlink",
    "split_batches",
]
