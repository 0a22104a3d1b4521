"""What the GCS sends a vessel, typed: origin, path windows, guidance, link plan, join window.

The dialect's typed messages are split by direction. This module holds the uplink, the GCS's
commands to its boats, each a frozen dataclass with ``to_mavlink`` (checked against the wire's
ranges, :mod:`dialect.fields`) and ``from_mavlink``: :class:`Origin` (the local ENU frame's
WGS-84 origin), :class:`PathWindow` (a window of a path's sub-waypoints), :class:`Guidance` (a
speed and heading reference), :class:`LinkPlan` (a vessel's share of the radio channel) and
:class:`JoinWindow` (where vessels without a slot may ask for one). What a vessel sends back
(its samples, telemetry, depth cells and acks) and the decoding of any oceano message by id are
in :mod:`dialect.messages`, which re-exports these names: import them from there or from the
face, :mod:`dialect`. Units and frames as :mod:`dialect.messages` states them.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from . import codec
from . import telemetry_codec as tc
from ._generated import oceano as mav
from .errors import DialectDecodeError, DialectRangeError
from .fields import (
    VESSEL_COMPONENT_ID,
    WINDOW_LAST,
    WINDOW_NEW_PATH,
    GuidanceMode,
    check_int,
    quantize_int,
)
from .soundings import DEFAULT_CELL_M
from .units import DEG_PER_E7, e7_to_deg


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
            check_int("target_system", self.target_system, 0, 255),
            check_int("target_component", self.target_component, 0, 255),
            quantize_int("lat_deg", self.lat_deg, DEG_PER_E7, -900_000_000, 900_000_000),
            quantize_int("lon_deg", self.lon_deg, DEG_PER_E7, -1_800_000_000, 1_800_000_000),
            quantize_int("alt_m", self.alt_m, 1e-3, -(2**31), 2**31 - 1),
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
            check_int("target_system", self.target_system, 1, 255),
            check_int("target_component", self.target_component, 0, 255),
            check_int("path_id", self.path_id, 1, 65535),
            check_int("first_index", self.first_index, 0, 65535 - len(pts)),
            check_int("flags", self.flags, 0, WINDOW_LAST | WINDOW_NEW_PATH),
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
            check_int("target_system", self.target_system, 1, 255),
            check_int("target_component", self.target_component, 0, 255),
            check_int("mode", int(self.mode), 0, max(GuidanceMode)),
            quantize_int("speed_mps", self.speed_mps, 0.01, -32768, 32767),
            heading,
            quantize_int("valid_s", self.valid_s, 1e-3, 0, 65535),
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
    #: ``slot_start_s``, ``slot_step_s`` apart (0: a slot not addressed; ``slot_step_s`` 0: one
    #: slot they share, parted by the radio's own TDM). See :meth:`for_vessel`.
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
        turn = check_int("depth_turn", depth_turn, 0, 254)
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
            # (slot_step 0: the vessels share one slot, which a radio's own TDM parts: SiK)
            shared = self.slot_step_s == 0
            if (
                not any(order)
                or len(order) > 32
                or not (shared or self.slot_step_s >= self.slot_len_s - 1e-9)
            ):
                raise DialectRangeError(
                    "slot_order",
                    order,
                    "1-32 system ids of slots at least a slot apart, or 0 apart (one slot shared: "
                    "a plan for several vessels)",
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
            check_int("target_system", self.target_system, 0, 255),
            check_int("target_component", self.target_component, 0, 255),
            check_int("plan_id", self.plan_id, 0, 65535),
            quantize_int("sample_rate_hz", self.sample_rate_hz, 0.01, 1, 65535),
            check_int("batch_len", self.batch_len, 1, 255),
            quantize_int("cycle_s", self.cycle_s, 1e-3, 1, 65535),
            quantize_int("slot_start_s", self.slot_start_s, 1e-3, 0, 65535),
            quantize_int("slot_len_s", self.slot_len_s, 1e-3, 1, 65535),
            quantize_int("std_interval_s", self.std_interval_s, 1e-3, 0, 65535),
            bytes(tc.check_steps(self.step_mult)),
            quantize_int("slot_step_s", self.slot_step_s, 1e-3, 0, 65535),
            bytes(check_int("slot_order", s, 0, 255) for s in order).ljust(32, b"\0"),
            0
            if abs(self.cell_m - DEFAULT_CELL_M) < 1e-9
            else quantize_int("cell_m", self.cell_m, 0.1, 1, 65535),
            quantize_int("depth_slot_start_s", self.depth_slot_start_s, 1e-3, 0, 65535),
            quantize_int("depth_slot_len_s", self.depth_slot_len_s, 1e-3, 0, 65535),
        )

    @classmethod
    def from_mavlink(cls, msg: mav.MAVLink_oceano_link_plan_message) -> LinkPlan:
        try:
            steps = tc.check_steps(bytes(msg.step_mult))
        except DialectRangeError as exc:
            raise DialectDecodeError("OCEANO_LINK_PLAN", str(exc)) from None
        order = tuple(bytes(msg.slot_order).rstrip(b"\0")) if msg.target_system == 0 else ()
        if msg.target_system == 0 and (not order or 0 < msg.slot_step_ms < msg.slot_len_ms):
            raise DialectDecodeError(
                "OCEANO_LINK_PLAN",
                "a plan for several vessels (target_system 0) needs "
                "a slot_order and a slot_step_ms of at least slot_len_ms (or 0: a shared slot)",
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
        ids = bytes(check_int(f"joined[{i}]", s, 1, 255) for i, s in enumerate(self.joined))
        gone = bytes(check_int(f"released[{i}]", s, 1, 255) for i, s in enumerate(self.released))
        return mav.MAVLink_oceano_join_window_message(
            0,
            0,
            check_int("plan_id", self.plan_id, 0, 65535),
            quantize_int("start_s", self.start_s, 1e-3, 0, 65535),
            check_int("minislots", self.minislots, 0, 255),
            quantize_int("minislot_s", self.minislot_s, 1e-3, 0, 255),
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


__all__ = ["Guidance", "JoinWindow", "LinkPlan", "Origin", "PathWindow"]
