"""The standard MAVLink requests a ground station makes of the boat, and their answers.

:class:`Commands` dispatches COMMAND_LONG and COMMAND_INT (arming, Rover modes, mission start
and current item, RTL, home (GET_HOME_POSITION and DO_SET_HOME), REQUEST_MESSAGE, autopilot
capabilities, message intervals, DO_CHANGE_SPEED, DO_REPOSITION: a guided goto), SET_MODE, the
parameter protocol, SET_GPS_GLOBAL_ORIGIN, REQUEST_DATA_STREAM (ArduPilot's stream groups),
SET_POSITION_TARGET_GLOBAL_INT (in GUIDED), TIMESYNC, PING and MAVFTP (a prompt NAK: no files
are served). Every command is answered with a
COMMAND_ACK to its sender, ``MAV_RESULT_UNSUPPORTED`` for one the boat does not implement
(clients retry and wait on silence), followed by the message it asked for, if any.
:class:`Parameters` holds a handful of ArduPilot parameters; the ones that mean something here
(FS_GCS_TIMEOUT, CRUISE_SPEED, WP_SPEED) are applied to the follower or the helm's limits, and
FS_GCS_ENABLE / FS_ACTION decide what the GCS-loss failsafe does in a plain AUTO mission, with
ArduPilot Rover's meanings (:meth:`simulator.vehicle.helm.Helm.gcs_failsafe`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import dialect as mav
from dialect.modes import RoverMode
from dialect.services import STREAM_GROUPS, ftp_nak
from dialect.stream import Frame
from planner import GeoOrigin
from simulator.guidance import PathFollower
from simulator.vehicle.helm import Helm
from simulator.vehicle.state import ReportedFrame, Whereabouts
from simulator.vehicle.telemetry import REQUESTABLE, STANDARD_STREAMS, Telemetry
from simulator.vehicle.transmitter import Transmitter


@dataclass(frozen=True)
class Param:
    """An onboard parameter (ArduPilot names; integers use MAVLink's cast encoding)."""

    name: str
    value: float
    type: int = mav.MAV_PARAM_TYPE_REAL32


class Parameters:
    """The boat's parameters in their fixed order (PARAM_VALUE carries the index)."""

    def __init__(self, sysid: int, follower: PathFollower, helm: Helm) -> None:
        self.follower = follower
        self.helm = helm
        lim = helm.limits
        self.params: dict[str, Param] = {}
        self.order: list[str] = []
        for prm in (
            Param("SYSID_THISMAV", float(sysid), mav.MAV_PARAM_TYPE_INT16),
            Param("FRAME_CLASS", 2.0, mav.MAV_PARAM_TYPE_INT8),  # 2 = boat
            # ArduPilot Rover's GCS failsafe (default off, as Rover's): see Helm.gcs_failsafe.
            Param("FS_GCS_ENABLE", 0.0, mav.MAV_PARAM_TYPE_INT8),
            Param("FS_ACTION", 2.0, mav.MAV_PARAM_TYPE_INT8),
            Param("FS_GCS_TIMEOUT", float(follower.params.gcs_timeout_s)),
            Param("CRUISE_SPEED", float(lim.speed_mps)),
            Param("WP_SPEED", float(lim.speed_mps)),
            Param("WP_RADIUS", 2.0),
            Param("TURN_MAX_G", float(lim.lateral_accel_mps2 / 9.80665)),
        ):
            self.params[prm.name] = prm
            self.order.append(prm.name)

    def value_message(self, name: str) -> mav.MAVLink_param_value_message:
        prm = self.params[name]
        return mav.MAVLink_param_value_message(
            name.encode("ascii"), prm.value, prm.type, len(self.order), self.order.index(name)
        )

    def set(self, name: str, value: float) -> None:
        prm = self.params[name]
        if prm.type != mav.MAV_PARAM_TYPE_REAL32:
            value = float(round(value))
        if name == "SYSID_THISMAV":
            return  # changing identity on the fly is not simulated
        self.params[name] = replace(prm, value=float(value))
        if name == "FS_GCS_TIMEOUT" and value > 0:
            self.follower.params = replace(self.follower.params, gcs_timeout_s=float(value))
        elif name in ("CRUISE_SPEED", "WP_SPEED") and value > 0:
            lim = self.helm.limits
            speed = float(value)
            self.helm.limits = lim.replace(
                speed_mps=speed, min_speed_mps=min(lim.min_speed_mps, speed)
            )


#: SET_POSITION_TARGET_GLOBAL_INT type_mask bits that say the position is not given.
_POSITION_IGNORED = 0b111


def _param_name(m) -> str:
    name = m.param_id if isinstance(m.param_id, str) else m.param_id.decode("ascii", "replace")
    return name.rstrip("\0")


#: The messages :meth:`Commands.handle` takes.
COMMAND_MESSAGES = frozenset(
    {
        mav.MAVLINK_MSG_ID_COMMAND_LONG,
        mav.MAVLINK_MSG_ID_COMMAND_INT,
        mav.MAVLINK_MSG_ID_SET_MODE,
        mav.MAVLINK_MSG_ID_PARAM_REQUEST_LIST,
        mav.MAVLINK_MSG_ID_PARAM_REQUEST_READ,
        mav.MAVLINK_MSG_ID_PARAM_SET,
        mav.MAVLINK_MSG_ID_SET_GPS_GLOBAL_ORIGIN,
        mav.MAVLINK_MSG_ID_REQUEST_DATA_STREAM,
        mav.MAVLINK_MSG_ID_TIMESYNC,
        mav.MAVLINK_MSG_ID_PING,
        mav.MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL,
        mav.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT,
    }
)


class Commands:
    """Commands, modes, parameters and the GPS origin (see the module).

    Parameters
    ----------
    helm : Helm
        Arming, modes and the mission.
    params : Parameters
    telemetry : Telemetry
        Builds what a command asks for; keeps the stream intervals.
    where : Whereabouts
        The boat's position and home (DO_SET_HOME changes it).
    frame : ReportedFrame
    tx : Transmitter
        Answers go out as acknowledgements.
    """

    def __init__(
        self,
        helm: Helm,
        params: Parameters,
        telemetry: Telemetry,
        where: Whereabouts,
        frame: ReportedFrame,
        tx: Transmitter,
    ) -> None:
        self.helm = helm
        self.params = params
        self.telemetry = telemetry
        self.where = where
        self.frame = frame
        self.tx = tx
        self.stats = {"unsupported_commands": 0}

    def handle(self, ev: Frame, now_s: float) -> None:
        """One message of :data:`COMMAND_MESSAGES` (already addressed to this boat)."""
        m = ev.message
        msgid = ev.msgid
        if msgid == mav.MAVLINK_MSG_ID_COMMAND_LONG:
            self._command(
                ev,
                m.command,
                (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7),
                False,
                now_s,
            )
        elif msgid == mav.MAVLINK_MSG_ID_COMMAND_INT:
            self._command(
                ev, m.command, (m.param1, m.param2, m.param3, m.param4, m.x, m.y, m.z), True, now_s
            )
        elif msgid == mav.MAVLINK_MSG_ID_SET_MODE:
            custom = bool(m.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
            ok = self.helm.set_mode_number(m.custom_mode) if custom else False
            self._ack(
                ev,
                mav.MAVLINK_MSG_ID_SET_MODE,
                mav.MAV_RESULT_ACCEPTED if ok else mav.MAV_RESULT_DENIED,
            )
        elif msgid == mav.MAVLINK_MSG_ID_PARAM_REQUEST_LIST:
            for name in self.params.order:
                self.tx.queue(self.params.value_message(name), ack=True)
        elif msgid == mav.MAVLINK_MSG_ID_PARAM_REQUEST_READ:
            name = _param_name(m)
            if 0 <= m.param_index < len(self.params.order):
                name = self.params.order[m.param_index]
            if name in self.params.params:
                self.tx.queue(self.params.value_message(name), ack=True)
        elif msgid == mav.MAVLINK_MSG_ID_PARAM_SET:
            name = _param_name(m)
            if name in self.params.params:
                self.params.set(name, float(m.param_value))
                self.tx.queue(self.params.value_message(name), ack=True)
        elif msgid == mav.MAVLINK_MSG_ID_REQUEST_DATA_STREAM:
            for stream_msgid in STREAM_GROUPS.get(m.req_stream_id, ()):
                if stream_msgid in STANDARD_STREAMS:
                    on = m.start_stop and m.req_message_rate > 0
                    self.telemetry.set_interval(
                        stream_msgid, 1e6 / m.req_message_rate if on else -1
                    )
        elif msgid == mav.MAVLINK_MSG_ID_TIMESYNC:
            if m.tc1 == 0:  # a request (an answer has tc1 set)
                self.tx.queue(
                    mav.MAVLink_timesync_message(max(1, int(now_s * 1e9)), m.ts1), ack=True
                )
        elif msgid == mav.MAVLINK_MSG_ID_PING:
            if m.target_system == 0:
                self.tx.queue(
                    mav.MAVLink_ping_message(m.time_usec, m.seq, ev.sysid, ev.compid), ack=True
                )
        elif msgid == mav.MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL:
            self.tx.queue(ftp_nak(m.payload, ev.sysid, ev.compid), ack=True)
        elif msgid == mav.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT:
            # A position target is taken in GUIDED only (ArduPilot ignores it in the other modes).
            if self.helm.mode == RoverMode.GUIDED and not m.type_mask & _POSITION_IGNORED:
                self.helm.goto(m.lat_int * 1e-7, m.lon_int * 1e-7)
        elif msgid == mav.MAVLINK_MSG_ID_SET_GPS_GLOBAL_ORIGIN:
            self.frame.set_origin(
                GeoOrigin(m.latitude * 1e-7, m.longitude * 1e-7, m.altitude * 1e-3), from_gcs=True
            )
            self.tx.queue(
                self.telemetry.message(mav.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, now_s), ack=True
            )

    def _ack(self, ev: Frame, command: int, result: int) -> None:
        self.tx.queue(
            mav.MAVLink_command_ack_message(command, result, 0, 0, ev.sysid, ev.compid), ack=True
        )

    def _command(self, ev: Frame, command: int, p: tuple, is_int: bool, now_s: float) -> None:
        helm = self.helm
        result = mav.MAV_RESULT_ACCEPTED
        follow_up = None
        if command == mav.MAV_CMD_COMPONENT_ARM_DISARM:
            helm.set_armed(p[0] > 0.5)
        elif command == mav.MAV_CMD_DO_SET_MODE:
            if int(p[0]) & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                result = (
                    mav.MAV_RESULT_ACCEPTED
                    if helm.set_mode_number(int(p[1]))
                    else mav.MAV_RESULT_DENIED
                )
            else:
                result = mav.MAV_RESULT_UNSUPPORTED
        elif command == mav.MAV_CMD_MISSION_START:
            first = int(p[0])
            ok = helm.start_mission(first if first >= 1 else None)
            result = mav.MAV_RESULT_ACCEPTED if ok else mav.MAV_RESULT_FAILED
        elif command == mav.MAV_CMD_DO_SET_MISSION_CURRENT:
            result = (
                mav.MAV_RESULT_ACCEPTED if helm.set_current(int(p[0])) else mav.MAV_RESULT_DENIED
            )
        elif command == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            helm.set_mode(RoverMode.RTL)
        elif command == mav.MAV_CMD_DO_SET_HOME:
            result = self._set_home(p, is_int)
            follow_up = (
                mav.MAVLINK_MSG_ID_HOME_POSITION if result == mav.MAV_RESULT_ACCEPTED else None
            )
        elif command == mav.MAV_CMD_REQUEST_MESSAGE:
            if int(p[0]) in REQUESTABLE:
                follow_up = int(p[0])
            else:
                result = mav.MAV_RESULT_UNSUPPORTED
        elif command == mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            follow_up = mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION
        elif command == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            result = self.telemetry.set_interval(int(p[0]), p[1])
        elif command == mav.MAV_CMD_GET_HOME_POSITION:
            follow_up = mav.MAVLINK_MSG_ID_HOME_POSITION
        elif command == mav.MAV_CMD_DO_CHANGE_SPEED:
            # param2: the speed (m/s); -1 (or any value <= 0) leaves it as it is, as ArduPilot does.
            if p[1] > 0:
                for name in ("CRUISE_SPEED", "WP_SPEED"):
                    self.params.set(name, float(p[1]))
        elif command == mav.MAV_CMD_DO_REPOSITION:
            lat, lon = (p[4] * 1e-7, p[5] * 1e-7) if is_int else (p[4], p[5])
            ok = -90 <= lat <= 90 and -180 <= lon <= 180 and self.helm.goto(lat, lon)
            result = mav.MAV_RESULT_ACCEPTED if ok else mav.MAV_RESULT_DENIED
        else:
            result = mav.MAV_RESULT_UNSUPPORTED
            self.stats["unsupported_commands"] += 1
        self._ack(ev, command, result)
        if follow_up is not None:
            self.tx.queue(self.telemetry.message(follow_up, now_s), ack=True)

    def _set_home(self, p: tuple, is_int: bool) -> int:
        if p[0] > 0.5:
            self.where.home = self.frame.latlon(self.where.state.x_m, self.where.state.y_m)
            return mav.MAV_RESULT_ACCEPTED
        lat, lon = (p[4] * 1e-7, p[5] * 1e-7) if is_int else (p[4], p[5])
        if not (-90 <= lat <= 90 and -180 <= lon <= 180) or (lat == 0 and lon == 0):
            return mav.MAV_RESULT_DENIED
        self.where.home = (float(lat), float(lon))
        return mav.MAV_RESULT_ACCEPTED


__all__ = ["COMMAND_MESSAGES", "Commands", "Param", "Parameters"]
