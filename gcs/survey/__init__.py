"""Fleet surveys in the GCS: the book of lines and coverage, its record and payloads, the desk.

:mod:`gcs.survey.book` keeps one survey's lines, owners and coverage from the fused tracks
(sans-IO); :mod:`gcs.survey.record` turns it into its durable record and its compact bus
payloads; :mod:`gcs.survey.desk` runs the ``survey`` verb on a :class:`gcs.core.GcsCore` and
reallocates when boats are lost or come back.
"""

from .book import LINE_STATES, Assignment, SurveyBook
from .desk import DeskConfig, SurveyDesk
from .record import coverage_payload, from_record, lines_payload, plan_payload, to_record

__all__ = [
    "LINE_STATES",
    "Assignment",
    "DeskConfig",
    "SurveyBook",
    "SurveyDesk",
    "coverage_payload",
    "from_record",
    "lines_payload",
    "plan_payload",
    "to_record",
]
