"""A survey's live depth grid as a console holds it: the GCS's grid tiles and bathymetry summary,
checked and bounded (sans-IO).

The GCS puts its live grid (issue 26) as tiles of 32 × 32 cells of the survey lattice
(:mod:`dialect.soundings`: cell ``(i, j)`` covers east ``[i·c, (i+1)·c)`` and north
``[j·c, (j+1)·c)`` m in the fleet's local ENU frame around the tiles' ``origin``) on
``oceano/<fleet>/survey/<id>/grid/<ti>_<tj>`` (``ti = floor(i / 32)``), and a summary of the whole
grid on ``oceano/<fleet>/survey/<id>/bathymetry``. A tile is ``full`` (it replaces what a console
holds) or a delta (the cells listed change, the others stay); a delta whose ``seq`` is not newer
than the tile's is ignored, so that deltas apply in order whatever the bus does.

Everything here is input from the bus and is treated as such: :func:`check_tile` and
:func:`check_bathymetry` turn a decoded payload into a value with every field's type, range and
length checked, or raise :class:`DepthPayloadError` whose ``reason`` the caller counts (the payload
is then dropped, never half applied). :class:`DepthGrids` keeps the merged tiles, at most
:data:`MAX_TILES` of them over :data:`MAX_SURVEYS` surveys (numpy arrays: about 22 kB a tile), and
gives a browser each update (:meth:`TileUpdate.message`) and, for one that connects late, every tile
at once (:meth:`DepthGrids.snapshot`). Depths are m, positive down; ``u95_m`` is the 95 %
uncertainty of a cell's depth; ``ok`` whether the cell meets the survey's IHO S-44 order; ``flag``
0 none, 1 flier, 2 inconsistent.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, TypeGuard

import numpy as np

from dialect.soundings import CELL_INDEX_MAX
from gcs.bus.keys import grid_tile_of, is_fleet_name, parse_survey_key
from gcs.errors import BusError
from gcs.schemas import SCHEMA_SURVEY_BATHYMETRY as SCHEMA_BATHYMETRY
from gcs.schemas import SCHEMA_SURVEY_GRID_TILE as SCHEMA_GRID_TILE

#: Cells along a tile's side.
TILE_CELLS = 32
CELLS_PER_TILE = TILE_CELLS * TILE_CELLS
#: Tile indices reachable by the lattice's int16 cell indices.
TILE_INDEX_MAX = CELL_INDEX_MAX // TILE_CELLS + 1
#: Tiles a console keeps over all surveys (1 M cells, 26 km² at 5 m cells; about 22 MB).
MAX_TILES = 1024
#: Surveys a console keeps grids of (as :data:`gcs.operator.console.MAX_SURVEYS`).
MAX_SURVEYS = 16
#: Holiday polygons of a summary, and their vertices in all.
MAX_HOLIDAYS = 256
MAX_HOLIDAY_POINTS = 20_000
#: IHO S-44 Ed. 6 orders a survey may name.
ORDERS = ("exclusive", "special", "1a", "1b", "2")
#: The deepest sea floor is under 11 km: a depth beyond this bound is not a depth.
MAX_DEPTH_M = 12_000.0
#: A local ENU coordinate beyond this (m) is outside any lattice (±32 767 cells of at most 100 m).
MAX_XY_M = 4.0e6
#: A tile's cell columns, in the order a message lists them, and what each holds.
FLOAT_COLUMNS = ("depth_m", "u95_m", "min_m", "max_m")
INT_COLUMNS = ("hits", "ok", "flag")
#: Flags a cell may carry: none, flier, inconsistent (two boats disagree).
FLAGS = (0, 1, 2)


class DepthPayloadError(BusError, ValueError):
    """A grid tile or bathymetry summary from the bus that is not of its schema's shape.

    ``reason`` is the short name a console counts it under (``grid:cells``, ``bathymetry:share``).
    """

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


# ------------------------------------------------------------------ keys
def parse_grid_key(key: str) -> tuple[str, str, int, int] | None:
    """Split ``oceano/<fleet>/survey/<id>/grid/<ti>_<tj>`` into ``(fleet, id, ti, tj)``; None for
    any other key (tile indices out of the lattice's range included)."""
    survey = parse_survey_key(key)
    tile = None if survey is None else grid_tile_of(survey[2])
    if (
        survey is None
        or tile is None
        or not (is_fleet_name(survey[0]) and is_fleet_name(survey[1]))
    ):
        return None
    a, b = tile
    if not (-TILE_INDEX_MAX <= a < TILE_INDEX_MAX and -TILE_INDEX_MAX <= b < TILE_INDEX_MAX):
        return None
    return survey[0], survey[1], a, b


def parse_bathymetry_key(key: str) -> tuple[str, str, str] | None:
    """Split ``oceano/<fleet>/survey/<id>/bathymetry`` into ``(fleet, id, "bathymetry")``; None for
    any other key."""
    survey = parse_survey_key(key)
    if survey is None or survey[2] != "bathymetry" or not is_fleet_name(survey[0] + survey[1]):
        return None
    return survey


def _is_int_text(text: str) -> bool:
    digits = text[1:] if text.startswith("-") else text
    return 0 < len(digits) <= 5 and digits.isascii() and digits.isdigit()


# ------------------------------------------------------------------ checks
def _is_num(value: Any) -> TypeGuard[int | float]:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _is_int(value: Any) -> TypeGuard[int]:
    return isinstance(value, int) and not isinstance(value, bool)


def _number(payload: dict, name: str, where: str, lo: float, hi: float) -> float:
    value = payload.get(name)
    if not _is_num(value) or not lo <= value <= hi:
        raise DepthPayloadError(
            f"{where}:{name}", f"{where} {name}={value!r}: must be a number in [{lo}, {hi}]"
        )
    return float(value)


def _count(payload: dict, name: str, where: str) -> int:
    value = payload.get(name)
    if not _is_int(value) or value < 0:
        raise DepthPayloadError(
            f"{where}:{name}", f"{where} {name}={value!r}: must be an integer >= 0"
        )
    return int(value)


def _order(payload: dict, where: str) -> str:
    order = payload.get("order")
    if order not in ORDERS:
        raise DepthPayloadError(
            f"{where}:order", f"{where} order={order!r}: must be one of {ORDERS}"
        )
    return str(order)


def _origin(payload: dict) -> tuple[float, float]:
    origin = payload.get("origin")
    if not isinstance(origin, dict):
        raise DepthPayloadError("grid:origin", f"grid origin={origin!r}: must be an object")
    return (
        _number(origin, "lat_deg", "grid origin", -90.0, 90.0),
        _number(origin, "lon_deg", "grid origin", -180.0, 180.0),
    )


def _is_num_or_none(value: Any) -> bool:
    return value is None or _is_num(value)


def _column(cells: dict, name: str, n: int, integer: bool, unknown: bool = False) -> np.ndarray:
    """``cells[name]`` as an array of ``n`` (``unknown``: null may stand for a value not known,
    NaN in the array)."""
    values = cells.get(name)
    test = _is_int if integer else _is_num_or_none if unknown else _is_num
    if not (isinstance(values, list) and len(values) == n and all(test(v) for v in values)):
        kind = "integers" if integer else "finite numbers" + (" or null" if unknown else "")
        raise DepthPayloadError(
            "grid:cells",
            f"grid cells.{name}: must be a list of {n} {kind} (as long as cells.k), got "
            f"{type(values).__name__} of {len(values) if isinstance(values, list) else '-'}",
        )
    return np.asarray(values, dtype=np.int64 if integer else np.float64)


@dataclass(frozen=True)
class TileUpdate:
    """One tile payload, checked: which cells (``k = j_local * 32 + i_local``) and their values.

    ``columns`` maps each of :data:`FLOAT_COLUMNS` and :data:`INT_COLUMNS` to an array as long as
    ``k``. ``origin`` is ``(lat_deg, lon_deg)`` of the local ENU frame, ``cell_m`` the lattice's
    cell size (m).
    """

    survey: str
    ti: int
    tj: int
    seq: int
    full: bool
    cell_m: float
    origin: tuple[float, float]
    order: str
    k: np.ndarray
    columns: dict[str, np.ndarray]

    def message(self) -> dict:
        """The browser's ``grid`` message of this update (only the cells it lists)."""
        return _grid_message(
            self.survey,
            self.ti,
            self.tj,
            self.seq,
            self.full,
            (self.cell_m, self.origin),
            self.order,
            self.k,
            self.columns,
        )


def check_tile(payload: Any, survey: str, ti: int, tj: int) -> TileUpdate:
    """The tile payload received on survey ``survey``'s key of tile ``(ti, tj)``, checked.

    Raises :class:`DepthPayloadError` if anything is off: the schema, the survey or tile that the
    key names, the lattice (32 cells a side, a cell size in (0, 100] m, an origin), the ``seq``,
    ``full``, or the cells (equal-length lists of at most 1024, distinct indices in [0, 1024),
    finite depths in ±12 km, u95 >= 0, hits >= 1, ok 0/1, flag 0/1/2; ``u95_m``, ``min_m`` and
    ``max_m`` may be null, not known).
    """
    if not isinstance(payload, dict):
        raise DepthPayloadError("not_object", f"grid tile: {type(payload).__name__}, not an object")
    if payload.get("schema") != SCHEMA_GRID_TILE:
        raise DepthPayloadError(
            f"schema:{payload.get('schema')}",
            f"grid tile schema={payload.get('schema')!r}: must be {SCHEMA_GRID_TILE!r}",
        )
    if payload.get("survey") != survey or payload.get("tile") != [ti, tj]:
        raise DepthPayloadError(
            "grid:key",
            f"grid tile survey={payload.get('survey')!r} tile={payload.get('tile')!r}: the key "
            f"names survey {survey!r} tile [{ti}, {tj}]",
        )
    if payload.get("tile_cells") != TILE_CELLS:
        raise DepthPayloadError(
            "grid:tile_cells",
            f"grid tile_cells={payload.get('tile_cells')!r}: must be {TILE_CELLS}",
        )
    cell_m = _number(payload, "cell_m", "grid", 1e-3, 100.0)
    origin = _origin(payload)
    order = _order(payload, "grid")
    seq, full = payload.get("seq"), payload.get("full")
    if not _is_int(seq) or seq < 0 or not isinstance(full, bool):
        raise DepthPayloadError(
            "grid:seq", f"grid seq={seq!r} full={full!r}: must be an integer >= 0 and a boolean"
        )
    cells = payload.get("cells")
    k = cells.get("k") if isinstance(cells, dict) else None
    if not isinstance(cells, dict) or not isinstance(k, list) or len(k) > CELLS_PER_TILE:
        raise DepthPayloadError(
            "grid:cells", f"grid cells.k: must be a list of at most {CELLS_PER_TILE} cell indices"
        )
    n = len(k)
    ks = _column(cells, "k", n, integer=True)
    if n and (ks.min() < 0 or ks.max() >= CELLS_PER_TILE or np.unique(ks).size != n):
        raise DepthPayloadError(
            "grid:cells",
            f"grid cells.k: indices must be distinct and in [0, {CELLS_PER_TILE}), got "
            f"[{ks.min()}, {ks.max()}] with {n - np.unique(ks).size} repeated",
        )
    cols = {
        name: _column(cells, name, n, integer=False, unknown=name != "depth_m")
        for name in FLOAT_COLUMNS
    }
    cols |= {name: _column(cells, name, n, integer=True) for name in INT_COLUMNS}
    with np.errstate(invalid="ignore"):  # NaN (null) compares false: an unknown value passes
        bad = (
            (np.abs(cols["depth_m"]) > MAX_DEPTH_M)
            | (np.abs(cols["min_m"]) > MAX_DEPTH_M)
            | (np.abs(cols["max_m"]) > MAX_DEPTH_M)
            | (cols["u95_m"] < 0)
            | (cols["u95_m"] > MAX_DEPTH_M)
            | (cols["hits"] < 1)
            | ((cols["ok"] != 0) & (cols["ok"] != 1))
            | ~np.isin(cols["flag"], FLAGS)
        )
    if bad.any():
        at = int(np.flatnonzero(bad)[0])
        raise DepthPayloadError(
            "grid:cells",
            f"grid cell k={int(ks[at])}: "
            + ", ".join(f"{c}={cols[c][at].item()!r}" for c in (*FLOAT_COLUMNS, *INT_COLUMNS))
            + " (depths within ±12 km, 0 <= u95, hits >= 1, ok 0/1, flag 0/1/2)",
        )
    return TileUpdate(survey, ti, tj, int(seq), full, cell_m, origin, order, ks, cols)


def check_bathymetry(payload: Any, survey: str) -> dict:
    """The bathymetry summary of survey ``survey``, checked, as a new dict of only its known fields
    (holiday rings as ``[[x, y], ...]`` local ENU m, at most :data:`MAX_HOLIDAYS` polygons and
    :data:`MAX_HOLIDAY_POINTS` vertices; ``holidays_count`` how many there are, the rings being
    perhaps only the largest); ``least_depth_m``, ``least_depth_xy_m`` and
    ``depth_range_m`` may be None (no cell with data yet). Raises :class:`DepthPayloadError`."""
    if not isinstance(payload, dict):
        raise DepthPayloadError(
            "not_object", f"bathymetry: {type(payload).__name__}, not an object"
        )
    if payload.get("schema") != SCHEMA_BATHYMETRY:
        raise DepthPayloadError(
            f"schema:{payload.get('schema')}",
            f"bathymetry schema={payload.get('schema')!r}: must be {SCHEMA_BATHYMETRY!r}",
        )
    if payload.get("survey") != survey:
        raise DepthPayloadError(
            "bathymetry:key",
            f"bathymetry survey={payload.get('survey')!r}: the key names survey {survey!r}",
        )
    where = "bathymetry"
    out: dict[str, Any] = {
        "schema": SCHEMA_BATHYMETRY,
        "survey": survey,
        "order": _order(payload, where),
        "cells": _count(payload, "cells", where),
        "with_data": _count(payload, "with_data", where),
        "compliant": _count(payload, "compliant", where),
        "compliant_share": _number(payload, "compliant_share", where, 0.0, 1.0),
    }
    if not out["compliant"] <= out["with_data"]:
        raise DepthPayloadError(
            "bathymetry:counts",
            f"bathymetry compliant={out['compliant']} with_data={out['with_data']}: compliant "
            "cells are cells with data",
        )
    least = payload.get("least_depth_m")
    out["least_depth_m"] = (
        None
        if least is None
        else _number(payload, "least_depth_m", where, -MAX_DEPTH_M, MAX_DEPTH_M)
    )
    out["least_depth_xy_m"] = _pair(payload, "least_depth_xy_m", MAX_XY_M)
    out["depth_range_m"] = _pair(payload, "depth_range_m", MAX_DEPTH_M)
    rng = out["depth_range_m"]
    if rng is not None and rng[0] > rng[1]:
        raise DepthPayloadError(
            "bathymetry:depth_range_m", f"bathymetry depth_range_m={rng!r}: must be [min, max]"
        )
    holidays = payload.get("holidays", [])
    if not isinstance(holidays, list) or len(holidays) > MAX_HOLIDAYS:
        raise DepthPayloadError(
            "bathymetry:holidays",
            f"bathymetry holidays: must be a list of at most {MAX_HOLIDAYS} polygons",
        )
    rings, points = [], 0
    for h in holidays:
        xy = h.get("xy_m") if isinstance(h, dict) else None
        if not isinstance(xy, list) or not all(_is_xy(p) for p in xy) or len(xy) < 3:
            raise DepthPayloadError(
                "bathymetry:holidays",
                "bathymetry holidays[].xy_m: must be a list of >= 3 [x, y] points (local ENU m)",
            )
        points += len(xy)
        if points > MAX_HOLIDAY_POINTS:
            raise DepthPayloadError(
                "bathymetry:holidays",
                f"bathymetry holidays: more than {MAX_HOLIDAY_POINTS} vertices in all",
            )
        rings.append({"xy_m": [[float(p[0]), float(p[1])] for p in xy]})
    out["holidays"] = rings
    # How many holidays there are: the payload may list only the largest.
    out["holidays_count"] = (
        _count(payload, "holidays_count", where) if "holidays_count" in payload else len(rings)
    )
    return out


def _is_xy(p: Any) -> bool:
    return isinstance(p, list) and len(p) == 2 and all(_is_num(v) and abs(v) <= MAX_XY_M for v in p)


def _pair(payload: dict, name: str, bound: float) -> list[float] | None:
    value = payload.get(name)
    if value is None:
        return None
    if (
        not isinstance(value, list)
        or len(value) != 2
        or not all(_is_num(v) and abs(v) <= bound for v in value)
    ):
        raise DepthPayloadError(
            f"bathymetry:{name}",
            f"bathymetry {name}={value!r}: must be two finite numbers within ±{bound:g}, or null",
        )
    return [float(value[0]), float(value[1])]


def _grid_message(
    survey: str,
    ti: int,
    tj: int,
    seq: int,
    full: bool,
    lattice: tuple[float, tuple[float, float]],
    order: str,
    k: np.ndarray,
    columns: dict[str, np.ndarray],
) -> dict:
    cell_m, (lat, lon) = lattice
    cells: dict[str, list] = {"k": k.tolist()}
    for name in FLOAT_COLUMNS:
        values = np.round(columns[name].astype(np.float64), 3).tolist()
        cells[name] = [None if v != v else v for v in values]  # NaN: not known
    for name in INT_COLUMNS:
        cells[name] = columns[name].tolist()
    return {
        "t": "grid",
        "id": survey,
        "tile": [ti, tj],
        "seq": seq,
        "full": full,
        "cell_m": cell_m,
        "origin": {"lat_deg": lat, "lon_deg": lon},
        "order": order,
        "cells": cells,
    }


# ------------------------------------------------------------------ the store
@dataclass
class Tile:
    """One tile's cells as the console merged them: NaN depth where no data yet."""

    seq: int
    stamp: int | None
    columns: dict[str, np.ndarray] = field(
        default_factory=lambda: {
            **{c: np.full(CELLS_PER_TILE, np.nan, np.float32) for c in FLOAT_COLUMNS},
            "hits": np.zeros(CELLS_PER_TILE, np.int32),
            "ok": np.zeros(CELLS_PER_TILE, np.uint8),
            "flag": np.zeros(CELLS_PER_TILE, np.uint8),
        }
    )

    def set(self, k: np.ndarray, values: dict[str, np.ndarray], full: bool) -> None:
        if full:
            for name, col in self.columns.items():
                col[:] = np.nan if name in FLOAT_COLUMNS else 0
        for name, col in self.columns.items():
            col[k] = values[name]

    def with_data(self) -> np.ndarray:
        """The indices ``k`` of the cells that have data."""
        return np.flatnonzero(~np.isnan(self.columns["depth_m"]))


@dataclass
class SurveyGrid:
    """One survey's lattice (cell size m, origin ``(lat_deg, lon_deg)``), its S-44 order (the
    latest tile's) and its tiles by ``(ti, tj)``."""

    lattice: tuple[float, tuple[float, float]]
    order: str
    tiles: dict[tuple[int, int], Tile] = field(default_factory=dict)


class DepthGrids:
    """The tiles of every survey's live grid, merged as they come, bounded.

    Parameters
    ----------
    ignored : Counter
        Where payloads not applied are counted, by reason (the console's own counter, so one line
        says what was dropped): ``stale`` (an older zenoh stamp than the tile's), ``grid:old_seq``
        (a delta not newer than the tile), ``grid:lattice`` (a cell size or origin other than
        the survey's tiles'), ``grid:too_many_tiles``, ``too_many_surveys``.
    max_tiles, max_surveys : int
        The bounds (:data:`MAX_TILES`, :data:`MAX_SURVEYS`).
    """

    def __init__(
        self,
        ignored: Counter[str] | None = None,
        max_tiles: int = MAX_TILES,
        max_surveys: int = MAX_SURVEYS,
    ) -> None:
        self.ignored: Counter[str] = Counter() if ignored is None else ignored
        self.max_tiles = int(max_tiles)
        self.max_surveys = int(max_surveys)
        self.surveys: dict[str, SurveyGrid] = {}
        self.n_tiles = 0

    def apply(self, update: TileUpdate, stamp: int | None = None) -> bool:
        """Merge one checked tile payload (``stamp``: its zenoh timestamp, ns, or None); returns
        whether it changed what is held (if not, it is counted in :attr:`ignored`)."""
        grid = self.surveys.get(update.survey)
        lattice = (update.cell_m, update.origin)
        if grid is None:
            if len(self.surveys) >= self.max_surveys:
                return self._drop("too_many_surveys")
            grid = self.surveys[update.survey] = SurveyGrid(lattice, update.order)
        if grid.lattice != lattice:
            if grid.tiles:
                return self._drop("grid:lattice")
            grid.lattice = lattice
        key = (update.ti, update.tj)
        tile = grid.tiles.get(key)
        if tile is None:
            if self.n_tiles >= self.max_tiles:
                return self._drop("grid:too_many_tiles")
            tile = grid.tiles[key] = Tile(update.seq, stamp)
            self.n_tiles += 1
        elif stamp is not None and tile.stamp is not None and stamp < tile.stamp:
            return self._drop("stale")  # a late query reply racing a newer put
        elif not update.full and update.seq <= tile.seq:
            return self._drop("grid:old_seq")
        tile.set(update.k, update.columns, update.full)
        tile.seq = update.seq
        grid.order = update.order
        tile.stamp = stamp if stamp is not None else tile.stamp
        return True

    def _drop(self, reason: str) -> bool:
        self.ignored[reason] += 1
        return False

    def cells_with_data(self, survey: str) -> int:
        grid = self.surveys.get(survey)
        return 0 if grid is None else sum(t.with_data().size for t in grid.tiles.values())

    def snapshot(self) -> list[dict]:
        """A ``full`` grid message for every tile held (what a browser that connects late needs)."""
        out = []
        for sid in sorted(self.surveys):
            grid = self.surveys[sid]
            for (ti, tj), tile in sorted(grid.tiles.items()):
                k = tile.with_data()
                cols = {name: col[k] for name, col in tile.columns.items()}
                out.append(
                    _grid_message(sid, ti, tj, tile.seq, True, grid.lattice, grid.order, k, cols)
                )
        return out


__all__ = [
    "CELLS_PER_TILE",
    "MAX_TILES",
    "SCHEMA_BATHYMETRY",
    "SCHEMA_GRID_TILE",
    "TILE_CELLS",
    "DepthGrids",
    "DepthPayloadError",
    "TileUpdate",
    "check_bathymetry",
    "check_tile",
    "parse_bathymetry_key",
    "parse_grid_key",
]
