"""What of a vessel outlives the process: its records for :mod:`gcs.store`, and taking them back.

A vessel's durable record is its kind, its next path id, its latest state payload and its
mission (the path, what the vessel holds of it and how far it has got, plus the path's
payload). The mission writes and reads its own part (:class:`gcs.core.mission.MissionUplink`'s
``to_record`` / ``from_record``), so a restart resumes an oceano boat's windows and a stock
boat's standard missions alike, where each had got to. These functions change only the
vessels they are given; the core (:meth:`gcs.core.GcsCore.snapshot` and ``restore``) chooses
which and keeps the fleet's path-id counter.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from ..store import VesselRecord
from ..uplink import CommandUplink
from .mission import mission_type
from .model import Action, CoreConfig, Notice, Publish, Vessel


def snapshot(vessels: Iterable[Vessel], state_payload: Callable[[Vessel], dict]) -> list[VesselRecord]:
    """The durable records of ``vessels`` (``state_payload``: a vessel's ``oceano.state/1``)."""
    out = []
    for v in vessels:
        path = None
        if v.path is not None and v.path_payload is not None:
            path = v.path.to_record(v.path_payload)
        out.append(VesselRecord(v.vid, v.kind, v.next_path_id, state_payload(v) if v.fused is not None else None,
                                path))
    return out


def restore(v: Vessel, r: VesselRecord, config: CoreConfig) -> list[Action]:
    """Take back into ``v`` what record ``r`` kept: its mission resumes where the vessel had got to."""
    actions: list[Action] = []
    v.next_path_id = r.next_path_id
    if v.commands is None:
        v.commands = CommandUplink(v.sysid, timing=config.timing)
    if r.path is not None:
        v.path = mission_type(v.kind).from_record(v.sysid, r.path, config.missions)
        v.path_payload = r.path.payload
        actions.append(Publish("path", r.vid, r.path.payload))
    if r.estimate is not None:
        actions.append(Publish("state", r.vid, r.estimate | {"restored": True}))
    actions.append(Notice("info", f"{v.name}: restored"
                                  + (f" path {r.path.path_id} at {r.path.current_index}/{len(r.path.points)}, "
                                     f"{r.path.held_end} held" if r.path else ""), r.vid))
    return actions


__all__ = ["restore", "snapshot"]
