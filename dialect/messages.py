"""Typed, immutable vessel samples and uplink commands, and their MAVLink messages.

These are what the rest of Oceano handles; MAVLink message objects appear only at the edge
(:meth:`to_mavlink` / :func:`from_mavlink`). Units are SI and frames explicit: positions local
ENU metres from the mission origin, headings ENU yaw in radians (counter-clockwise from east),
accelerations in the body frame (x forward, y to port).

NaN and validity: a measurement whose validity bit is clear is not encoded (it costs nothing
in a batch) and decodes as NaN. A set bit with a non-finite or out-of-range value is refused
with :class:`~dialect.errors.DialectRangeError`; :meth:`VesselSample.from_readings` clears the
bit of every non-finite reading for a caller that has NaN for "no reading".
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from . import codec
from . import depth_codec as dc
from . import telemetry_codec as tc
from ._generated import oceano as mav
from .errors import BatchOverflowError, DialectDecodeError, DialectRangeError
from .soundings import DEFAULT_CELL_M, DepthReport
from .units import DEG_PER_E7, e7_to_deg

GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = mav.MAV_COMP_ID_MISSIONPLANNER
VESSEL_COMPONENT_ID = mav.MAV_COMP_ID_AUTOPILOT1


class Valid(enum.IntFlag):
    """Validity bits of a sample (``OCEANO_VALID``), in measurement order."""

    X = mav.OCEANO_VALID_X
    Y = mav.OCEANO_VALID_Y
    VX = mav.OCEANO_VALID_VX
    VY = mav.OCEANO_VALID_VY
    AX = mav.OCEANO_VALID_AX
    AY = mav.OCEANO_VALID_AY
    HEADING = mav.OCEANO_VALID_HEADING
    YAW_RATE = mav.OCEANO_VALID_YAW_RATE
    ALL = 0xFF
    NONE = 0


class Result(enum.IntEnum):
    """``OCEANO_RESULT``: the answer to an uplink message."""

    ACCEPTED = mav.OCEANO_RESULT_ACCEPTED
    GAP = mav.OCEANO_RESULT_GAP
    UNKNOWN_PATH = mav.OCEANO_RESULT_UNKNOWN_PATH
    INVALID = mav.OCEANO_RESULT_INVALID
    FULL = mav.OCEANO_RESULT_FULL
    DENIED = mav.OCEANO_RESULT_DENIED


class GuidanceMode(enum.IntEnum):
    """``OCEANO_GUIDANCE_MODE``."""

    PATH = mav.OCEANO_GUIDANCE_MODE_PATH
    DIRECT = mav.OCEANO_GUIDANCE_MODE_DIRECT
    HOLD = mav.OCEANO_GUIDANCE_MODE_HOLD


WINDOW_LAST = mav.OCEANO_WINDOW_FLAGS_LAST
WINDOW_NEW_PATH = mav.OCEANO_WINDOW_FLAGS_NEW_PATH


def _check_int(name: str, value: int, lo: int, hi: int) -> int:
    if not isinstance(value, (int, np.integer)) or not lo <= value <= hi:
        raise DialectRangeError(name, value, f"an integer in [{lo}, {hi}]")
    return int(value)


def _quantize_int(name: str, value: float, step: float, lo: int, hi: int) -> int:
    if not math.isfinite(value):
        raise DialectRangeError(name, value, "a finite number")
    q = math.floor(value / step + 0.5)
    if not lo <= q <= hi:
        raise DialectRangeError(
            name, value, f"[{lo * step:.6g}, {hi * step:.6g}] in steps of {step:.6g}"
        )
    return q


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
        _check_int("time_boot_ms", self.time_boot_ms, 0, codec.UINT32_MAX)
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
    _check_int("batch_len", batch_len, 1, 255)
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
            _check_int("time_boot_ms", s.time_boot_ms, 0, codec.UINT32_MAX)
            _check_int("valid", int(s.valid), 0, codec.ALL_VALID)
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
class Origin:
    """Mission origin that local ENU coordinates refer to (WGS-84)."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0
    target_system: int = 0
    target_component: int = 0

    def to_mavlink(self) -> mav.MAVLink_oceano_origin_message:
        return mav.MAVLink_oceano_origin_message(
            _check_int("target_system", self.target_system, 0, 255),
            _check_int("target_component", self.target_component, 0, 255),
            _quantize_int("lat_deg", self.lat_deg, DEG_PER_E7, -900_000_000, 900_000_000),
            _quantize_int("lon_deg", self.lon_deg, DEG_PER_E7, -1_800_000_000, 1_800_000_000),
            _quantize_int("alt_m", self.alt_m, 1e-3, -(2**31), 2**31 - 1),
        )

    @classmethod
    def from_mavlink(cls, msg: mav.MAVLink_oceano_origin_message) -> Origin:
        return cls(
            e7_to_deg(msg.latitude),
            e7_to_deg(msg.longitude),
            msg.altitude * 1e-3,
            msg.target_system,
            msg.target_component,
        )


@dataclass(frozen=True)
class PathWindow:
    """A window of consecutive sub-waypoints of one path (local ENU).

    Attributes
    ----------
    path_id : int
        Path number, 1..65535 (0 means "no path").
    first_index : int
        Index of the first point in the path.
    points : numpy.ndarray
        Shape (n, 3): x m, y m, speed reference m/s; 1 <= n <= ``codec.WINDOW_MAX_POINTS`` (40).
    flags : int
        ``WINDOW_LAST`` / ``WINDOW_NEW_PATH`` bits.
    """

    target_system: int
    path_id: int
    first_index: int
    points: np.ndarray = field(repr=False)
    flags: int = 0
    target_component: int = VESSEL_COMPONENT_ID

    @property
    def end_index(self) -> int:
        """One past the index of the window's last point."""
        return self.first_index + len(self.points)

    @property
    def last(self) -> bool:
        return bool(self.flags & WINDOW_LAST)

    def to_mavlink(self) -> mav.MAVLink_oceano_path_window_message:
        pts = np.asarray(self.points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise DialectRangeError(
                "points", pts.shape, "an array of shape (n, 3): x m, y m, speed m/s"
            )
        x0, y0, packed = codec.pack_window_points(pts[:, 0], pts[:, 1], pts[:, 2])
        return mav.MAVLink_oceano_path_window_message(
            _check_int("target_system", self.target_system, 1, 255),
            _check_int("target_component", self.target_component, 0, 255),
            _check_int("path_id", self.path_id, 1, 65535),
            _check_int("first_index", self.first_index, 0, 65535 - len(pts)),
            _check_int("flags", self.flags, 0, WINDOW_LAST | WINDOW_NEW_PATH),
            x0,
            y0,
            len(pts),
            packed.ljust(codec.WINDOW_MAX_POINTS * codec.WINDOW_POINT_BYTES, b"\0"),
        )

    @classmethod
    def from_mavlink(cls, msg: mav.MAVLink_oceano_path_window_message) -> PathWindow:
        pts = codec.unpack_window_points(msg.x, msg.y, msg.count, bytes(msg.points))
        return cls(
            msg.target_system, msg.path_id, msg.first_index, pts, msg.flags, msg.target_component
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
            _check_int("target_system", self.target_system, 0, 255),
            _check_int("target_component", self.target_component, 0, 255),
            _check_int("path_id", self.path_id, 0, 65535),
            _check_int("held_first", self.held_first, 0, 65535),
            _check_int("held_end", self.held_end, 0, 65535),
            _check_int("current_index", self.current_index, 0, 65535),
            _check_int("result", int(self.result), 0, 255),
            _check_int("flags", self.flags, 0, 255),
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
class Guidance:
    """Speed and heading reference, valid for ``valid_s`` seconds after reception."""

    target_system: int
    mode: GuidanceMode
    speed_mps: float = 0.0
    heading_rad: float = 0.0
    valid_s: float = 1.0
    target_component: int = VESSEL_COMPONENT_ID

    def to_mavlink(self) -> mav.MAVLink_oceano_guidance_message:
        heading = codec.SAMPLE_FIELDS[6].quantize(self.heading_rad, "heading_rad")
        return mav.MAVLink_oceano_guidance_message(
            _check_int("target_system", self.target_system, 1, 255),
            _check_int("target_component", self.target_component, 0, 255),
            _check_int("mode", int(self.mode), 0, max(GuidanceMode)),
            _quantize_int("speed_mps", self.speed_mps, 0.01, -32768, 32767),
            heading,
            _quantize_int("valid_s", self.valid_s, 1e-3, 0, 65535),
        )

    @classmethod
    def from_mavlink(cls, msg: mav.MAVLink_oceano_guidance_message) -> Guidance:
        try:
            mode = GuidanceMode(msg.mode)
        except ValueError:
            raise DialectDecodeError("OCEANO_GUIDANCE", f"unknown mode {msg.mode}") from None
        if msg.heading >= codec.HEADING_COUNTS:
            raise DialectDecodeError(
                "OCEANO_GUIDANCE", f"heading {msg.heading} cdeg outside [0, 36000)"
            )
        return cls(
            msg.target_system,
            mode,
            msg.speed * 0.01,
            codec.SAMPLE_FIELDS[6].dequantize(msg.heading),
            msg.valid_ms * 1e-3,
            msg.target_component,
        )


@dataclass(frozen=True, slots=True)
class LinkPlan:
    """A vessel's share of the radio channel (a slot of a time-division cycle).

    Times are seconds; the cycle starts when the vessel hears the GCS HEARTBEAT beacon.
    """

    target_system: int
    plan_id: int
    sample_rate_hz: float
    batch_len: int
    cycle_s: float
    slot_start_s: float
    slot_len_s: float
    std_interval_s: float = 0.0
    target_component: int = VESSEL_COMPONENT_ID
    #: Step multiples of the coarse telemetry (:func:`dialect.telemetry_codec.steps_for_sigma`).
    step_mult: tuple[int, ...] = tc.FULL_STEPS
    #: A plan for several vessels (``target_system`` 0): the system ids of consecutive slots from
    #: ``slot_start_s``, ``slot_step_s`` apart (0: a slot not addressed). See :meth:`for_vessel`.
    slot_step_s: float = 0.0
    slot_order: tuple[int, ...] = ()
    #: The survey lattice's cell size (m) the vessel grids its soundings in (``cell_dm``).
    cell_m: float = DEFAULT_CELL_M
    #: The channel's shared depth slot (s from the beacon, as the vessel slot; length 0: none):
    #: one OCEANO_DEPTH_CELLS frame a cycle, sent by the vessel the cycle's beacon names
    #: (:func:`beacon_custom_mode`).
    depth_slot_start_s: float = 0.0
    depth_slot_len_s: float = 0.0

    @staticmethod
    def beacon_mode(cycle_s: float, depth_turn: int | None = None) -> int:
        """The GCS beacon's (HEARTBEAT's) ``custom_mode``: the cycle in force (ms), and on a channel
        with a depth slot the system id whose turn it is this cycle in bits 16-23 (0: nobody's;
        None: no depth slot, the cycle alone, as before the depth slot)."""
        if depth_turn is None:
            return min(0xFFFFFFFF, round(cycle_s * 1000))
        turn = _check_int("depth_turn", depth_turn, 0, 254)
        return min(0xFFFF, round(cycle_s * 1000)) | turn << 16

    @staticmethod
    def beacon_fields(custom_mode: int) -> tuple[int, int]:
        """(cycle ms, depth turn's system id or 0) of a beacon's ``custom_mode``
        (:meth:`beacon_mode`)."""
        return custom_mode & 0xFFFF, (custom_mode >> 16) & 0xFF

    def for_vessel(self, sysid: int) -> LinkPlan | None:
        """This plan as vessel ``sysid``'s own (None: it does not address the vessel)."""
        if self.target_system != 0:
            return self if self.target_system == sysid else None
        if sysid == 0 or sysid not in self.slot_order:
            return None
        k = self.slot_order.index(sysid)
        return replace(
            self,
            target_system=sysid,
            slot_start_s=round(self.slot_start_s + k * self.slot_step_s, 3),
            slot_step_s=0.0,
            slot_order=(),
        )

    def to_mavlink(self) -> mav.MAVLink_oceano_link_plan_message:
        order = tuple(self.slot_order)
        if self.target_system == 0:
            if not any(order) or len(order) > 32 or self.slot_step_s < self.slot_len_s - 1e-9:
                raise DialectRangeError(
                    "slot_order",
                    order,
                    "1-32 system ids of slots at least a slot apart (a plan for several vessels)",
                )
            last = max(k for k, s in enumerate(order) if s)
            end = self.slot_start_s + last * self.slot_step_s + self.slot_len_s
        else:
            if order:
                raise DialectRangeError(
                    "slot_order", order, "empty for a vessel's own plan (target_system > 0)"
                )
            end = self.slot_start_s + self.slot_len_s
        if end > self.cycle_s + 1e-9:
            raise DialectRangeError(
                "slot_start_s",
                self.slot_start_s,
                f"slots that end within the cycle of {self.cycle_s} s",
            )
        if self.depth_slot_len_s and self.depth_slot_start_s + self.depth_slot_len_s > (
            self.cycle_s + 1e-9
        ):
            raise DialectRangeError(
                "depth_slot_start_s",
                self.depth_slot_start_s,
                f"a depth slot that ends within the cycle of {self.cycle_s} s",
            )
        return mav.MAVLink_oceano_link_plan_message(
            _check_int("target_system", self.target_system, 0, 255),
            _check_int("target_component", self.target_component, 0, 255),
            _check_int("plan_id", self.plan_id, 0, 65535),
            _quantize_int("sample_rate_hz", self.sample_rate_hz, 0.01, 1, 65535),
            _check_int("batch_len", self.batch_len, 1, 255),
            _quantize_int("cycle_s", self.cycle_s, 1e-3, 1, 65535),
            _quantize_int("slot_start_s", self.slot_start_s, 1e-3, 0, 65535),
            _quantize_int("slot_len_s", self.slot_len_s, 1e-3, 1, 65535),
            _quantize_int("std_interval_s", self.std_interval_s, 1e-3, 0, 65535),
            bytes(tc.check_steps(self.step_mult)),
            _quantize_int("slot_step_s", self.slot_step_s, 1e-3, 0, 65535),
            bytes(_check_int("slot_order", s, 0, 255) for s in order).ljust(32, b"\0"),
            0
            if abs(self.cell_m - DEFAULT_CELL_M) < 1e-9
            else _quantize_int("cell_m", self.cell_m, 0.1, 1, 65535),
            _quantize_int("depth_slot_start_s", self.depth_slot_start_s, 1e-3, 0, 65535),
            _quantize_int("depth_slot_len_s", self.depth_slot_len_s, 1e-3, 0, 65535),
        )

    @classmethod
    def from_mavlink(cls, msg: mav.MAVLink_oceano_link_plan_message) -> LinkPlan:
        try:
            steps = tc.check_steps(bytes(msg.step_mult))
        except DialectRangeError as exc:
            raise DialectDecodeError("OCEANO_LINK_PLAN", str(exc)) from None
        order = tuple(bytes(msg.slot_order).rstrip(b"\0")) if msg.target_system == 0 else ()
        if msg.target_system == 0 and (not order or msg.slot_step_ms < msg.slot_len_ms):
            raise DialectDecodeError(
                "OCEANO_LINK_PLAN",
                "a plan for several vessels (target_system 0) needs "
                "a slot_order and a slot_step_ms of at least slot_len_ms",
            )
        return cls(
            msg.target_system,
            msg.plan_id,
            msg.sample_rate * 0.01,
            msg.batch_len,
            msg.cycle_ms * 1e-3,
            msg.slot_start_ms * 1e-3,
            msg.slot_len_ms * 1e-3,
            msg.std_interval_ms * 1e-3,
            msg.target_component,
            steps,
            msg.slot_step_ms * 1e-3 if order else 0.0,
            order,
            msg.cell_dm * 0.1 if msg.cell_dm else DEFAULT_CELL_M,
            msg.depth_slot_start_ms * 1e-3,
            msg.depth_slot_len_ms * 1e-3,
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
        _check_int("time_boot_ms", self.report.time_boot_ms, 0, codec.UINT32_MAX)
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
class JoinWindow:
    """Where vessels without a slot may ask for one this cycle, and who has been given one.

    Times are seconds from the start of the cycle (the beacon); ``minislots`` 0: no window.
    """

    plan_id: int
    start_s: float
    minislots: int
    minislot_s: float
    joined: tuple[int, ...] = ()
    #: Vessels whose slot was released: one that still holds a slot drops it and asks again.
    released: tuple[int, ...] = ()

    def to_mavlink(self) -> mav.MAVLink_oceano_join_window_message:
        for name, listed, most in (("joined", self.joined, 32), ("released", self.released, 16)):
            if len(listed) > most:
                raise DialectRangeError(name, len(listed), f"at most {most} system ids")
        ids = bytes(_check_int(f"joined[{i}]", s, 1, 255) for i, s in enumerate(self.joined))
        gone = bytes(_check_int(f"released[{i}]", s, 1, 255) for i, s in enumerate(self.released))
        return mav.MAVLink_oceano_join_window_message(
            0,
            0,
            _check_int("plan_id", self.plan_id, 0, 65535),
            _quantize_int("start_s", self.start_s, 1e-3, 0, 65535),
            _check_int("minislots", self.minislots, 0, 255),
            _quantize_int("minislot_s", self.minislot_s, 1e-3, 0, 255),
            ids.ljust(32, b"\0"),
            gone.ljust(16, b"\0"),
        )

    @classmethod
    def from_mavlink(cls, msg: mav.MAVLink_oceano_join_window_message) -> JoinWindow:
        def listed(raw: bytes) -> tuple[int, ...]:
            return tuple(raw[: raw.index(0)] if 0 in raw else raw)

        return cls(
            msg.plan_id,
            msg.start_ms * 1e-3,
            msg.minislots,
            msg.minislot_ms * 1e-3,
            listed(bytes(msg.joined)),
            listed(bytes(msg.released)),
        )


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
            _check_int("target_system", self.target_system, 0, 255),
            _check_int("target_component", self.target_component, 0, 255),
            _check_int("msgid", self.msgid, 0, 2**24 - 1),
            _check_int("ref", self.ref, 0, 65535),
            _check_int("result", int(self.result), 0, 255),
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
