"""What of a vessel outlives the process: its records (:mod:`gcs.core.records`), taken back.

A vessel's durable record is its kind, its next path id, its latest state payload and its
mission (the path, what the vessel holds of it and how far it has got, plus the path's
payload). The mission's part is written by :func:`gcs.core.mission.path_record` and read back by
the mission itself (:class:`gcs.core.mission.MissionUplink`'s ``from_record``), so a restart
resumes an oceano boat's windows and a stock boat's standard missions alike, where each had got
to. These functions change only the vessels they are given; the core
(:meth:`gcs.core.GcsCore.snapshot` and ``restore``) chooses which and keeps the fleet's path-id
counter.

A network's durable record (:class:`gcs.core.records.ChannelRecord`) is its link plan and the plan
id each of its vessels acknowledged, with the origin they hold: a restarted GCS runs the same plan
(:meth:`gcs.core.channel.Channel.restore`), sends no boat a plan or an origin it holds, and
takes each restored vessel back as *not yet heard* (:meth:`gcs.core.registry.Registry.restore`): in
its slot, not lost before :data:`RESTORE_GRACE_CYCLES` cycles, found by its first frame.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any, Protocol

from planner import GeoOrigin

from ..uplink import CommandUplink
from ..vessel_id import vessel_id
from .channel import PHASE_LISTEN_CYCLES, Channel
from .mission import mission_type, path_record
from .model import Action, CoreConfig, Notice, Publish, Vessel
from .records import ChannelRecord, VesselRecord
from .registry import Registry

#: A restored vessel is not declared lost before this many cycles after the restart (the listen
#: for the boats' phase and the cycles after the first beacon): silent for that long, it is lost.
RESTORE_GRACE_CYCLES = PHASE_LISTEN_CYCLES + 3


def snapshot(
    vessels: Iterable[Vessel], state_payload: Callable[[Vessel], dict[str, Any]]
) -> list[VesselRecord]:
    """The durable records of ``vessels`` (``state_payload``: a vessel's ``oceano.state/1``)."""
    out = []
    for v in vessels:
        path = None
        if v.path is not None and v.path_payload is not None:
            path = path_record(v.path, v.path_payload)
        out.append(
            VesselRecord(
                v.vid,
                v.kind,
                v.next_path_id,
                state_payload(v) if v.fused is not None else None,
                path,
            )
        )
    return out


def restore(v: Vessel, r: VesselRecord, config: CoreConfig) -> list[Action]:
    """Take back into ``v`` what record ``r`` kept: its mission resumes where the vessel had got
    to."""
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
    actions.append(
        Notice(
            "info",
            f"{v.name}: restored"
            + (
                f" path {r.path.path_id} at {r.path.current_index}/{len(r.path.points)}, "
                f"{r.path.held_end} held"
                if r.path
                else ""
            ),
            r.vid,
        )
    )
    return actions


def channel_record(
    ch: Channel, vessels: dict[int, Vessel], origin: GeoOrigin
) -> ChannelRecord | None:
    """The durable record of ``ch`` (None without a plan): its plan, and of its vessels the plan id
    each acknowledged (an origin acknowledged is ``origin_held``)."""
    if ch.plan is None:
        return None
    acked = {
        s.sysid: v.plan_id_acked
        for s in ch.plan.slots
        if (v := vessels.get(vessel_id(ch.network, s.sysid))) is not None
        and isinstance(v.plan_id_acked, int)
        and v.plan_id_acked >= 1
    }  # (None: it gave its slot up and beat for a new one)
    held = tuple(
        sorted(
            s.sysid
            for s in ch.plan.slots
            if (v := vessels.get(vessel_id(ch.network, s.sysid))) is not None and v.origin_held
        )
    )
    return ChannelRecord(ch.network, ch.plan, acked, held, (origin.lat_deg, origin.lon_deg))


class RecordedCore(Protocol):
    """What :func:`channel_records` reads of a :class:`gcs.core.core.GcsCore` (not imported: the
    core imports this module)."""

    channels: dict[int, Channel]
    vessels: dict[int, Vessel]
    config: CoreConfig


def channel_records(core: RecordedCore, networks: list[int]) -> list[ChannelRecord]:
    """The durable records of ``core``'s ``networks`` that have a plan."""
    out = [
        channel_record(core.channels[n], core.vessels, core.config.origin)
        for n in networks
        if n in core.channels
    ]
    return [r for r in out if r is not None]


def restore_channel(
    ch: Channel,
    r: ChannelRecord,
    vessels: dict[int, Vessel],
    registry: Registry,
    origin: GeoOrigin,
) -> list[Action]:
    """Take ``ch``'s plan back from ``r``: the vessels of its slots keep them, unheard yet; those
    that held ``origin`` (the GCS's now) are not sent it again."""
    ch.restore(r.plan)
    grace = RESTORE_GRACE_CYCLES * r.plan.cycle_s
    for slot in r.plan.slots:
        vid = vessel_id(ch.network, slot.sysid)
        v = vessels.setdefault(vid, Vessel(vid))
        if not v.oceano:
            continue
        if r.acked.get(slot.sysid) == r.plan.plan_id:
            v.plan_id_acked, v.plan_acked = r.plan.plan_id, r.plan.message_for(slot.sysid)
        v.origin_held = (
            slot.sysid in r.origin_held
            and r.origin is not None
            and all(abs(a - b) < 1e-6 for a, b in zip(r.origin, (origin.lat_deg, origin.lon_deg)))
        )
        registry.restore(vid, v.kind, grace)
        ch.members.add(vid)
    where = f" on network {ch.network}" if ch.network else ""
    return [
        Notice(
            "info",
            f"link plan {r.plan.plan_id}{where} restored: {len(r.plan.slots)} vessel"
            + "s" * (len(r.plan.slots) != 1)
            + f", {r.plan.cycle_s:g} s cycle; listening for the boats' phase",
        )
    ]


def resumed(ch: Channel) -> Notice:
    """What the first cycle of a restored channel says: whether it took the boats' phase."""
    where = f" on network {ch.network}" if ch.network else ""
    how = (
        "at the boats' phase"
        if ch.phase_adopted
        else "at a phase of its own (no boat heard in its slot)"
    )
    return Notice("info", f"link plan {ch.plan_id}{where}: cycles resumed {how}")


__all__ = [
    "RESTORE_GRACE_CYCLES",
    "channel_record",
    "channel_records",
    "restore",
    "restore_channel",
    "resumed",
    "snapshot",
]
