"""The live grid again, from the tlog: what the GCS had over the radio, rebuilt frame by frame.

The GCS writes every frame it hears to its tlog before it handles it, so replaying a tlog through
a fresh core (:func:`gcs.records.replay.replay_soundings`) gives the same depth reports, on the
same clock, with the same fused horizontal σ, in the same order, as the running GCS fed its
survey's :class:`~gcs.survey.grid.LiveGrid`; merging them again gives that grid cell for cell.
This is the grid's second durability (the first is the survey's record in the state DB, written
every two seconds): a state DB lost with its disk, the tlog still gives the chart.

The area is the survey's (its record's, when the state DB is at hand) or, without one, the box
around every cell reported plus :data:`BOX_MARGIN_M`.
"""

from __future__ import annotations

from pathlib import Path

from shapely.geometry import box

from ..core import CoreConfig
from ..errors import SurveyError
from ..records.replay import replay_soundings
from .grid import LiveGrid
from .s44 import s44_order

#: Without a survey area: the reported cells' box grown by this much, m.
BOX_MARGIN_M = 10.0


def rebuild_grid(
    tlog: str | Path,
    config: CoreConfig | None = None,
    area=None,
    order: str = "1a",
) -> LiveGrid:
    """The live grid of the depth reports in ``tlog`` over ``area`` (a planner Region; None: the
    reports' own box); raises :class:`~gcs.errors.SurveyError` when the tlog holds none."""
    reports = list(replay_soundings(tlog, *([config] if config is not None else [])))
    if not reports:
        raise SurveyError(f"{tlog}: no depth reports (OCEANO_DEPTH_CELLS) in this tlog")
    cell_m = reports[0].report.cell_m
    if area is None:
        i = [c.i for s in reports for c in s.report.cells if s.report.cell_m == cell_m]
        j = [c.j for s in reports for c in s.report.cells if s.report.cell_m == cell_m]
        m = BOX_MARGIN_M
        area = box(min(i) * cell_m - m, min(j) * cell_m - m, (max(i) + 1) * cell_m + m,
                   (max(j) + 1) * cell_m + m)  # fmt: skip
    grid = LiveGrid(cell_m, s44_order(order), area)
    for s in reports:  # (a report before its vessel's first fix is refused and counted, as live)
        grid.add(s.report.cells, s.horizontal_sigma_m, s.report.cell_m)
    grid.flush()
    return grid


__all__ = ["BOX_MARGIN_M", "rebuild_grid"]
