"""The link budget comes from packed frames and meets the dialect's targets."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from dialect.budget import LinkParams, measure, realistic_samples
from dialect.errors import DialectRangeError
from dialect.messages import SampleBatch
from dialect.stream import Encoder


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "gcs.cli", "link-budget", *args],
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_cli_json_meets_targets() -> None:
    out = _cli("--json")
    assert out.returncode == 0, out.stderr
    enc = json.loads(out.stdout)["encodings"]
    assert set(enc) == {
        "standard",
        "high_latency2",
        "oceano_sample",
        "oceano_batch",
        "oceano_telemetry",  # the encoding in use, priced by the GCS's link plan
    }
    assert enc["oceano_sample"]["bytes_per_sample"] <= 32
    assert enc["oceano_batch"]["bytes_per_sample"] <= 14
    assert enc["oceano_batch"]["max_boats"] >= 8
    assert enc["standard"]["max_boats"] == 1
    assert enc["standard"]["bytes_per_sample"] > 3 * enc["oceano_sample"]["bytes_per_sample"]
    assert {"vx", "vy", "yaw_rate"} <= set(enc["high_latency2"]["missing"])


def test_figures_are_the_real_frames() -> None:
    params = LinkParams(rate_hz=5, batch_len=5)
    samples = realistic_samples(50)
    budgets = {b.name: b for b in measure(params, samples)}
    enc = Encoder(1, 1)
    frame_bytes = [len(enc.encode(SampleBatch(tuple(samples[i : i + 5])))) for i in range(0, 50, 5)]
    assert budgets["oceano_batch"].bytes_per_sample == pytest.approx(sum(frame_bytes) / 50)
    assert budgets["oceano_sample"].bytes_per_sample == pytest.approx(
        sum(len(enc.encode(s)) for s in samples) / 50
    )
    # Capacity follows from the bytes: max boats * per-boat rate fits in what the reserve leaves.
    for b in budgets.values():
        assert (
            b.max_boats * b.bytes_per_boat_s <= 0.85 * 960 < (b.max_boats + 1) * b.bytes_per_boat_s
        )


def test_signing_costs_13_bytes_a_frame() -> None:
    plain = {b.name: b for b in measure(LinkParams())}
    signed = {b.name: b for b in measure(LinkParams(signed=True))}
    assert signed["oceano_sample"].bytes_per_sample - plain[
        "oceano_sample"
    ].bytes_per_sample == pytest.approx(13)
    assert signed["oceano_batch"].bytes_per_sample - plain[
        "oceano_batch"
    ].bytes_per_sample == pytest.approx(13 / 5)


def test_longer_batches_cost_less_per_sample() -> None:
    costs = [
        {b.name: b for b in measure(LinkParams(batch_len=n))}["oceano_batch"].bytes_per_sample
        for n in (1, 2, 5, 10)
    ]
    assert costs == sorted(costs, reverse=True)


def test_bad_parameters_are_named() -> None:
    with pytest.raises(DialectRangeError, match="uplink_reserve"):
        LinkParams(uplink_reserve=1.5)
    out = _cli("--batch", "0")
    assert out.returncode == 2 and "batch_len" in out.stderr
