"""The live grid on the bus: tiles with deltas, and the bathymetry summary (sans-IO payloads).

A console on the ship's network must not get the whole grid every second, so the grid goes out
tile by tile (:data:`~gcs.survey.grid.TILE_CELLS` × 32 cells), under
``oceano/<fleet>/survey/<id>/grid/<ti>_<tj>`` (``ti = floor(i / 32)``, ``tj = floor(j / 32)``),
and only the tiles whose cells changed since their last put, at most once an update period.
A put is a **delta** (``"full": false``: only the cells that changed) or, every
:data:`FULL_EVERY` puts of a tile and on request, a **full** tile (``"full": true``: every cell
of the tile with data; a cell not listed has none).

``oceano.survey.grid_tile/1`` (JSON)::

    {"schema": "oceano.survey.grid_tile/1", "survey": "s1", "tile": [ti, tj],
     "tile_cells": 32, "cell_m": 5.0,
     "origin": {"lat_deg": 57.0525, "lon_deg": 9.927},   # the local ENU frame's origin
     "order": "1a", "seq": 7, "full": false,
     "cells": {"k": [j_local * 32 + i_local, ...],
               "depth_m": [...], "u95_m": [...], "hits": [...], "min_m": [...], "max_m": [...],
               "ok": [1 | 0, ...],        # compliant with the order
               "flag": [0 | 1 | 2, ...]}} # none, flier, inconsistent

Cell ``k`` of tile ``(ti, tj)`` is lattice cell ``i = 32·ti + k % 32``, ``j = 32·tj + k // 32``,
covering east ``[i·cell_m, (i+1)·cell_m)`` and north ``[j·cell_m, (j+1)·cell_m)`` m of the origin
(local ENU). Depths are metres, positive down, floats rounded to cm; ``u95_m`` is the 95 %
vertical uncertainty. ``seq`` counts the tile's puts (1, 2, ...): a console that sees a gap
(``seq`` not one more than the last it applied) keeps what it has and waits for the next full
tile (or asks for one: ``{"verb": "survey", "action": "grid", "id": ...}``).

``oceano.survey.bathymetry/1`` (kind ``bathymetry``, on change)::

    {"schema": "oceano.survey.bathymetry/1", "survey": "s1", "order": "1a",
     "cells": n_area_cells, "with_data": n, "compliant": n, "compliant_share": 0.0..1.0,
     "least_depth_m": d | null, "least_depth_xy_m": [x, y] | null,
     "holidays": [{"xy_m": [[x, y], ...]}, ...],   # exterior rings, local ENU m, the largest
     "holidays_count": n, "depth_range_m": [min, max] | null}
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from shapely.geometry import Polygon

from planner.geodesy import GeoOrigin

from ..schemas import SCHEMA_SURVEY_BATHYMETRY as SCHEMA_BATHYMETRY
from ..schemas import SCHEMA_SURVEY_GRID_TILE as SCHEMA_GRID_TILE
from .grid import TILE_CELLS, LiveGrid

#: Every this many puts of a tile, the put is a full tile.
FULL_EVERY = 30
#: Holidays described in the bathymetry payload (the largest), and their rings' simplification, m.
MAX_PAYLOAD_HOLIDAYS = 50
HOLIDAY_SIMPLIFY_M = 1.0


def tile_kind(ti: int, tj: int) -> str:
    """The key suffix of tile ``(ti, tj)``: ``grid/<ti>_<tj>``."""
    return f"grid/{ti}_{tj}"


def _cm(a: np.ndarray) -> list:
    return [None if not np.isfinite(v) else v for v in np.round(a.astype(float), 2).tolist()]


def tile_payload(
    grid: LiveGrid, survey_id: str, ti: int, tj: int, origin: GeoOrigin, seq: int, full: bool
) -> dict:
    """``oceano.survey.grid_tile/1`` of tile ``(ti, tj)``: every cell with data (``full``) or
    those changed since the tile was last sent."""
    c = grid.tile_cells(ti, tj, only_unsent=not full)
    k = c["k"]
    cells: dict[str, list] = {"k": k.tolist()}
    if len(k):
        cells |= {
            "depth_m": _cm(c["depth_m"]),
            "u95_m": _cm(c["u95_m"]),
            "hits": c["hits"].tolist(),
            "min_m": _cm(c["min_m"]),
            "max_m": _cm(c["max_m"]),
            "ok": c["ok"].astype(int).tolist(),
            "flag": c["flag"].astype(int).tolist(),
        }
    else:
        cells |= {key: [] for key in ("depth_m", "u95_m", "hits", "min_m", "max_m", "ok", "flag")}
    return {
        "schema": SCHEMA_GRID_TILE,
        "survey": survey_id,
        "tile": [ti, tj],
        "tile_cells": TILE_CELLS,
        "cell_m": grid.cell_m,
        "origin": {"lat_deg": origin.lat_deg, "lon_deg": origin.lon_deg},
        "order": grid.order.name,
        "seq": seq,
        "full": full,
        "cells": cells,
    }


def bathymetry_payload(grid: LiveGrid, survey_id: str) -> dict:
    """``oceano.survey.bathymetry/1``: the grid's figures and its largest holidays."""
    least = grid.least_depth()
    rng = grid.depth_range()
    hol = grid.holidays()
    rings = []
    for h in hol[:MAX_PAYLOAD_HOLIDAYS]:
        if h.polygon is None:
            continue
        simple = h.polygon.simplify(HOLIDAY_SIMPLIFY_M)
        for poly in getattr(simple, "geoms", [simple]):
            if isinstance(poly, Polygon) and not poly.is_empty:
                xy = np.round(np.asarray(poly.exterior.coords), 1).tolist()
                rings.append({"xy_m": xy})
    return {
        "schema": SCHEMA_BATHYMETRY,
        "survey": survey_id,
        "order": grid.order.name,
        "cells": grid.area_cells,
        "with_data": grid.with_data,
        "compliant": grid.compliant,
        "compliant_share": round(grid.compliant_share(), 4),
        "least_depth_m": None if least is None else round(least[0], 2),
        "least_depth_xy_m": None if least is None else [round(v, 1) for v in least[1]],
        "holidays": rings,
        "holidays_count": len(hol),
        "depth_range_m": None if rng is None else [round(rng[0], 2), round(rng[1], 2)],
    }


@dataclass
class TileFeed:
    """What one survey's grid has put on the bus: each tile's ``seq``, and full tiles owed."""

    seq: dict[tuple[int, int], int] = field(default_factory=dict)
    full_due: bool = False  # every tile with data goes full at the next put

    def take(self, grid: LiveGrid, survey_id: str, origin: GeoOrigin) -> list[tuple[str, dict]]:
        """``(kind, payload)`` of every tile to put now: changed tiles (delta, or full every
        :data:`FULL_EVERY` puts), and every tile with data full when one was requested."""
        tiles = grid.tiles() if self.full_due else grid.unsent_tiles()
        out = []
        for ti, tj in sorted(tiles):
            n = self.seq.get((ti, tj), 0) + 1
            self.seq[(ti, tj)] = n
            full = self.full_due or n == 1 or n % FULL_EVERY == 0
            out.append((tile_kind(ti, tj), tile_payload(grid, survey_id, ti, tj, origin, n, full)))
            grid.mark_sent(ti, tj)
        self.full_due = False
        return out


__all__ = [
    "FULL_EVERY",
    "SCHEMA_BATHYMETRY",
    "SCHEMA_GRID_TILE",
    "TileFeed",
    "bathymetry_payload",
    "tile_kind",
    "tile_payload",
]
