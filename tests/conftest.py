"""Test-run wiring: the end-to-end tests (real processes on loopback, ``@pytest.mark.e2e``) share one
xdist group, so that under ``pytest -n 2 --dist loadgroup`` (README's command) they run one after
another on one worker, their module fixtures once, while the in-process tests use the other core.
Without xdist the marker does nothing."""

from __future__ import annotations

import pytest


def pytest_collection_modifyitems(config, items) -> None:
    for item in items:
        if item.get_closest_marker("e2e") is not None:
            item.add_marker(pytest.mark.xdist_group("e2e"))
