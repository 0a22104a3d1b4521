"""Test-run wiring: the end-to-end tests (real processes on loopback, ``@pytest.mark.e2e``) run in
two xdist groups, so that under ``pytest -n 2 --dist loadgroup`` (README's command) each worker runs
one group's tests one after another (their module fixtures once) and the in-process tests fill the
gaps. The groups are split by what they load the machine with: :data:`SPED_UP` holds the modules
whose processes run sped-up clocks (the demos: many processes, each busy), the other group the
modules whose processes mostly wait on wall-clock time (real-time boats, MAVSDK, MAVProxy), so two
sped-up demos never share the 2 cores. Without xdist the marker does nothing."""

from __future__ import annotations

import pytest

#: Modules (file stems) of the sped-up group; every other e2e module is in the wall-clock group.
SPED_UP = frozenset(
    {
        "test_demo_survey",
        "test_demo_bathymetry",
        "test_demo_processes",
        "test_demo_words",
        "test_demo_web",
        "test_demo_sigterm",
        "test_pieces_speed",
        "test_mesh",
        "test_survey_restart",
        "test_telemetry_spoof",
        "test_survey_fleet",
        "test_browser",
        "test_survey_overlay",
    }
)


def pytest_collection_modifyitems(config, items) -> None:
    for item in items:
        if item.get_closest_marker("e2e") is not None:
            group = "e2e-sped-up" if item.path.stem in SPED_UP else "e2e-wall-clock"
            item.add_marker(pytest.mark.xdist_group(group))
