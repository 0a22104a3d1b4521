"""The dense telemetry frame: status and samples at the noise's step, residuals, Rice codes.

One ``OCEANO_TELEMETRY`` frame carries what a vessel says in a cycle of the link plan: its
status (what a HEARTBEAT and an OCEANO_PATH_ACK would say) and its samples. Three things make
it dense:

* **Steps tied to the noise.** Each measurement is quantised with a step that is a whole
  multiple ``mult`` of its OCEANO_SAMPLE resolution (:data:`codec.SAMPLE_FIELDS`), chosen by
  :func:`steps_for_sigma` as about a quarter of the sensor's 1-sigma noise: the rounding then
  adds ``step**2 / 12 = sigma**2 / 192`` (0.5 %) to the variance, where a 1 cm step on a 0.5 m
  GNSS spends six bits a sample on noise the filter averages away. The link plan carries the
  multiples; the frame says with one bit whether it uses them ("coarse") or full resolution.
* **Residuals against a prediction both ends compute**, in integer counts so that C and Python
  agree bit for bit: position moves by the previous sample's velocity over the time step,
  heading turns by the previous yaw rate, every other field holds. What is left is mostly the
  sensors' noise.
* **Rice codes** of the zig-zagged residuals, one parameter ``k`` (3 bits) per field and frame,
  chosen by the encoder as the one that codes the frame's residuals in the fewest bits; a
  quotient of :data:`RICE_LIMIT` or more escapes to 34 raw bits, so a glitch costs a few bytes
  instead of a run of ones.

Layout (little-endian bit stream, as :mod:`dialect.codec`; the first sample's time is the
message's ``time_boot_ms``)::

    count - 1                     Rice k=3
    mode, armed, failsafe         5 + 1 + 1 bit (ArduPilot Rover mode number)
    coarse, path                  1 + 1 bit
    [path] path_id, current_index 16 + 16 bit
           held_end - current     Rice(zigzag) k=4
           last                   1 bit (OCEANO_WINDOW_FLAGS_LAST)
    valid of sample 0             8 bit
    each valid field of sample 0  heading: its count in width(heading, mult) bits; the others
                                  Rice(zigzag(count)), k = width(field, mult) - FIRST_DROP
                                  (a count within 1/16 of the field's range for x, y, vx, vy,
                                  1/512 for ax, ay, yaw rate, costs fewer bits than its width)
    [count > 1]
      valid constant              1 bit
      k of the time step, k of each of the 8 fields   9 x 3 bit
      each further sample:  [valid 8 bit unless constant]
                            time step: first Rice k=7 of dt, then Rice(zigzag(dt - dt_before))
                            each valid field: Rice(zigzag(count - prediction))

An invalid field is not sent: its count is its prediction (0 in the first sample) and it
decodes as NaN. ``dialect/c/oceano_codec.h`` packs the same frame (``oceano_pack_telemetry``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from .codec import HEADING_COUNTS, SAMPLE_FIELDS, BitReader, BitWriter
from .errors import BatchOverflowError, DialectDecodeError, DialectRangeError
from .wrap import UINT32_RANGE, serial_delta

TELEMETRY_DATA_BYTES = 248
RICE_LIMIT = 24
RICE_ESCAPE_BITS = 34  # a time step's change can need 33 bits
RICE_K_BITS = 3
RICE_K_MAX = (1 << RICE_K_BITS) - 1
DT_FIRST_K = 7
PATH_RICE_K = 4
COUNT_K = 3
#: The first sample's Rice parameters: each field's width less this (None: fixed width).
FIRST_DROP = (4, 4, 4, 4, 9, 9, None, 9)
HEADING = 6
FULL_STEPS: tuple[int, ...] = (1,) * len(SAMPLE_FIELDS)
# Heading turns by the yaw rate: 0.5 mrad/s counts over a ms, in centidegrees, is
# 0.5e-3 * 1e-3 * 18000 / pi = 2.8648e-6; both ends use 2865 / 1e9 (integer arithmetic).
_YAW_CDEG_NUM = 2865
_YAW_CDEG_DEN = 1_000_000_000


def _heading_divisors() -> tuple[int, ...]:
    return tuple(d for d in range(1, 256) if HEADING_COUNTS % d == 0)


HEADING_MULTS = _heading_divisors()


def steps_for_sigma(sigmas: Sequence[float], fraction: float = 0.25) -> tuple[int, ...]:
    """Step multiple of each measurement for sensors of 1-sigma noise ``sigmas`` (SI units).

    The step is the largest whole multiple of the field's full resolution that is at most
    ``fraction * sigma`` (at least 1, at most 255; for heading a divisor of 36000 so that a
    turn is a whole number of steps). A sigma of 0 or NaN keeps full resolution.
    """
    if len(sigmas) != len(SAMPLE_FIELDS):
        raise DialectRangeError("sigmas", len(sigmas), f"exactly {len(SAMPLE_FIELDS)} values")
    if not 0 < fraction <= 1:
        raise DialectRangeError("fraction", fraction, "in (0, 1]")
    out = []
    for i, (f, sigma) in enumerate(zip(SAMPLE_FIELDS, sigmas)):
        if not math.isfinite(sigma) or sigma < 0:
            raise DialectRangeError(f"sigmas[{i}]", sigma, "a finite number >= 0")
        m = max(1, min(255, int(fraction * sigma / f.step + 1e-9)))
        if i == HEADING:
            m = max(d for d in HEADING_MULTS if d <= m)
        out.append(m)
    return tuple(out)


def check_steps(mults: Sequence[int]) -> tuple[int, ...]:
    """``mults`` validated (0 read as 1, the full resolution of an old link plan)."""
    if len(mults) != len(SAMPLE_FIELDS):
        raise DialectRangeError(
            "step_mult", tuple(mults), f"exactly {len(SAMPLE_FIELDS)} multiples"
        )
    out = tuple(int(m) or 1 for m in mults)
    for i, m in enumerate(out):
        if not 1 <= m <= 255 or (i == HEADING and HEADING_COUNTS % m):
            raise DialectRangeError(f"step_mult[{i}]", m, "1 to 255 (heading: a divisor of 36000)")
    return out


def field_width(i: int, mult: int) -> int:
    """Bits of the absolute count of field ``i`` at ``mult`` times its resolution."""
    if i == HEADING:
        return (HEADING_COUNTS // mult - 1).bit_length()
    return SAMPLE_FIELDS[i].bits - (mult.bit_length() - 1)


def first_k(i: int, mult: int) -> int:
    """Rice parameter of field ``i`` of a frame's first sample."""
    drop = FIRST_DROP[i]
    if drop is None:
        raise DialectRangeError("field", i, "a Rice-coded field (the heading has a fixed width)")
    return max(0, field_width(i, mult) - drop)


def _bounds(i: int, mult: int) -> tuple[int, int]:
    if i == HEADING:
        return 0, HEADING_COUNTS // mult - 1
    w = field_width(i, mult)
    return -(1 << (w - 1)), (1 << (w - 1)) - 1


def quantize(values: Sequence[float], valid: int, mults: Sequence[int]) -> tuple[int, ...]:
    """Counts of the eight measurements at ``mults`` times their resolution (0 where invalid).

    Rounds as ``floor(v / (step * mult) + 0.5)``, as the C codec does.
    """
    counts = []
    for i, (f, v, m) in enumerate(zip(SAMPLE_FIELDS, values, mults)):
        if not valid >> i & 1:
            counts.append(0)
            continue
        name = f.name
        if not math.isfinite(v):
            raise DialectRangeError(name, v, "a finite number (clear the validity bit instead)")
        step = f.step * m
        q = math.floor(v / step + 0.5)
        lo, hi = _bounds(i, m)
        if i == HEADING:
            q %= hi + 1
        elif not lo <= q <= hi:
            raise DialectRangeError(
                name, v, f"[{lo * step:.6g}, {hi * step:.6g}] in steps of {step:.6g}"
            )
        counts.append(q)
    return tuple(counts)


def dequantize(counts: Sequence[int], valid: int, mults: Sequence[int]) -> tuple[float, ...]:
    """Physical values of counts at ``mults``; NaN where the validity bit is clear."""
    out = []
    for i, (f, q, m) in enumerate(zip(SAMPLE_FIELDS, counts, mults)):
        if not valid >> i & 1:
            out.append(math.nan)
            continue
        v = q * f.step * m
        out.append(v - 2 * math.pi if i == HEADING and v > math.pi else v)
    return tuple(out)


def _rdiv(num: int, den: int) -> int:
    """``num / den`` rounded half up (``den`` > 0), in integers: floor((2 num + den) / (2 den))."""
    return (2 * num + den) // (2 * den)


def predict(prev: Sequence[int], dt_ms: int, mults: Sequence[int]) -> list[int]:
    """Counts both ends expect ``dt_ms`` after a sample of counts ``prev`` (at ``mults``).

    Position moves by the velocity (1 cm/s counts over ms into 1 cm counts: / 1000), heading
    by the yaw rate; the rest holds.
    """
    p = list(prev)
    p[0] = prev[0] + _rdiv(prev[2] * mults[2] * dt_ms, 1000 * mults[0])
    p[1] = prev[1] + _rdiv(prev[3] * mults[3] * dt_ms, 1000 * mults[1])
    modulus = HEADING_COUNTS // mults[HEADING]
    p[HEADING] = (
        prev[HEADING]
        + _rdiv(prev[7] * mults[7] * dt_ms * _YAW_CDEG_NUM, _YAW_CDEG_DEN * mults[HEADING])
    ) % modulus
    return p


def zigzag(v: int) -> int:
    """The zig-zag code of a signed count (0, -1, 1, -2 ... -> 0, 1, 2, 3 ...), for Rice codes."""
    return 2 * v if v >= 0 else -2 * v - 1


def _unzigzag(u: int) -> int:
    return u >> 1 if not u & 1 else -((u + 1) >> 1)


def rice_bits(u: int, k: int) -> int:
    """Length of the Rice code of ``u`` >= 0 with parameter ``k`` (with the escape)."""
    q = u >> k
    return RICE_LIMIT + RICE_ESCAPE_BITS if q >= RICE_LIMIT else q + 1 + k


def put_rice(w: BitWriter, u: int, k: int) -> None:
    q = u >> k
    if q >= RICE_LIMIT:
        w.put((1 << RICE_LIMIT) - 1, RICE_LIMIT)
        w.put(u, RICE_ESCAPE_BITS)
        return
    w.put((1 << q) - 1, q + 1)  # q ones, then a zero
    w.put(u, k)


def get_rice(r: BitReader, k: int) -> int:
    q = 0
    while r.get(1):
        q += 1
        if q == RICE_LIMIT:
            return r.get(RICE_ESCAPE_BITS)
    return (q << k) | r.get(k)


def best_k(values: Sequence[int]) -> int:
    """The Rice parameter (0..7) that codes ``values`` (>= 0) in the fewest bits."""
    return min(range(RICE_K_MAX + 1), key=lambda k: (sum(rice_bits(u, k) for u in values), k))


@dataclass(frozen=True, slots=True)
class Status:
    """What the vessel's HEARTBEAT and progress report say, folded into the frame.

    ``path`` is ``(path_id, held_end, current_index, last)`` or None (no path held): what the
    GCS's window uplink reads of an OCEANO_PATH_ACK.
    """

    mode: int = 0
    armed: bool = False
    failsafe: bool = False
    path: tuple[int, int, int, bool] | None = None


def residual(i: int, q: int, pred: int, mults: Sequence[int]) -> int:
    """Field ``i``'s count ``q`` less its prediction ``pred`` (counts); a heading's wraps."""
    d = q - pred
    if i == HEADING:
        m = HEADING_COUNTS // mults[HEADING]
        d = (d + m // 2) % m - m // 2
    return d


def pack(
    status: Status,
    times_ms: Sequence[int],
    counts: Sequence[Sequence[int]],
    valids: Sequence[int],
    mults: Sequence[int],
    coarse: bool,
) -> bytes:
    """Packed data of a telemetry frame (without trailing zero padding).

    ``counts`` come from :func:`quantize` at ``mults`` (``FULL_STEPS`` unless ``coarse``).

    Raises
    ------
    DialectRangeError
        For a status field out of range or time going backwards.
    BatchOverflowError
        If the frame exceeds :data:`TELEMETRY_DATA_BYTES`.
    """
    n = len(counts)
    if not 1 <= n <= 255:
        raise DialectRangeError("samples", n, "1 to 255 samples per frame")
    if not 0 <= status.mode <= 31:
        raise DialectRangeError("mode", status.mode, "0 to 31")
    w = BitWriter()
    put_rice(w, n - 1, COUNT_K)
    w.put(status.mode, 5)
    w.put(int(status.armed), 1)
    w.put(int(status.failsafe), 1)
    w.put(int(coarse), 1)
    w.put(int(status.path is not None), 1)
    if status.path is not None:
        path_id, end, current, last = status.path
        for name, v in (("path_id", path_id), ("held_end", end), ("current_index", current)):
            if not 0 <= v <= 65535:
                raise DialectRangeError(name, v, "0 to 65535")
        w.put(path_id, 16)
        w.put(current, 16)
        put_rice(w, zigzag(end - current), PATH_RICE_K)
        w.put(int(last), 1)
    w.put(valids[0], 8)
    for i in range(len(SAMPLE_FIELDS)):
        if valids[0] >> i & 1:
            if FIRST_DROP[i] is None:
                w.put(counts[0][i], field_width(i, mults[i]))
            else:
                put_rice(w, zigzag(counts[0][i]), first_k(i, mults[i]))
    if n > 1:
        prev = list(counts[0])
        dts: list[int] = []
        cols: list[list[int]] = [[] for _ in SAMPLE_FIELDS]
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
            dts.append(dt)
            pred = predict(prev, dt, mults)
            for i in range(len(SAMPLE_FIELDS)):
                if valids[k] >> i & 1:
                    cols[i].append(zigzag(residual(i, counts[k][i], pred[i], mults)))
                    prev[i] = counts[k][i]
                else:
                    prev[i] = pred[i]
        dt_codes = [zigzag(dts[j] - dts[j - 1]) for j in range(1, len(dts))]
        ks = [best_k(dt_codes)] + [best_k(c) for c in cols]
        constant = all(v == valids[0] for v in valids)
        w.put(int(constant), 1)
        for k in ks:
            w.put(k, RICE_K_BITS)
        pos = [0] * len(SAMPLE_FIELDS)
        for j in range(n - 1):
            valid = valids[j + 1]
            if not constant:
                w.put(valid, 8)
            if j == 0:
                put_rice(w, dts[0], DT_FIRST_K)
            else:
                put_rice(w, dt_codes[j - 1], ks[0])
            for i in range(len(SAMPLE_FIELDS)):
                if valid >> i & 1:
                    put_rice(w, cols[i][pos[i]], ks[i + 1])
                    pos[i] += 1
    data = w.to_bytes()
    if len(data) > TELEMETRY_DATA_BYTES:
        raise BatchOverflowError(
            "samples",
            f"{n} samples packing to {len(data)} bytes",
            f"at most {TELEMETRY_DATA_BYTES} bytes per frame",
        )
    return data


def unpack(
    time0_ms: int, data: bytes, steps: Sequence[int]
) -> tuple[Status, bool, list[int], list[tuple[int, ...]], list[int]]:
    """Status, coarse flag, times, counts and validity bytes of a packed frame.

    ``steps`` are the multiples the link plan gave the vessel; a frame that says it is not
    coarse is read at full resolution.

    Raises
    ------
    DialectDecodeError
        If the stream is too short or decodes to out-of-range values.
    """
    name = "OCEANO_TELEMETRY"
    r = BitReader(bytes(data))
    n = get_rice(r, COUNT_K) + 1
    if n > 255:
        raise DialectDecodeError(name, f"{n} samples (at most 255)")
    mode, armed, failsafe, coarse, has_path = r.get(5), r.get(1), r.get(1), r.get(1), r.get(1)
    mults = tuple(steps) if coarse else FULL_STEPS
    path = None
    if has_path:
        path_id, current = r.get(16), r.get(16)
        end = current + _unzigzag(get_rice(r, PATH_RICE_K))
        if not 0 <= end <= 65535:
            raise DialectDecodeError(name, f"held_end {end} outside [0, 65535]")
        path = (path_id, end, current, bool(r.get(1)))
    status = Status(mode, bool(armed), bool(failsafe), path)
    bounds = [_bounds(i, m) for i, m in enumerate(mults)]
    valid0 = r.get(8)
    first_counts = []
    for i in range(len(SAMPLE_FIELDS)):
        q = 0
        if valid0 >> i & 1:
            if FIRST_DROP[i] is None:
                w = field_width(i, mults[i])
                q = r.get(w)
                if i != HEADING and q >> (w - 1):
                    q -= 1 << w
            else:
                q = _unzigzag(get_rice(r, first_k(i, mults[i])))
            if not bounds[i][0] <= q <= bounds[i][1]:
                raise DialectDecodeError(
                    name, f"{SAMPLE_FIELDS[i].name} count {q} outside {bounds[i]}"
                )
        first_counts.append(q)
    times, counts, valids = [time0_ms], [tuple(first_counts)], [valid0]
    if n > 1:
        constant = r.get(1)
        ks = [r.get(RICE_K_BITS) for _ in range(1 + len(SAMPLE_FIELDS))]
        prev = first_counts
        t, dt = time0_ms, 0
        for j in range(n - 1):
            valid = valid0 if constant else r.get(8)
            dt = get_rice(r, DT_FIRST_K) if j == 0 else dt + _unzigzag(get_rice(r, ks[0]))
            if not 0 <= dt < UINT32_RANGE // 2:  # as the packer allows: a longer step reads as back
                raise DialectDecodeError(name, f"time step {dt} ms after {t} ms")
            t = (t + dt) % UINT32_RANGE  # time_boot_ms wraps after 49.7 days
            pred = predict(prev, dt, mults)
            for i in range(len(SAMPLE_FIELDS)):
                if valid >> i & 1:
                    q = pred[i] + _unzigzag(get_rice(r, ks[i + 1]))
                    lo, hi = bounds[i]
                    if i == HEADING:
                        q %= hi + 1
                    elif not lo <= q <= hi:
                        raise DialectDecodeError(
                            name, f"{SAMPLE_FIELDS[i].name} count {q} outside [{lo}, {hi}]"
                        )
                    pred[i] = q
            prev = pred
            times.append(t)
            counts.append(tuple(prev))
            valids.append(valid)
    return status, bool(coarse), times, counts, valids


def residual_entropy_bits(
    times_ms: Sequence[int], counts: Sequence[Sequence[int]], mults: Sequence[int]
) -> float:
    """Empirical entropy (bits per sample) of the quantised residuals of a run of samples.

    Each field's residuals against :func:`predict` (and the time steps' changes) are counted
    in a histogram; the sum of the fields' entropies is the floor for any memoryless code of
    these residuals at these steps.
    """
    cols: list[list[int]] = [[] for _ in range(1 + len(SAMPLE_FIELDS))]
    for k in range(1, len(counts)):
        dt = times_ms[k] - times_ms[k - 1]
        if k > 1:
            cols[0].append(dt - (times_ms[k - 1] - times_ms[k - 2]))
        pred = predict(counts[k - 1], dt, mults)
        for i in range(len(SAMPLE_FIELDS)):
            cols[i + 1].append(residual(i, counts[k][i], pred[i], mults))
    total = 0.0
    for col in cols:
        if not col:
            continue
        hist: dict[int, int] = {}
        for v in col:
            hist[v] = hist.get(v, 0) + 1
        total -= sum(c / len(col) * math.log2(c / len(col)) for c in hist.values())
    return total


__all__ = [
    "FULL_STEPS",
    "HEADING_MULTS",
    "TELEMETRY_DATA_BYTES",
    "Status",
    "check_steps",
    "dequantize",
    "field_width",
    "pack",
    "predict",
    "quantize",
    "residual",
    "residual_entropy_bits",
    "steps_for_sigma",
    "unpack",
    "zigzag",
]
