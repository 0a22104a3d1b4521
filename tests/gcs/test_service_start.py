"""What the service does before its loop runs, so that a fleet found at once does not pay for it."""

from __future__ import annotations

import asyncio

from gcs.config import GcsConfig, LinkConfig
from gcs.core.linkplan import (
    LinkPlanError,
    VesselTraffic,
    batch_frame_bytes,
    plan_channel,
    telemetry_frame_bytes,
)
from gcs.service.shell import GcsService


def test_start_prices_every_plan_the_core_can_make_at_its_own_steps() -> None:
    """After start, planning a channel of 250 vessels (too many for 9 600 baud: every cycle and
    rate is tried) packs no frame: every size it needs was priced at the core's steps."""
    telemetry_frame_bytes.cache_clear()
    batch_frame_bytes.cache_clear()
    cfg = GcsConfig(fleet="t", links=(LinkConfig("udpin:127.0.0.1:0"),))

    async def started() -> GcsService:
        service = GcsService(cfg)
        await service.start()
        service.close()
        return service

    cc = asyncio.run(started()).core.config
    priced = telemetry_frame_bytes.cache_info()
    assert priced.misses >= 8  # every batch length of 5 Hz x 1-4 s and of the lower rates, twice
    for signed in (False, True):
        try:
            plan_channel(
                [VesselTraffic(k) for k in range(1, 251)],
                rate_hz=cc.rate_hz,
                cycle_s=cc.cycle_s,
                signed=signed,
                steps=cc.steps,
                encoding=cc.encoding,
            )
        except LinkPlanError:
            pass
    after = telemetry_frame_bytes.cache_info()
    assert after.misses == priced.misses
    assert after.hits > priced.hits
