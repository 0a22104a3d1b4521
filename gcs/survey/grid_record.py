"""The live grid's durable record: every cell's sums packed, base64 in the survey record (pure).

A :class:`gcs.survey.grid.LiveGrid` is sums (see its module), so its record is the sums, and a
grid restored from it goes on merging exactly as if it had never stopped. Each cell with data is
one packed little-endian row of :data:`RECORD_DTYPE` (76 bytes): ``i, j`` int32 (the lattice
cell); ``W = Σw``, ``S1 = Σw·d``, ``S2 = Σw·d²``, ``SH = Σw·σh²``, ``WW = Σw²`` float64 (``w =
1/σ²`` of each summary, m⁻²; d m positive down; σh m); ``n`` int32 (summaries); ``hits`` int64;
``min, max`` float64 (m). The record (:data:`RECORD_SCHEMA`)::

    {"schema": "oceano.survey.grid/2", "cell_m": 5.0, "order": "1a", "cells": N,
     "data": base64(N rows), "stats": {"merged": ..., "refused_outside": ..., ...}}

Version 1 (:data:`RECORD_SCHEMA_V1`, 68 bytes a row, no ``WW``) is still read: its ``WW`` is
taken as ``W²/n``, what ``n`` summaries of equal weight give (exact for one summary).
:func:`unpack` checks every field and raises :class:`~gcs.errors.GridRecordError` naming where
and what; the caller (the grid) checks that the cells lie in its area.
"""

from __future__ import annotations

import base64
import math

import numpy as np

from ..errors import GridRecordError

RECORD_SCHEMA = "oceano.survey.grid/2"
RECORD_SCHEMA_V1 = "oceano.survey.grid/1"
#: The sums a cell's row holds, in the grid's own names.
SUMS = ("w", "s1", "s2", "sh", "ww", "n", "hits", "mn", "mx")
_V1_FIELDS = [
    ("i", "<i4"),
    ("j", "<i4"),
    ("w", "<f8"),
    ("s1", "<f8"),
    ("s2", "<f8"),
    ("sh", "<f8"),
    ("n", "<i4"),
    ("hits", "<i8"),
    ("mn", "<f8"),
    ("mx", "<f8"),
]
RECORD_DTYPE = np.dtype(_V1_FIELDS[:6] + [("ww", "<f8")] + _V1_FIELDS[6:])
RECORD_DTYPE_V1 = np.dtype(_V1_FIELDS)


def pack(cell_m: float, order: str, rows: np.ndarray, stats: dict[str, int]) -> dict:
    """The record of a grid of ``cell_m`` (m) and S-44 ``order`` whose cells are ``rows``
    (:data:`RECORD_DTYPE`)."""
    return {
        "schema": RECORD_SCHEMA,
        "cell_m": cell_m,
        "order": order,
        "cells": len(rows),
        "data": base64.b64encode(rows.astype(RECORD_DTYPE, copy=False).tobytes()).decode("ascii"),
        "stats": dict(stats),
    }


def unpack(doc: object, max_cells: int, where: str = "grid") -> tuple[object, object, np.ndarray]:
    """A record's ``cell_m``, ``order`` (unchecked: the grid checks them) and its cells as
    :data:`RECORD_DTYPE` rows, every sum checked finite, positive or ordered, no cell twice."""

    def fail(what: str) -> GridRecordError:
        return GridRecordError(f"{where}: {what}")

    if not isinstance(doc, dict) or doc.get("schema") not in (RECORD_SCHEMA, RECORD_SCHEMA_V1):
        raise fail(f"expected an object with schema {RECORD_SCHEMA!r} (or {RECORD_SCHEMA_V1!r})")
    dtype = RECORD_DTYPE if doc["schema"] == RECORD_SCHEMA else RECORD_DTYPE_V1
    data, cells = doc.get("data"), doc.get("cells")
    if not (isinstance(cells, int) and not isinstance(cells, bool)):
        raise fail(f"cells = {cells!r}: expected a count")
    if not 0 <= cells <= max_cells or not isinstance(data, str):
        raise fail(f"cells = {cells}: expected 0..{max_cells} and base64 data")
    if len(data) > 4 * math.ceil(cells * dtype.itemsize / 3) + 4:
        raise fail(f"data: {len(data)} characters, more than {cells} cells take")
    try:
        raw = base64.b64decode(data, validate=True)
    except ValueError:
        raise fail("data: not base64") from None
    if len(raw) != cells * dtype.itemsize:
        raise fail(f"data: {len(raw)} bytes, expected {cells} x {dtype.itemsize} bytes")
    rec = np.frombuffer(raw, dtype)
    if dtype is RECORD_DTYPE_V1:
        up = np.zeros(len(rec), RECORD_DTYPE)
        for name in RECORD_DTYPE_V1.names or ():
            up[name] = rec[name]
        up["ww"] = rec["w"] * rec["w"] / np.maximum(rec["n"], 1)
        rec = up
    finite = all(np.isfinite(rec[f]).all() for f in ("w", "s1", "s2", "sh", "ww", "mn", "mx"))
    if cells and not (
        finite
        and (rec["w"] > 0).all()
        and (rec["ww"] > 0).all()
        and (rec["n"] >= 1).all()
        and (rec["hits"] >= rec["n"]).all()
        and (rec["sh"] >= 0).all()
        and (rec["mn"] <= rec["mx"]).all()
    ):
        raise fail("data: a sum not finite, positive or ordered")
    if cells:
        key = rec["i"].astype(np.int64) * (1 << 32) + rec["j"].astype(np.int64)
        if len(np.unique(key)) != cells:
            raise fail("data: a cell appears twice")
    return doc.get("cell_m"), doc.get("order"), rec


def stats_of(doc: dict, known: dict[str, int]) -> dict[str, int]:
    """The record's counters that ``known`` names, where they are counts (others ignored)."""
    st = doc.get("stats", {})
    out = dict(known)
    if isinstance(st, dict):
        for key, v in st.items():
            if key in out and isinstance(v, int) and not isinstance(v, bool) and v >= 0:
                out[key] = v
    return out


__all__ = [
    "RECORD_DTYPE",
    "RECORD_DTYPE_V1",
    "RECORD_SCHEMA",
    "RECORD_SCHEMA_V1",
    "SUMS",
    "pack",
    "stats_of",
    "unpack",
]
