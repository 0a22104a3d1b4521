"""Fixtures shared by the estimator tests."""

import pytest


@pytest.fixture(params=["numba", "numpy"])
def backend(request):
    """Each :class:`~estimator.fleet.FleetFilter` backend (numba skipped when not installed)."""
    if request.param == "numba":
        pytest.importorskip("numba")
    return request.param
