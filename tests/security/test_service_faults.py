"""One input, one bug, never stops the service: faults injected into tick, handle and a command.

A real :class:`GcsService` on a UDP socket of loopback; the boat is a plain socket sending
oceano samples. Each injected exception is counted by where and kind, logged once, and the
samples that follow are still fused.
"""

from __future__ import annotations

import asyncio
import socket

import pytest

from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder
from gcs.config import GcsConfig, LinkConfig
from gcs.core.commands import CommandError
from gcs.service.shell import CommandFailed, GcsService


class _Once:
    """Wraps a method so that its first call (after arming) raises ``exc``."""

    def __init__(self, fn, exc: BaseException) -> None:
        self.fn, self.exc, self.armed = fn, exc, False

    def __call__(self, *a, **kw):
        if self.armed:
            self.armed = False
            raise self.exc
        return self.fn(*a, **kw)


async def _until(predicate, limit: int = 400) -> bool:
    for _ in range(limit):
        if predicate():
            return True
        await asyncio.sleep(0.01)
    return predicate()


def test_injected_faults_are_survived_counted_and_logged_once(
    caplog: pytest.LogCaptureFixture,
) -> None:
    async def scenario() -> None:
        service = GcsService(GcsConfig(links=(LinkConfig("udpin:127.0.0.1:0"),)))
        core = service.core
        tick = core.tick = _Once(core.tick, RuntimeError("injected in tick"))
        handle = core.handle = _Once(core.handle, KeyError("injected in handle"))
        command = core.command = _Once(core.command, ZeroDivisionError("injected in a command"))
        stop = asyncio.Event()
        task = asyncio.create_task(service.run(stop))
        await service.ready.wait()
        boat = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        enc = Encoder(1, 1)
        batches = dm.split_batches(realistic_samples(200), 5)

        def send(k: int) -> None:
            boat.sendto(enc.encode(batches[k]), service.local_address())

        try:
            send(0)
            assert await _until(lambda: core.stats["samples"] == 5)
            tick.armed = True
            assert await _until(lambda: not tick.armed)
            handle.armed = True
            send(1)  # this datagram meets the injected fault: it is lost, the next ones are not
            assert await _until(lambda: not handle.armed)
            for k in range(2, 6):
                send(k)
            assert await _until(lambda: core.stats["samples"] == 25)
            command.armed = True
            with pytest.raises(CommandFailed, match="injected in a command"):
                service.command({"verb": "status"})
            # The two commands that killed the GCS after replying ok are refused before anything
            # changes.
            for bad in (
                {"verb": "set_rates", "rate_hz": 0.001},
                {"verb": "assign", "vessel": 1, "waypoints": [[0, 0], [3e7, 0]]},
            ):
                with pytest.raises(CommandError):
                    service.command(bad)
            status = service.command({"verb": "status"})
            beacons = core.stats["beacons"]
            assert await _until(lambda: core.stats["beacons"] >= beacons + 2)  # the loop goes on
            faults = status["service"]["faults"]
            assert faults == {
                "tick:RuntimeError": 1,
                "handle:KeyError": 1,
                "command:ZeroDivisionError": 1,
            }
            assert status["service"]["command_errors"] == 3
            for k in range(6, 8):
                send(k)
            assert await _until(lambda: core.stats["samples"] == 35)
        finally:
            boat.close()
            stop.set()
            await task

    asyncio.run(scenario())
    logged = [r for r in caplog.records if "logged once" in r.getMessage()]
    assert len(logged) == 3 and all(r.exc_info for r in logged)
