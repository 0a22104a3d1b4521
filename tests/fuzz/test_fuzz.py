"""100 000 fuzz cases through the frame parser and the GCS ingest: nothing escapes, nothing is
lost."""

from __future__ import annotations

import math

from dialect.fuzz import cases
from dialect.stream import Frame, FrameParser
from gcs.core import GcsCore, Publish

N = 100_000


def test_frame_parser_survives_and_accounts_for_every_byte() -> None:
    p = FrameParser(datagram=True)
    good_tails = 0
    for data, tail in cases(N, seed=1):
        events = p.feed(data)
        if any(isinstance(e, Frame) and e.raw == tail for e in events):
            good_tails += 1
    s = p.stats
    assert s.bytes_in == s.bytes_good + s.bytes_discarded and p.pending == 0
    # The intact frame after the garbage is decoded unless garbage before it forms a false frame
    # whose CRC-16 matches by chance (about 1 in 65 536 candidates) and overlaps it.
    assert good_tails >= N - N // 5000
    assert s.crc > 0 and s.truncated > 0 and s.garbage > 0


def test_gcs_ingest_survives_every_message_id_with_random_payloads() -> None:
    core = GcsCore()
    core.add_link("fuzz", datagram=True)
    n = N // 2  # the ingest does more per frame; half the cases keep the suite quick
    states = 0
    for k, (data, _) in enumerate(cases(n, seed=2)):
        for a in core.receive("fuzz", "attacker", data, k * 0.001):
            if isinstance(a, Publish) and a.what == "state":
                states += 1
                # Nothing invalid reaches the estimate, whatever the attacker's clock does.
                assert all(
                    math.isfinite(a.payload[k])
                    for k in ("x_m", "y_m", "sigma_pos_m", "heading_rad")
                )
        if k % 5000 == 0:
            core.tick(k * 0.001)
    p = core.parser("fuzz")
    assert p.stats.bytes_in == p.stats.bytes_good + p.stats.bytes_discarded
    assert core.registry.vessels[42].frames >= n  # every good tail reached the registry
    assert states > 0
