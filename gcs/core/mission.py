"""The mission uplink: the one face the core sees of a path being put on a vessel.

An oceano boat holds its path as OCEANO_PATH_WINDOWs (:class:`gcs.uplink.PathUplink`, driven by
the core's uplink slot); a stock boat flies it as windowed standard missions
(:class:`gcs.standard.StandardMission`, driven by the MAVSDK shell). The core plans, publishes,
reports and persists both through :class:`MissionUplink` alone: progress (``current_index``,
``held_end``, ``total``, ``finished``, ``path_id``), the counters of status and link payloads, and
a durable record (:func:`path_record`, ``from_record``). Which one a vessel gets is decided once, by
its kind, in :func:`mission_type`; nothing else asks which one it has, and nothing outside the
two classes writes their internals.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from ..standard.mission import StandardMission
from ..uplink import MissionSettings, PathUplink, StoredPath
from .records import PathRecord

if TYPE_CHECKING:
    from typing import Self

#: The counters every mission uplink keeps, as status and link payloads name them.
UPLINK_COUNTERS = ("windows_sent", "windows_acked", "retries", "failures", "last_ack_delay_s")


@runtime_checkable
class MissionUplink(StoredPath, Protocol):
    """A planned path on its way to one vessel, and how far the vessel has got along it.

    Its ``path_id``, ``points``, ``held_first``, ``held_end`` and ``current_index`` are what a
    restart resumes it from (:class:`gcs.uplink.StoredPath`, :func:`path_record`)."""

    sysid: int
    path_id: int
    points: np.ndarray  # (M, 3): x m, y m (local ENU), speed m/s
    held_first: int  # the first point of what the vessel holds (where a restored path resumed)

    @property
    def lowest_index_sent(self) -> int | None:
        """The lowest point index sent in this process; None where not tracked."""

    @property
    def total(self) -> int: ...

    @property
    def finished(self) -> bool: ...

    def counters(self) -> dict[str, Any]:
        """The :data:`UPLINK_COUNTERS` (status and link payloads)."""

    def details(self) -> dict[str, Any]:
        """Counters of this kind of uplink only (status)."""

    @classmethod
    def plan(cls, sysid: int, path_id: int, points: np.ndarray, settings: MissionSettings) -> Self:
        """A new path, from its first point."""

    @classmethod
    def from_record(cls, sysid: int, record: StoredPath, settings: MissionSettings) -> Self:
        """A stored path, resumed where the vessel had got to."""


def path_record(mission: MissionUplink, payload: dict[str, Any]) -> PathRecord:
    """The durable record of ``mission``'s path and progress (``payload``: its path payload)."""
    return PathRecord(
        mission.path_id,
        mission.points,
        mission.held_first,
        mission.held_end,
        mission.current_index,
        payload,
    )


def mission_type(kind: str) -> type[MissionUplink]:
    """The mission uplink of a vessel of ``kind``: oceano windows, or standard missions for a stock
    boat."""
    return PathUplink if kind == "oceano" else StandardMission


__all__ = ["UPLINK_COUNTERS", "MissionSettings", "MissionUplink", "mission_type", "path_record"]
