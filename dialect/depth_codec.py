"""The dense depth frame: a boat's closed survey cells at the sounder's step, predicted, Rice coded.

One ``OCEANO_DEPTH_CELLS`` frame carries a :class:`~dialect.soundings.DepthReport`: the cells a
boat closed since its last frame (each cell's depth, 1σ, hits, shallowest and deepest sounding)
and its latest nadir depth. A multibeam closes about three 5 m cells a second at 2 m/s, a row of
about seven across its swath at a time, so the frame is built for many similar neighbours:

* **Depth at a step tied to the sounder's noise** (:func:`depth_step_for`: a whole number of mm,
  1 cm by default), stated in the frame so that a GCS needs no plan to read it. The rounding's
  own error (``step / √12``) is folded into the σ sent: the σ on the wire is the uncertainty of
  the depth on the wire.
* **Positions as steps**: the first cell's ``(i, j)`` absolute (int16 each), every further cell
  as ``(di, dj)`` from the cell before it, zig-zag Rice coded: along a swath row a step is
  ``(1, 0)``, two or three bits.
* **Depth against a prediction both ends make from the cells already in the frame**: the plane
  through three neighbours ``a + b − c`` (west or east ``a``, south or north ``b``, the corner
  ``c`` between them; JPEG-LS's idea, which cancels the seabed's slope both ways) when a corner of
  the cell has all three, else an edge neighbour's depth, else the previous cell's. σ, hits and
  the spread are predicted by the *earliest* edge neighbour in the frame (the cell of the row
  before, at the same place across the swath, so with the same beams and hits), else the
  previous cell.
* **σ on a log scale**: :data:`SIGMA_PER_OCTAVE` codes an octave (±9 % rounding), from
  :data:`SIGMA_MIN_M` (a smaller σ is sent as that) to :data:`SIGMA_MAX_M`.
* **Hits saturating** at :data:`HITS_MAX` (64: more reads as 64; the σ carries the weight).
* **min / max** as non-negative offsets below / above the frame's depth at a coarser step (the
  spread step, a whole multiple of the depth step), rounded outwards: the decoded min is never
  deeper, the decoded max never shallower than the boat's.
* **Rice codes** with one parameter ``k`` (3 bits, 0..7) per field and frame, chosen as the one
  that codes the frame's values in the fewest bits (:func:`dialect.telemetry_codec.best_k`);
  a quotient of 24 or more escapes to 34 raw bits, as in the telemetry.

Layout (little-endian bit stream, as :mod:`dialect.codec`; the frame's time is the message's
``time_boot_ms``, on the telemetry's clock)::

    count                         Rice k=4 (cells in the frame, 0..DEPTH_MAX_CELLS)
    cell is the default 5 m       1 bit; else cell size in dm, 16 bit (1..65535)
    depth step - 1                Rice k=4, mm (1..1000 mm)
    spread step multiple - 1      Rice k=2 (1..255 depth steps)
    nadir valid                   1 bit
    [nadir]  depth                Rice k=10, depth steps
             age                  Rice k=7, ms before time_boot_ms
    [count > 0]
      k of di, dj, depth, sigma, hits, below, above          7 x 3 bit
      i, j of the first cell      16 + 16 bit two's complement
      depth of the first cell     Rice k=10, depth steps
      sigma code, hits - 1        6 + 6 bit
      below, above                Rice (k below, k above), spread steps
      each further cell           zz(di - step prediction), zz(dj - step prediction),
                                  zz(depth - prediction), then zz(value - the reference cell's)
                                  of sigma, hits, below, above (Rice with the frame's ks)

The step prediction is the step the reference cell of the cell before took to its successor in
the frame (the row before walked the same way: a swath row after row costs a bit a coordinate),
else the step before.

``zz`` is the zig-zag code (0, -1, 1, -2 ... -> 0, 1, 2, 3 ...). Bounds: depth 0 to
:data:`DEPTH_MAX_M` m, positive down; indices ±:data:`~dialect.soundings.CELL_INDEX_MAX`; σ up to
:data:`SIGMA_MAX_M`; nadir age 0 to :data:`NADIR_AGE_MAX_MS`. A frame never exceeds
:data:`DEPTH_DATA_BYTES`: :func:`pack` packs as many of the report's cells, in their order, as fit
and says how many. The order of the cells is kept (the boat's gridder decides it). The C codec
(``dialect/c/``) does not pack this frame yet.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .codec import BitReader, BitWriter
from .errors import DialectDecodeError, DialectRangeError
from .soundings import CELL_INDEX_MAX, DEFAULT_CELL_M, CellSummary, DepthReport
from .telemetry_codec import (
    RICE_K_BITS,
    RICE_K_MAX,
    get_rice,
    put_rice,
    rice_bits,
    zigzag,
)

#: Bytes of the message's ``data`` field (the frame's packed stream at most).
DEPTH_DATA_BYTES = 248
#: Depth step by default (m): 1 cm, a quarter to a half of a survey sounder's per-sounding noise
#: at 10 m (0.01 m + 0.1 % of depth), and a 2.9 mm rounding error against Order 1a's 0.26 m TVU.
DEFAULT_DEPTH_STEP_M = 0.01
#: The spread (min / max offsets) step by default, m: 10 cm.
DEFAULT_SPREAD_STEP_M = 0.1
DEPTH_MAX_M = 12_000.0
DEPTH_STEP_MAX_MM = 1000
SPREAD_MULT_MAX = 255
#: σ codes: ``round(SIGMA_PER_OCTAVE * log2(sigma / SIGMA_MIN_M))`` in 6 bits.
SIGMA_PER_OCTAVE = 4
SIGMA_MIN_M = 0.001
SIGMA_CODE_BITS = 6
SIGMA_CODE_MAX = (1 << SIGMA_CODE_BITS) - 1
SIGMA_MAX_M = SIGMA_MIN_M * 2 ** (SIGMA_CODE_MAX / SIGMA_PER_OCTAVE)  # 55.1 m
HITS_BITS = 6
HITS_MAX = 1 << HITS_BITS
NADIR_AGE_MAX_MS = 600_000
#: The fewest bits a further cell costs (seven Rice codes of k = 0): bounds ``count``.
_MIN_CELL_BITS = 7
DEPTH_MAX_CELLS = DEPTH_DATA_BYTES * 8 // _MIN_CELL_BITS
COUNT_K, STEP_K, MULT_K, FIRST_DEPTH_K, AGE_K = 4, 4, 2, 10, 7
_CELL_DM_BITS = 16
_INDEX_BITS = 16
_FIELDS = ("di", "dj", "depth", "sigma", "hits", "below", "above")
_NAME = "OCEANO_DEPTH_CELLS"


def unzigzag(u: int) -> int:
    """The signed count of a zig-zag code (:func:`dialect.telemetry_codec.zigzag`'s inverse)."""
    return u >> 1 if not u & 1 else -((u + 1) >> 1)


class Packed(NamedTuple):
    """What :func:`pack` made: the frame's data and how many of the report's cells it holds."""

    data: bytes
    cells: int


def depth_step_for(sigma_m: float, fraction: float = 0.5) -> float:
    """Depth step (m, whole mm, 1 mm to 1 m) for a sounder of per-sounding 1σ ``sigma_m``.

    The largest whole millimetre at most ``fraction * sigma_m``: the rounding then adds
    ``fraction² / 12`` of a sounding's variance (2 % at one half).
    """
    if not math.isfinite(sigma_m) or sigma_m <= 0:
        raise DialectRangeError("sigma_m", sigma_m, "a finite number > 0")
    if not 0 < fraction <= 1:
        raise DialectRangeError("fraction", fraction, "in (0, 1]")
    mm = int(fraction * sigma_m * 1000 + 1e-9)
    return max(1, min(DEPTH_STEP_MAX_MM, mm)) / 1000


def sigma_code(sigma_m: float) -> int:
    """The 6-bit log-scale code of a 1σ (m): see :data:`SIGMA_PER_OCTAVE`."""
    if not math.isfinite(sigma_m) or sigma_m <= 0:
        raise DialectRangeError("sigma_m", sigma_m, f"a finite number in (0, {SIGMA_MAX_M:.4g}]")
    code = max(0, round(SIGMA_PER_OCTAVE * math.log2(sigma_m / SIGMA_MIN_M)))
    if code > SIGMA_CODE_MAX:
        raise DialectRangeError("sigma_m", sigma_m, f"(0, {SIGMA_MAX_M:.4g}] m")
    return code


def sigma_of(code: int) -> float:
    """The 1σ (m) a code stands for."""
    return float(SIGMA_MIN_M * 2 ** (code / SIGMA_PER_OCTAVE))


def _whole_mm(name: str, value_m: float, lo_mm: int, hi_mm: int) -> int:
    mm = round(value_m * 1000) if math.isfinite(value_m) else -1
    if not lo_mm <= mm <= hi_mm or abs(mm - value_m * 1000) > 1e-6:
        raise DialectRangeError(name, value_m, f"a whole number of mm in [{lo_mm}, {hi_mm}] mm")
    return mm


def _depth_count(name: str, depth_m: float, step_m: float) -> int:
    if not math.isfinite(depth_m) or not 0 <= depth_m <= DEPTH_MAX_M:
        raise DialectRangeError(name, depth_m, f"[0, {DEPTH_MAX_M:g}] m, positive down")
    return math.floor(depth_m / step_m + 0.5)


def _neighbours(
    at: dict[tuple[int, int], tuple[int, int]], i: int, j: int, previous: int
) -> tuple[int, int]:
    """(index of the reference cell for σ/hits/spread, predicted depth count) for cell (i, j).

    ``at`` maps a cell already in the frame to (its index, its depth count); ``previous`` is the
    index of the cell before. Both ends call this with the same table.
    """
    for si, sj in ((-1, -1), (1, -1), (-1, 1), (1, 1)):
        a, b, c = at.get((i + si, j)), at.get((i, j + sj)), at.get((i + si, j + sj))
        if a is not None and b is not None and c is not None:
            pred = a[1] + b[1] - c[1]
            break
    else:
        pred = -1
    edges = [
        n
        for n in (at.get((i - 1, j)), at.get((i + 1, j)), at.get((i, j - 1)), at.get((i, j + 1)))
        if n
    ]
    if not edges:
        return previous, pred
    first = min(edges)
    return first[0], pred if pred >= 0 else first[1]


class _Coded(NamedTuple):
    head: tuple[int, ...]  # i, j, depth count, sigma code, hits - 1 of the first cell
    columns: list[list[int]]  # per field of _FIELDS: the codes of cells 1.. (below/above: 0..)


def _step_prediction(refs: list[int], pos: list[tuple[int, int]], n: int) -> tuple[int, int]:
    """The step (di, dj) both ends expect from cell ``n - 1`` to cell ``n``: the step the reference
    cell of ``n - 1`` took to its successor (the row before walked the same way), else the step
    before, else none."""
    p = n - 1
    r = refs[p]
    if r >= 0 and r + 1 < n:
        return pos[r + 1][0] - pos[r][0], pos[r + 1][1] - pos[r][1]
    if p >= 1:
        return pos[p][0] - pos[p - 1][0], pos[p][1] - pos[p - 1][1]
    return 0, 0


class _Walk:
    """What both ends know of the cells coded so far: positions, references, values."""

    __slots__ = ("at", "pos", "refs", "values")

    def __init__(self) -> None:
        self.at: dict[tuple[int, int], tuple[int, int]] = {}
        self.pos: list[tuple[int, int]] = []
        self.refs: list[int] = []
        self.values: list[tuple[int, int, int, int, int]] = []  # depth, sigma, hits, below, above

    def add(self, i: int, j: int, ref: int, value: tuple[int, int, int, int, int]) -> None:
        self.at.setdefault((i, j), (len(self.pos), value[0]))
        self.pos.append((i, j))
        self.refs.append(ref)
        self.values.append(value)


def _code_cells(cells: tuple[CellSummary, ...], step_m: float, spread_m: float) -> _Coded:
    q_sigma = step_m / math.sqrt(12.0)
    columns: list[list[int]] = [[] for _ in _FIELDS]
    walk = _Walk()
    head: tuple[int, ...] = ()
    for n, c in enumerate(cells):
        where = f"cells[{n}]"
        for name, v in (("i", c.i), ("j", c.j)):
            if not -CELL_INDEX_MAX <= v <= CELL_INDEX_MAX:
                raise DialectRangeError(
                    f"{where}.{name}", v, f"[-{CELL_INDEX_MAX}, {CELL_INDEX_MAX}]"
                )
        d = _depth_count(f"{where}.depth_m", c.depth_m, step_m)
        if not math.isfinite(c.sigma_m) or c.sigma_m <= 0:
            raise DialectRangeError(f"{where}.sigma_m", c.sigma_m, "a finite number > 0")
        try:
            s = sigma_code(math.hypot(c.sigma_m, q_sigma))
        except DialectRangeError:
            raise DialectRangeError(
                f"{where}.sigma_m", c.sigma_m, f"(0, {SIGMA_MAX_M:.4g}] m"
            ) from None
        if c.hits < 1:
            raise DialectRangeError(
                f"{where}.hits", c.hits, f">= 1 (more than {HITS_MAX} reads as {HITS_MAX})"
            )
        h = min(int(c.hits), HITS_MAX)
        # A cell's depth is its plane fit's at the centre, which on a convex or concave bottom
        # can lie outside its soundings' [min, max]: the offsets are then 0 (the decoded min or
        # max is the depth), still bounding the soundings' range outwards, never inwards.
        for name, val, ok in (
            ("min_m", c.min_m, math.isfinite(c.min_m) and c.min_m <= c.max_m),
            ("max_m", c.max_m, math.isfinite(c.max_m)),
        ):
            if not ok:
                raise DialectRangeError(
                    f"{where}.{name}", val, f"a finite depth with min_m <= max_m={c.max_m}"
                )
        depth_q = d * step_m
        below = max(0, math.ceil((depth_q - c.min_m) / spread_m - 1e-9))
        above = max(0, math.ceil((c.max_m - depth_q) / spread_m - 1e-9))
        if n == 0:
            head = (c.i, c.j, d, s, h - 1)
            columns[5].append(below)
            columns[6].append(above)
            walk.add(c.i, c.j, -1, (d, s, h, below, above))
            continue
        pi, pj = walk.pos[n - 1]
        si, sj = _step_prediction(walk.refs, walk.pos, n)
        ref, pred = _neighbours(walk.at, c.i, c.j, n - 1)
        if pred < 0:
            pred = walk.values[n - 1][0]
        _, rs, rh, rb, ra = walk.values[ref]
        columns[0].append(zigzag(c.i - pi - si))
        columns[1].append(zigzag(c.j - pj - sj))
        columns[2].append(zigzag(d - pred))
        columns[3].append(zigzag(s - rs))
        columns[4].append(zigzag(h - rh))
        columns[5].append(zigzag(below - rb))
        columns[6].append(zigzag(above - ra))
        walk.add(c.i, c.j, ref, (d, s, h, below, above))
    return _Coded(head, columns)


def _header_bits(
    report: DepthReport, cell_default: bool, step_mm: int, mult: int, nadir: int | None, age: int
) -> int:
    bits = 1 + (0 if cell_default else _CELL_DM_BITS)
    bits += rice_bits(step_mm - 1, STEP_K) + rice_bits(mult - 1, MULT_K) + 1
    if nadir is not None:
        bits += rice_bits(nadir, FIRST_DEPTH_K) + rice_bits(age, AGE_K)
    return bits


def pack(
    report: DepthReport,
    depth_step_m: float = DEFAULT_DEPTH_STEP_M,
    spread_step_m: float = DEFAULT_SPREAD_STEP_M,
    max_bytes: int = DEPTH_DATA_BYTES,
) -> Packed:
    """The packed data of a frame holding the first cells of ``report`` that fit ``max_bytes``.

    Returns the data (no trailing zero padding) and how many cells it holds (the rest is for
    another frame). ``spread_step_m`` is rounded to a whole multiple of ``depth_step_m``.

    Raises
    ------
    DialectRangeError
        For a value out of range (named ``cells[k].field``), a step that is not a whole mm, or
        ``max_bytes`` outside 1..DEPTH_DATA_BYTES.
    """
    if not 1 <= max_bytes <= DEPTH_DATA_BYTES:
        raise DialectRangeError("max_bytes", max_bytes, f"1 to {DEPTH_DATA_BYTES}")
    step_mm = _whole_mm("depth_step_m", depth_step_m, 1, DEPTH_STEP_MAX_MM)
    step = step_mm / 1000
    if not math.isfinite(spread_step_m) or spread_step_m <= 0:
        raise DialectRangeError("spread_step_m", spread_step_m, "a finite number > 0")
    mult = max(1, round(spread_step_m / step))
    if mult > SPREAD_MULT_MAX:
        raise DialectRangeError(
            "spread_step_m", spread_step_m, f"at most {SPREAD_MULT_MAX} depth steps"
        )
    cell_dm = round(report.cell_m * 10) if math.isfinite(report.cell_m) else 0
    if not 1 <= cell_dm < 1 << _CELL_DM_BITS or abs(cell_dm - report.cell_m * 10) > 1e-6:
        raise DialectRangeError("cell_m", report.cell_m, "a whole number of dm, 0.1 to 6553.5 m")
    cell_default = cell_dm == round(DEFAULT_CELL_M * 10)
    nadir: int | None = None
    age = 0
    if not math.isnan(report.nadir_m):
        nadir = _depth_count("nadir_m", report.nadir_m, step)
        age = report.nadir_age_ms
        if not 0 <= age <= NADIR_AGE_MAX_MS:
            raise DialectRangeError("nadir_age_ms", age, f"0 to {NADIR_AGE_MAX_MS} ms")
    cells = report.cells[:DEPTH_MAX_CELLS]
    coded = _code_cells(cells, step, mult * step)
    n_all = len(cells)
    fixed = _header_bits(report, cell_default, step_mm, mult, nadir, age)
    # Bits of each field's column for the first n cells at each k (prefix sums), so that the
    # frame's size for any n is a sum of minima, and the largest n that fits is found directly.
    prefix = []
    for col in coded.columns:
        rows = []
        for k in range(RICE_K_MAX + 1):
            acc, run = [0], 0
            for u in col:
                run += rice_bits(u, k)
                acc.append(run)
            rows.append(acc)
        prefix.append(rows)

    def size(n: int) -> tuple[int, list[int]]:
        bits = fixed + rice_bits(n, COUNT_K)
        if n == 0:
            return bits, []
        h = coded.head
        bits += len(_FIELDS) * RICE_K_BITS + 2 * _INDEX_BITS + rice_bits(h[2], FIRST_DEPTH_K)
        bits += SIGMA_CODE_BITS + HITS_BITS
        ks = []
        for f, rows in enumerate(prefix):
            m = n if f >= 5 else n - 1
            k = min(range(RICE_K_MAX + 1), key=lambda k: (rows[k][m], k))
            ks.append(k)
            bits += rows[k][m]
        return bits, ks

    n = n_all
    bits, ks = size(n)
    while bits > 8 * max_bytes and n > 0:
        n -= 1
        bits, ks = size(n)
    if bits > 8 * max_bytes:
        raise DialectRangeError(
            "max_bytes", max_bytes, f"at least {(bits + 7) // 8} bytes for the header"
        )
    w = BitWriter()
    put_rice(w, n, COUNT_K)
    w.put(int(cell_default), 1)
    if not cell_default:
        w.put(cell_dm, _CELL_DM_BITS)
    put_rice(w, step_mm - 1, STEP_K)
    put_rice(w, mult - 1, MULT_K)
    w.put(int(nadir is not None), 1)
    if nadir is not None:
        put_rice(w, nadir, FIRST_DEPTH_K)
        put_rice(w, age, AGE_K)
    if n:
        for k in ks:
            w.put(k, RICE_K_BITS)
        i0, j0, d0, s0, h0 = coded.head
        w.put_signed(i0, _INDEX_BITS)
        w.put_signed(j0, _INDEX_BITS)
        put_rice(w, d0, FIRST_DEPTH_K)
        w.put(s0, SIGMA_CODE_BITS)
        w.put(h0, HITS_BITS)
        cols = coded.columns
        for c in range(n):
            if c:
                for f in range(5):
                    put_rice(w, cols[f][c - 1], ks[f])
            put_rice(w, cols[5][c], ks[5])
            put_rice(w, cols[6][c], ks[6])
    return Packed(w.to_bytes(), n)


def unpack(time_boot_ms: int, data: bytes) -> DepthReport:
    """The report a frame's packed ``data`` holds, with its ``time_boot_ms`` (uint32 ms).

    Depths are the frame's steps; σ the code's value (which includes the step's rounding).

    Raises
    ------
    DialectDecodeError
        Naming what is inconsistent: a stream too short for its count, an index, depth, σ or hit
        count out of range.
    """
    r = BitReader(bytes(data))
    total_bits = 8 * len(data)
    n = get_rice(r, COUNT_K)
    if n > DEPTH_MAX_CELLS:
        raise DialectDecodeError(_NAME, f"count {n} above {DEPTH_MAX_CELLS}")
    cell_dm = round(DEFAULT_CELL_M * 10) if r.get(1) else r.get(_CELL_DM_BITS)
    if cell_dm == 0:
        raise DialectDecodeError(_NAME, "cell size 0 dm")
    step_mm = get_rice(r, STEP_K) + 1
    mult = get_rice(r, MULT_K) + 1
    if step_mm > DEPTH_STEP_MAX_MM or mult > SPREAD_MULT_MAX:
        raise DialectDecodeError(_NAME, f"depth step {step_mm} mm x spread {mult} out of range")
    step = step_mm / 1000
    spread = mult * step
    nadir_m, age = math.nan, 0
    if r.get(1):
        nadir_m = get_rice(r, FIRST_DEPTH_K) * step
        age = get_rice(r, AGE_K)
        if nadir_m > DEPTH_MAX_M or age > NADIR_AGE_MAX_MS:
            raise DialectDecodeError(_NAME, f"nadir {nadir_m:g} m, {age} ms old: out of range")
    cells: list[CellSummary] = []
    if n:
        if n * _MIN_CELL_BITS > total_bits:
            raise DialectDecodeError(_NAME, f"{n} cells cannot fit {len(data)} bytes")
        ks = [r.get(RICE_K_BITS) for _ in _FIELDS]
        i, j = r.get_signed(_INDEX_BITS), r.get_signed(_INDEX_BITS)
        d = get_rice(r, FIRST_DEPTH_K)
        s, h = r.get(SIGMA_CODE_BITS), r.get(HITS_BITS) + 1
        walk = _Walk()
        for c in range(n):
            ref = -1
            if c:
                si, sj = _step_prediction(walk.refs, walk.pos, c)
                i += si + unzigzag(get_rice(r, ks[0]))
                j += sj + unzigzag(get_rice(r, ks[1]))
                ref, pred = _neighbours(walk.at, i, j, c - 1)
                if pred < 0:
                    pred = walk.values[c - 1][0]
                _, rs, rh, rb, ra = walk.values[ref]
                d = pred + unzigzag(get_rice(r, ks[2]))
                s = rs + unzigzag(get_rice(r, ks[3]))
                h = rh + unzigzag(get_rice(r, ks[4]))
                below = rb + unzigzag(get_rice(r, ks[5]))
                above = ra + unzigzag(get_rice(r, ks[6]))
            else:
                below, above = get_rice(r, ks[5]), get_rice(r, ks[6])
            where = f"cells[{c}]"
            if not (
                -CELL_INDEX_MAX <= i <= CELL_INDEX_MAX and -CELL_INDEX_MAX <= j <= CELL_INDEX_MAX
            ):
                raise DialectDecodeError(
                    _NAME, f"{where} index ({i}, {j}) outside ±{CELL_INDEX_MAX}"
                )
            if not 0 <= d * step <= DEPTH_MAX_M:
                raise DialectDecodeError(
                    _NAME, f"{where} depth {d * step:g} m outside [0, {DEPTH_MAX_M:g}]"
                )
            if not 0 <= s <= SIGMA_CODE_MAX:
                raise DialectDecodeError(
                    _NAME, f"{where} sigma code {s} outside [0, {SIGMA_CODE_MAX}]"
                )
            if not 1 <= h <= HITS_MAX:
                raise DialectDecodeError(_NAME, f"{where} hits {h} outside [1, {HITS_MAX}]")
            if below < 0 or above < 0:
                raise DialectDecodeError(_NAME, f"{where} spread {below}, {above} below 0")
            depth = d * step
            cells.append(
                CellSummary(
                    i,
                    j,
                    depth,
                    sigma_of(s),
                    h,
                    max(0.0, depth - below * spread),
                    depth + above * spread,
                )
            )
            walk.add(i, j, ref, (d, s, h, below, above))
    return DepthReport(int(time_boot_ms), cell_dm / 10, nadir_m, age, tuple(cells))


__all__ = [
    "DEFAULT_DEPTH_STEP_M",
    "DEFAULT_SPREAD_STEP_M",
    "DEPTH_DATA_BYTES",
    "DEPTH_MAX_CELLS",
    "DEPTH_MAX_M",
    "HITS_MAX",
    "NADIR_AGE_MAX_MS",
    "SIGMA_MAX_M",
    "SIGMA_MIN_M",
    "SIGMA_PER_OCTAVE",
    "Packed",
    "depth_step_for",
    "pack",
    "sigma_code",
    "sigma_of",
    "unpack",
    "unzigzag",
]
