"""The boat's helm: its mode and arming, and what the follower follows.

Three things ask the follower for something: commands (arm, mode, mission start, RTL), the
oceano uplink (path windows, DIRECT/HOLD/PATH guidance) and the mission protocol (a new or a
cleared mission). :class:`Helm` is the one place that turns mode, arming, guidance and the path
or mission held into the follower's state: follow what it holds, return home, or hold station
where the boat is (:data:`FollowerTarget`); it applies a target only when it changes, since
holding station again would move the hold point. It also plans a standard mission on board
(:func:`planner.plan_path`) and reports its items as they are reached.
:class:`VehicleGuidance` stands in for the :class:`simulator.guidance.PathFollower` in the
fleet's control loop and applies the mode, arming and guidance overrides to it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

import dialect as mav
from dialect.modes import RoverMode
from dialect.units import e7_to_deg
from planner import PlannerError, VehicleLimits, plan_path
from simulator.errors import WindowError
from simulator.guidance import GuidanceOutput, Mode, PathFollower
from simulator.vehicle.config import VehicleConfig
from simulator.vehicle.missions import MissionServer, mission_current_message
from simulator.vehicle.state import (
    MANUAL_MODES,
    MISSION_PATH_ID,
    RETURN_MODES,
    Following,
    ReportedFrame,
    Whereabouts,
)
from simulator.vehicle.transmitter import Transmitter


class VehicleGuidance:
    """What the fleet's control loop calls instead of the boat's :class:`PathFollower`.

    It runs the follower (so its progress and failsafe bookkeeping go on) and then applies
    the vehicle's state: disarmed or a manual mode → thrust off (``Mode.IDLE``); an oceano
    DIRECT guidance → its speed and heading until it expires; a PATH guidance → the path's
    speed profile scaled so that its cruise speed becomes the commanded one.
    """

    def __init__(self, follower: PathFollower) -> None:
        self.follower = follower
        self.armed = False
        self.mode = RoverMode.HOLD
        self.direct: tuple[float, float, float] | None = None  # speed, heading, until_s
        self.speed_override: tuple[float, float] | None = None  # speed, until_s
        self.cruise_mps = 0.0

    @property
    def params(self):
        return self.follower.params

    @property
    def progress(self):
        return self.follower.progress

    def update(
        self, t_s: float, position_m: np.ndarray, velocity_mps: np.ndarray, heading_rad: float
    ) -> GuidanceOutput:
        """Same contract as :meth:`PathFollower.update`."""
        out = self.follower.update(t_s, position_m, velocity_mps, heading_rad)
        if not self.armed or self.mode in MANUAL_MODES:
            return GuidanceOutput(0.0, float(heading_rad), 0.0, np.nan, Mode.IDLE)
        if self.direct is not None:
            speed, heading, until = self.direct
            if t_s < until:
                return GuidanceOutput(speed, heading, 0.0, np.nan, Mode.FOLLOW)
            self.direct = None
        if self.speed_override is not None:
            speed, until = self.speed_override
            if t_s >= until:
                self.speed_override = None
            elif out.mode is Mode.FOLLOW and self.cruise_mps > 0:
                scale = speed / self.cruise_mps
                return GuidanceOutput(
                    out.speed_mps * scale,
                    out.heading_rad,
                    out.yaw_rate_radps * scale,
                    out.cross_track_m,
                    out.mode,
                )
        return out


@dataclass(frozen=True)
class Follow:
    """Follow what the follower holds (an oceano path or the planned mission)."""


@dataclass(frozen=True)
class ReturnHome:
    """Hold station at home (at the boat when there is no home yet)."""

    home: tuple[float, float] | None


@dataclass(frozen=True)
class HoldHere:
    """Hold station where the boat is; a change of any field takes a new hold point."""

    mode: RoverMode
    guidance_hold: bool
    following: Following | None


FollowerTarget = Follow | ReturnHome | HoldHere
FOLLOW = Follow()


@dataclass
class _ActiveMission:
    seqs: list[int]  # mission items being followed
    sub_index: list[int]  # the sub-waypoint at which each is reached
    next_k: int = 0


class Helm:
    """Mode, arming and the follower's target (see the module).

    Parameters
    ----------
    follower : PathFollower
    missions : MissionServer
        The stored mission (its items).
    tx : Transmitter
        MISSION_ITEM_REACHED and MISSION_CURRENT go there.
    where : Whereabouts
        The boat's position (for holds and the mission's first leg) and home.
    frame : ReportedFrame
    config : VehicleConfig
        ``join_distance_m`` and ``spacing_m``; ``limits`` is only the start of :attr:`limits`.
    notify : callable
        ``notify(text, severity)`` says why a mission cannot be planned (a STATUSTEXT).
    """

    def __init__(
        self,
        follower: PathFollower,
        missions: MissionServer,
        tx: Transmitter,
        where: Whereabouts,
        frame: ReportedFrame,
        config: VehicleConfig,
        notify: Callable[[str, int], None],
    ) -> None:
        self.follower = follower
        self.guidance = VehicleGuidance(follower)
        self.missions = missions
        self.tx = tx
        self.where = where
        self.frame = frame
        self.config = config
        self.notify = notify
        #: Planning limits (CRUISE_SPEED and WP_SPEED change them).
        self.limits: VehicleLimits = config.limits
        self.following: Following | None = None
        self.path_last = False  # the oceano path held ends with its last window
        self.guidance_hold = False
        # The target last applied; None: unknown (the follower was reloaded), apply the next one.
        # The follower starts out following whatever it is given.
        self._applied: FollowerTarget | None = FOLLOW
        #: Sub-waypoints of the path being followed (physics frame), shape (M, 2), for plots.
        self.reference_xy = np.zeros((0, 2))
        self._reference_base = 0
        self._mission: _ActiveMission | None = None
        self.mission_current = 0
        self.mission_complete = False

    @property
    def mode(self) -> RoverMode:
        return self.guidance.mode

    @property
    def armed(self) -> bool:
        return self.guidance.armed

    # -- mode and arming -------------------------------------------------------------------
    def set_armed(self, armed: bool) -> None:
        """Arm or disarm (no pre-arm checks are simulated)."""
        self.guidance.armed = bool(armed)
        self.sync()

    def set_mode_number(self, custom_mode: int) -> bool:
        """Switch to Rover mode number ``custom_mode``; False when there is no such mode."""
        try:
            mode = RoverMode(custom_mode)
        except ValueError:
            return False
        self.set_mode(mode)
        return True

    def set_mode(self, mode: RoverMode) -> None:
        """Switch the Rover mode; entering AUTO with a mission and no oceano path starts it."""
        old = self.guidance.mode
        self.guidance.mode = RoverMode(mode)
        if self.following is Following.GUIDED and mode != RoverMode.GUIDED:
            self.following = None  # a guided goto ends when the mode leaves GUIDED
        if mode == RoverMode.AUTO and old != RoverMode.AUTO:
            self.guidance_hold = False
            if (
                self.following is None
                and len(self.missions.items) > 1
                and not self.mission_complete
            ):
                self.start_mission(None)
                return
        self.sync()

    def sync(self) -> None:
        """Put the follower in the state the mode, arming and guidance ask for."""
        g = self.guidance
        s = self.where.state
        target: FollowerTarget
        guided = self.following is Following.GUIDED
        if not self.guidance_hold and (
            (g.mode == RoverMode.AUTO and self.following is not None and not guided)
            or (g.mode == RoverMode.GUIDED and guided)
        ):
            target = FOLLOW
        elif g.mode in RETURN_MODES:
            target = ReturnHome(self.where.home)
        else:
            target = HoldHere(g.mode, self.guidance_hold, self.following)
        if target == self._applied:
            return
        self._applied = target
        if target is FOLLOW:
            self.follower.resume()
        elif isinstance(target, ReturnHome) and target.home is not None:
            hx, hy = self.frame.local([target.home[0]], [target.home[1]])
            self.follower.hold(float(hx[0]), float(hy[0]), s.heading_rad)
        else:
            self.follower.hold(s.x_m, s.y_m, s.heading_rad)

    # -- oceano guidance -------------------------------------------------------------------
    def guidance_hold_station(self) -> None:
        """GUIDANCE HOLD: hold station until other guidance comes."""
        self.guidance.direct = None
        self.guidance_hold = True
        self.sync()

    def guidance_direct(self, speed_mps: float, heading_rad: float, until_s: float) -> None:
        """GUIDANCE DIRECT: this speed and heading until ``until_s``, then the path again."""
        self.guidance_hold = False
        self.guidance.direct = (speed_mps, heading_rad, until_s)
        self.sync()

    def guidance_path(self, speed_override: tuple[float, float] | None) -> None:
        """GUIDANCE PATH: follow the path, optionally at (speed, until_s)."""
        self.guidance_hold = False
        self.guidance.direct = None
        self.guidance.speed_override = speed_override
        self.sync()

    def follow_window(
        self,
        path_id: int,
        first_index: int,
        x_m: np.ndarray,
        y_m: np.ndarray,
        speed_mps: np.ndarray,
        *,
        new: bool,
        last: bool,
    ) -> bool:
        """Load an oceano path window (physics frame); False when the follower refuses it."""
        if new:
            self.follower.path_id = None  # drop whatever is held, even under the same id
        try:
            self.follower.load_window(path_id, first_index, x_m, y_m, speed_mps)
        except WindowError:
            if new:
                self.following = None
            return False
        self.path_last = last
        xy = np.stack([x_m, y_m], axis=1)
        on_path = self.following is Following.PATH
        if new or not on_path or self.reference_xy.size == 0:
            self.reference_xy, self._reference_base = xy, first_index
        else:
            keep = max(first_index - self._reference_base, 0)
            self.reference_xy = np.vstack([self.reference_xy[:keep], xy])
        if new or not on_path:
            self.guidance.cruise_mps = float(np.max(speed_mps))
            self._mission = None
        else:
            self.guidance.cruise_mps = max(self.guidance.cruise_mps, float(np.max(speed_mps)))
        self.following = Following.PATH
        self.sync()
        return True

    # -- the standard mission --------------------------------------------------------------
    def mission_stored(self) -> None:
        """A new mission replaced the stored one; a running mission restarts on it (in AUTO)."""
        running = self.following is Following.MISSION
        self._mission = None
        self.mission_complete = False
        self.mission_current = 1 if len(self.missions.items) > 1 else 0
        if running:
            self.following = None
            if self.guidance.mode == RoverMode.AUTO:
                self.start_mission(1)
            else:
                self.sync()

    def mission_cleared(self) -> None:
        """The mission is gone; a running one stops (the boat holds station)."""
        self._mission = None
        self.mission_current = 0
        self.mission_complete = False
        if self.following is Following.MISSION:
            self.following = None
            self.follower.path_id = None
            self._applied = None
            self.sync()

    def set_current(self, seq: int) -> bool:
        """Make ``seq`` the current item (a running mission jumps there); False when it cannot."""
        if not 1 <= seq < len(self.missions.items):
            return False
        self.mission_current = seq
        self.mission_complete = False
        if self.following is Following.MISSION:
            return self.start_mission(seq)
        return True

    def mission_current_message(self) -> mav.MAVLink_mission_current_message:
        return mission_current_message(
            len(self.missions.items),
            self.mission_current,
            self.mission_complete,
            self._mission is not None,
            self.guidance.mode,
        )

    def start_mission(self, first_seq: int | None) -> bool:
        """Plan the mission from ``first_seq`` (default: the current item) and follow it in AUTO.

        The path starts at the boat when it is farther than ``join_distance_m`` from the
        first waypoint. Returns False (and says why) when it cannot be planned.
        """
        items = self.missions.items
        if len(items) <= 1:
            self.notify("no mission", mav.MAV_SEVERITY_WARNING)
            return False
        seq0 = first_seq if first_seq is not None else max(self.mission_current, 1)
        if self.mission_complete and first_seq is None:
            seq0 = 1
        wps = [it for it in items[seq0:] if it.command == mav.MAV_CMD_NAV_WAYPOINT]
        self.guidance.mode = RoverMode.AUTO
        self.guidance_hold = False
        self.mission_complete = False
        self.mission_current = seq0
        if not wps:
            self.mission_complete = True
            self.sync()
            return True
        lat = e7_to_deg(np.array([it.x for it in wps]))
        lon = e7_to_deg(np.array([it.y for it in wps]))
        x, y = self.frame.local(lat, lon)
        seqs = [it.seq for it in wps]
        xy = np.stack([x, y], axis=1)
        here = np.array([self.where.state.x_m, self.where.state.y_m])
        # Drop waypoints that coincide with the one before (the planner refuses them); where two
        # are still closer than this boat's turns need (a stock autopilot flies any list, this
        # one plans its turns), thin wider: a waypoint within reach of the one before counts as
        # reached, as ArduPilot's WP_RADIUS does.
        path = None
        error = "a single waypoint at the boat"
        for thin_m in THIN_STEPS_M:
            xy_k = xy[_thin(xy, thin_m)]
            candidates = []
            if np.hypot(*(xy_k[0] - here)) > self.config.join_distance_m:
                candidates.append(np.vstack([here, xy_k]))
            if len(xy_k) >= 2:
                candidates.append(xy_k)
            for pts in candidates:
                try:
                    path = plan_path(pts, limits=self.limits, spacing_m=self.config.spacing_m)
                    break
                except PlannerError as exc:
                    error = str(exc)
            if path is not None or len(xy_k) < 2:
                break
        if path is None:
            self.notify(f"mission not planned: {error}"[:50], mav.MAV_SEVERITY_ERROR)
            if len(xy_k) == 1:
                self.mission_complete = True
                self.sync()
                return True
            return False
        self.follow_planned(path, seqs, xy)
        return True

    def goto(self, lat_deg: float, lon_deg: float) -> bool:
        """A guided goto: plan a path from the boat to the point and follow it in GUIDED.

        What DO_REPOSITION, a MISSION_ITEM with current = 2 and SET_POSITION_TARGET_GLOBAL_INT
        ask for; at the point the boat holds station (ArduPilot Rover loiters there). The stored
        mission is kept. False (and a STATUSTEXT) when no path can be planned there.
        """
        x, y = self.frame.local([lat_deg], [lon_deg])
        here = np.array([self.where.state.x_m, self.where.state.y_m])
        goal = np.array([float(x[0]), float(y[0])])
        self.guidance.mode = RoverMode.GUIDED
        self.guidance_hold = False
        self._mission = None
        if np.hypot(*(goal - here)) < 1.0:
            self.following = None
            self.sync()
            return True
        try:
            path = plan_path(
                np.vstack([here, goal]), limits=self.limits, spacing_m=self.config.spacing_m
            )
        except PlannerError as exc:
            self.notify(f"goto not planned: {exc}"[:50], mav.MAV_SEVERITY_ERROR)
            return False
        px, py = np.asarray(path.x_m, float), np.asarray(path.y_m, float)
        self.follower.path_id = None
        self.follower.load_window(
            MISSION_PATH_ID,
            0,
            px,
            py,
            np.asarray(path.speed_mps, float),
            np.asarray(path.heading_rad, float),
            np.asarray(path.curvature_1pm, float),
        )
        self.reference_xy = np.stack([px, py], axis=1)
        self._reference_base = 0
        self.guidance.cruise_mps = float(np.max(path.speed_mps))
        self.following = Following.GUIDED
        self.path_last = True
        self._applied = None
        self.sync()
        return True

    def follow_planned(self, path, seqs: list[int], waypoints_xy_m: np.ndarray) -> None:
        """Follow a planned path (physics frame) as the mission items ``seqs`` in AUTO.

        Parameters
        ----------
        path : planner.PlannedPath
        seqs : list of int
            Mission sequence numbers of the waypoints, shape (K,).
        waypoints_xy_m : ndarray, shape (K, 2)
            Where those items are; each is reached at the sub-waypoint nearest to it.
        """
        px, py = np.asarray(path.x_m, float), np.asarray(path.y_m, float)
        xy = np.asarray(waypoints_xy_m, float)
        sub = []
        lo = 0
        for i in range(len(xy)):
            d = np.hypot(px[lo:] - xy[i, 0], py[lo:] - xy[i, 1])
            j = lo + int(np.argmin(d))
            sub.append(j)
            lo = j
        sub[-1] = len(px) - 1
        self.follower.path_id = None  # a new path whatever was held before
        self.follower.load_window(
            MISSION_PATH_ID,
            0,
            px,
            py,
            np.asarray(path.speed_mps, float),
            np.asarray(path.heading_rad, float),
            np.asarray(path.curvature_1pm, float),
        )
        self.reference_xy = np.stack([px, py], axis=1)
        self._reference_base = 0
        self.guidance.cruise_mps = float(np.max(path.speed_mps))
        self.guidance.mode = RoverMode.AUTO
        self.guidance_hold = False
        self.mission_complete = False
        self.mission_current = seqs[0]
        self._mission = _ActiveMission(list(seqs), sub)
        self.following = Following.MISSION
        self.path_last = True
        self._applied = None  # the follower now holds a new path: resume it even if it was followed
        self.sync()
        self.tx.queue(self.mission_current_message(), key=mav.MAVLINK_MSG_ID_MISSION_CURRENT)

    def gcs_failsafe(self, enable: int, action: int) -> RoverMode | None:
        """The GCS-loss failsafe has fired: ArduPilot Rover's ``FS_GCS_ENABLE`` in a plain AUTO
        mission.

        ``enable`` 0: disabled (the mission goes on); 1: take ``FS_ACTION`` (0 nothing, 1 RTL,
        2 HOLD, 3 SmartRTL-or-RTL and 4 SmartRTL-or-HOLD, both without SmartRTL here); 2: take it,
        except in AUTO, where the mission continues. An oceano path is not a plain mission: it
        needs the GCS for its next windows, so the boat finishes what it holds and holds station
        whatever these say (:mod:`simulator.guidance`). Returns the mode switched to, or None.
        """
        if enable not in (1, 2) or self.following is Following.PATH:
            return None
        if enable == 2 and self.mode == RoverMode.AUTO:
            return None
        mode = {1: RoverMode.RTL, 2: RoverMode.HOLD, 3: RoverMode.RTL, 4: RoverMode.HOLD}.get(
            action
        )
        if mode is None or mode == self.mode or not self.armed:
            return None
        self.set_mode(mode)
        return mode

    def check_progress(self) -> None:
        """MISSION_ITEM_REACHED for each item passed since the last look."""
        ms = self._mission
        if ms is None or self.following is not Following.MISSION:
            return
        prog = self.follower.progress
        if prog.path_id != MISSION_PATH_ID:
            return
        changed = False
        while ms.next_k < len(ms.seqs) and (
            prog.finished or prog.current_index > ms.sub_index[ms.next_k]
        ):
            self.tx.queue(mav.MAVLink_mission_item_reached_message(ms.seqs[ms.next_k]), ack=True)
            ms.next_k += 1
            changed = True
            if ms.next_k < len(ms.seqs):
                self.mission_current = ms.seqs[ms.next_k]
            else:
                self.mission_complete = True
        if changed:
            self.tx.queue(self.mission_current_message(), key=mav.MAVLINK_MSG_ID_MISSION_CURRENT)


__all__ = [
    "FOLLOW",
    "Follow",
    "FollowerTarget",
    "Helm",
    "HoldHere",
    "ReturnHome",
    "VehicleGuidance",
]


#: How far apart (m) consecutive mission waypoints must be for the boat to plan its turns between
#: them, tried in turn: the first only drops coincident ones (the planner refuses those).
THIN_STEPS_M = (0.5, 2.0, 5.0, 10.0)


def _thin(xy: np.ndarray, min_m: float) -> list[int]:
    """Indices of the waypoints ``xy`` (local ENU, m) kept when each must lie ``min_m`` from the
    last one kept; the last waypoint is always kept (it replaces a kept one too near it)."""
    keep = [0]
    for i in range(1, len(xy)):
        if np.hypot(*(xy[i] - xy[keep[-1]])) > min_m:
            keep.append(i)
    last = len(xy) - 1
    if keep[-1] != last:
        if len(keep) > 1:
            keep[-1] = last
        else:
            keep.append(last)
    return keep
