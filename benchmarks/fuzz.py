"""A million fuzz cases through Oceano's frame parser, against pymavlink's own parser.

    python benchmarks/fuzz.py [--cases 1000000]

Each case is garbage (random bytes, a mutated or truncated frame, a wrong length byte, a
random message id with a random payload) followed by one intact HEARTBEAT. Reported: cases per
second, exceptions escaping, bytes unaccounted for, and how many of the intact frames behind the
garbage each parser recovers. Peer: pymavlink's generated ``MAVLink.parse_buffer`` with
``robust_parsing`` (what mavutil uses), on the same bytes in the same run.
"""

from __future__ import annotations

import argparse
import time

import dialect as mav
from dialect.fuzz import cases
from dialect.stream import Frame, FrameParser


def run_oceano(items) -> tuple[float, int, int, int]:
    p = FrameParser(datagram=True)
    found = errors = 0
    t0 = time.perf_counter()
    for data, tail in items:
        try:
            events = p.feed(data)
        except Exception:
            errors += 1
            continue
        found += any(isinstance(e, Frame) and e.raw == tail for e in events)
    dt = time.perf_counter() - t0
    s = p.stats
    return dt, found, errors, s.bytes_in - s.bytes_good - s.bytes_discarded - p.pending


def run_pymavlink(items) -> tuple[float, int, int]:
    m = mav.MAVLink(None)
    m.robust_parsing = True
    found = errors = 0
    t0 = time.perf_counter()
    for data, tail in items:
        try:
            msgs = m.parse_buffer(data) or []
        except Exception:
            errors += 1
            m = mav.MAVLink(None)
            m.robust_parsing = True
            continue
        found += any(getattr(x, "get_msgbuf", lambda: b"")() == tail for x in msgs)
    return time.perf_counter() - t0, found, errors


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", type=int, default=1_000_000)
    ap.add_argument("--seed", type=int, default=3)
    args = ap.parse_args()
    items = list(cases(args.cases, seed=args.seed))
    dt, found, errors, unaccounted = run_oceano(items)
    print(
        f"oceano FrameParser: {args.cases} cases in {dt:.1f} s ({args.cases / dt:,.0f}/s), "
        f"exceptions {errors}, "
        f"bytes unaccounted {unaccounted}, intact frames recovered {found}/{args.cases} "
        f"({found / args.cases:.2%})"
    )
    dt2, found2, errors2 = run_pymavlink(items)
    print(
        f"pymavlink parse_buffer (robust): {dt2:.1f} s ({args.cases / dt2:,.0f}/s), "
        f"exceptions {errors2}, "
        f"intact frames recovered {found2}/{args.cases} ({found2 / args.cases:.2%})"
    )
    print(
        f"ratio: oceano recovers {found / max(found2, 1):.2f}x the frames pymavlink does, at "
        f"{dt2 / dt:.2f}x its speed"
    )


if __name__ == "__main__":
    main()
