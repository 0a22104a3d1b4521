"""How the survey desk reacts (:class:`DeskConfig`): its policy, periods and limits, checked.

The ``[survey]`` section of the GCS config (:class:`gcs.config.SurveyConfig`) becomes one of
these in :mod:`gcs.survey.shell`; :mod:`gcs.survey.desk` says what each field does to a survey.
Every field is checked at construction (SurveyError naming the field, its value and its range).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import SurveyError
from .s44 import ORDERS

POLICIES = ("auto", "manual")


@dataclass(frozen=True)
class DeskConfig:
    """How the desk reacts: ``policy`` ``auto`` reallocates on a boat lost or back, ``manual``
    waits for the operator's ``survey action=reallocate``; coverage is updated every
    ``update_period_s`` (s)."""

    policy: str = "auto"
    update_period_s: float = 2.0
    #: A boat's lines go to the others once it has been lost this long (s): a boat behind a lossy
    #: link is lost and found again within seconds, and reallocating each time churns every route.
    reallocate_after_s: float = 10.0
    #: The S-44 order a survey's grid is judged against (a start's ``order`` overrides it).
    order: str = "1a"
    #: Compliant share of the area's cells at which a survey with data is complete (0..1].
    target_coverage: float = 0.99
    #: A boat at the end of its route gets infill once it has been there this long (s).
    infill_settle_s: float = 10.0
    #: Under-keel safety (:mod:`gcs.survey.keel`): a survey boat whose nadir depth, or the grid on
    #: its path ahead, is shallower than this is held and an alert raised (m; None: no check).
    min_depth_m: float | None = None
    #: A boat the keel watch holds for shoal water on its path ahead gets its own work replanned
    #: round the shoals the grid knows (:meth:`SurveyBook.replan`) instead of staying held.
    keel_replan: bool = True

    def __post_init__(self) -> None:
        if self.min_depth_m is not None and not (
            math.isfinite(self.min_depth_m) and 0 < self.min_depth_m <= 100
        ):
            raise SurveyError(f"survey min_depth_m = {self.min_depth_m!r}: expected (0, 100] m")
        if self.order not in ORDERS:
            raise SurveyError(f"survey order {self.order!r}: expected one of {tuple(ORDERS)}")
        if not (math.isfinite(self.target_coverage) and 0 < self.target_coverage <= 1):
            raise SurveyError(f"survey target_coverage = {self.target_coverage!r}: expected (0, 1]")
        if not (math.isfinite(self.infill_settle_s) and 0 <= self.infill_settle_s <= 3600):
            raise SurveyError(
                f"survey infill_settle_s = {self.infill_settle_s!r}: expected 0..3600 s"
            )
        if self.policy not in POLICIES:
            raise SurveyError(f"survey policy {self.policy!r}: expected one of {POLICIES}")
        if not (math.isfinite(self.update_period_s) and 0.1 <= self.update_period_s <= 600):
            raise SurveyError(
                f"survey update_period_s = {self.update_period_s!r}: expected 0.1..600 s"
            )
        if not (math.isfinite(self.reallocate_after_s) and 0 <= self.reallocate_after_s <= 3600):
            raise SurveyError(
                f"survey reallocate_after_s = {self.reallocate_after_s!r}: expected 0..3600 s"
            )


__all__ = ["POLICIES", "DeskConfig"]
