"""Fleet surveys in the GCS: the book of lines and coverage, its record and payloads, the desk.

:mod:`gcs.survey.book` keeps one survey's lines, owners and coverage from the fused tracks
(sans-IO); :mod:`gcs.survey.record` turns it into its durable record and its compact bus
payloads; :mod:`gcs.survey.desk` runs the ``survey`` verb on a :class:`gcs.core.GcsCore` and
reallocates when boats are lost or come back. :mod:`gcs.survey.grid` is the live bathymetry grid
(the boats' cell summaries merged, judged per cell to IHO S-44, :mod:`gcs.survey.s44`), put on the
bus as tiles (:mod:`gcs.survey.tiles`); :mod:`gcs.survey.exports` writes it as GeoTIFF, netCDF-CF
and a PNG (I/O, imported on its own).
"""

from .book import LINE_STATES, Assignment, SurveyBook
from .desk import DeskConfig, SurveyDesk
from .grid import GridLayers, Holiday, LiveGrid
from .record import coverage_payload, from_record, lines_payload, plan_payload, to_record
from .s44 import ORDERS, S44Order, s44_order, thu_m, tvu_m
from .tiles import TileFeed, bathymetry_payload, tile_kind, tile_payload

__all__ = [
    "LINE_STATES",
    "ORDERS",
    "Assignment",
    "DeskConfig",
    "GridLayers",
    "Holiday",
    "LiveGrid",
    "S44Order",
    "SurveyBook",
    "SurveyDesk",
    "TileFeed",
    "bathymetry_payload",
    "coverage_payload",
    "from_record",
    "lines_payload",
    "plan_payload",
    "s44_order",
    "thu_m",
    "tile_kind",
    "tile_payload",
    "to_record",
    "tvu_m",
]
