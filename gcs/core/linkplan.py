"""Time-division plan of the shared half-duplex channel.

The GCS owns the airtime. Each cycle (1 s by default) starts with the GCS's HEARTBEAT beacon
and the GCS's uplink slot, then the vessel slots, then the join window for vessels without a
slot (while there is room). Every oceano vessel gets a slot long enough for one cycle of
its telemetry plus a guard time, the radio's turnaround (a setting: ``guard_s``). A cycle of
telemetry is one ``OCEANO_TELEMETRY`` frame per batch: the samples at the steps the plan
gives (tied to the sensors' noise, :func:`dialect.telemetry_codec.steps_for_sigma`) with the
vessel's status and path progress folded in, so no HEARTBEAT or PATH_ACK is planned for.
``encoding="batch"`` plans the previous encoding (OCEANO_SAMPLE_BATCH, a HEARTBEAT a second
and a PATH_ACK a cycle), kept to compare. Standard vessels (stock autopilots) cannot keep to a
slot, so their expected traffic is reserved as contention airtime. When the requested rate does
not fit, the plan lengthens batches, then lowers the rate, and says so; when nothing fits it
raises :class:`LinkPlanError` naming what was asked and what the channel holds.

Depth summaries (OCEANO_DEPTH_CELLS, a survey's gridded cells) go in one shared **depth slot**
per cycle, right after the GCS's slot and before the vessel slots, long enough for one depth frame
(:data:`DEPTH_SLOT_BYTES`, or ``depth_bytes_per_s`` × cycle × vessels when that is more), and given
to the vessels in turn: the beacon that opens a cycle names the vessel whose turn it is
(:meth:`dialect.messages.LinkPlan.beacon_mode`: the system id in bits 16-23 of its
``custom_mode``), and only that vessel sends in it, one frame of the cells it has queued.
A depth frame is 80-90 B; spread over the vessels' own slots, 8 B/s adds 8-16 B to each a cycle,
and airtime cannot be saved up across cycles, so a frame never fitted a tightly planned slot: a
frame every N cycles in a slot of its own is what the same airtime buys. With 12 boats in a 1 s
cycle each gets a 96 B turn every 12 s, 8 B/s, the 12 s frame :func:`dialect.budget.depth_budget`
prices at 7.9 B/s; but the slot's 105 ms leaves 12 boats at 5 Hz room in a 1 s cycle only with a
5 % uplink reserve (22 B a cycle, no path window): 10 fit at 15 %, 11 at 10 %, and 12 at 15 % in a
2 s cycle (``benchmarks/channel.py`` prints the cycle's budget). The GCS names (see
:mod:`gcs.core.transmit`) only vessels that have acknowledged the plan in force, round robin in
slot order, and a vessel that missed the beacon keeps quiet, so a vessel with an older plan (whose
depth slot may lie elsewhere) never sends into another's airtime; a cycle whose turn is nobody's
(no vessel acknowledged yet, or every vessel lost) gives the depth slot to the GCS's uplink, which
runs on into it. Placed before the vessel slots and sized without the vessel count below the
threshold, the depth slot does not move when a vessel joins, so a join still moves no other
vessel's slot. The plan message carries the slot (``depth_slot_start_ms``, ``depth_slot_len_ms``)
and the survey lattice's cell size (``cell_dm``, 0 for the default 5 m). ``depth_bytes_per_s`` 0
(the default): no depth slot, and every plan is what it was before the depth slot, to the byte.

Frame sizes come from the dialect's real encoder (a realistic batch, packed once per batch
length), with a margin, not from constants typed in.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from dialect import telemetry_codec as tc
from dialect.budget import realistic_samples
from dialect.messages import LinkPlan, SampleBatch, Telemetry
from dialect.soundings import DEFAULT_CELL_M
from dialect.stream import Encoder
from dialect.units import BAUD, bytes_per_s

from ..errors import LinkPlanError

HEARTBEAT_BYTES = 21
PATH_ACK_BYTES = 12 + 14
SIGNATURE_BYTES = 13
#: Guard between slots: a half-duplex radio's turnaround from receive to transmit plus the
#: slot clock's jitter (s). The turnaround is the radio's; set ``guard_s`` for yours.
DEFAULT_GUARD_S = 0.005
#: The simulated sensors' 1-sigma noise (m, m/s, m/s^2, rad, rad/s), in sample order.
DEFAULT_SIGMAS = (0.5, 0.5, 0.05, 0.05, 0.05, 0.05, 0.02, 0.005)
DEFAULT_STEPS = tc.steps_for_sigma(DEFAULT_SIGMAS)
#: A join request's minislot (s): a HEARTBEAT's 22 ms and a guard; and how many a window has at
#: most.
DEFAULT_JOIN_MINISLOT_S = 0.03
MAX_JOIN_MINISLOTS = 24
JOIN_SHARE = 0.6  # of the airtime free after the slots, for the join window
#: The issue's survey (5 m cells, 2 m/s, a 120° swath over 10 m: 2.8 cells/s) in frames of 12 s:
#: :func:`dialect.budget.depth_budget` measures 7.9 B/s unsigned (the frames' framing included).
SURVEY_DEPTH_BYTES_PER_S = 8.0
#: The depth slot's room at least (B on the air, unsigned: a signature is added for a signed
#: channel): the issue's frame of 12 s (31 cells, 88 B on average) and its spread.
DEPTH_SLOT_BYTES = 96
#: The largest OCEANO_DEPTH_CELLS frame (B on the air, unsigned): 12 of MAVLink 2, 4 + 248 of
#: payload.
DEPTH_FRAME_MAX_BYTES = 12 + 4 + 248


@dataclass(frozen=True)
class VesselTraffic:
    """What a vessel asks of the channel."""

    sysid: int
    kind: str = "oceano"  # "oceano" or "standard"
    standard_bytes_per_s: float = 0.0  # for standard vessels: their expected stream traffic


@dataclass(frozen=True)
class Slot:
    sysid: int
    start_s: float
    len_s: float


@dataclass(frozen=True)
class ChannelPlan:
    """A cycle: the GCS slot first, then one slot per oceano vessel."""

    plan_id: int
    cycle_s: float
    rate_hz: float
    batch_len: int
    gcs_slot_s: float
    slots: tuple[Slot, ...]
    contention_s: float  # per cycle, reserved for standard vessels
    utilisation: float
    bytes_per_s: float
    notes: tuple[str, ...] = ()
    step_mult: tuple[int, ...] = tc.FULL_STEPS
    guard_s: float = DEFAULT_GUARD_S
    join_start_s: float = 0.0  # the join window, from the end of the beacon (as the slots)
    join_len_s: float = 0.0  # 0: the channel is full (see gcs.core.join)
    depth_bytes_per_s: float = 0.0  # OCEANO_DEPTH_CELLS asked for per vessel (B/s; 0: none)
    cell_m: float = DEFAULT_CELL_M  # the survey lattice's cell size (m)
    #: The shared depth slot, from the end of the beacon as the vessel slots (s; length 0: none).
    depth_slot_start_s: float = 0.0
    depth_slot_len_s: float = 0.0

    @property
    def depth_slot_bytes(self) -> int:
        """Bytes the depth slot holds on the air (0: no depth slot)."""
        return int(self.depth_slot_len_s * self.bytes_per_s + 1e-6)

    @property
    def depth_share_bytes_per_s(self) -> float:
        """The depth slot's bytes per vessel per second when the turns go round the plan's vessels
        (0 without a depth slot or vessels)."""
        n = len(self.slots)
        return self.depth_slot_bytes / (n * self.cycle_s) if n and self.depth_slot_len_s else 0.0

    def slot_of(self, sysid: int) -> Slot | None:
        return next((s for s in self.slots if s.sysid == sysid), None)

    def message_for(self, sysid: int, std_interval_s: float = 0.0) -> LinkPlan:
        slot = self.slot_of(sysid)
        if slot is None:
            raise LinkPlanError(f"system {sysid} has no slot in plan {self.plan_id}")
        return LinkPlan(
            sysid,
            self.plan_id,
            self.rate_hz,
            self.batch_len,
            self.cycle_s,
            slot.start_s,
            slot.len_s,
            std_interval_s,
            step_mult=self.step_mult,
            cell_m=self.cell_m,
            depth_slot_start_s=self.depth_slot_start_s,
            depth_slot_len_s=self.depth_slot_len_s,
        )

    def message_for_many(self, sysids: Sequence[int], std_interval_s: float = 0.0) -> LinkPlan:
        """One OCEANO_LINK_PLAN (``target_system`` 0) for the vessels ``sysids``, which lie within
        32 consecutive slots of the plan: what a fleet that joins gets in one frame instead of one
        each."""
        index = {s.sysid: k for k, s in enumerate(self.slots)}
        ks = sorted(index[s] for s in sysids if s in index)
        if not ks or ks[-1] - ks[0] >= 32:
            raise LinkPlanError(
                f"systems {sorted(sysids)}: need 1-32 consecutive slots of plan {self.plan_id}"
            )
        wanted = set(sysids)
        order = tuple(s.sysid if s.sysid in wanted else 0 for s in self.slots[ks[0] : ks[-1] + 1])
        first = self.slots[ks[0]]
        step = self.slots[1].start_s - self.slots[0].start_s if len(self.slots) > 1 else first.len_s
        return LinkPlan(
            0,
            self.plan_id,
            self.rate_hz,
            self.batch_len,
            self.cycle_s,
            first.start_s,
            first.len_s,
            std_interval_s,
            target_component=0,
            step_mult=self.step_mult,
            slot_step_s=round(step, 3),
            slot_order=order,
            cell_m=self.cell_m,
            depth_slot_start_s=self.depth_slot_start_s,
            depth_slot_len_s=self.depth_slot_len_s,
        )

    @property
    def uplink_bytes_per_cycle(self) -> int:
        """Bytes the GCS may send in its slot after the beacon (a guard before the first
        vessel's)."""
        return max(0, int((self.gcs_slot_s - self.guard_s) * self.bytes_per_s) - HEARTBEAT_BYTES)


@functools.lru_cache(maxsize=64)
def batch_frame_bytes(batch_len: int, signed: bool = False) -> int:
    """Largest frame of a realistic run packed in batches of ``batch_len`` (bytes on the air)."""
    samples = realistic_samples(n=max(40, 4 * batch_len))
    enc = Encoder(1, 1)
    sizes = [
        len(enc.encode(SampleBatch(tuple(samples[i : i + batch_len]))))
        for i in range(0, len(samples) - batch_len + 1, batch_len)
    ]
    return max(sizes) + (SIGNATURE_BYTES if signed else 0)


@functools.lru_cache(maxsize=256)
def telemetry_frame_bytes(
    batch_len: int, steps: tuple[int, ...] = DEFAULT_STEPS, signed: bool = False
) -> int:
    """Largest OCEANO_TELEMETRY frame of a realistic run in batches of ``batch_len`` at ``steps``,
    with a path's progress in the status (bytes on the air)."""
    samples = realistic_samples(n=max(40, 4 * batch_len))
    enc = Encoder(1, 1)
    status = tc.Status(10, True, False, (1, 350, 320, False))
    coarse = steps != tc.FULL_STEPS
    sizes = [
        len(enc.encode(Telemetry(tuple(samples[i : i + batch_len]), status, steps, coarse)))
        for i in range(0, len(samples) - batch_len + 1, batch_len)
    ]
    return max(sizes) + (SIGNATURE_BYTES if signed else 0)


def _vessel_bytes_per_cycle(
    cycle_s: float,
    rate_hz: float,
    batch_len: int,
    signed: bool,
    margin: float,
    encoding: str,
    steps: tuple[int, ...],
) -> float:
    batches = math.ceil(rate_hz * cycle_s / batch_len - 1e-9)
    if encoding == "telemetry":
        return batches * telemetry_frame_bytes(batch_len, steps, signed) * (1.0 + margin)
    extra = SIGNATURE_BYTES if signed else 0
    heartbeats = math.ceil(cycle_s - 1e-9)  # 1 Hz
    # A progress report (PATH_ACK) every cycle keeps the GCS's view of the path fresh.
    raw = (
        batches * batch_frame_bytes(batch_len, signed)
        + heartbeats * (HEARTBEAT_BYTES + extra)
        + (PATH_ACK_BYTES + extra)
    )
    return raw * (1.0 + margin)


def depth_slot_s(
    depth_bytes_per_s: float, cycle_s: float, vessels: int, bps: float, signed: bool = False
) -> float:
    """The depth slot's length (s, whole ms; 0 when ``depth_bytes_per_s`` is 0): one frame of
    :data:`DEPTH_SLOT_BYTES`, or of ``depth_bytes_per_s`` × ``cycle_s`` × ``vessels`` (each
    vessel's turn comes every ``vessels`` cycles) when that is more, up to the largest frame."""
    if depth_bytes_per_s <= 0:
        return 0.0
    need = math.ceil(depth_bytes_per_s * cycle_s * max(1, vessels) - 1e-9)
    frame = min(DEPTH_FRAME_MAX_BYTES, max(DEPTH_SLOT_BYTES, need))
    frame += SIGNATURE_BYTES if signed else 0
    return math.ceil(frame / bps * 1000 - 1e-6) / 1000


def plan_channel(
    vessels: Sequence[VesselTraffic],
    *,
    baud: int = BAUD,
    rate_hz: float = 5.0,
    cycle_s: float = 1.0,
    uplink_reserve: float = 0.15,
    guard_s: float = DEFAULT_GUARD_S,
    margin: float = 0.05,
    signed: bool = False,
    plan_id: int = 1,
    max_cycle_s: float = 4.0,
    min_rate_hz: float = 1.0,
    steps: tuple[int, ...] = DEFAULT_STEPS,
    encoding: str = "telemetry",
    order: Sequence[int] = (),
    join_minislot_s: float = DEFAULT_JOIN_MINISLOT_S,
    depth_bytes_per_s: float = 0.0,
    cell_m: float = DEFAULT_CELL_M,
) -> ChannelPlan:
    """Plan the channel for ``vessels``.

    Every oceano vessel sends one batch of ``rate_hz * cycle_s`` samples per cycle in its slot,
    at the step multiples ``steps`` (``FULL_STEPS``: full resolution). When that does not fit,
    the cycle is lengthened (longer batches: less overhead, more latency) up to
    ``max_cycle_s``, then the rate is halved, down to ``min_rate_hz``. Slots follow ``order``
    (the previous plan's), then the new vessels by system id: a vessel that joins then changes
    no other vessel's slot, and only it needs a new OCEANO_LINK_PLAN. ``depth_bytes_per_s``:
    the depth summaries asked for each oceano vessel (B/s; > 0: a shared depth slot, see the
    module docstring and :func:`depth_slot_s`), in the lattice of ``cell_m`` cells (m).
    """
    if baud <= 0 or not 0 <= uplink_reserve < 1 or cycle_s <= 0 or rate_hz <= 0 or guard_s < 0:
        raise LinkPlanError(
            f"baud={baud}, rate_hz={rate_hz}, uplink_reserve={uplink_reserve}, cycle_s={cycle_s}, "
            f"guard_s={guard_s}: need baud > 0, rate > 0, reserve in [0, 1), cycle > 0, guard >= 0"
        )
    if encoding not in ("telemetry", "batch"):
        raise LinkPlanError(f"encoding={encoding!r}: need 'telemetry' or 'batch'")
    if not (0 <= depth_bytes_per_s <= 65535 and 0.1 <= cell_m <= 6553.5):
        raise LinkPlanError(
            f"depth_bytes_per_s={depth_bytes_per_s}, cell_m={cell_m}: need 0..65535 B/s and "
            "0.1..6553.5 m cells"
        )
    steps = tc.check_steps(steps)
    bps = bytes_per_s(baud)
    present = {v.sysid for v in vessels if v.kind == "oceano"}
    kept = list(dict.fromkeys(s for s in order if s in present))
    oceano = kept + sorted(present - set(kept))
    contention_per_s = sum(v.standard_bytes_per_s for v in vessels if v.kind != "oceano") / bps
    notes: list[str] = []
    tried = []
    rate = rate_hz
    chosen = None
    while chosen is None:
        cycle = cycle_s
        while cycle <= max_cycle_s + 1e-9:
            batch = max(1, round(rate * cycle))
            per = (
                _vessel_bytes_per_cycle(cycle, rate, batch, signed, margin, encoding, steps) / bps
                + guard_s
            )
            # Whole milliseconds, as the link plan carries them: the slots then lie exactly a
            # step apart, and one OCEANO_LINK_PLAN can place a whole run of them.
            per = math.ceil(per * 1000 - 1e-6) / 1000
            depth_s = depth_slot_s(depth_bytes_per_s, cycle, len(oceano), bps, signed)
            depth_total = depth_s + guard_s if depth_s else 0.0
            need = (
                uplink_reserve * cycle + contention_per_s * cycle + per * len(oceano) + depth_total
            )
            tried.append(f"{rate:g} Hz, {cycle:g} s cycle: {need / cycle:.0%}")
            if need <= cycle and batch <= 255:
                chosen = (rate, cycle, batch, per, need, depth_s)
                break
            cycle += cycle_s
        if chosen is None:
            if rate <= min_rate_hz:
                raise LinkPlanError(
                    f"{len(oceano)} oceano vessels and {len(vessels) - len(oceano)} standard ones "
                    f"do not fit {baud} baud with {uplink_reserve:.0%} uplink reserve "
                    f"(tried {'; '.join(tried)})"
                )
            rate = max(min_rate_hz, rate / 2)
    rate, cycle, batch, per, need, depth_s = chosen
    if (rate, cycle) != (rate_hz, cycle_s):
        notes.append(
            f"asked {rate_hz:g} Hz in a {cycle_s:g} s cycle; the channel holds {rate:g} Hz in a "
            f"{cycle:g} s cycle (batches of {batch})"
        )
    # The GCS's slot opens the cycle, then the depth slot (if any), then the vessel slots in
    # ``order`` (a vessel that joins takes the next slot and moves none of the others), then the
    # join window (``JOIN_SHARE`` of what is free after them). The rest stays free: a boat whose
    # clock runs a little slow (a sped-up simulation on a busy machine) still ends its slot before
    # the next beacon.
    gcs_slot = uplink_reserve * cycle
    beacon_s = HEARTBEAT_BYTES / bps  # vessels time their slots from the end of the beacon
    first_ms, per_ms = round((gcs_slot - beacon_s) * 1000), round(per * 1000)
    depth_ms = round((depth_s + guard_s) * 1000) if depth_s else 0
    slots = [
        Slot(sysid, (first_ms + depth_ms + i * per_ms) / 1000, round(per - guard_s, 3))
        for i, sysid in enumerate(oceano)
    ]
    free_from = gcs_slot + depth_ms / 1000 + per * len(oceano)
    free = cycle - free_from - contention_per_s * cycle
    join_len = 0.0
    if join_minislot_s > 0 and free >= 2 * join_minislot_s:
        join_len = join_minislot_s * min(
            MAX_JOIN_MINISLOTS, max(2, int(free * JOIN_SHARE / join_minislot_s + 1e-9))
        )
    return ChannelPlan(
        plan_id,
        cycle,
        rate,
        batch,
        gcs_slot,
        tuple(slots),
        contention_per_s * cycle,
        need / cycle,
        bps,
        tuple(notes),
        steps if encoding == "telemetry" else tc.FULL_STEPS,
        guard_s,
        round(free_from - beacon_s, 3),
        join_len,
        float(depth_bytes_per_s),
        float(cell_m),
        first_ms / 1000 if depth_s else 0.0,
        depth_s,
    )


PLAN_RECORD_SCHEMA = "oceano.link-plan/1"


def plan_record(plan: ChannelPlan) -> dict[str, Any]:
    """``plan`` as a JSON object (:func:`plan_from_record` takes it back exactly): what a state DB
    keeps, so that a restarted GCS runs the plan its boats still keep to."""
    depth = (
        {"depth_slot_start_s": plan.depth_slot_start_s, "depth_slot_len_s": plan.depth_slot_len_s}
        if plan.depth_slot_len_s
        else {}
    )
    return {
        "schema": PLAN_RECORD_SCHEMA,
        "plan_id": plan.plan_id,
        "cycle_s": plan.cycle_s,
        "rate_hz": plan.rate_hz,
        "batch_len": plan.batch_len,
        "gcs_slot_s": plan.gcs_slot_s,
        "slots": [[s.sysid, s.start_s, s.len_s] for s in plan.slots],
        "contention_s": plan.contention_s,
        "utilisation": plan.utilisation,
        "bytes_per_s": plan.bytes_per_s,
        "notes": list(plan.notes),
        "step_mult": list(plan.step_mult),
        "guard_s": plan.guard_s,
        "join_start_s": plan.join_start_s,
        "join_len_s": plan.join_len_s,
        "depth_bytes_per_s": plan.depth_bytes_per_s,
        "cell_m": plan.cell_m,
        **depth,  # (only with a depth slot: the record of a plan without is what it was)
    }


def plan_from_record(doc: object) -> ChannelPlan:
    """The plan a :func:`plan_record` object holds; raises :class:`LinkPlanError` naming the field
    of one that is not a plan (read from a file: nothing in it is trusted)."""
    if not isinstance(doc, dict) or doc.get("schema") != PLAN_RECORD_SCHEMA:
        raise LinkPlanError(
            f"link plan record: expected a JSON object of schema {PLAN_RECORD_SCHEMA!r}"
        )

    def num(name: str, lo: float, hi: float) -> float:
        v = doc.get(name)
        if (
            isinstance(v, bool)
            or not isinstance(v, (int, float))
            or not (math.isfinite(v) and lo <= v <= hi)
        ):
            raise LinkPlanError(
                f"link plan record: {name} = {v!r}: expected a number in {lo:g}..{hi:g}"
            )
        return v

    plan_id = num("plan_id", 1, 65535)
    cycle = num("cycle_s", 1e-3, 3600.0)
    batch = num("batch_len", 1, 255)
    if plan_id != int(plan_id) or batch != int(batch):
        raise LinkPlanError(
            f"link plan record: plan_id = {plan_id!r}, batch_len = {batch!r}: expected integers"
        )
    slots, seen = [], set()
    raw = doc.get("slots")
    if not isinstance(raw, list) or len(raw) > 254:
        raise LinkPlanError(
            "link plan record: slots: expected a list of at most 254 [sysid, start_s, len_s]"
        )
    for k, item in enumerate(raw):
        ok = (
            isinstance(item, list)
            and len(item) == 3
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in item)
        )
        if ok:
            sysid, start, length = item
            ok = (
                sysid == int(sysid)
                and 1 <= sysid <= 254
                and sysid not in seen
                and math.isfinite(start)
                and math.isfinite(length)
                and start >= 0
                and length > 0
                and start + length <= cycle + 1e-9
            )
        if not ok:
            raise LinkPlanError(
                f"link plan record: slots[{k}] = {item!r}: expected [sysid 1..254 (once), start_s "
                f">= 0, len_s > 0] within the {cycle:g} s cycle"
            )
        seen.add(int(sysid))
        slots.append(Slot(int(sysid), float(start), float(length)))
    notes, steps = doc.get("notes"), doc.get("step_mult")
    if not (
        isinstance(notes, list)
        and all(isinstance(n, str) and len(n) <= 1000 for n in notes)
        and len(notes) <= 16
    ):
        raise LinkPlanError("link plan record: notes: expected a list of at most 16 strings")
    try:
        steps = tc.check_steps(tuple(steps)) if isinstance(steps, list) else None
    except (ValueError, TypeError) as exc:
        raise LinkPlanError(f"link plan record: step_mult: {exc}") from None
    if steps is None:
        raise LinkPlanError("link plan record: step_mult: expected a list of step multiples")
    return ChannelPlan(
        int(plan_id),
        float(cycle),
        num("rate_hz", 1e-3, 1000.0),
        int(batch),
        num("gcs_slot_s", 0.0, cycle),
        tuple(slots),
        num("contention_s", 0.0, cycle),
        num("utilisation", 0.0, 1.0 + 1e-9),
        num("bytes_per_s", 1e-3, 1e9),
        tuple(notes),
        steps,
        num("guard_s", 0.0, cycle),
        num("join_start_s", 0.0, cycle),
        num("join_len_s", 0.0, cycle),
        # (a record of a GCS before the depth summaries has neither: none planned, 5 m cells)
        num("depth_bytes_per_s", 0.0, 65535.0) if "depth_bytes_per_s" in doc else 0.0,
        num("cell_m", 0.1, 6553.5) if "cell_m" in doc else DEFAULT_CELL_M,
        # (nor a depth slot: a record of a GCS before it)
        num("depth_slot_start_s", 0.0, cycle) if "depth_slot_start_s" in doc else 0.0,
        num("depth_slot_len_s", 0.0, cycle) if "depth_slot_len_s" in doc else 0.0,
    )


def price_batches(
    rate_hz: float = 5.0,
    cycle_s: float = 1.0,
    *,
    signed: bool = False,
    max_cycle_s: float = 4.0,
    min_rate_hz: float = 1.0,
    steps: tuple[int, ...] = DEFAULT_STEPS,
) -> None:
    """Price every batch length a plan of these settings may choose, ahead of the first plan.

    :func:`batch_frame_bytes` packs a realistic run the first time it sees a length (1-2 ms
    each, ~20 ms for all); a GCS does this at start-up rather than while a fleet it has just
    found waits for its plan. A plan for a channel of 1 baud tries every combination and fits
    none.
    """
    try:
        plan_channel(
            [VesselTraffic(1)],
            baud=1,
            rate_hz=rate_hz,
            cycle_s=cycle_s,
            signed=signed,
            max_cycle_s=max_cycle_s,
            min_rate_hz=min_rate_hz,
            steps=steps,
        )
    except LinkPlanError:
        pass


__all__ = [
    "DEFAULT_GUARD_S",
    "DEFAULT_SIGMAS",
    "DEFAULT_STEPS",
    "DEPTH_FRAME_MAX_BYTES",
    "DEPTH_SLOT_BYTES",
    "PLAN_RECORD_SCHEMA",
    "SURVEY_DEPTH_BYTES_PER_S",
    "ChannelPlan",
    "LinkPlanError",
    "Slot",
    "VesselTraffic",
    "batch_frame_bytes",
    "depth_slot_s",
    "plan_channel",
    "plan_from_record",
    "plan_record",
    "price_batches",
    "telemetry_frame_bytes",
]
