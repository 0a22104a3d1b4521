"""The durable records: what of a vessel and of a network outlives the process.

Plain frozen dataclasses the core builds and takes back (:mod:`gcs.core.durability`,
:func:`gcs.core.mission.path_record`, the mission uplinks' ``from_record``) and the state DB
writes and reads (:mod:`gcs.records.store`, which imports them from here: the core knows nothing of
SQLite). A :class:`VesselRecord` is a vessel's kind, its next path id, its latest state payload
and its mission (:class:`PathRecord`); a :class:`ChannelRecord` is a network's link plan and what
each of its boats acknowledged.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .linkplan import ChannelPlan

__all__ = ["ChannelRecord", "PathRecord", "VesselRecord"]


@dataclass(frozen=True)
class ChannelRecord:
    """A network's link plan and the plan id each of its vessels (by sysid) last acknowledged."""

    network: int
    plan: ChannelPlan
    acked: dict[int, int]
    origin_held: tuple[int, ...] = ()  # system ids that acknowledged ``origin``
    origin: tuple[float, float] | None = (
        None  # the GCS's origin then (latitude, longitude, degrees)
    )


@dataclass(frozen=True)
class PathRecord:
    """A vessel's mission: the path, what the vessel holds of it and how far it has got."""

    path_id: int
    points: np.ndarray  # (M, 3): x m, y m (local ENU), speed m/s
    held_first: int
    held_end: int
    current_index: int
    payload: dict[str, Any]  # the path's ``oceano.path/1`` payload


@dataclass(frozen=True)
class VesselRecord:
    """A vessel's durable record: its kind, next path id, latest state payload and mission."""

    vid: int  # vessel id (gcs.vessel_id)
    kind: str
    next_path_id: int
    estimate: dict[str, Any] | None  # its latest ``oceano.state/1`` payload
    path: PathRecord | None
