"""Fixed-point codecs and bit packing for the oceano dialect.

A vessel sample is eight measurements plus a validity byte. Standard MAVLink types would
spend 25 bytes on it; packed at exactly the resolution the estimator needs it takes 16. A
batch codes every sample after the first as the difference to the sample before it, each
field with the fewest bits that hold the largest difference in that batch, so a batch of
samples of a boat moving at survey speed costs about half a full sample each.

Bit streams are little-endian: the first field occupies the lowest bits of byte 0. The C
implementation in ``dialect/c/oceano_codec.h`` packs the same layout bit for bit.

Layout of a packed sample (128 bits, :data:`SAMPLE_FIELDS` order)::

    x, y            22 bit signed, 1 cm         (+-20 971.51 m)
    vx, vy          12 bit signed, 1 cm/s       (+-20.47 m/s)
    ax, ay (body)   11 bit signed, 2 cm/s^2     (+-20.46 m/s^2)
    heading         16 bit, 0.01 deg, 0..35999  (ENU yaw, wraps)
    yaw rate        14 bit signed, 0.5 mrad/s   (+-4.0955 rad/s)
    validity         8 bit, OCEANO_VALID bits

Layout of a batch of ``count`` samples: the first sample as above (its time is the
message's ``time_boot_ms``); then, when ``count > 1``, nine 5-bit widths (time step, then the
eight fields in order), one bit that says the validity byte is the same for every sample,
and for every further sample: its validity byte (unless constant), its time step in ms
(unsigned, width 0), and the eight signed differences to the sample before (heading
differences wrapped to [-18000, 18000)). A field whose validity bit is clear repeats the
previous value (difference 0) and decodes as NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import BatchOverflowError, DialectDecodeError, DialectRangeError
from .wrap import UINT32_RANGE, serial_delta

HEADING_STEP_RAD = math.pi / 18000.0
HEADING_COUNTS = 36000
UINT32_MAX = 0xFFFFFFFF
BATCH_DATA_BYTES = 240
WINDOW_MAX_POINTS = 40
WINDOW_POINT_BYTES = 5
WINDOW_SPEED_STEP_MPS = 0.05
WIDTH_BITS = 5


@dataclass(frozen=True)
class FixedField:
    """A quantity stored as an integer count of ``step`` in ``bits`` bits.

    Parameters
    ----------
    name : str
        Field name as it appears in errors (with its unit, e.g. ``"x_m"``).
    bits : int
        Width on the wire.
    step : float
        Physical value of one count (SI units).
    wrap : int
        0 for a signed two's-complement field; else the modulus of an unsigned angle field
        (the value is wrapped into ``[0, wrap)`` counts, never refused for its size).
    """

    name: str
    bits: int
    step: float
    wrap: int = 0

    @property
    def lo(self) -> int:
        return 0 if self.wrap else -(1 << (self.bits - 1))

    @property
    def hi(self) -> int:
        return self.wrap - 1 if self.wrap else (1 << (self.bits - 1)) - 1

    def quantize(self, value: float, field: str | None = None) -> int:
        """Count nearest to ``value`` (ties away from -inf, as ``floor(v/step + 0.5)`` in C).

        Raises
        ------
        DialectRangeError
            If ``value`` is not finite or outside the representable range.
        """
        name = field or self.name
        if not math.isfinite(value):
            raise DialectRangeError(name, value, "a finite number (clear the validity bit instead)")
        q = math.floor(value / self.step + 0.5)
        if self.wrap:
            return q % self.wrap
        if q < self.lo or q > self.hi:
            raise DialectRangeError(
                name,
                value,
                f"[{self.lo * self.step:.6g}, {self.hi * self.step:.6g}]"
                f" in steps of {self.step:.6g}",
            )
        return q

    def dequantize(self, q: int) -> float:
        if self.wrap:
            angle = q * self.step
            return angle - 2 * math.pi if angle > math.pi else angle
        return q * self.step

    def to_raw(self, q: int) -> int:
        """Count as the unsigned bit pattern stored on the wire."""
        return q & ((1 << self.bits) - 1)

    def from_raw(self, raw: int) -> int:
        if self.wrap:
            return raw
        return raw - (1 << self.bits) if raw & (1 << (self.bits - 1)) else raw


SAMPLE_FIELDS: tuple[FixedField, ...] = (
    FixedField("x_m", 22, 0.01),
    FixedField("y_m", 22, 0.01),
    FixedField("vx_mps", 12, 0.01),
    FixedField("vy_mps", 12, 0.01),
    FixedField("ax_body_mps2", 11, 0.02),
    FixedField("ay_body_mps2", 11, 0.02),
    FixedField("heading_rad", 16, HEADING_STEP_RAD, wrap=HEADING_COUNTS),
    FixedField("yaw_rate_radps", 14, 0.0005),
)
"""The eight measurements of a sample in wire order: validity bit ``i`` is field ``i``."""

FIELD_NAMES: tuple[str, ...] = tuple(f.name for f in SAMPLE_FIELDS)
# (name, step, wrap, lo, hi) of each field, looked up once: decoding runs per received sample
_DECODE = tuple((f.name, f.step, f.wrap, f.lo, f.hi) for f in SAMPLE_FIELDS)
_TWO_PI = 2 * math.pi
SAMPLE_STATE_BYTES = 16
ALL_VALID = 0xFF


class BitWriter:
    """Append unsigned integers of given widths to a little-endian bit stream."""

    __slots__ = ("_acc", "_pos")

    def __init__(self) -> None:
        self._acc = 0
        self._pos = 0

    def put(self, raw: int, bits: int) -> None:
        if bits:
            self._acc |= (raw & ((1 << bits) - 1)) << self._pos
            self._pos += bits

    def put_signed(self, value: int, bits: int) -> None:
        self.put(value & ((1 << bits) - 1) if bits else 0, bits)

    @property
    def bit_length(self) -> int:
        return self._pos

    def to_bytes(self) -> bytes:
        return self._acc.to_bytes((self._pos + 7) // 8, "little")


class BitReader:
    """Read unsigned integers of given widths from a little-endian bit stream."""

    __slots__ = ("_acc", "_len", "_pos")

    def __init__(self, data: bytes) -> None:
        self._acc = int.from_bytes(data, "little")
        self._pos = 0
        self._len = len(data) * 8

    def get(self, bits: int) -> int:
        if self._pos + bits > self._len:
            raise DialectDecodeError(
                "bit stream", f"needs {self._pos + bits} bits, has {self._len}"
            )
        raw = (self._acc >> self._pos) & ((1 << bits) - 1)
        self._pos += bits
        return raw

    def get_signed(self, bits: int) -> int:
        if bits == 0:
            return 0
        raw = self.get(bits)
        return raw - (1 << bits) if raw & (1 << (bits - 1)) else raw


def quantize_sample(values: tuple[float, ...], valid: int) -> tuple[int, ...]:
    """Counts of the eight measurements; an invalid measurement counts 0.

    Raises
    ------
    DialectRangeError
        For a valid measurement that is not finite or out of range.
    """
    if not 0 <= valid <= ALL_VALID:
        raise DialectRangeError("valid", valid, "a bitmask in [0, 255]")
    return tuple(
        f.quantize(v) if valid >> i & 1 else 0
        for i, (f, v) in enumerate(zip(SAMPLE_FIELDS, values))
    )


def dequantize_sample(counts: tuple[int, ...], valid: int) -> tuple[float, ...]:
    """Physical values of the counts; NaN where the validity bit is clear."""
    return tuple(
        (q * step - _TWO_PI if wrap and q * step > math.pi else q * step)
        if valid >> i & 1
        else math.nan
        for i, ((_, step, wrap, _, _), q) in enumerate(zip(_DECODE, counts))
    )


def _write_state(w: BitWriter, counts: tuple[int, ...], valid: int) -> None:
    for f, q in zip(SAMPLE_FIELDS, counts):
        w.put(f.to_raw(q), f.bits)
    w.put(valid, 8)


def _read_state(r: BitReader) -> tuple[tuple[int, ...], int]:
    counts = []
    for f in SAMPLE_FIELDS:
        q = f.from_raw(r.get(f.bits))
        if f.wrap and q >= f.wrap:
            raise DialectDecodeError("OCEANO_SAMPLE", f"{f.name} count {q} outside [0, {f.wrap})")
        counts.append(q)
    return tuple(counts), r.get(8)


def pack_state(counts: tuple[int, ...], valid: int) -> bytes:
    """The 16-byte packed state of one sample from its counts."""
    w = BitWriter()
    _write_state(w, counts, valid)
    return w.to_bytes()


def unpack_state(state: bytes) -> tuple[tuple[int, ...], int]:
    """Counts and validity byte of a 16-byte packed state."""
    return _read_state(BitReader(bytes(state)))


def _signed_width(values: list[int]) -> int:
    """Fewest bits of a two's-complement field that hold every value (0 when all are 0)."""
    width = 0
    for v in values:
        need = (v.bit_length() + 1) if v >= 0 else ((-v - 1).bit_length() + 1)
        if v and need > width:
            width = need
    return width


def _wrap_heading_delta(d: int) -> int:
    return (d + HEADING_COUNTS // 2) % HEADING_COUNTS - HEADING_COUNTS // 2


def pack_batch(times_ms: list[int], counts: list[tuple[int, ...]], valids: list[int]) -> bytes:
    """Packed data of a batch (without its trailing zero padding).

    Parameters
    ----------
    times_ms : list of int
        Sample times, non-decreasing, each in [0, 2**32 - 1].
    counts : list of tuple of int
        Counts of each sample (from :func:`quantize_sample`).
    valids : list of int
        Validity byte of each sample.

    Raises
    ------
    DialectRangeError
        If time goes backwards.
    BatchOverflowError
        If the packed batch exceeds the 240 bytes of one frame.
    """
    n = len(counts)
    w = BitWriter()
    _write_state(w, counts[0], valids[0])
    if n > 1:
        # Invalid fields repeat the previous count so they cost nothing in the differences.
        prev = list(counts[0])
        columns: list[list[int]] = [[] for _ in range(1 + len(SAMPLE_FIELDS))]
        for k in range(1, n):
            dt = serial_delta(
                times_ms[k], times_ms[k - 1], UINT32_RANGE
            )  # over the wrap: a step on
            if dt < 0:
                raise DialectRangeError(
                    f"samples[{k}].time_boot_ms",
                    times_ms[k],
                    f">= {times_ms[k - 1]} (the sample before it)",
                )
            columns[0].append(dt)
            for i, f in enumerate(SAMPLE_FIELDS):
                q = counts[k][i] if valids[k] >> i & 1 else prev[i]
                d = q - prev[i]
                columns[i + 1].append(_wrap_heading_delta(d) if f.wrap else d)
                prev[i] = q
        widths = [max(dt.bit_length() for dt in columns[0])] + [
            _signed_width(c) for c in columns[1:]
        ]
        for width in widths:
            w.put(width, WIDTH_BITS)
        constant = all(v == valids[0] for v in valids)
        w.put(1 if constant else 0, 1)
        for k in range(n - 1):
            if not constant:
                w.put(valids[k + 1], 8)
            w.put(columns[0][k], widths[0])
            for i in range(len(SAMPLE_FIELDS)):
                w.put_signed(columns[i + 1][k], widths[i + 1])
    data = w.to_bytes()
    if len(data) > BATCH_DATA_BYTES:
        raise BatchOverflowError(
            "samples",
            f"{n} samples packing to {len(data)} bytes",
            f"at most {BATCH_DATA_BYTES} bytes per batch",
        )
    return data


def unpack_batch(
    time0_ms: int, count: int, data: bytes
) -> tuple[list[int], list[tuple[int, ...]], list[int]]:
    """Times, counts and validity bytes of every sample of a packed batch.

    Raises
    ------
    DialectDecodeError
        If the stream is too short for ``count`` samples or decodes to out-of-range values.
    """
    if count < 1:
        raise DialectDecodeError("OCEANO_SAMPLE_BATCH", f"count {count} < 1")
    r = BitReader(bytes(data))
    first, valid0 = _read_state(r)
    times, counts, valids = [time0_ms], [first], [valid0]
    if count > 1:
        widths = [r.get(WIDTH_BITS) for _ in range(1 + len(SAMPLE_FIELDS))]
        constant = r.get(1)
        prev = list(first)
        t = time0_ms
        for _ in range(count - 1):
            valid = valid0 if constant else r.get(8)
            t = (t + r.get(widths[0])) % UINT32_RANGE  # time_boot_ms wraps after 49.7 days
            for i, (name, _, wrap, lo, hi) in enumerate(_DECODE):
                q = prev[i] + r.get_signed(widths[i + 1])
                if wrap:
                    q %= wrap
                elif not lo <= q <= hi:
                    raise DialectDecodeError(
                        "OCEANO_SAMPLE_BATCH", f"{name} count {q} outside [{lo}, {hi}]"
                    )
                prev[i] = q
            times.append(t)
            counts.append(tuple(prev))
            valids.append(valid)
    return times, counts, valids


_SPEED_FIELD = FixedField("speed_mps", 9, WINDOW_SPEED_STEP_MPS)  # range checked below, 0..255
_POINT_FIELD = FixedField("x_m", 32, 0.01)


def pack_window_points(
    x_m: np.ndarray, y_m: np.ndarray, speed_mps: np.ndarray
) -> tuple[int, int, bytes]:
    """First point's absolute counts and the packed per-point bytes of a window.

    Returns
    -------
    x0_cm, y0_cm : int
        First point, centimetres (local ENU).
    points : bytes
        ``5 * len(x_m)`` bytes: int16 dx cm, int16 dy cm, uint8 speed in 5 cm/s per point.
    """
    n = len(x_m)
    if not 1 <= n <= WINDOW_MAX_POINTS:
        raise DialectRangeError("points", n, f"1 to {WINDOW_MAX_POINTS} points per window")
    out = bytearray()
    prev_x = prev_y = 0
    x0 = y0 = 0
    for i in range(n):
        qx = _POINT_FIELD.quantize(float(x_m[i]), f"points[{i}].x_m")
        qy = _POINT_FIELD.quantize(float(y_m[i]), f"points[{i}].y_m")
        v = float(speed_mps[i])
        if not math.isfinite(v) or v < 0:
            raise DialectRangeError(
                f"points[{i}].speed_mps", v, f"[0, {255 * WINDOW_SPEED_STEP_MPS}]"
            )
        qv = _SPEED_FIELD.quantize(v, f"points[{i}].speed_mps")
        if qv > 255:
            raise DialectRangeError(
                f"points[{i}].speed_mps", v, f"[0, {255 * WINDOW_SPEED_STEP_MPS}]"
            )
        if i == 0:
            x0, y0 = qx, qy
            dx = dy = 0
        else:
            dx, dy = qx - prev_x, qy - prev_y
            for name, d in (("dx", dx), ("dy", dy)):
                if not -32768 <= d <= 32767:
                    raise DialectRangeError(
                        f"points[{i}].{name}_m",
                        d / 100,
                        "[-327.68, 327.67] m from the point before",
                    )
        prev_x, prev_y = qx, qy
        out += (
            dx.to_bytes(2, "little", signed=True)
            + dy.to_bytes(2, "little", signed=True)
            + bytes((qv,))
        )
    return x0, y0, bytes(out)


def unpack_window_points(x0_cm: int, y0_cm: int, count: int, points: bytes) -> np.ndarray:
    """Points of a window as an array of shape (count, 3): x m, y m, speed m/s."""
    if not 1 <= count <= WINDOW_MAX_POINTS:
        raise DialectDecodeError(
            "OCEANO_PATH_WINDOW", f"count {count} outside [1, {WINDOW_MAX_POINTS}]"
        )
    raw = np.frombuffer(
        bytes(points[: count * WINDOW_POINT_BYTES]).ljust(count * WINDOW_POINT_BYTES, b"\0"),
        dtype=np.dtype([("dx", "<i2"), ("dy", "<i2"), ("v", "u1")]),
    )
    xs = x0_cm + np.cumsum(raw["dx"].astype(np.int64))
    ys = y0_cm + np.cumsum(raw["dy"].astype(np.int64))
    return np.column_stack((xs * 0.01, ys * 0.01, raw["v"] * WINDOW_SPEED_STEP_MPS))
