"""The GCS core's memory is bounded by its fleet and its configuration, not by how long it runs.

Issue 30: under a steady fleet the GCS's resident size grew ~40 B for every sample received (each
vessel's sample ages were a deque of 4 096 Python floats, filling for 14 minutes at 5 Hz). Here
the core runs in process on the simulated clock under a synthetic fleet, and tracemalloc counts
the bytes still held at the end of a run that were not held at its start, per sample received.
The long form, the real processes for 30 minutes, is benchmarks/soak.py.
"""

from __future__ import annotations

import gc
import tracemalloc

import numpy as np
import pytest

from dialect.messages import SampleBatch, Valid, VesselSample
from dialect.stream import Encoder
from gcs.core import CoreConfig, GcsCore
from gcs.core.downlink import SampleAges
from gcs.core.fusion import Fusion
from gcs.errors import ConfigError

RATE_HZ, BATCH = 5, 5  # one frame of 5 samples a second per vessel, as benchmarks/gcs.py sends
#: Bytes a run may leave held per sample received. Measured after the fix: 0.15 to 0.37 B a sample
#: over runs of 6 000 to 18 000 samples (2 to 3 kB in all, not growing with the run: a dict
#: resized, the latest states replaced); before it, 31 B a sample.
BOUND_B_PER_SAMPLE = 1.0


def _frame(enc: Encoder, n: int, end_ms: int, noise: np.ndarray) -> bytes:
    period_ms = 1000 // RATE_HZ
    return enc.encode(
        SampleBatch(
            tuple(
                VesselSample(
                    end_ms - (BATCH - 1 - k) * period_ms,
                    10.0 * n + 0.4 * end_ms / 1000 + noise[k, 0],
                    5.0 + noise[k, 1],
                    0.4,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    Valid.ALL,
                )
                for k in range(BATCH)
            )
        )
    )


def _drive(core: GcsCore, encs: list[Encoder], first_s: int, seconds: int, rng) -> int:
    """Every vessel's frame each second of the simulated clock, spread over the second, the core
    ticked between; the samples sent."""
    n = len(encs)
    for s in range(first_s, first_s + seconds):
        noise = rng.normal(0, 0.5, (n, BATCH, 2))
        for i, enc in enumerate(encs):
            t = s + i / n
            core.receive(
                "l", ("127.0.0.1", 20000 + i), _frame(enc, i + 1, int((t + 10) * 1000), noise[i]), t
            )
            if i % 10 == 0:
                core.tick(t)
    return n * seconds * BATCH


def _held_b(before: tracemalloc.Snapshot, after: tracemalloc.Snapshot) -> int:
    return sum(d.size_diff for d in after.compare_to(before, "filename"))


def test_core_holds_no_bytes_per_sample() -> None:
    vessels, seconds = 40, 30
    core = GcsCore(CoreConfig(lost_after_s=30.0))
    core.add_link("l")
    encs = [Encoder(i + 1, 1) for i in range(vessels)]
    rng = np.random.default_rng(1)
    tracemalloc.start(1)
    try:
        # The warm-up makes every vessel's structures (its slot, ring, latest state, link report)
        # and lets the dicts reach their size; what the run adds after it grows with time.
        t = 10
        _drive(core, encs, 0, t, rng)
        gc.collect()
        before = tracemalloc.take_snapshot()
        sent = _drive(core, encs, t, seconds, rng)
        gc.collect()
        after = tracemalloc.take_snapshot()
    finally:
        tracemalloc.stop()
    assert core.stats["samples"] == (t + seconds) * vessels * BATCH  # every sample was fused
    held = _held_b(before, after)
    assert held / sent < BOUND_B_PER_SAMPLE, (
        f"{held} B held after {sent} samples: {held / sent:.1f} B a sample"
    )


def test_sample_ages_keep_a_fixed_ring_of_the_latest() -> None:
    ages = SampleAges(keep=8, floor_s=0.0)
    assert ages.percentile(99) is None and len(ages) == 0
    ages.add(100.0, [99.0])  # lag 1 s: the freshest sample, the floor of every age
    ages.add(200.0, [190.0] * 20)  # 10 s lags, more than the ring holds: the 1 s lag is pushed out
    assert len(ages) == 8
    assert ages.percentile(50) == 9.0  # ages over the 8 held, against the least lag ever seen
    with pytest.raises(ConfigError, match="keep"):
        SampleAges(keep=0)
    with pytest.raises(ConfigError, match="sample_age_window"):
        CoreConfig(sample_age_window=0)


def test_a_forgotten_vessel_leaves_nothing_in_the_fusion() -> None:
    """A stock boat gone for the retention time: its filter slot is freed and its kind forgotten,
    so a vessel that comes back later with that id starts as any new vessel (an oceano boat)."""
    fusion = Fusion()
    samples = [
        VesselSample(1000 + 200 * k, 0.4 * k, 5.0, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0, Valid.ALL)
        for k in range(5)
    ]
    fusion.set_kind(7, "standard")
    assert len(fusion.fuse({7: samples})) == 5
    assert (fusion.filter.indices.size, fusion.standard_filter.indices.size) == (0, 1)
    fusion.forget(7)
    assert fusion.last_time(7) is None and fusion.standard_filter.indices.size == 0
    fusion.fuse({7: samples})
    assert (fusion.filter.indices.size, fusion.standard_filter.indices.size) == (1, 0)
