"""Bytes on the air per full vessel sample, per encoding, against standard MAVLink messages.

    python benchmarks/link_budget.py [--baud 9600] [--rate 5] [--batch 5]

Every figure comes from frames packed from a realistic run (dialect.budget.realistic_samples);
the last column is each encoding's bytes per sample relative to GLOBAL_POSITION_INT + ATTITUDE +
SCALED_IMU, the peer. The oceano_telemetry row is the encoding in use, priced and counted by the
GCS's link plan (gcs.cli.link_budget.telemetry_budget).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the repository, before gcs.py here

from dialect.budget import LinkParams, format_table, measure
from dialect.units import BAUD
from gcs.cli.link_budget import telemetry_budget


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--baud", type=int, default=BAUD)
    parser.add_argument("--rate", type=float, default=5.0)
    parser.add_argument("--batch", type=int, default=5)
    args = parser.parse_args()
    for signed in (False, True):
        params = LinkParams(baud=args.baud, rate_hz=args.rate, batch_len=args.batch, signed=signed)
        rows = measure(params) + [telemetry_budget(params)]  # the encoding in use, as planned
        print(format_table(params, rows, ratio_to="standard"))
        print()
    print("batch length sweep (unsigned): samples per frame -> bytes per sample, max boats")
    for n in (1, 2, 3, 5, 8, 10, 20):
        b = {
            e.name: e for e in measure(LinkParams(baud=args.baud, rate_hz=args.rate, batch_len=n))
        }["oceano_batch"]
        print(f"  {n:>3} -> {b.bytes_per_sample:6.2f} B, {b.max_boats} boats")


if __name__ == "__main__":
    main()
