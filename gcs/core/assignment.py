"""Paths given to vessels: planned, numbered with the fleet's path ids, installed as missions.

:class:`Assigner` is a collaborator the :class:`~gcs.core.core.GcsCore` holds (``core.assigner``).
It plans waypoints or a mission file for a vessel (the checks and the planner:
:mod:`gcs.core.paths`), gives the path an id the vessel has never held (one counter for the
fleet, kept past the vessel's own and past the ids a previous run handed out:
:meth:`Assigner.id_floor`), and installs it as the vessel's mission
(:func:`gcs.core.mission.mission_type`: windows for an oceano boat, a standard mission for a stock
one) with its ``oceano.path`` payload.

The seam: the fleet's path-id counter and the rule that a path id is never reused are one fact,
and this is the one place that hands ids out; the core's operator verbs and a restore both go
through it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from dialect.wrap import next_id
from planner import Mission, PlannedPath, VehicleLimits, load_mission
from planner.errors import FileRefusedError, PlannerError
from planner.files import FileAccess

from ..errors import OperatorFileError
from . import paths
from .commands import CommandError
from .mission import mission_type
from .model import Action, CoreConfig, Notice, Publish, Vessel
from .payloads import Payloads

if TYPE_CHECKING:
    from shapely.geometry import MultiPolygon, Polygon


@dataclass(frozen=True)
class AssignerTables:
    """What path assignment may see and touch of the core: its current configuration and file
    reader (both replaced while it runs: ``set_rates``, an operator's command), the payload
    builders, and the dirty mark of a vessel whose mission changed."""

    config: Callable[[], CoreConfig]
    files: Callable[[], FileAccess]
    payloads: Payloads
    #: A vessel's durable state changed.
    vessel_changed: Callable[[int], None]


class Assigner:
    """Plans and installs vessels' paths (held by :class:`~gcs.core.core.GcsCore`)."""

    def __init__(self, tables: AssignerTables) -> None:
        self._t = tables
        # One counter for the fleet: a path id is never reused (gcs.records.store).
        self._next_path_id = 1

    def waypoints(
        self,
        v: Vessel,
        waypoints_xy_m: np.ndarray,
        *,
        closed: bool = False,
        limits: VehicleLimits | None = None,
        spacing_m: float | None = None,
        geofence: Polygon | MultiPolygon | None = None,
    ) -> list[Action]:
        """Plan ``waypoints_xy_m`` (local ENU) for ``v`` and install the path."""
        return self.install(
            v,
            *paths.plan_waypoints(
                v,
                waypoints_xy_m,
                self._t.config(),
                closed=closed,
                limits=limits,
                spacing_m=spacing_m,
                geofence=geofence,
            ),
        )

    def mission_file(
        self, v: Vessel, mission_path: str, offset_m: tuple[float, float] = (0.0, 0.0)
    ) -> list[Action]:
        """Plan a mission file (TOML or GeoJSON) for ``v``, in the fleet's local frame."""
        files = self._t.files()
        try:
            held = files.loaded("mission", mission_path)  # a Mission a reader read ahead
            mission = held if isinstance(held, Mission) else load_mission(mission_path, files)
        except FileRefusedError as exc:
            raise OperatorFileError(str(exc), "assign", "mission") from None
        except (PlannerError, OSError, ValueError) as exc:
            raise CommandError(f"mission {mission_path}: {exc}", "assign", "mission") from exc
        return self.install(
            v, *paths.plan_mission(v, mission, mission_path, self._t.config(), offset_m)
        )

    def install(self, v: Vessel, path: PlannedPath, note: str | None = None) -> list[Action]:
        """Make ``path`` ``v``'s mission under a new path id: its payload and a notice."""
        points = paths.wire_points(path)
        pid = self._new_path_id(v)
        v.path = mission_type(v.kind).plan(v.sysid, pid, points, self._t.config().missions)
        self._t.vessel_changed(v.vid)
        v.path_payload = self._t.payloads.path(v, path, pid, len(points))
        return [
            Publish("path", v.vid, v.path_payload),
            Notice(
                "info",
                f"{v.name}: path {pid}, {len(points)} sub-waypoints, "
                f"{path.length_m:.0f} m" + (f"; {note}" if note else ""),
                v.vid,
            ),
        ]

    def _new_path_id(self, v: Vessel) -> int:
        """A path id this vessel has never held: the fleet's counter, past the vessel's own."""
        pid = max(self._next_path_id, v.next_path_id)
        if (
            next_id(pid) == v.next_path_id
        ):  # over the wrap: 65535 is the id it holds, 1 comes after it
            pid = v.next_path_id
        self._next_path_id = v.next_path_id = next_id(pid)
        return pid

    def id_floor(self, floor: int) -> None:
        """Path ids below ``floor`` may be held by a boat (a previous run's): never hand them
        out."""
        self._next_path_id = max(self._next_path_id, int(floor))
