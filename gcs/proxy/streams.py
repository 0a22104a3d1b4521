"""One client's telemetry rates: defaults, SET_MESSAGE_INTERVAL and REQUEST_DATA_STREAM.

Each client of the proxy has its own :class:`ClientStreams`: the interval of every periodic
message (s; 0 = off), changed per message by MAV_CMD_SET_MESSAGE_INTERVAL (interval µs;
-1 off, 0 back to the default) and per ArduPilot stream group by REQUEST_DATA_STREAM
(:data:`dialect.services.STREAM_GROUPS`, ArduPilot's ``GCS_MAVLINK::STREAM_*`` membership).
Rates are bounded (:data:`MIN_INTERVAL_S`): a client cannot make the GCS send
more than 10 messages a second of each kind per vessel. :meth:`ClientStreams.due` takes the
time and returns what is due; nothing here reads a clock or touches a socket.
"""

from __future__ import annotations

import math

import dialect as mav
from dialect.services import STREAM_GROUPS

MIN_INTERVAL_S = 0.1  # 10 Hz at most per message and vessel
_EARLY_S = 1e-3  # a tick this much before the due time counts as on time (sums of intervals round)
MAX_INTERVAL_S = 3600.0

#: The default intervals (s) before a client asks for anything (HEARTBEAT is always 1 Hz).
DEFAULT_INTERVALS_S: dict[int, float] = {
    mav.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mav.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.5,
    mav.MAVLINK_MSG_ID_ATTITUDE: 0.5,
    mav.MAVLINK_MSG_ID_VFR_HUD: 1.0,
    mav.MAVLINK_MSG_ID_GPS_RAW_INT: 1.0,
    mav.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    mav.MAVLINK_MSG_ID_HOME_POSITION: 5.0,
    mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 5.0,
}

#: Messages SET_MESSAGE_INTERVAL may stream (HEARTBEAT too: its rate stays the client's choice).
STREAMABLE = frozenset(DEFAULT_INTERVALS_S)


class ClientStreams:
    """The periodic messages of one client and when each is next due (s)."""

    def __init__(self) -> None:
        self.intervals_s: dict[int, float] = dict(DEFAULT_INTERVALS_S)
        self._next: dict[int, float] = {}

    def set_interval(self, msgid: int, interval_us: float) -> int:
        """MAV_CMD_SET_MESSAGE_INTERVAL; returns its MAV_RESULT."""
        if msgid not in STREAMABLE or not math.isfinite(interval_us):
            return mav.MAV_RESULT_DENIED if msgid in STREAMABLE else mav.MAV_RESULT_UNSUPPORTED
        if interval_us < 0:
            self.intervals_s[msgid] = 0.0
        elif interval_us == 0:
            self.intervals_s[msgid] = DEFAULT_INTERVALS_S[msgid]
        else:
            self.intervals_s[msgid] = min(max(interval_us * 1e-6, MIN_INTERVAL_S), MAX_INTERVAL_S)
        self._next.pop(msgid, None)
        return mav.MAV_RESULT_ACCEPTED

    def request_stream(self, stream_id: int, rate_hz: int, start: bool) -> bool:
        """REQUEST_DATA_STREAM (no answer in the protocol); False for a group the proxy does not
        have."""
        group = STREAM_GROUPS.get(stream_id)
        if group is None:
            return False
        for msgid in group:
            if msgid not in STREAMABLE:
                continue
            if not start or rate_hz <= 0:
                self.intervals_s[msgid] = 0.0 if not start else DEFAULT_INTERVALS_S[msgid]
            else:
                self.intervals_s[msgid] = min(max(1.0 / rate_hz, MIN_INTERVAL_S), MAX_INTERVAL_S)
            self._next.pop(msgid, None)
        return True

    def interval_s(self, msgid: int) -> float:
        return self.intervals_s.get(msgid, 0.0)

    def due(self, now_s: float) -> list[int]:
        """The messages due at ``now_s`` (each then next due one interval later)."""
        out = []
        for msgid, iv in self.intervals_s.items():
            if iv <= 0:
                continue
            t = self._next.get(msgid, -math.inf)
            if now_s >= t - _EARLY_S:
                out.append(msgid)
                # Keep the cadence, but never owe a burst after a pause.
                self._next[msgid] = now_s + iv if now_s - t > iv else t + iv
        return out


__all__ = ["DEFAULT_INTERVALS_S", "MIN_INTERVAL_S", "STREAMABLE", "ClientStreams"]
