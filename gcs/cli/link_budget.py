"""``oceano link-budget``: what each encoding costs on the shared radio channel.

The rows of :func:`dialect.budget.measure` price each encoding as a stream (bytes a sample, a
boat's bytes a second, the boats that fit in what the uplink reserve leaves). The encoding the
GCS uses, ``OCEANO_TELEMETRY`` (one frame a cycle with the boat's status folded in, at the
noise-tied steps, in a time-division slot with its guard), is priced by the GCS's own link plan
(:func:`gcs.core.linkplan.plan_channel`), not by a formula beside it: its "max boats" is the
largest fleet the plan keeps at ``--rate`` in a ``--cycle`` s cycle (12 at 9600 baud, 5 Hz, 1 s,
15 % reserve, unsigned; 10 signed), the figure the README and ``benchmarks/README.md`` state.
"""

from __future__ import annotations

import argparse

COMMAND = "link-budget"
HELP = "bytes on the air per sample and boats per channel, for each telemetry encoding"
IN_USE = "oceano_telemetry"  # the encoding the GCS's link plan schedules
PLAN_MARGIN = 0.05  # plan_channel's margin on a slot's frames


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from dialect.units import BAUD, BITS_PER_BYTE_8N1

    parser.add_argument(
        "--baud",
        type=int,
        default=BAUD,
        help=f"channel rate, bits/s (8N1: baud/{BITS_PER_BYTE_8N1} bytes/s)",
    )
    parser.add_argument(
        "--rate", type=float, default=5.0, metavar="HZ", help="samples per second per boat"
    )
    parser.add_argument(
        "--batch", type=int, default=5, metavar="N", help="samples per OCEANO_SAMPLE_BATCH"
    )
    parser.add_argument(
        "--cycle",
        type=float,
        default=1.0,
        metavar="S",
        help="the link plan's cycle for OCEANO_TELEMETRY, s (one frame a cycle; default 1)",
    )
    parser.add_argument(
        "--uplink-reserve",
        type=float,
        default=0.15,
        metavar="FRACTION",
        help="share of the channel kept free for the uplink",
    )
    parser.add_argument(
        "--signed", action="store_true", help="MAVLink 2 signed frames (13 bytes more each)"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def telemetry_budget(params, cycle_s: float = 1.0, max_boats: int = 254):
    """OCEANO_TELEMETRY priced by the GCS's link plan, a :class:`dialect.budget.EncodingBudget`.

    A boat sends ``rate × cycle`` samples a cycle in frames of the plan's batch (the largest
    frame of a realistic run, :func:`gcs.core.linkplan.telemetry_frame_bytes`); its airtime is
    its slot (the frames, the plan's 5 % margin and the radio's guard, whole ms) over the cycle;
    its max boats the largest fleet :func:`~gcs.core.linkplan.plan_channel` plans at the rate and
    cycle asked (0 when one boat does not fit). Raises :class:`gcs.errors.LinkPlanError` for
    settings no plan takes.
    """
    import math

    from dialect.budget import EncodingBudget
    from gcs.core.linkplan import (
        DEFAULT_GUARD_S,
        DEFAULT_STEPS,
        VesselTraffic,
        plan_channel,
        telemetry_frame_bytes,
    )
    from gcs.errors import LinkPlanError

    def plan(n: int):
        return plan_channel(
            [VesselTraffic(i + 1) for i in range(n)],
            baud=params.baud,
            rate_hz=params.rate_hz,
            cycle_s=cycle_s,
            uplink_reserve=params.uplink_reserve,
            signed=params.signed,
            max_cycle_s=cycle_s,  # the count is at the cycle asked: a longer one is another row
            min_rate_hz=params.rate_hz,
        )

    batch = max(1, round(params.rate_hz * cycle_s))
    frame = telemetry_frame_bytes(batch, DEFAULT_STEPS, params.signed)
    frames_per_s = math.ceil(params.rate_hz * cycle_s / batch - 1e-9) / cycle_s
    try:
        one = plan(1)
        slot_s = one.slots[0].len_s + one.guard_s
    except LinkPlanError:  # not one boat fits: the slot it would need, as the plan sizes it
        slot_s = frames_per_s * cycle_s * frame * (1 + PLAN_MARGIN) / params.bytes_per_s
        slot_s = math.ceil((slot_s + DEFAULT_GUARD_S) * 1000 - 1e-6) / 1000
    fits = 0
    lo, hi = 1, max_boats  # the largest n that plans: fits(n) is monotone in n
    while lo <= hi:
        mid = (lo + hi) // 2
        try:
            plan(mid)
        except LinkPlanError:  # mid boats do not fit
            hi = mid - 1
        else:
            fits, lo = mid, mid + 1
    return EncodingBudget(
        IN_USE,
        f"OCEANO_TELEMETRY (in use): {batch} samples a frame, the status folded in (no "
        f"HEARTBEAT), in a {slot_s * 1000:.0f} ms slot a {cycle_s:g} s cycle, its "
        f"{DEFAULT_GUARD_S * 1000:g} ms guard included",
        frame / batch,
        frame * frames_per_s,
        slot_s / cycle_s,
        fits,
    )


def run(args: argparse.Namespace) -> int:
    import json
    import sys

    from dialect.budget import LinkParams, format_table, measure, standard_boats, to_json
    from dialect.errors import DialectRangeError
    from gcs.errors import LinkPlanError

    try:
        if not args.cycle > 0:
            raise LinkPlanError(f"--cycle {args.cycle!r}: must be > 0 s")
        params = LinkParams(
            baud=args.baud,
            rate_hz=args.rate,
            batch_len=args.batch,
            uplink_reserve=args.uplink_reserve,
            signed=args.signed,
        )
        in_use = telemetry_budget(params, args.cycle)
    except (DialectRangeError, LinkPlanError) as exc:
        print(f"oceano link-budget: {exc}", file=sys.stderr)
        return 2
    budgets = measure(params) + [in_use]
    boats = standard_boats(params)
    if args.json:
        # Whole stock boats are a separate table: their rates are the streams', not --rate.
        out = to_json(params, budgets)
        out["in_use"] = IN_USE
        out["link"]["cycle_s"] = args.cycle
        out["standard_boats"] = to_json(params, boats)["encodings"]
        print(json.dumps(out, indent=2))
    else:
        print(format_table(params, budgets + boats))
        n = in_use.max_boats
        print(
            f"in use: {IN_USE}, {n} boat{'' if n == 1 else 's'} at {params.rate_hz:g} Hz "
            f"({in_use.description.partition(': ')[2]}); the link plan's count. The other "
            "rows are streams, without slots or guards"
        )
    return 0
