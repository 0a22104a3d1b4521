"""What a boat says of the sea floor: its gridded cell summaries and its nadir depth (no I/O).

The survey's cells are one lattice in the fleet's local ENU frame (the mission origin every
vessel holds from OCEANO_ORIGIN): cell ``(i, j)`` covers east ``[i·c, (i+1)·c)`` and north
``[j·c, (j+1)·c)`` metres, ``c`` the cell size (:data:`DEFAULT_CELL_M` unless the link plan says
otherwise). :func:`cell_of` and :func:`cell_centre` are the one definition of that lattice, used
by the boat that grids its soundings, the GCS that merges them and the exports that draw them.

Depth is metres, positive down, below the water surface at the transducer's time (no tide
reduction). ``sigma_m`` is a cell's standard (1σ) uncertainty of its depth: S-44's 95 % figure
is 1.96 σ. :func:`combine_summaries` is how two summaries of one cell become one (a boat's queue
combines a cell it closed again before sending it, as the GCS's merge would).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: The survey lattice's cell size, m (the issue's 5 m cells: a 120° swath over 10 m of water
#: spans about seven of them).
DEFAULT_CELL_M = 5.0
#: Cell indices are int16 on the link: ±32 767 cells (±164 km at 5 m cells) around the origin.
CELL_INDEX_MAX = 32_767


def cell_of(x_m: float, y_m: float, cell_m: float = DEFAULT_CELL_M) -> tuple[int, int]:
    """The cell ``(i, j)`` holding the local ENU point ``(x_m, y_m)`` (m)."""
    return math.floor(x_m / cell_m), math.floor(y_m / cell_m)


def cell_centre(i: int, j: int, cell_m: float = DEFAULT_CELL_M) -> tuple[float, float]:
    """The local ENU centre ``(x_m, y_m)`` of cell ``(i, j)`` (m)."""
    return (i + 0.5) * cell_m, (j + 0.5) * cell_m


@dataclass(frozen=True, slots=True)
class CellSummary:
    """One cell's soundings as a boat gridded them when it left the cell.

    ``depth_m`` is the depth at the cell's centre from the soundings the boat accepted (fliers
    rejected on board), by a weighted plane fit: a plain mean is biased on a slope where the
    swath grazes the cell (:class:`simulator.vehicle.soundings.OnboardGrid`); ``sigma_m`` the 1σ
    uncertainty of that depth (the sounder's per-sounding uncertainty over √hits on a flat,
    well-covered cell, scaled up by the residuals' spread), ``min_m``/``max_m`` the shallowest
    and deepest accepted sounding, ``hits`` how many were accepted (≥ 1). All depths m,
    positive down.
    """

    i: int
    j: int
    depth_m: float
    sigma_m: float
    hits: int
    min_m: float
    max_m: float


@dataclass(frozen=True, slots=True)
class DepthReport:
    """One OCEANO_DEPTH_CELLS frame: the cells a boat closed since its last frame.

    ``time_boot_ms`` is on the telemetry's clock (the vessel's boot, as OCEANO_TELEMETRY's):
    when the frame's last cell was closed. ``nadir_m`` is the latest nadir (single-beam or
    centre-beam) depth, m, and ``nadir_age_ms`` how long before ``time_boot_ms`` it was
    measured (NaN depth: no nadir depth yet). ``cell_m`` echoes the lattice's cell size the
    boat gridded with, so a GCS never merges cells of another lattice.
    """

    time_boot_ms: int
    cell_m: float
    nadir_m: float
    nadir_age_ms: int
    cells: tuple[CellSummary, ...]


def combine_summaries(a: CellSummary, b: CellSummary) -> CellSummary:
    """One summary of a cell from two of its summaries over disjoint soundings (the boat came
    back before the first was sent): what the GCS's merge would make of the two
    (:mod:`gcs.survey.judge`), inverse-variance weighted, hits added, min and max kept, and two
    that disagree beyond 3 σ of their difference widened to their own DerSimonian–Laird
    ``τ²`` (σ = half the difference for equal σ), so one summary on the link says no less."""
    wa, wb = a.sigma_m**-2, b.sigma_m**-2
    w = wa + wb
    depth = (wa * a.depth_m + wb * b.depth_m) / w
    q = (a.depth_m - b.depth_m) ** 2 / (a.sigma_m**2 + b.sigma_m**2)
    var = 1.0 / w
    if q > 9.0:
        ww = wa * wa + wb * wb
        var += (q - 1.0) / (w - ww / w) * ww / (w * w)
    return CellSummary(
        a.i,
        a.j,
        depth,
        math.sqrt(var),
        a.hits + b.hits,
        min(a.min_m, b.min_m),
        max(a.max_m, b.max_m),
    )


__all__ = [
    "CELL_INDEX_MAX",
    "DEFAULT_CELL_M",
    "CellSummary",
    "DepthReport",
    "cell_centre",
    "cell_of",
    "combine_summaries",
]
