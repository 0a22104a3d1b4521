"""A survey as JSON: its durable record (the state DB) and its bus payloads (compact).

:func:`to_record` / :func:`from_record` round-trip a :class:`~gcs.survey.book.SurveyBook`: the
area and water (WKT, local metres), the lines, who holds which, the decimated tracks (the
footprint and every line's state are rebuilt from them, so a restarted GCS resumes where the
survey was and sails nothing covered again). The record is input on the way back: every field
is checked, and a record that is not valid is a :class:`~gcs.errors.SurveyError` naming the
field.

The payloads (``oceano.survey.plan/1``, ``oceano.survey.lines/1``,
``oceano.survey.coverage/1``) are for consoles on a slow ship network: local metres to 0.1 m,
the area simplified to 1 m, holidays simplified to 2 m and at most :data:`MAX_HOLIDAYS`, a
line's state as one letter (``p`` pending, ``r`` running, ``t`` partial, ``d`` done).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon

from planner import VehicleLimits
from planner.survey_area import SurveyLines

from ..errors import SurveyError
from ..schemas import SCHEMA_SURVEY_COVERAGE, SCHEMA_SURVEY_LINES, SCHEMA_SURVEY_PLAN
from .book import LINE_STATES, MAX_TRACK_POINTS, Line, SurveyBook
from .grid import LiveGrid

RECORD_SCHEMA = "oceano.survey-state/1"
SCHEMA_PLAN, SCHEMA_LINES, SCHEMA_COVERAGE = (
    SCHEMA_SURVEY_PLAN,
    SCHEMA_SURVEY_LINES,
    SCHEMA_SURVEY_COVERAGE,
)
STATE_CODE = {"pending": "p", "running": "r", "partial": "t", "done": "d"}
MAX_HOLIDAYS = 50
MAX_LINES = 10_000
MAX_WKT = 2_000_000


def to_record(book: SurveyBook) -> dict:
    """The durable record of ``book`` (JSON-ready)."""
    return {
        "schema": RECORD_SCHEMA,
        "id": book.survey_id,
        "area": book.area.wkt,
        "water": book.water.wkt,
        "swath_m": book.lines.swath_m,
        "spacing_m": book.lines.spacing_m,
        "heading_rad": book.lines.heading_rad,
        "limits": {
            k: getattr(book.limits, k)
            for k in (
                "speed_mps",
                "lateral_accel_mps2",
                "yaw_accel_radps2",
                "min_speed_mps",
                "longitudinal_accel_mps2",
            )
        },
        "lines": [
            [
                lid,
                *np.round(book.lines.xy_m[i].ravel(), 3).tolist(),
                float(book.lines.row[i]),
                book.book[lid].vessel,
                book.book[lid].order,
            ]
            for i, lid in enumerate(book.lines.ids)
        ],
        "boats": sorted(book.boats),
        "tracks": {
            str(v): np.round(np.asarray(t, float), 2).ravel().tolist()
            for v, t in book.tracks.items()
        },
        # each boat's last fused position: a line its owner is still on stays running across a
        # restart
        "positions": {str(v): [round(x, 2), round(y, 2)] for v, (x, y) in book.position.items()},
        "reallocations": book.reallocations,
        "order": book.order,
        "target_coverage": book.target_coverage,
        **({"grid": book.grid.to_record()} if book.grid is not None else {}),
        **({"infill": _infill_record(book)} if book.infill or book.infill_tries else {}),
    }


def _infill_record(book: SurveyBook) -> dict:
    """The infill given (lines: id, ends, owner, order, state letter), its figures, and the
    rounds of infill each cell had (``[i, j, tries]``: a cell tried enough is not again)."""
    return {
        "lines": [
            [lid, *np.round(ln.xy_m.ravel(), 2).tolist(), ln.vessel, ln.order, STATE_CODE[ln.state]]
            for lid, ln in book.infill.items()
        ],
        "stats": dict(book.infill_stats),
        "cells": [[i, j, n] for (i, j), n in sorted(book.infill_tries.items())],
    }


def _restore_infill(book: SurveyBook, doc: Any, sid: Any) -> None:
    """The infill part of a record (see :func:`_infill_record`) into ``book``; checked."""
    if not isinstance(doc, dict):
        raise _fail(sid, "infill: expected an object with lines, stats, cells")
    states = {v: k for k, v in STATE_CODE.items()}
    lines = doc.get("lines", [])
    if not isinstance(lines, list) or len(lines) > MAX_LINES:
        raise _fail(sid, f"infill.lines: expected a list of at most {MAX_LINES}")
    for k, r in enumerate(lines):
        if not (
            isinstance(r, list)
            and len(r) == 8
            and isinstance(r[0], str)
            and 0 < len(r[0]) <= 64
            and all(_finite(v) for v in r[1:5])
            and (r[5] is None or (isinstance(r[5], int) and not isinstance(r[5], bool)))
            and isinstance(r[6], int)
            and r[7] in states
        ):
            raise _fail(
                sid, f"infill.lines[{k}]: expected [id, x0, y0, x1, y1, vessel, order, state]"
            )
        book.infill[r[0]] = Line(
            r[0], np.reshape(np.asarray(r[1:5], float), (2, 2)), r[5], r[6], states[r[7]]
        )
    stats = doc.get("stats", {})
    if not isinstance(stats, dict) or not all(
        isinstance(k, str) and k in book.infill_stats and _finite(v) for k, v in stats.items()
    ):
        raise _fail(sid, f"infill.stats: expected numbers named {sorted(book.infill_stats)}")
    book.infill_stats.update(stats)
    cells = doc.get("cells", [])
    if not isinstance(cells, list) or len(cells) > 10_000_000:
        raise _fail(sid, "infill.cells: expected a list of [i, j, tries]")
    for k, c in enumerate(cells):
        if not (
            isinstance(c, list)
            and len(c) == 3
            and all(isinstance(v, int) and not isinstance(v, bool) for v in c)
            and 0 < c[2] <= 1000
        ):
            raise _fail(sid, f"infill.cells[{k}]: expected [i, j, tries 1..1000]")
        book.infill_tries[(c[0], c[1])] = c[2]


def _finite(v: Any) -> bool:
    return (
        isinstance(v, (int, float))
        and not isinstance(v, bool)
        and math.isfinite(v)
        and abs(v) < 1e9
    )


def _fail(sid: Any, what: str) -> SurveyError:
    return SurveyError(f"survey record {sid!r}: {what}")


def _number(doc: dict, key: str, sid: Any, lo: float, hi: float) -> float:
    x = doc.get(key)
    if (
        isinstance(x, bool)
        or not isinstance(x, (int, float))
        or not math.isfinite(x)
        or not lo <= x <= hi
    ):
        raise _fail(sid, f"{key} = {x!r}: expected a number in [{lo:g}, {hi:g}]")
    return float(x)


def _geometry(doc: dict, key: str, sid: Any) -> Polygon | MultiPolygon:
    text = doc.get(key)
    if not isinstance(text, str) or len(text) > MAX_WKT:
        raise _fail(sid, f"{key}: expected WKT text of at most {MAX_WKT} characters")
    try:
        geom = shapely.from_wkt(text)
    except Exception as exc:  # shapely raises its own GEOSException for bad text
        raise _fail(sid, f"{key}: not WKT ({exc})") from None
    if not isinstance(geom, (Polygon, MultiPolygon)) or geom.is_empty or not geom.is_valid:
        raise _fail(sid, f"{key}: expected a valid Polygon or MultiPolygon")
    return geom


def from_record(doc: Any) -> SurveyBook:
    """A :class:`SurveyBook` from its record, every field checked; raises :class:`SurveyError`."""
    if not isinstance(doc, dict) or doc.get("schema") != RECORD_SCHEMA:
        raise SurveyError(f"survey record: expected an object with schema {RECORD_SCHEMA!r}")
    sid = doc.get("id")
    area, water = _geometry(doc, "area", sid), _geometry(doc, "water", sid)
    swath = _number(doc, "swath_m", sid, 0.01, 10_000.0)
    spacing = _number(doc, "spacing_m", sid, 0.01, swath)
    heading = _number(doc, "heading_rad", sid, -10.0, 10.0)
    lim = doc.get("limits")
    try:
        limits = VehicleLimits(**lim) if isinstance(lim, dict) else None
    except (TypeError, ValueError) as exc:
        raise _fail(sid, f"limits: {exc}") from None
    if limits is None:
        raise _fail(sid, "limits: expected an object of VehicleLimits fields")
    rows = doc.get("lines")
    if not isinstance(rows, list) or not 1 <= len(rows) <= MAX_LINES:
        raise _fail(sid, f"lines: expected 1..{MAX_LINES} lines")
    ids, xy, row, owners = [], [], [], []
    for k, r in enumerate(rows):
        ok = (
            isinstance(r, list)
            and len(r) == 8
            and isinstance(r[0], str)
            and 0 < len(r[0]) <= 40
            and all(
                isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c)
                for c in r[1:6]
            )
            and (
                r[6] is None or (isinstance(r[6], int) and not isinstance(r[6], bool) and r[6] > 0)
            )
            and isinstance(r[7], int)
            and not isinstance(r[7], bool)
        )
        if not ok:
            raise _fail(
                sid, f"lines[{k}]: expected [id, x0, y0, x1, y1, row, vessel or null, order]"
            )
        ids.append(r[0])
        xy.append(np.reshape(np.asarray(r[1:5], float), (2, 2)))
        row.append(float(r[5]))
        owners.append((r[6], r[7]))
    if len(set(ids)) != len(ids):
        raise _fail(sid, "lines: a line id appears twice")
    lines = SurveyLines(tuple(ids), np.asarray(xy), np.asarray(row), swath, spacing, heading)
    order = doc.get("order", "1a")
    target = _number(doc, "target_coverage", sid, 0.01, 1.0) if "target_coverage" in doc else 0.99
    if not isinstance(order, str):
        raise _fail(sid, f"order = {order!r}: expected an S-44 order's name")
    try:
        book = SurveyBook(
            sid if isinstance(sid, str) else "", area, water, lines, limits, order, target
        )
    except SurveyError as exc:
        raise _fail(sid, str(exc)) from None
    if "grid" in doc:  # a GridRecordError (a SurveyError) names the field
        book.grid = LiveGrid.from_record(doc["grid"], area, f"survey record {sid!r}: grid")
        if book.grid.order.name != book.order:
            raise _fail(sid, f"grid: order {book.grid.order.name!r}, the survey's {book.order!r}")
    for lid, (vid, order) in zip(ids, owners):
        book.book[lid].vessel, book.book[lid].order = vid, order
    boats = doc.get("boats", [])
    if not isinstance(boats, list) or not all(
        isinstance(v, int) and not isinstance(v, bool) for v in boats
    ):
        raise _fail(sid, "boats: expected a list of vessel ids")
    book.boats = set(boats)
    tracks = doc.get("tracks", {})
    if not isinstance(tracks, dict):
        raise _fail(sid, "tracks: expected an object vessel id -> [x0, y0, x1, y1, ...]")
    for key, flat in tracks.items():
        if not (
            isinstance(key, str)
            and key.isdigit()
            and isinstance(flat, list)
            and len(flat) % 2 == 0
            and len(flat) <= 2 * MAX_TRACK_POINTS
        ):
            raise _fail(
                sid,
                f"tracks[{key!r}]: expected an even list of at most {2 * MAX_TRACK_POINTS} numbers",
            )
        arr = np.asarray(flat, float).reshape(-1, 2) if flat else np.empty((0, 2))
        if not np.isfinite(arr).all():
            raise _fail(sid, f"tracks[{key!r}]: not finite")
        book.tracks[int(key)] = [tuple(p) for p in arr.tolist()]
    positions = doc.get("positions", {})
    if not isinstance(positions, dict) or len(positions) > len(book.tracks) + len(book.boats):
        raise _fail(sid, "positions: expected an object vessel id -> [x, y], one per boat")
    for key, xy in positions.items():
        if not (
            isinstance(key, str)
            and key.isdigit()
            and isinstance(xy, list)
            and len(xy) == 2
            and all(
                isinstance(c, (int, float))
                and not isinstance(c, bool)
                and math.isfinite(c)
                and abs(c) < 1e6
                for c in xy
            )
        ):
            raise _fail(sid, f"positions[{key!r}]: expected [x, y], finite metres")
        book.position[int(key)] = (float(xy[0]), float(xy[1]))
    book.reallocations = (
        int(_number(doc, "reallocations", sid, 0, 1e9)) if "reallocations" in doc else 0
    )
    if "infill" in doc:
        _restore_infill(book, doc["infill"], sid)
    book.update()  # the footprint and every line's state, from the tracks
    return book


def _rings(geom, tol: float) -> list:
    out = []
    for poly in getattr(geom.simplify(tol), "geoms", [geom.simplify(tol)]):
        if isinstance(poly, Polygon) and not poly.is_empty:
            out.append(
                [
                    np.round(np.asarray(r.coords), 1).ravel().tolist()
                    for r in (poly.exterior, *poly.interiors)
                ]
            )
    return out


def plan_payload(book: SurveyBook) -> dict:
    """``oceano.survey.plan/1``: the area (rings of x, y pairs flattened, m) and every line."""
    return {
        "schema": SCHEMA_PLAN,
        "survey": book.survey_id,
        "swath_m": round(book.lines.swath_m, 2),
        "spacing_m": round(book.lines.spacing_m, 2),
        "area": _rings(book.area, 1.0),
        "lines": [
            [
                lid,
                *np.round(book.lines.xy_m[i].ravel(), 1).tolist(),
                book.book[lid].vessel,
                book.book[lid].order,
            ]
            for i, lid in enumerate(book.lines.ids)
        ],
    }


def lines_payload(book: SurveyBook) -> dict:
    """``oceano.survey.lines/1``: each line's state letter, covered %, owner; the counts."""
    return {
        "schema": SCHEMA_LINES,
        "survey": book.survey_id,
        "counts": book.counts(),
        "lines": [
            [ln.line_id, STATE_CODE[ln.state], round(100 * ln.covered, 1), ln.vessel]
            for ln in book.book.values()
        ],
    }


def coverage_payload(book: SurveyBook) -> dict:
    """``oceano.survey.coverage/1``: coverage %, counts, the largest holidays (simplified rings)."""
    hol = sorted(book.holidays(), key=lambda g: -g.area)[:MAX_HOLIDAYS]
    return {
        "schema": SCHEMA_COVERAGE,
        "survey": book.survey_id,
        "coverage_pct": round(100 * book.coverage(), 2),
        "counts": book.counts(),
        "complete": book.complete,
        "boats": sorted(book.boats),
        "reallocations": book.reallocations,
        "holidays": [r for g in hol for r in _rings(g, 2.0)],
    }


__all__ = [
    "LINE_STATES",
    "RECORD_SCHEMA",
    "SCHEMA_COVERAGE",
    "SCHEMA_LINES",
    "SCHEMA_PLAN",
    "STATE_CODE",
    "coverage_payload",
    "from_record",
    "lines_payload",
    "plan_payload",
    "to_record",
]
