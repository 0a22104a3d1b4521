"""A planned path flown by a stock boat as standard missions, a window at a time (sans-IO).

:func:`decimate` picks the planned sub-waypoints worth a MISSION_ITEM_INT, and
:class:`StandardMission` keeps a window of them on the boat ahead of its progress
(MISSION_CURRENT / MISSION_ITEM_REACHED), the way :class:`gcs.uplink.PathUplink` keeps
OCEANO_PATH_WINDOWs; both implement :class:`gcs.core.mission.MissionUplink`. Mission item 0 is
home (ArduPilot's convention), items 1.. the window's waypoints. The next window starts at the
waypoint the boat is heading to, and is uploaded when ``refill_items`` or fewer remain ahead;
after an upload during a running mission the MAVSDK shell (:mod:`gcs.standard.mavsdk`) sets item
1 current, so the boat goes on with the same waypoint whatever its firmware does with the index
on an upload.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dialect.units import deg_to_e7
from planner import GeoOrigin, to_geodetic

from ..uplink import MissionBook, MissionSettings, StoredPath
from .errors import StandardError

MAV_CMD_NAV_WAYPOINT = 16
MAV_FRAME_GLOBAL_INT = 5
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
MISSION_STATE_COMPLETE = 5


def decimate(xy_m: np.ndarray, every: int = 10, max_turn_rad: float = 0.35) -> np.ndarray:
    """Indices of the sub-waypoints that become mission items.

    Every ``every``-th point on a straight, and wherever the course has turned by more than
    ``max_turn_rad`` since the last kept point (so turns keep their shape); first and last
    always.

    Parameters
    ----------
    xy_m : ndarray, (M, 2)
        Sub-waypoints, local ENU (m).

    Returns
    -------
    ndarray of int, (K,)
        Increasing indices into ``xy_m``.
    """
    xy = np.asarray(xy_m, float)
    if xy.ndim != 2 or xy.shape[1] != 2 or len(xy) == 0:
        raise StandardError(f"decimate: xy_m must have shape (M, 2) with M >= 1, got {xy.shape}")
    if every < 1:
        raise StandardError(f"decimate: every={every}: must be >= 1")
    n = len(xy)
    if n <= 2:
        return np.arange(n)
    d = np.diff(xy, axis=0)
    course = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))  # course of the leg leaving point i
    keep = [0]
    for i in range(1, n - 1):
        last = keep[-1]
        if i - last >= every or abs(course[i] - course[last]) > max_turn_rad:
            keep.append(i)
    keep.append(n - 1)
    return np.asarray(keep)


@dataclass(frozen=True)
class MissionWindow:
    """One window of mission items: ``waypoints[k]`` is item ``k + 1`` (item 0 is home)."""

    first_k: int  # index into the mission's waypoint list of item 1
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    speed_mps: np.ndarray
    last: bool  # the final window of the mission

    def __len__(self) -> int:
        return len(self.lat_deg)


class StandardMission(MissionBook):
    """A planned path flown as standard missions in windows (sans-IO).

    A :class:`gcs.core.mission.MissionUplink`, as the oceano :class:`~gcs.uplink.PathUplink` is:
    ``path_id``, ``points``, ``total``, ``current_index``, ``held_first``, ``held_end``,
    ``finished``, its counters and its durable record.

    Parameters
    ----------
    sysid, path_id : int
    points : ndarray, (M, 3)
        Sub-waypoints: x, y (local ENU, m), speed (m/s).
    origin : GeoOrigin
        Of the local frame.
    window_items : int
        Waypoints per upload (plus item 0, home).
    refill_items : int
        Upload the next window when this many waypoints or fewer remain ahead of the boat.
    every, max_turn_rad :
        Decimation (:func:`decimate`).
    retry_s : float
        After a failed upload, wait this long (GCS clock) before the next attempt.
    """

    def __init__(
        self,
        sysid: int,
        path_id: int,
        points: np.ndarray,
        origin: GeoOrigin,
        *,
        window_items: int = 8,
        refill_items: int = 2,
        every: int = 10,
        max_turn_rad: float = 0.35,
        retry_s: float = 5.0,
    ) -> None:
        pts = np.asarray(points, float)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 1:
            raise StandardError(
                f"vessel {sysid}: path {path_id} needs points of shape (M, 3), got {pts.shape}"
            )
        if not 1 <= refill_items < window_items:
            raise StandardError(
                f"window_items={window_items}, refill_items={refill_items}: "
                "need 1 <= refill_items < window_items"
            )
        self.sysid, self.path_id, self.points = sysid, path_id, pts
        self.keep = decimate(pts[:, :2], every, max_turn_rad)
        lat, lon = to_geodetic(pts[self.keep, 0], pts[self.keep, 1], origin)
        self.lat_deg, self.lon_deg = np.atleast_1d(np.asarray(lat)), np.atleast_1d(np.asarray(lon))
        self.window_items, self.refill_items, self.retry_s = window_items, refill_items, retry_s
        self.window: MissionWindow | None = None  # on the boat
        self.uploading: MissionWindow | None = None
        self.current_k = 0  # waypoint (index into keep) the boat is heading to
        self.done = False
        # After a new window, reports of the old one may still arrive; the old one's carry a seq
        # at least this (where the boat was when the upload began), the new one's start at 1.
        self._resync_below = 0
        # A window whose upload failed for want of an answer (the MISSION_ACK may be the frame
        # that was lost), and the seq the boat headed to in the old window when it began:
        # while the boat holds the old window it never reports a lower one.
        self._unconfirmed: tuple[MissionWindow, int] | None = None
        self._retry_at = -math.inf
        self._upload_started = 0.0
        self.held_first = 0
        self.windows_sent = self.windows_acked = self.retries_total = self.failures = 0
        self.acks_inferred = 0  # failed uploads the boat's reports showed it had taken
        self.last_ack_delay_s: float | None = None
        self.items_sent = 0

    lowest_index_sent = None  # windows are uploaded whole, from where the boat is: not tracked

    # -- the MissionUplink face
    @classmethod
    def plan(
        cls, sysid: int, path_id: int, points: np.ndarray, settings: MissionSettings
    ) -> StandardMission:
        return cls(
            sysid,
            path_id,
            points,
            settings.origin,
            window_items=settings.standard_window_items,
            refill_items=settings.standard_refill_items,
            every=settings.standard_every,
        )

    @classmethod
    def from_record(
        cls, sysid: int, record: StoredPath, settings: MissionSettings
    ) -> StandardMission:
        """Resume a stored path at the waypoint the boat was heading to (its first window is
        uploaded anew)."""
        m = cls.plan(sysid, record.path_id, record.points, settings)
        m.current_k = int(np.searchsorted(m.keep, record.current_index))
        return m

    def details(self) -> dict:
        return {
            "mission_items_sent": self.items_sent,
            "waypoints": self.waypoints,
            "acks_inferred": self.acks_inferred,
        }

    @property
    def total(self) -> int:
        return len(self.points)

    @property
    def current_index(self) -> int:
        return self.total - 1 if self.done else int(self.keep[max(self.current_k - 1, 0)])

    @property
    def held_end(self) -> int:
        if self.window is None:
            return 0
        return int(self.keep[self.window.first_k + len(self.window) - 1]) + 1

    @property
    def finished(self) -> bool:
        return self.done

    @property
    def waypoints(self) -> int:
        return len(self.keep)

    # -- uploads
    def next_upload(self, now_s: float) -> MissionWindow | None:
        """The window to upload now, if one is due (then :meth:`on_uploaded` must follow)."""
        if self.done or self.uploading is not None or now_s < self._retry_at:
            return None
        w = self.window
        if w is not None:
            end = w.first_k + len(w)
            if w.last or end - self.current_k > self.refill_items:
                return None
        self._unconfirmed = None
        first = self.current_k
        end = min(first + self.window_items, len(self.keep))
        sl = slice(first, end)
        self.uploading = MissionWindow(
            first,
            self.lat_deg[sl],
            self.lon_deg[sl],
            self.points[self.keep[sl], 2],
            end == len(self.keep),
        )
        self._upload_started = now_s
        self.windows_sent += 1
        self.items_sent += len(self.uploading) + 1
        return self.uploading

    def on_uploaded(self, ok: bool, now_s: float) -> None:
        """The upload :meth:`next_upload` gave finished (``ok``: MISSION_ACK accepted)."""
        up, self.uploading = self.uploading, None
        if up is None:
            return
        if not ok:
            self.failures += 1
            self.retries_total += 1
            self._retry_at = now_s + self.retry_s
            if self.window is not None and up.first_k > self.window.first_k:
                self._unconfirmed = (up, self._seq_at(self.window, up))
            return
        self.last_ack_delay_s = now_s - self._upload_started
        self._take(up)

    @staticmethod
    def _seq_at(held: MissionWindow, up: MissionWindow) -> int:
        """The seq the boat heads to in the window it holds (``held``) when ``up`` (which starts
        there) begins."""
        return max(2, up.first_k - held.first_k + 1)

    def _take(self, up: MissionWindow) -> None:
        self._resync_below = 0 if self.window is None else self._seq_at(self.window, up)
        self.window = up
        self.windows_acked += 1

    def _confirm(self, seq: int, reached: bool) -> None:
        """Take the unconfirmed window if a report of ``seq`` can only be of it (``reached``:
        a MISSION_ITEM_REACHED, whose item before the upload is one below the threshold).

        A MISSION_ACK lost on the way back fails the upload at the GCS (MAVSDK waits for it and
        gives up) while the boat flies the new window. Its reports then start again at item 1,
        below anything the old window could report: from the first of them the GCS reads
        progress in the window the boat really holds, and plans the next one from there.
        """
        if self._unconfirmed is None or self.uploading is not None:
            return
        up, below = self._unconfirmed
        if not 1 <= seq < below - reached:
            return
        self._unconfirmed = None
        self._retry_at = -math.inf
        self.acks_inferred += 1
        self._take(up)
        self._resync_below = 0  # this report is of the new window

    def _trusted(self, seq: int) -> bool:
        if not self._resync_below:
            return True
        if seq >= self._resync_below:
            return False
        self._resync_below = 0
        return True

    # -- progress
    def on_current(self, seq: int, mission_state: int | None = None) -> bool:
        """MISSION_CURRENT: the boat heads to item ``seq`` of the window it holds; True on a
        change."""
        self._confirm(seq, reached=False)
        w = self.window
        if w is None or self.uploading is not None or not self._trusted(seq):
            return False  # the seq may be of the old or the new window
        before = (self.current_k, self.done)
        if mission_state == MISSION_STATE_COMPLETE and w.last:
            self.done = True
        elif 1 <= seq <= len(w):
            self.current_k = max(self.current_k, w.first_k + seq - 1)
        return (self.current_k, self.done) != before

    def on_reached(self, seq: int) -> bool:
        """MISSION_ITEM_REACHED of item ``seq``; True on a change."""
        self._confirm(seq, reached=True)
        w = self.window
        if (
            w is None
            or self.uploading is not None
            or not 1 <= seq <= len(w)
            or not self._trusted(seq)
        ):
            return False
        before = (self.current_k, self.done)
        self.current_k = max(self.current_k, w.first_k + seq)
        if w.last and seq == len(w):
            self.done = True
        return (self.current_k, self.done) != before


def mission_items(up: MissionWindow, home: tuple[float, float]) -> list[tuple]:
    """MISSION_ITEM_INT fields ``(seq, frame, command, current, autocontinue, p1..p4, x, y, z)`` of
    a window."""
    items = [
        (
            0,
            MAV_FRAME_GLOBAL_INT,
            MAV_CMD_NAV_WAYPOINT,
            0,
            1,
            0.0,
            0.0,
            0.0,
            math.nan,
            deg_to_e7(home[0]),
            deg_to_e7(home[1]),
            0.0,
        )
    ]
    for k in range(len(up)):
        # param2 is the acceptance radius (m); ArduPilot uses WP_RADIUS when it is 0.
        items.append(
            (
                k + 1,
                MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                MAV_CMD_NAV_WAYPOINT,
                1 if k == 0 else 0,
                1,
                0.0,
                2.0,
                0.0,
                math.nan,
                deg_to_e7(up.lat_deg[k]),
                deg_to_e7(up.lon_deg[k]),
                0.0,
            )
        )
    return items
