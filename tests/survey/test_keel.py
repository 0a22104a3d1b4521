"""Under-keel safety (gcs.survey.keel): shallow water under a survey boat or on its path ahead in
the live grid holds it, once per approach."""

from __future__ import annotations

import numpy as np
from shapely.geometry import box

from dialect.soundings import CellSummary
from gcs.survey.grid import LiveGrid
from gcs.survey.keel import LOOKAHEAD_MIN_M, REARM_M, KeelWatch

CELL_M = 5.0


def _grid(shoal_i: int, shoal_depth_m: float = 1.2) -> LiveGrid:
    """A 300 m x 100 m area at 8 m, a shoal cell at column ``shoal_i`` of row 10 (y 50-55 m)."""
    grid = LiveGrid(CELL_M, "1a", box(0.0, 0.0, 300.0, 100.0))
    cells = [CellSummary(i, 10, 8.0, 0.02, 30, 7.9, 8.1) for i in range(60)]
    cells[shoal_i] = CellSummary(shoal_i, 10, shoal_depth_m + 0.1, 0.02, 30, shoal_depth_m, 1.5)
    grid.add(cells, 0.1, CELL_M)
    return grid


def _path(x0: float, x1: float) -> np.ndarray:
    x = np.arange(x0, x1, 1.0)
    return np.stack([x, np.full_like(x, 52.5)], axis=1)


def test_a_shoal_on_the_path_within_the_lookahead_holds_the_boat() -> None:
    grid = _grid(shoal_i=20)  # the shoal's cell spans x 100-105 m
    watch = KeelWatch({1: 2.0})
    alert = watch.ahead(1, (80.0, 52.5), 2.0, _path(81.0, 300.0), grid.shallowest_at, CELL_M)
    assert alert is not None and alert.what == "ahead"
    assert alert.depth_m == 1.2 and alert.xy_m == (102.5, 52.5)
    assert "1.20 m of water on its path ahead" in alert.text("boat 1")
    # Held once: not again from where it was held, again once it has moved REARM_M on.
    assert watch.ahead(1, (80.0, 52.5), 2.0, _path(81.0, 300.0), grid.shallowest_at, CELL_M) is None
    x = 80.0 + REARM_M + 1.0
    assert watch.ahead(1, (x, 52.5), 0.5, _path(x + 1, 300.0), grid.shallowest_at, CELL_M)
    assert watch.counts["ahead"] == 2


def test_water_deep_enough_or_beyond_the_lookahead_does_not() -> None:
    grid = _grid(shoal_i=40)  # x 200-205 m: 120 m ahead of a boat at x 80 m
    watch = KeelWatch({1: 2.0})
    assert LOOKAHEAD_MIN_M < 120.0 - 2.0 * 20.0
    assert watch.ahead(1, (80.0, 52.5), 2.0, _path(81.0, 300.0), grid.shallowest_at, CELL_M) is None
    deep = KeelWatch({1: 1.0})  # the shoal's 1.2 m is enough for a boat that needs 1 m
    near = _grid(shoal_i=20)
    assert deep.ahead(1, (80.0, 52.5), 2.0, _path(81.0, 300.0), near.shallowest_at, CELL_M) is None
    # A vessel without a limit is not watched.
    assert watch.ahead(2, (80.0, 52.5), 2.0, _path(81.0, 300.0), near.shallowest_at, CELL_M) is None


def test_shallow_nadir_under_the_boat_holds_it() -> None:
    watch = KeelWatch({1: 2.0})
    assert watch.nadir(1, 2.5, (10.0, 10.0)) is None
    assert watch.nadir(1, 1.7, None) is None  # no fused position yet: not under way
    alert = watch.nadir(1, 1.7, (10.0, 10.0))
    assert alert is not None and alert.what == "nadir" and "under the boat" in alert.text("b")
    assert watch.nadir(1, 1.6, (12.0, 10.0)) is None  # still held from there
    assert watch.nadir(1, 1.6, (10.0, 10.0 + REARM_M + 0.1)) is not None


def test_the_grid_reads_no_water_where_it_has_none_or_flags_a_flier() -> None:
    grid = _grid(shoal_i=20)
    d = grid.shallowest_at(np.array([20, 21, 200]), np.array([10, 10, 10]))
    assert d[0] == 1.2 and d[1] == 7.9 and np.isnan(d[2])
