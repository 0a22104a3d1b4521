"""The boat's side of the MAVLink mission protocol, sans-IO: messages in, events out.

:class:`MissionServer` stores the mission (``MAV_MISSION_TYPE_MISSION``; fences and rally points
are answered but not kept) and runs the upload (MISSION_COUNT, then MISSION_REQUEST_INT for each
item in turn, re-requested after ``item_timeout_s`` up to ``retries`` times, MISSION_ACK at the
end) and the download (MISSION_REQUEST_LIST, MISSION_REQUEST(_INT)). It never sends anything
and never reads a clock: :meth:`~MissionServer.receive` and :meth:`~MissionServer.tick` take
the time and return frozen events, :class:`Reply` for a message to send (the caller queues it
as an acknowledgement) and :class:`MissionStored`, :class:`MissionCleared` and
:class:`CurrentRequested` for what the autopilot must act on, in the order they happened.
Planning and following the mission is the helm's (:mod:`simulator.vehicle.helm`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

import dialect as mav
from dialect.modes import RoverMode
from dialect.units import DEG_PER_E7, deg_to_e7

_GLOBAL_FRAMES = frozenset(
    {
        mav.MAV_FRAME_GLOBAL,
        mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mav.MAV_FRAME_GLOBAL_INT,
        mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        mav.MAV_FRAME_GLOBAL_TERRAIN_ALT,
        mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
    }
)
_INT_FRAMES = {
    mav.MAV_FRAME_GLOBAL: mav.MAV_FRAME_GLOBAL_INT,
    mav.MAV_FRAME_GLOBAL_RELATIVE_ALT: mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mav.MAV_FRAME_GLOBAL_TERRAIN_ALT: mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
}
_FLOAT_FRAMES = {v: k for k, v in _INT_FRAMES.items()}

#: The messages :meth:`MissionServer.receive` takes.
MISSION_MESSAGES = frozenset(
    {
        mav.MAVLINK_MSG_ID_MISSION_COUNT,
        mav.MAVLINK_MSG_ID_MISSION_ITEM_INT,
        mav.MAVLINK_MSG_ID_MISSION_ITEM,
        mav.MAVLINK_MSG_ID_MISSION_REQUEST_LIST,
        mav.MAVLINK_MSG_ID_MISSION_REQUEST_INT,
        mav.MAVLINK_MSG_ID_MISSION_REQUEST,
        mav.MAVLINK_MSG_ID_MISSION_CLEAR_ALL,
        mav.MAVLINK_MSG_ID_MISSION_SET_CURRENT,
        mav.MAVLINK_MSG_ID_MISSION_ACK,
    }
)


@dataclass(frozen=True)
class MissionItem:
    """A stored MISSION_ITEM_INT (integer lat/lon in 1e-7 degrees for global frames)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float

    def to_mavlink(
        self, target_system: int, target_component: int
    ) -> mav.MAVLink_mission_item_int_message:
        return mav.MAVLink_mission_item_int_message(
            target_system,
            target_component,
            self.seq,
            self.frame,
            self.command,
            self.current,
            self.autocontinue,
            self.param1,
            self.param2,
            self.param3,
            self.param4,
            self.x,
            self.y,
            self.z,
            mav.MAV_MISSION_TYPE_MISSION,
        )

    def to_mavlink_float(
        self, target_system: int, target_component: int
    ) -> mav.MAVLink_mission_item_message:
        """As the deprecated MISSION_ITEM (float degrees, or metres ×1e-4 for local frames)."""
        scale = DEG_PER_E7 if self.frame in _GLOBAL_FRAMES else 1e-4
        return mav.MAVLink_mission_item_message(
            target_system,
            target_component,
            self.seq,
            _FLOAT_FRAMES.get(self.frame, self.frame),
            self.command,
            self.current,
            self.autocontinue,
            self.param1,
            self.param2,
            self.param3,
            self.param4,
            self.x * scale,
            self.y * scale,
            self.z,
        )

    @classmethod
    def from_mavlink(cls, m) -> MissionItem:
        if m.get_msgId() == mav.MAVLINK_MSG_ID_MISSION_ITEM:
            frame = _INT_FRAMES.get(m.frame, m.frame)
            glob = m.frame in _GLOBAL_FRAMES
            x = deg_to_e7(m.x) if glob else int(round(m.x * 1e4))
            y = deg_to_e7(m.y) if glob else int(round(m.y * 1e4))
            return cls(
                m.seq,
                frame,
                m.command,
                m.current,
                m.autocontinue,
                m.param1,
                m.param2,
                m.param3,
                m.param4,
                x,
                y,
                m.z,
            )
        return cls(
            m.seq,
            m.frame,
            m.command,
            m.current,
            m.autocontinue,
            m.param1,
            m.param2,
            m.param3,
            m.param4,
            m.x,
            m.y,
            m.z,
        )

    def refusal(self) -> int | None:
        """The MAV_MISSION_RESULT that refuses this item, or None when the boat can fly it."""
        if self.command == mav.MAV_CMD_NAV_WAYPOINT:
            if self.frame not in _GLOBAL_FRAMES:
                return mav.MAV_MISSION_UNSUPPORTED_FRAME
            if not (
                -900_000_000 <= self.x <= 900_000_000 and -1_800_000_000 <= self.y <= 1_800_000_000
            ):
                return mav.MAV_MISSION_INVALID_PARAM5_X
        return None


def waypoint_items(home: tuple[float, float], lat_deg, lon_deg) -> list[MissionItem]:
    """A mission of NAV_WAYPOINT items: item 0 at ``home`` (lat, lon deg), then one per waypoint."""
    items = [
        MissionItem(
            0,
            mav.MAV_FRAME_GLOBAL_INT,
            mav.MAV_CMD_NAV_WAYPOINT,
            0,
            1,
            0,
            0,
            0,
            0,
            deg_to_e7(home[0]),
            deg_to_e7(home[1]),
            0.0,
        )
    ]
    for k, (la, lo) in enumerate(zip(np.atleast_1d(lat_deg), np.atleast_1d(lon_deg)), start=1):
        items.append(
            MissionItem(
                k,
                mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                mav.MAV_CMD_NAV_WAYPOINT,
                0,
                1,
                0,
                0,
                0,
                0,
                deg_to_e7(la),
                deg_to_e7(lo),
                0.0,
            )
        )
    return items


@dataclass(frozen=True)
class Reply:
    """A message to send back now (an acknowledgement, a request, a count or an item)."""

    message: object


@dataclass(frozen=True)
class MissionStored:
    """A whole new mission is stored (it replaces the old one)."""

    items: tuple[MissionItem, ...]


@dataclass(frozen=True)
class MissionCleared:
    """The mission was cleared (MISSION_CLEAR_ALL, or an upload of no items)."""


@dataclass(frozen=True)
class CurrentRequested:
    """MISSION_SET_CURRENT: the client asks for ``seq`` as the current item (the helm decides)."""

    seq: int


MissionEvent = Reply | MissionStored | MissionCleared | CurrentRequested


@dataclass
class Upload:
    """An upload under way: who sends it, how many items, those received so far."""

    sysid: int
    compid: int
    count: int
    items: list[MissionItem] = field(default_factory=list)
    requested_at: float = 0.0
    retries: int = 0


def _ack(sysid: int, compid: int, result: int, *mission_type: int) -> Reply:
    return Reply(mav.MAVLink_mission_ack_message(sysid, compid, result, *mission_type))


class MissionServer:
    """The mission store and its protocol state machine (sans-IO: the caller passes the time).

    Parameters
    ----------
    item_timeout_s : float
        Re-request an item after this long without it (s).
    retries : int
        Re-requests of one item before the upload is cancelled.
    """

    def __init__(self, item_timeout_s: float = 1.5, retries: int = 5) -> None:
        self.item_timeout_s = item_timeout_s
        self.retries = retries
        self.items: list[MissionItem] = []
        self.upload: Upload | None = None

    def store(self, items: list[MissionItem]) -> MissionStored:
        """Store a mission made on board (no protocol)."""
        self.items = list(items)
        return MissionStored(tuple(self.items))

    def clear(self) -> None:
        self.items = []

    def receive(self, message, sysid: int, compid: int, now_s: float) -> list[MissionEvent]:
        """One mission-protocol message from ``sysid``/``compid``; returns what it causes."""
        msgid = message.get_msgId()
        if msgid == mav.MAVLINK_MSG_ID_MISSION_SET_CURRENT:  # the one without a mission_type
            return [CurrentRequested(message.seq)]
        mtype = message.mission_type
        if msgid == mav.MAVLINK_MSG_ID_MISSION_COUNT:
            return self._on_count(message.count, mtype, sysid, compid, now_s)
        if msgid in (mav.MAVLINK_MSG_ID_MISSION_ITEM_INT, mav.MAVLINK_MSG_ID_MISSION_ITEM):
            if self.upload is None or mtype != mav.MAV_MISSION_TYPE_MISSION:
                return []
            return self._on_item(message, now_s)
        if msgid == mav.MAVLINK_MSG_ID_MISSION_REQUEST_LIST:
            n = len(self.items) if mtype == mav.MAV_MISSION_TYPE_MISSION else 0
            return [Reply(mav.MAVLink_mission_count_message(sysid, compid, n, mtype))]
        if msgid in (mav.MAVLINK_MSG_ID_MISSION_REQUEST_INT, mav.MAVLINK_MSG_ID_MISSION_REQUEST):
            if mtype != mav.MAV_MISSION_TYPE_MISSION or not 0 <= message.seq < len(self.items):
                return [_ack(sysid, compid, mav.MAV_MISSION_INVALID_SEQUENCE, mtype)]
            item = self.items[message.seq]
            if msgid == mav.MAVLINK_MSG_ID_MISSION_REQUEST_INT:
                return [Reply(item.to_mavlink(sysid, compid))]
            return [Reply(item.to_mavlink_float(sysid, compid))]
        if msgid == mav.MAVLINK_MSG_ID_MISSION_CLEAR_ALL:
            events: list[MissionEvent] = []
            if mtype in (mav.MAV_MISSION_TYPE_MISSION, mav.MAV_MISSION_TYPE_ALL):
                self.clear()
                events.append(MissionCleared())
            return events + [_ack(sysid, compid, mav.MAV_MISSION_ACCEPTED, mtype)]
        return []  # MISSION_ACK from a client ends a download: nothing to do

    def tick(self, now_s: float) -> list[MissionEvent]:
        """Re-request an overdue item, or cancel the upload after ``retries``."""
        up = self.upload
        if up is None or not now_s - up.requested_at > self.item_timeout_s:
            return []
        if up.retries >= self.retries:
            self.upload = None
            return [_ack(up.sysid, up.compid, mav.MAV_MISSION_OPERATION_CANCELLED)]
        up.retries += 1
        return [self._request(up, now_s)]

    def _on_count(
        self, count: int, mtype: int, sysid: int, compid: int, now_s: float
    ) -> list[MissionEvent]:
        if mtype != mav.MAV_MISSION_TYPE_MISSION:
            return [
                _ack(
                    sysid,
                    compid,
                    mav.MAV_MISSION_ACCEPTED if count == 0 else mav.MAV_MISSION_UNSUPPORTED,
                    mtype,
                )
            ]
        if count == 0:
            self.clear()
            return [MissionCleared(), _ack(sysid, compid, mav.MAV_MISSION_ACCEPTED)]
        self.upload = Upload(sysid, compid, count)
        return [self._request(self.upload, now_s)]

    def _on_item(self, message, now_s: float) -> list[MissionEvent]:
        up = self.upload
        expected = len(up.items)
        if message.seq != expected:
            # An earlier one again (our request crossed it): ask again for the one we need.
            return [self._request(up, now_s)] if message.seq < expected else []
        item = MissionItem.from_mavlink(message)
        error = item.refusal()
        if error is not None:
            self.upload = None
            return [_ack(up.sysid, up.compid, error)]
        up.items.append(item)
        up.retries = 0
        if len(up.items) < up.count:
            return [self._request(up, now_s)]
        self.upload = None
        return [self.store(up.items), _ack(up.sysid, up.compid, mav.MAV_MISSION_ACCEPTED)]

    @staticmethod
    def _request(up: Upload, now_s: float) -> Reply:
        up.requested_at = now_s
        return Reply(mav.MAVLink_mission_request_int_message(up.sysid, up.compid, len(up.items)))


def mission_current_message(
    n_items: int, current: int, complete: bool, running: bool, mode: RoverMode
) -> mav.MAVLink_mission_current_message:
    """MISSION_CURRENT for a mission of ``n_items`` (item 0 is home); ``running``: it has been
    started."""
    if n_items <= 1:
        return mav.MAVLink_mission_current_message(
            0, 65535 if n_items == 0 else 0, mav.MISSION_STATE_NO_MISSION, 0
        )
    if complete:
        state = mav.MISSION_STATE_COMPLETE
    elif running:
        state = mav.MISSION_STATE_ACTIVE if mode == RoverMode.AUTO else mav.MISSION_STATE_PAUSED
    else:
        state = mav.MISSION_STATE_NOT_STARTED
    in_auto = 1 if mode == RoverMode.AUTO else 2
    return mav.MAVLink_mission_current_message(current, n_items - 1, state, in_auto)


__all__ = [
    "MISSION_MESSAGES",
    "CurrentRequested",
    "MissionCleared",
    "MissionEvent",
    "MissionItem",
    "MissionServer",
    "MissionStored",
    "Reply",
    "Upload",
    "mission_current_message",
    "waypoint_items",
]
