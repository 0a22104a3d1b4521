"""Exceptions raised by the path planner.

Every error the planner raises derives from :class:`PlannerError`; each subclass also
inherits the matching built-in (mostly ``ValueError``) so callers that do not know the
planner can still catch it. Messages name the field or leg, the value and what was allowed.
"""

from __future__ import annotations


class PlannerError(Exception):
    """Root of all planner errors."""


class PlannerInputError(PlannerError, ValueError):
    """An argument is out of range, of the wrong shape, or not finite."""


class PlannerDuplicateWaypointError(PlannerInputError):
    """Two consecutive waypoints coincide, so the leg between them has no direction."""

    def __init__(self, message: str, index: int) -> None:
        super().__init__(message)
        self.index = index


class PlannerGeometryError(PlannerError, ValueError):
    """The waypoints cannot be joined by a feasible path."""


class PlannerLegTooShortError(PlannerGeometryError):
    """A leg cannot hold the transition curves of its two turns at any allowed speed."""

    def __init__(self, message: str, leg: int, length_m: float, needed_m: float) -> None:
        super().__init__(message)
        self.leg = leg
        self.length_m = length_m
        self.needed_m = needed_m


class SurveyRouteError(PlannerGeometryError):
    """A survey route cannot be sailed inside the water: the message names the place (local ENU
    m, ``x_m``/``y_m``), the reason, and where known the boat and the line.

    Raised when no transit inside the water joins two points, when a join between lines cannot
    hold the turns it needs, or when a planned route would leave the water; ``--start`` (the
    boats' positions) is the fix named when the start is the place."""

    def __init__(
        self, message: str, x_m: float, y_m: float, vessel: int | None = None, line: str = ""
    ) -> None:
        super().__init__(message)
        self.x_m = x_m
        self.y_m = y_m
        self.vessel = vessel
        self.line = line


class GeofenceViolationError(PlannerError, ValueError):
    """The planned path leaves the water polygon."""

    def __init__(self, message: str, element: str, s_m: float, x_m: float, y_m: float) -> None:
        super().__init__(message)
        self.element = element
        self.s_m = s_m
        self.x_m = x_m
        self.y_m = y_m


class MissionFileError(PlannerError, ValueError):
    """A mission or geofence file cannot be read; the message names the file and key/line."""


class FileRefusedError(MissionFileError):
    """A named file is not read: missing, outside the allowed folders, not a plain file, too large.

    For an untrusted name the message is the same for every one of those but size, and never
    shows the file's real path (see :mod:`planner.files`). ``what`` is the kind of file asked
    for (``"mission"``, ``"area"``, ``"lines"``, ``"geofence"``).
    """

    def __init__(self, message: str, what: str = "") -> None:
        super().__init__(message)
        self.what = what
