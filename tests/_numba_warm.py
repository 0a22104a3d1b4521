"""A pytest plugin that compiles the fleet step's numba kernel once, in the process that starts the
run, before any xdist worker or test process imports it.

``estimator._kernel`` compiles at import and caches the machine code beside the package
(numba's ``cache=True``); a fresh clone has no cache, so every process that imported it before the
first had written its cache compiled it again: each xdist worker on its first estimator test, and
every ``oceano gcs`` the e2e tests started in the suite's first minute (the fleet filter's
``auto`` backend is numba). Compiled here, they all load it (~1 s against ~5 s of CPU a compile,
3-4 times that at load 4). Without numba there is nothing to compile."""

from __future__ import annotations


def pytest_configure(config) -> None:
    if hasattr(config, "workerinput"):  # an xdist worker: the controller compiled it first
        return
    try:
        import estimator._kernel  # noqa: F401  (compiled and cached as it is imported)
    except ImportError:
        pass
