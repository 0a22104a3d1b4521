"""Where a client's uploaded mission is on the planned path: the proxy core's mission bookkeeping.

A ground station uploads a mission to a vessel as it would to ArduPilot; the GCS plans it as an
Euler-spiral path (verb ``assign``) and reports progress as MISSION_CURRENT and
MISSION_ITEM_REACHED. :class:`ProxyMissions` keeps one :class:`~gcs.proxy.state.ClientMission`
a vessel and answers, from the fleet's path, the questions the core asks of it: the planner's
waypoints of an upload (:meth:`~ProxyMissions.plan_upload`, :meth:`~ProxyMissions.assign`),
the mission counts a view carries (:meth:`~ProxyMissions.progress`), the items newly reached
(:meth:`~ProxyMissions.reached`) and the HOLD at a mission's end
(:meth:`~ProxyMissions.mission_ends`, :func:`gcs.proxy.habits.ends_in_hold`). The seam: none of
this speaks to a client (the mission protocol's messages, and the answers, stay in
:mod:`gcs.proxy.core`); it shares the core's :class:`~gcs.proxy.state.ProxyStats` and fleet.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

import dialect as mav
from dialect.modes import RoverMode
from dialect.units import e7_to_deg
from simulator.vehicle.missions import MissionItem

from ..errors import CommandError
from .habits import ends_in_hold
from .state import ClientMission, ProxyFleet, ProxyStats
from .telemetry import VesselView

_NAV = mav.MAV_CMD_NAV_WAYPOINT
#: Frames of a waypoint the planner takes (MISSION_ITEM_INT carries 1e-7 degrees in any of them).
_GLOBAL = frozenset(
    {
        mav.MAV_FRAME_GLOBAL,
        mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mav.MAV_FRAME_GLOBAL_TERRAIN_ALT,
        mav.MAV_FRAME_GLOBAL_INT,
        mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
    }
)


class ProxyMissions:
    """Every vessel's uploaded mission (``sessions``, by vessel id) against ``fleet``'s paths;
    counts into ``stats`` (the core's)."""

    def __init__(self, fleet: ProxyFleet, stats: ProxyStats) -> None:
        self.fleet = fleet
        self.stats = stats
        self.sessions: dict[int, ClientMission] = {}

    def session(self, vid: int) -> ClientMission:
        s = self.sessions.get(vid)
        if s is None:
            s = self.sessions[vid] = ClientMission()
        return s

    def plan_upload(
        self, s: ClientMission, v: VesselView, items: tuple[MissionItem, ...], now_s: float
    ) -> str | None:
        """Give the planner an uploaded mission's waypoints (item 0 is home); the reason if
        refused."""
        nav = [it for it in items if it.seq >= 1 and it.command == _NAV and it.frame in _GLOBAL]
        if not nav:
            s.nav_seqs, s.marks, s.path_id, s.reached = [], [], None, 0
            return None
        return self.assign(s, v, nav, now_s)

    def assign(
        self, s: ClientMission, v: VesselView, nav: list[MissionItem], now_s: float
    ) -> str | None:
        """Plan mission items ``nav`` as the vessel's path (at the session's speed); the reason if
        refused."""
        wps = np.array([self.fleet.to_local(e7_to_deg(it.x), e7_to_deg(it.y)) for it in nav])
        request = {"verb": "assign", "vessel": v.vid, "waypoints": wps.tolist()}
        if s.speed_mps is not None:
            request["speed_mps"] = s.speed_mps
        try:
            self.fleet.command(request, now_s)
        except CommandError as exc:
            return str(exc)
        path = self.fleet.path(v.vid)
        s.nav_seqs, s.marks = [it.seq for it in nav], self.fleet.marks(v.vid, wps)
        s.path_id, s.reached = (path[0] if path else None), 0
        return None

    def progress(self, v: VesselView) -> VesselView:
        """The view with its mission's item counts, from the uploaded mission and the path's
        progress."""
        s = self.sessions.get(v.vid)
        if s is None or not s.missions.items:
            return v
        path = self.fleet.path(v.vid)
        if path is None or path[0] != s.path_id or not s.marks:
            return replace(v, mission_total=len(s.missions.items), mission_seq=0)
        _, index, _, finished = path
        ahead = [k for k, mark in enumerate(s.marks) if mark > index]
        k = ahead[0] if ahead and not finished else len(s.marks) - 1
        return replace(
            v,
            mission_total=len(s.missions.items),
            mission_seq=s.nav_seqs[k],
            mission_started=index > 0 or v.mode == int(RoverMode.AUTO),
            mission_complete=finished,
        )

    def reached(self, v: VesselView) -> list[int]:
        """Item seqs newly reached by ``v`` (MISSION_ITEM_REACHED)."""
        s = self.sessions.get(v.vid)
        path = self.fleet.path(v.vid)
        if s is None or path is None or path[0] != s.path_id:
            return []
        _, index, _, finished = path
        out = []
        while s.reached < len(s.marks) and (
            finished or (index > 0 and index >= s.marks[s.reached])
        ):
            out.append(s.nav_seqs[s.reached])
            s.reached += 1
        return out

    def mission_ends(self, modes: dict[int, int | None], now_s: float) -> None:
        """HOLD where an uploaded mission ended in AUTO, as ArduPilot Rover does (MIS_DONE_BEHAVE
        0)."""
        for vid, s in self.sessions.items():
            if vid in modes and ends_in_hold(
                self.fleet.path(vid), s.path_id, modes[vid], s.held_path_id
            ):
                s.held_path_id = (
                    s.path_id
                )  # once per mission, refused or not: no HOLD sent every tick
                try:
                    self.fleet.command({"verb": "hold", "vessel": vid}, now_s)
                    self.stats.missions_held += 1
                except CommandError:
                    self.stats.commands_refused += 1


__all__ = ["ProxyMissions"]
