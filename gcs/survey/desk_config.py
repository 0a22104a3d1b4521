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
    #: Vessels whose limit is their own (vessel id, m), in place of ``min_depth_m``: a boat of
    #: deeper draft needs more water; each vessel once.
    vessel_min_depth_m: tuple[tuple[int, float], ...] = ()
    #: A boat the keel watch holds for shoal water on its path ahead gets its own work replanned
    #: round the shoals the grid knows (:meth:`SurveyBook.replan`) instead of staying held.
    keel_replan: bool = True

    def __post_init__(self) -> None:
        if self.min_depth_m is not None and not (
            math.isfinite(self.min_depth_m) and 0 < self.min_depth_m <= 100
        ):
            raise SurveyError(f"survey min_depth_m = {self.min_depth_m!r}: expected (0, 100] m")
        seen: set[int] = set()
        for vid, limit in self.vessel_min_depth_m:
            if vid in seen:
                raise SurveyError(f"survey keel: vessel {vid} given twice")
            seen.add(vid)
            if not (math.isfinite(limit) and 0 < limit <= 100):
                raise SurveyError(
                    f"survey keel: vessel {vid} min_depth_m = {limit!r}: expected (0, 100] m"
                )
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

    def min_depth_for(self, vid: int) -> float | None:
        """Vessel ``vid``'s under-keel limit (m): its own, else the fleet's (None: not watched)."""
        return dict(self.vessel_min_depth_m).get(vid, self.min_depth_m)

    def plan_min_depth_m(self, vids) -> float | None:
        """The limit a survey's routes keep clear for (m): the deepest of its boats' (``vids``),
        since any of its lines may go to any of them at the next reallocation; None when none of
        them is watched. A survey with no boats yet (restored before its plan) takes the deepest
        limit configured."""
        vids = list(vids)
        if vids:
            limits = [x for x in (self.min_depth_for(v) for v in vids) if x is not None]
        else:
            limits = [x for _, x in self.vessel_min_depth_m]
            limits += [] if self.min_depth_m is None else [self.min_depth_m]
        return max(limits) if limits else None


__all__ = ["POLICIES", "DeskConfig"]
