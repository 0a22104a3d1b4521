"""A survey plan as a pure job: what the planner is asked, snapshotted, so it can run anywhere.

Planning a survey's routes (:func:`planner.survey_alloc.allocate`: the makespan allocation and
every boat's transits round the shore) takes 0.35-0.41 s of CPU for a 64-boat survey of the
Limfjord area, far past a GCS loop step. So the book (:class:`~gcs.survey.book.SurveyBook`)
splits each allocation in three:

1. *asking*, on the loop: :meth:`SurveyBook.allocate_job` or :meth:`SurveyBook.infill_job`
   work out what is left (cut at the shoals), the boats' start poses (local ENU m, rad) and the
   water the transits keep to, and freeze them into a :class:`PlanJob` with the book's
   :attr:`~SurveyBook.generation` at that moment;
2. *planning*, anywhere: :meth:`PlanJob.run` reads nothing but the job (immutable: a frozen
   dataclass of tuples, numpy arrays the book never writes and shapely geometries, the transit
   water prepared before it is handed over so that no thread prepares it in place) and returns
   the planner's :class:`~planner.survey_alloc.SurveyPlan`, or raises SurveyError;
3. *applying*, on the loop: :meth:`SurveyBook.apply_allocate` or :meth:`SurveyBook.apply_infill`
   book the plan (owners, infill lines, tries) — which the survey desk does only while the
   book's generation is still the job's (:mod:`gcs.survey.desk`, *Planning off the loop*).

Sans-IO: no thread here; whoever runs :meth:`PlanJob.run` decides where (the desk inline, or
the service's worker: :mod:`gcs.survey.shell`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np
import shapely
import shapely.ops
from shapely.geometry import Polygon

from planner.limits import VehicleLimits
from planner.survey_alloc import Boat, SurveyPlan, allocate
from planner.survey_area import Region, SurveyLines

from ..errors import SurveyError


@dataclass(frozen=True)
class Assignment:
    """A boat's new route: its waypoints (local ENU, m) and the line ids in the order sailed."""

    vessel: int
    waypoints_xy_m: np.ndarray
    line_ids: tuple[str, ...]
    duration_s: float


def start_fleet(
    boats: Mapping[int, tuple[float, ...]], start_water: Region | Polygon, limits: VehicleLimits
) -> tuple[Boat, ...]:
    """The planner's boats for ``boats`` (vessel id → ``(x_m, y_m[, heading_rad])``, local ENU):
    one outside ``start_water`` starts from the nearest point inside it (it goes there first)."""
    fleet = []
    for v, p in sorted(boats.items()):
        x, y = float(p[0]), float(p[1])
        if not shapely.contains_xy(start_water, x, y):
            _, q = shapely.ops.nearest_points(shapely.Point(x, y), start_water)
            x, y = float(q.x), float(q.y)
        fleet.append(Boat(v, (x, y), limits, float(p[2]) if len(p) > 2 else None))
    return tuple(fleet)


#: What a job plans: everything left among the boats, or infill for the idle ones.
JOB_KINDS = ("allocate", "infill")


@dataclass(frozen=True, eq=False)
class PlanJob:
    """One plan asked of the planner (module docstring): ``lines`` (None: nothing to plan, the
    job's result is None) to ``fleet`` (each boat's start pose) transiting in ``sea``.

    ``boats`` is the vessel id → start pose ``(x_m, y_m[, heading_rad])`` the job was asked
    for (local ENU), ``busy`` the survey's boats left alone (infill), ``planned`` the infill
    plan ids → their cells ``(i, j)`` (the book's at asking), ``generation`` the book's then.
    Compared by identity: each job is its own request."""

    survey_id: str
    kind: str
    generation: int
    lines: SurveyLines | None
    fleet: tuple[Boat, ...] = ()
    sea: Region | Polygon = field(default_factory=Polygon)
    boats: Mapping[int, tuple[float, ...]] = field(default_factory=dict)
    busy: frozenset[int] = frozenset()
    planned: Mapping[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.kind not in JOB_KINDS:
            raise SurveyError(f"survey {self.survey_id}: plan job kind {self.kind!r}")
        if self.lines is not None:
            shapely.prepare(self.sea)  # here, on the asking thread: planner threads only read it

    def run(self) -> SurveyPlan | None:
        """The planner's plan (pure; any thread). A boat's heading can leave no room to turn onto
        what is near it (a short first leg): then it is planned again from the boats' positions
        alone, each route leaving on the bearing to its first waypoint.

        Raises
        ------
        SurveyError
            The planner cannot plan the routes (its first message).
        """
        from planner.errors import PlannerError

        if self.lines is None:
            return None
        try:
            return allocate(self.lines, list(self.fleet), self.sea)
        except PlannerError as exc:
            first = exc
        try:
            return allocate(
                self.lines, [replace(b, heading_rad=None) for b in self.fleet], self.sea
            )
        except PlannerError:
            raise SurveyError(
                f"survey {self.survey_id}: cannot plan what is left: {first}"
            ) from first


__all__ = ["JOB_KINDS", "Assignment", "PlanJob", "start_fleet"]
