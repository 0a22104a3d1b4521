"""The geometry of infill: from a survey's holiday cells to lines a boat can sail (sans-IO).

:class:`~gcs.survey.book.SurveyBook` decides *which* cells are to be infilled (those nobody holds
and not yet tried :data:`~gcs.survey.book.MAX_INFILL_TRIES` times) and books the lines it gets;
this module is the pure geometry between, as filterpy keeps its ``predict``/``update`` functions
beside the class that holds the state. :func:`holiday_rows` groups the cells 8-connected, counts
the groups of fewer than :data:`MIN_INFILL_CELLS` cells as too small and lays lines along the
survey's heading with nadir over each other group (:func:`planner.survey_area.holiday_lines`),
clipped to the water infill may use (:func:`sailable_spans`); a group with no sailable line left
is unreachable. :func:`merge_close` joins lines a boat could not turn between. Functions of
arrays and shapely regions (local ENU, m), no state and no I/O.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import shapely

from planner.survey_area import Region, SurveyLines, holiday_lines

from .grid import GridLayers

#: A holiday shorter than this along its line is not worth a line of its own, m: the coverage of a
#: track is judged straight over 15 m chords, so a shorter re-run between two turns would map
#: nothing and be re-queued for ever. It stays a holiday in the report.
MIN_REQUEUE_M = 15.0
#: A re-queued stretch is sailed this much longer at each end (within its line), m, so that its
#: straight run is long enough to be seen straight and its swath overlaps what is mapped.
REQUEUE_EXTEND_M = 10.0
#: A holiday of fewer cells than this is too small to sail for (counted, reported).
MIN_INFILL_CELLS = 2

#: One infill line: its ends ``p0``, ``p1`` (local ENU, m) and the grid cells ``i``, ``j`` of the
#: holiday it was laid over.
Row = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def sailable_spans(
    p0: np.ndarray, p1: np.ndarray, sea: Region
) -> list[tuple[np.ndarray, np.ndarray]]:
    """The pieces of the segment ``p0``-``p1`` (local ENU, m) inside ``sea``, each oriented as
    the segment."""
    cut = sea.intersection(shapely.LineString([p0, p1]))
    out = []
    for g in getattr(cut, "geoms", [cut]):
        if isinstance(g, shapely.LineString) and g.length > 0:
            c = np.asarray(g.coords)
            out.append((c[0], c[-1]) if np.dot(c[-1] - c[0], p1 - p0) >= 0 else (c[-1], c[0]))
    return out


def holiday_rows(
    bad: np.ndarray, lay: GridLayers, lines: SurveyLines, water: Region
) -> tuple[list[Row], dict[str, int]]:
    """Infill lines over the holiday cells ``bad`` (a mask over ``lay``'s cells), the largest
    groups first, clipped to ``water``; and the counts ``too_small``, ``too_small_cells``,
    ``unreachable``, ``unreachable_cells`` of the groups left out."""
    from scipy import ndimage

    c = lay.cell_m
    labels, count = ndimage.label(bad, structure=np.ones((3, 3), bool))
    small = small_cells = unreachable = unreachable_cells = 0
    rows_of: list[Row] = []
    if count:
        r_all, q_all = np.nonzero(labels)
        lab_all = labels[r_all, q_all]
        by = np.argsort(lab_all, kind="stable")
        groups = np.split(by, np.flatnonzero(np.diff(lab_all[by])) + 1)
        for g in sorted(groups, key=len, reverse=True):
            r, q = r_all[g], q_all[g]
            ci, cj = lay.i0 + q, lay.j0 + r
            if len(r) < MIN_INFILL_CELLS:
                small, small_cells = small + 1, small_cells + len(r)
                continue
            ends = holiday_lines(
                np.column_stack([(ci + 0.5) * c, (cj + 0.5) * c]),
                c,
                lines.heading_rad,
                lines.spacing_m,
                REQUEUE_EXTEND_M,
                MIN_REQUEUE_M,
            )
            got = [
                (p0, p1)
                for a, b in ends
                for p0, p1 in sailable_spans(a, b, water)
                if float(np.hypot(*(p1 - p0))) >= MIN_REQUEUE_M
            ]
            if not got:  # no line a boat can sail maps it: reported, not sailed for
                unreachable, unreachable_cells = unreachable + 1, unreachable_cells + len(r)
                continue
            rows_of += [(p0, p1, ci, cj) for p0, p1 in got]
    counts = {
        "too_small": small,
        "too_small_cells": small_cells,
        "unreachable": unreachable,
        "unreachable_cells": unreachable_cells,
    }
    return rows_of, counts


def merge_close(rows: list[Row], lines: SurveyLines, gap_m: float, water: Region) -> list[Row]:
    """Infill lines less than half a spacing apart across whose stretches overlap or nearly
    touch (less than ``gap_m`` between them, m: the book gives two run-outs) become one, at their
    length-weighted mean offset, over both stretches: two neighbouring holidays make one line, not
    two a boat cannot turn between (the planner refuses a join shorter than its turns). Order
    kept (the first of each merged set's place); the merged lines are clipped to ``water``
    again."""
    h = lines.heading_rad
    u, v = np.array([math.cos(h), math.sin(h)]), np.array([-math.sin(h), math.cos(h)])
    items: list[list[Any]] = []  # [offset across m, along from m, along to m, [ci], [cj]]
    for p0, p1, ci, cj in rows:
        a0, a1 = sorted((float(p0 @ u), float(p1 @ u)))
        items.append([0.5 * float((p0 + p1) @ v), a0, a1, [ci], [cj]])
    merged = True
    while merged:
        merged = False
        for i in range(len(items)):
            for j in range(i + 1, len(items)):
                n_i, a0i, a1i, _, _ = items[i]
                n_j, a0j, a1j, _, _ = items[j]
                if abs(n_i - n_j) < 0.5 * lines.spacing_m and (
                    max(a0i, a0j) - min(a1i, a1j) < gap_m
                ):
                    wi, wj = a1i - a0i, a1j - a0j
                    items[i] = [
                        (wi * n_i + wj * n_j) / (wi + wj),
                        min(a0i, a0j),
                        max(a1i, a1j),
                        items[i][3] + items[j][3],
                        items[i][4] + items[j][4],
                    ]
                    del items[j]
                    merged = True
                    break
            if merged:
                break
    out = []
    for n, a0, a1, cis, cjs in items:
        ci, cj = np.concatenate(cis), np.concatenate(cjs)
        for p0, p1 in sailable_spans(a0 * u + n * v, a1 * u + n * v, water):
            if float(np.hypot(*(p1 - p0))) >= MIN_REQUEUE_M:
                out.append((p0, p1, ci, cj))
    return out


__all__ = [
    "MIN_INFILL_CELLS",
    "MIN_REQUEUE_M",
    "REQUEUE_EXTEND_M",
    "Row",
    "holiday_rows",
    "merge_close",
    "sailable_spans",
]
