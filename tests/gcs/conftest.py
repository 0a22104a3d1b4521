"""Fixtures of the bus tests (tests/gcs/test_bus*.py): a free Zenoh endpoint on loopback and a
:class:`~gcs.bus.FleetBus` listening on it (its embedded router), closed after the test."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from gcs.bus import BusConfig, FleetBus
from tests.gcs.test_bus import free_endpoint


@pytest.fixture
def endpoint() -> str:
    return free_endpoint()


@pytest.fixture
def bus(endpoint: str) -> Iterator[FleetBus]:
    with FleetBus(BusConfig(fleet="test", listen=(endpoint,))) as b:
        yield b
