"""Test-run wiring: the end-to-end tests (real processes on loopback, ``@pytest.mark.e2e``) run in
three xdist groups, so that under ``pytest -n 2 --dist loadgroup`` (README's command) a worker runs
a group's tests one after another (their module fixtures once) and the in-process tests fill the
gaps. The groups are split by what they load the machine with: :data:`SPED_UP` holds the modules
whose processes run sped-up clocks (the demos: many processes, each busy), so two sped-up demos
never share the 2 cores; the other modules' processes mostly wait on wall-clock time (real-time
boats, MAVSDK, MAVProxy) and are two groups, :data:`WALL_CLOCK_2` and the rest (about 455 and
450 s of a loaded run's durations): as one group of 900 s they were the longest unit of work,
longer than half the suite once the rest got quicker, and waiting tests may overlap each other as
they overlap the sped-up group. (xdist's ``loadscope-reorder``, its default, hands the groups out
first, the largest first; the in-process tests fill the workers after.)

An in-process module whose tests share a fixture of module (or class) scope is a group of its own
(``module:<path>``): ``loadgroup`` hands every other test out one by one, so the module's tests
went to both workers and each paid the fixture (the honest-σ run, 15 s, twice; the soundings flow's
13-17 s, twice). Without xdist the marker does nothing."""

from __future__ import annotations

import pytest

#: The fleet kernel compiled once, before the workers and the e2e processes import it.
pytest_plugins = ["tests._numba_warm"]

#: Modules (file stems) of the sped-up group; every other e2e module is in a wall-clock group.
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

#: Modules (file stems) of the second wall-clock group; every other e2e module not sped up is in the
#: first.
WALL_CLOCK_2 = frozenset(
    {
        "test_restart_quiet",
        "test_stop_words",
        "test_mavproxy_proxy",
        "test_mavsdk_commands",
        "test_chart_browser",
        "test_depth_layer",
        "test_gcs_words",
        "test_mavsdk_proxy",
        "test_key_rotation_live",
        "test_restart",
        "test_output_faults",
        "test_link_reconnect",
    }
)

#: The fixture scopes whose value the tests of one module share.
SHARED_SCOPES = frozenset({"module", "class", "package"})


def _shares_a_fixture(item) -> bool:
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return False
    return any(defs[-1].scope in SHARED_SCOPES for defs in info.name2fixturedefs.values() if defs)


def pytest_collection_modifyitems(config, items) -> None:
    for item in items:
        if item.get_closest_marker("e2e") is not None:
            stem = item.path.stem
            group = (
                "e2e-sped-up"
                if stem in SPED_UP
                else "e2e-wall-clock-2"
                if stem in WALL_CLOCK_2
                else "e2e-wall-clock"
            )
            item.add_marker(pytest.mark.xdist_group(group))
        elif _shares_a_fixture(item):
            item.add_marker(pytest.mark.xdist_group(f"module:{item.nodeid.split('::')[0]}"))
