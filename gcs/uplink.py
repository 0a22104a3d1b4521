"""Uplink state machines: sub-waypoint windows and commands, retried until acknowledged.

Sans-IO: the GCS core asks each machine for its next frame when the GCS's slot of the channel
has room, and feeds it the vessel's acknowledgements. Timing follows the MAVLink mission
protocol's recommendations (1.5 s for an acknowledgement, 5 retries) stretched by the link:
a vessel answers only in its own slot, so an acknowledgement can take a whole cycle plus the
frames' airtime, and the timeout is never shorter than that. :class:`PathUplink` is the oceano
boat's :class:`gcs.core.mission.MissionUplink`; :class:`MissionBook` is the bookkeeping every
mission uplink shares (its counters), :class:`StoredPath` what a mission resumes from.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

import dialect as mav
from dialect.codec import WINDOW_MAX_POINTS
from dialect.messages import WINDOW_LAST, WINDOW_NEW_PATH, PathAck, PathWindow, Result
from planner import GeoOrigin

from .errors import UplinkError


@dataclass(frozen=True)
class UplinkTiming:
    """Timeouts and retries (MAVLink mission protocol defaults, scaled to the link)."""

    ack_timeout_s: float = 1.5
    max_retries: int = 5
    backoff_s: float = 5.0  # after the retries are spent, wait this long before trying again

    def timeout(self, cycle_s: float, airtime_s: float) -> float:
        """Time to wait for an acknowledgement on a slotted link."""
        return max(self.ack_timeout_s, 2.0 * cycle_s + 2.0 * airtime_s)


@dataclass(frozen=True)
class MissionSettings:
    """What a mission uplink is built with (taken from :class:`gcs.core.CoreConfig`)."""

    origin: GeoOrigin
    timing: UplinkTiming = UplinkTiming()
    window_points: int = 20  # oceano: sub-waypoints per OCEANO_PATH_WINDOW
    lookahead_points: int = 30  # oceano: send the next window when fewer are held ahead
    standard_window_items: int = 8  # stock: waypoints per mission upload
    standard_refill_items: int = 2  # stock: upload the next window at this many left
    standard_every: int = 10  # stock: a mission item every N sub-waypoints on a straight


class PathState(enum.Enum):
    SENDING = "sending"
    COMPLETE = "complete"  # the vessel holds the whole path
    STALLED = "stalled"  # retries spent; backing off


@dataclass(frozen=True)
class UplinkFailed:
    sysid: int
    what: str


@dataclass(frozen=True)
class PathProgress:
    sysid: int
    path_id: int
    current_index: int
    total: int


class StoredPath(Protocol):
    """What a mission resumes from: a stored path and its progress (a ``PathRecord``)."""

    @property
    def path_id(self) -> int: ...

    @property
    def points(self) -> np.ndarray:
        """(M, 3): x m, y m (local ENU), speed m/s."""

    @property
    def held_first(self) -> int: ...

    @property
    def held_end(self) -> int: ...

    @property
    def current_index(self) -> int: ...


class MissionBook:
    """Counters kept alike by every mission uplink (a mixin)."""

    path_id: int
    points: np.ndarray
    held_first: int
    windows_sent: int
    windows_acked: int
    retries_total: int
    failures: int
    last_ack_delay_s: float | None

    def counters(self) -> dict:
        """``windows_sent``, ``windows_acked``, ``retries``, ``failures``, ``last_ack_delay_s``."""
        return {
            "windows_sent": self.windows_sent,
            "windows_acked": self.windows_acked,
            "retries": self.retries_total,
            "failures": self.failures,
            "last_ack_delay_s": self.last_ack_delay_s,
        }


def first_window_latency_s(
    cycle_s: float,
    uplink_bytes_per_cycle: int,
    gcs_slot_s: float,
    window_bytes: int,
    windows_ahead: float = 1.0,
) -> float:
    """The time (s) from a path's planning to its first window heard by the boat, expected.

    The model, a slotted link's: the GCS sends only in its slot, once a cycle of ``cycle_s``;
    a path planned at a random moment of the cycle waits half a cycle on average for the next
    slot. There the uplink's ``uplink_bytes_per_cycle`` go round robin to the vessels with
    something to send, so the window of the last of ``windows_ahead`` paths planned together
    (each ``window_bytes`` with whatever goes before it, e.g. the AUTO command) is sent in the
    ``ceil(windows_ahead * window_bytes / uplink_bytes_per_cycle)``-th slot, and heard by the end
    of that slot (``gcs_slot_s``). The survey desk passes all ``n`` paths planned together: the
    last boat's window; a boat that gets its own sooner is short of the point, on the path it
    holds, which the new one continues (:meth:`gcs.survey.desk.SurveyDesk.start_pose`). Not
    counted: a lost window costs its timeout
    (:meth:`UplinkTiming.timeout`, about two cycles) once in ``1 / loss`` tries, which leaves
    the boat past the point planned from, on the new path where its first window starts
    (:meth:`PathUplink.start_near`), rather than short of it.
    """
    per_cycle = max(int(uplink_bytes_per_cycle), 1)
    slots = max(math.ceil(max(windows_ahead, 1.0) * max(window_bytes, 1) / per_cycle - 1e-9), 1)
    return 0.5 * cycle_s + (slots - 1) * cycle_s + gcs_slot_s


#: :meth:`PathUplink.start_near`: how far from the path (m) and how far along it (points) a
#: vessel may be for its first window to start where it is.
START_NEAR_REACH_M = 6.0
START_NEAR_SEARCH_POINTS = 150


class PathUplink(MissionBook):
    """Keeps a window of a planned path on one vessel ahead of its progress.

    Parameters
    ----------
    sysid : int
        Vessel.
    path_id : int
        1..65535, new for every path assigned to the vessel.
    points : ndarray, (M, 3)
        Sub-waypoints: x m, y m (local ENU), speed reference m/s.
    window_points : int
        Points per window (at most 40).
    lookahead_points : int
        Send the next window when the vessel holds fewer than this many points ahead of it.
    """

    def __init__(
        self,
        sysid: int,
        path_id: int,
        points: np.ndarray,
        *,
        window_points: int = 20,
        lookahead_points: int = 30,
        timing: UplinkTiming = UplinkTiming(),
        start_index: int = 0,
        held_end: int = 0,
    ) -> None:
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 1:
            raise UplinkError(
                f"vessel {sysid}: path {path_id} needs points of shape (M, 3), got {pts.shape}"
            )
        if not 1 <= window_points <= WINDOW_MAX_POINTS:
            raise UplinkError(f"window_points={window_points}: must be in [1, {WINDOW_MAX_POINTS}]")
        self.sysid = sysid
        self.path_id = path_id
        self.points = pts
        self.window_points = window_points
        self.lookahead_points = lookahead_points
        self.timing = timing
        self.held_first = start_index
        self.held_end = held_end  # one past the last point the vessel acknowledged holding
        self.current_index = start_index
        self._outstanding: PathWindow | None = None
        self._sent_at = 0.0
        self._retries = 0
        self._stalled_until = 0.0
        self.state = PathState.SENDING
        self.windows_sent = 0
        self.windows_acked = 0
        self.retries_total = 0
        self.failures = 0
        self.last_ack_delay_s: float | None = None
        self._first_sent_at: float | None = None
        self.refusals = 0
        self.acks_clamped = 0  # reports past the path's end, taken only up to it
        self.lowest_index_sent: int | None = (
            None  # in this process: a restart must not go below what was held
        )
        self.points_skipped = 0  # behind a moving vessel before its first window (start_near)

    @classmethod
    def plan(
        cls, sysid: int, path_id: int, points: np.ndarray, settings: MissionSettings
    ) -> PathUplink:
        return cls(
            sysid,
            path_id,
            points,
            window_points=settings.window_points,
            lookahead_points=settings.lookahead_points,
            timing=settings.timing,
        )

    @classmethod
    def from_record(cls, sysid: int, record: StoredPath, settings: MissionSettings) -> PathUplink:
        """Resume a stored path: the vessel holds ``held_first..held_end`` and is at
        ``current_index``."""
        up = cls(
            sysid,
            record.path_id,
            record.points,
            window_points=settings.window_points,
            lookahead_points=settings.lookahead_points,
            timing=settings.timing,
            start_index=record.held_first,
            held_end=record.held_end,
        )
        up.current_index = record.current_index
        # a held window counts as acknowledged: the next one continues the path (no WINDOW_NEW_PATH)
        up.windows_acked = 1 if record.held_end > record.held_first else 0
        return up

    def start_near(
        self,
        x_m: float,
        y_m: float,
        *,
        reach_m: float = START_NEAR_REACH_M,
        search_points: int = START_NEAR_SEARCH_POINTS,
    ) -> int:
        """Before the vessel holds any of this path, start it where the vessel already is.

        A path replanned for a moving vessel (a survey's lines moved, a command) begins at
        the pose it was planned from; its first window can reach the boat many seconds later
        (the GCS slot is shared, frames are lost), by when the boat has sailed tens of metres
        on along it (30 m in the survey demo). A window wholly behind the boat leaves it
        nothing ahead: it stops and turns back for the window's end. So, while nothing of the
        path is acknowledged, the first window starts at the sub-waypoint just behind the
        vessel's fused position ``x_m``, ``y_m`` (local ENU, m) when that position lies within
        ``reach_m`` of the path's first ``search_points`` points past the start. Returns the
        points skipped (0: the path starts as planned); an outstanding first window is
        rebuilt from there, keeping its retries.
        """
        if self.windows_acked or self.held_end != self.held_first:
            return 0
        first = self.held_first
        seg = self.points[first : min(first + search_points, self.total), :2]
        if len(seg) < 3:
            return 0
        d = np.hypot(seg[:, 0] - x_m, seg[:, 1] - y_m)
        j = int(np.argmin(d))
        if d[j] > reach_m:
            return 0
        if 0 < j < len(seg) - 1:  # past point j along the path: start there, else at the one before
            t = seg[j + 1] - seg[j - 1]
            j -= int(float(np.dot(np.array([x_m, y_m]) - seg[j], t)) < 0.0)
        if j < 2:  # at the start (where a path planned from the pose begins): as planned
            return 0
        k = first + j
        self.held_first = self.held_end = self.current_index = k
        self.points_skipped += j
        if self._outstanding is not None:
            n = len(self._outstanding.points)
            end = min(k + n, self.total)
            self._outstanding = PathWindow(
                self.sysid,
                self.path_id,
                k,
                self.points[k:end],
                WINDOW_NEW_PATH | (WINDOW_LAST if end == self.total else 0),
            )
        return j

    @property
    def total(self) -> int:
        return len(self.points)

    @property
    def may_hold_end(self) -> int:
        """One past the last point the vessel may hold: ``held_end``, or the end of the window in
        flight (sent, not yet acknowledged: the boat may have it and sail on along it)."""
        w = self._outstanding
        return max(self.held_end, w.end_index) if w is not None else self.held_end

    @property
    def finished(self) -> bool:
        """The vessel reached the last point."""
        return self.held_end >= self.total and self.current_index >= self.total - 1

    def details(self) -> dict:
        """``points_skipped``: sub-waypoints behind a moving vessel left out of its first window."""
        return {"points_skipped": self.points_skipped}

    def next_frame(
        self, now_s: float, cycle_s: float, airtime_s: float, max_points: int | None = None
    ) -> tuple[PathWindow | None, list[UplinkFailed]]:
        """The window to send now, if any (a new one, or a retry after a timeout), of at most
        ``max_points`` points (what the GCS slot has room for; a retry that is longer waits)."""
        events: list[UplinkFailed] = []
        if self._outstanding is not None:
            if now_s - self._sent_at < self.timing.timeout(cycle_s, airtime_s):
                return None, events
            if max_points is not None and len(self._outstanding.points) > max_points:
                return None, events
            if self._retries >= self.timing.max_retries:
                self.failures += 1
                self.state = PathState.STALLED
                self._stalled_until = now_s + self.timing.backoff_s
                events.append(
                    UplinkFailed(
                        self.sysid,
                        f"window {self._outstanding.first_index}-"
                        f"{self._outstanding.end_index - 1} of path {self.path_id} "
                        f"unacknowledged after {self._retries} retries",
                    )
                )
                self._outstanding = None
                self._retries = 0
                return None, events
            self._retries += 1
            self.retries_total += 1
            self._sent_at = now_s
            self.windows_sent += 1
            return self._outstanding, events
        if self.state is PathState.STALLED:
            if now_s < self._stalled_until:
                return None, events
            self.state = PathState.SENDING
        if self.held_end >= self.total:
            self.state = PathState.COMPLETE
            return None, events
        if self.held_end - self.current_index >= self.lookahead_points:
            return None, events
        first = self.held_end
        end = min(first + min(self.window_points, max_points or self.window_points), self.total)
        flags = (WINDOW_NEW_PATH if first == self.held_first and self.windows_acked == 0 else 0) | (
            WINDOW_LAST if end == self.total else 0
        )
        self._outstanding = PathWindow(
            self.sysid, self.path_id, first, self.points[first:end], flags
        )
        self.lowest_index_sent = (
            first if self.lowest_index_sent is None else min(self.lowest_index_sent, first)
        )
        self._sent_at = now_s
        self._first_sent_at = now_s
        self._retries = 0
        self.windows_sent += 1
        return self._outstanding, events

    def on_ack(self, ack: PathAck, now_s: float) -> list[PathProgress]:
        """Take a vessel's report of what it holds."""
        if ack.path_id != self.path_id:
            if self._outstanding is not None and ack.result is Result.UNKNOWN_PATH:
                # The vessel lost our path (a reboot): start it again from where it was.
                self.held_first = self.held_end = max(self.current_index, 0)
                self.windows_acked = 0
                self._outstanding = None
            return []
        # A report past the path's end is not believed beyond it (a confused or forged boat).
        current, held = min(ack.current_index, self.total - 1), min(ack.held_end, self.total)
        if (current, held) != (ack.current_index, ack.held_end):
            self.acks_clamped += 1
        self.current_index = max(self.current_index, current)
        if ack.result is Result.ACCEPTED or ack.result is Result.GAP:
            self.held_end = max(held, self.current_index) if ack.result is Result.ACCEPTED else held
        if self._outstanding is not None:
            if held >= self._outstanding.end_index:
                self.windows_acked += 1
                if self._first_sent_at is not None:
                    self.last_ack_delay_s = now_s - self._first_sent_at
                self._outstanding = None
                self._retries = 0
            elif ack.result in (Result.GAP, Result.UNKNOWN_PATH):
                self._outstanding = None  # the next window starts where the vessel says it is
                self._retries = 0
            elif ack.result is not Result.ACCEPTED:
                # Refused for its contents or the vessel's state: it stays outstanding, so it is
                # resent on the timeout until the retries run out and the failure is reported
                # (resending at once would spend the whole uplink slot on it, cycle after cycle).
                self.refusals += 1
        if self.held_end >= self.total:
            self.state = PathState.COMPLETE
        return [PathProgress(self.sysid, self.path_id, self.current_index, self.total)]


@dataclass
class PendingCommand:
    command: int
    params: tuple[float, ...]
    sent_at: float = 0.0
    retries: int = 0
    confirmation: int = 0
    sent: bool = False


class CommandUplink:
    """COMMAND_LONG to one vessel, one at a time, retried until its COMMAND_ACK."""

    def __init__(
        self,
        sysid: int,
        compid: int = mav.MAV_COMP_ID_AUTOPILOT1,
        timing: UplinkTiming = UplinkTiming(),
    ) -> None:
        self.sysid = sysid
        self.compid = compid
        self.timing = timing
        self.queue: list[PendingCommand] = []
        self.results: list[tuple[int, int]] = []  # (command, MAV_RESULT)

    def submit(self, command: int, *params: float) -> None:
        p = tuple(float(x) for x in params) + (0.0,) * (7 - len(params))
        self.queue.append(PendingCommand(command, p[:7]))

    def next_frame(self, now_s: float, cycle_s: float, airtime_s: float):
        events: list[UplinkFailed] = []
        if not self.queue:
            return None, events
        cmd = self.queue[0]
        if cmd.sent and now_s - cmd.sent_at < self.timing.timeout(cycle_s, airtime_s):
            return None, events
        if cmd.sent and cmd.retries >= self.timing.max_retries:
            self.queue.pop(0)
            self.results.append((cmd.command, -1))
            events.append(
                UplinkFailed(
                    self.sysid, f"command {cmd.command} unacknowledged after {cmd.retries} retries"
                )
            )
            return None, events
        if cmd.sent:
            cmd.retries += 1
            cmd.confirmation = min(255, cmd.confirmation + 1)
        cmd.sent, cmd.sent_at = True, now_s
        msg = mav.MAVLink_command_long_message(
            self.sysid, self.compid, cmd.command, cmd.confirmation, *cmd.params
        )
        return msg, events

    def on_ack(self, command: int, result: int) -> bool:
        """Take a COMMAND_ACK; True when it answered the command in flight."""
        if self.queue and self.queue[0].command == command and self.queue[0].sent:
            if result == mav.MAV_RESULT_IN_PROGRESS:
                return False
            self.queue.pop(0)
            self.results.append((command, result))
            return True
        return False
