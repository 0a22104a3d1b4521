"""What a ground station expects of a vehicle, built from what the GCS knows of one vessel.

:class:`VesselView` is one vessel as the proxy sees it at one moment (a frozen snapshot the
fleet adapter makes from the GCS core's vessel model and fused state: never parsed from radio
frames here), and :func:`build` turns it into the standard messages: HEARTBEAT (an ArduPilot
Rover boat, the same builder as the SITL boat's), SYS_STATUS, GLOBAL_POSITION_INT, ATTITUDE,
VFR_HUD, GPS_RAW_INT, MISSION_CURRENT, HOME_POSITION (the mission origin),
EXTENDED_SYS_STATE, AUTOPILOT_VERSION and PROTOCOL_VERSION (built by :mod:`gcs.proxy.habits`:
no dialect pymavlink 2.4 generates it). Frames: WGS-84 positions, NED velocities, compass
yaw; the GCS's local frame is ENU, converted here at the edge. BATTERY_STATUS is not built:
neither the oceano dialect nor the stock-boat driver reports a battery to the GCS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import dialect as mav
from dialect.modes import RoverMode
from simulator.vehicle.telemetry import heartbeat_message

from .habits import PROTOCOL_VERSION_ID, ProtocolVersion

#: Sensors the fused state stands for (SYS_STATUS present, enabled, and healthy while heard).
#: The geofence is reported as what it is: present and healthy (so that ground stations, MAVProxy's
#: "fence breach", do not read a missing bit as a breach) but not enabled: no fence is enforced
#: (the fence list is empty, FENCE_ENABLE 0); the planner keeps paths inside the water polygon.
SENSORS = (
    mav.MAV_SYS_STATUS_SENSOR_GPS
    | mav.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mav.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mav.MAV_SYS_STATUS_AHRS
    | mav.MAV_SYS_STATUS_GEOFENCE
    | mav.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mav.MAV_SYS_STATUS_SENSOR_YAW_POSITION
)
_NEED_FIX = (
    mav.MAV_SYS_STATUS_SENSOR_GPS
    | mav.MAV_SYS_STATUS_AHRS
    | mav.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
)

#: ArduPilot Rover 4.5.0 (official), as ArduPilot packs a version: major, minor, patch, type.
FLIGHT_SW_VERSION = (4 << 24) | (5 << 16) | (0 << 8) | 255
CAPABILITIES = (
    mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mav.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | mav.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
)


@dataclass(frozen=True)
class VesselView:
    """One vessel as the proxy shows it (SI units, local ENU velocities, WGS-84 degrees).

    ``lat_deg`` is None until the GCS has a fused state. ``mission_seq``/``mission_total``
    count mission items as the client uploaded them (item 0 is home); ``mission_total`` 0: none.
    """

    vid: int
    sysid: int  # the system id on this endpoint
    kind: str
    mode: int | None
    armed: bool
    lost: bool
    home_lat_deg: float
    home_lon_deg: float
    home_alt_m: float
    lat_deg: float | None = None
    lon_deg: float | None = None
    vx_mps: float = 0.0  # east
    vy_mps: float = 0.0  # north
    heading_rad: float = 0.0  # ENU yaw, counter-clockwise from east
    yaw_rate_radps: float = 0.0  # ENU, counter-clockwise positive
    sigma_pos_m: float = 0.0
    t_s: float = 0.0  # of the fused state (the boat's clock, s)
    mission_seq: int = 0
    mission_total: int = 0
    mission_started: bool = False
    mission_complete: bool = False
    link_loss: float = (
        0.0  # fraction of the boat's frames missing by sequence number (the GCS's registry)
    )
    frames_missing: int = 0  # how many, since it was first heard

    @property
    def speed_mps(self) -> float:
        return math.hypot(self.vx_mps, self.vy_mps)

    @property
    def compass_rad(self) -> float:
        """NED yaw: clockwise from north, [0, 2π)."""
        return (math.pi / 2 - self.heading_rad) % (2 * math.pi)


def _i16(v: float) -> int:
    return max(-32768, min(32767, round(v)))


def _cdeg(rad: float) -> int:
    return round(math.degrees(rad) * 100) % 36000


def _rover_mode(mode: int | None) -> RoverMode:
    try:
        return RoverMode(mode if mode is not None else RoverMode.HOLD)
    except ValueError:
        return RoverMode.HOLD


def heartbeat(v: VesselView) -> mav.MAVLink_heartbeat_message:
    hb = heartbeat_message(_rover_mode(v.mode), v.armed, v.lost)
    if v.mode is not None:
        hb.custom_mode = int(v.mode)  # a mode number the table does not name is shown as it is
    return hb


def sys_status(v: VesselView) -> mav.MAVLink_sys_status_message:
    healthy = SENSORS if (v.lat_deg is not None and not v.lost) else SENSORS & ~_NEED_FIX
    # Battery unknown: voltage UINT16_MAX, current -1, remaining -1 (MAVLink's "not known").
    # The drop rate is the radio link's as the GCS counts it (c%: 1 = 0.01 %), not the endpoint's.
    drop_cpct = min(10000, max(0, round(v.link_loss * 10000)))
    return mav.MAVLink_sys_status_message(
        SENSORS,
        SENSORS & ~mav.MAV_SYS_STATUS_GEOFENCE,
        healthy,
        0,
        65535,
        -1,
        -1,
        drop_cpct,
        min(65535, max(0, v.frames_missing)),
        0,
        0,
        0,
        0,
    )


def global_position_int(v: VesselView, boot_ms: int) -> mav.MAVLink_global_position_int_message:
    return mav.MAVLink_global_position_int_message(
        boot_ms & 0xFFFFFFFF,
        round((v.lat_deg or 0.0) * 1e7),
        round((v.lon_deg or 0.0) * 1e7),
        round(v.home_alt_m * 1000),
        0,
        _i16(v.vy_mps * 100),
        _i16(v.vx_mps * 100),
        0,
        _cdeg(v.compass_rad),
    )


def attitude(v: VesselView, boot_ms: int) -> mav.MAVLink_attitude_message:
    return mav.MAVLink_attitude_message(
        boot_ms & 0xFFFFFFFF,
        0.0,
        0.0,
        math.remainder(v.compass_rad, 2 * math.pi),
        0.0,
        0.0,
        -v.yaw_rate_radps,
    )


def vfr_hud(v: VesselView) -> mav.MAVLink_vfr_hud_message:
    return mav.MAVLink_vfr_hud_message(
        v.speed_mps, v.speed_mps, round(math.degrees(v.compass_rad)) % 360, 0, 0.0, 0.0
    )


def gps_raw_int(v: VesselView, boot_ms: int) -> mav.MAVLink_gps_raw_int_message:
    """The fused position as a fix: 3D while the vessel is heard, none before (eph from σ, cm)."""
    fix = (
        mav.GPS_FIX_TYPE_3D_FIX
        if (v.lat_deg is not None and not v.lost)
        else mav.GPS_FIX_TYPE_NO_FIX
    )
    eph = min(65534, round(max(v.sigma_pos_m, 0.01) * 100))
    return mav.MAVLink_gps_raw_int_message(
        boot_ms * 1000,
        fix,
        round((v.lat_deg or 0.0) * 1e7),
        round((v.lon_deg or 0.0) * 1e7),
        round(v.home_alt_m * 1000),
        eph,
        65535,
        min(65534, round(v.speed_mps * 100)),
        _cdeg(math.atan2(v.vx_mps, v.vy_mps)),
        255,
    )


def mission_current(v: VesselView) -> mav.MAVLink_mission_current_message:
    if v.mission_total <= 1:
        return mav.MAVLink_mission_current_message(0, 0, mav.MISSION_STATE_NO_MISSION, 0)
    if v.mission_complete:
        state = mav.MISSION_STATE_COMPLETE
    elif v.mission_started:
        state = mav.MISSION_STATE_ACTIVE if v.mode == RoverMode.AUTO else mav.MISSION_STATE_PAUSED
    else:
        state = mav.MISSION_STATE_NOT_STARTED
    return mav.MAVLink_mission_current_message(
        v.mission_seq, v.mission_total - 1, state, 1 if v.mode == RoverMode.AUTO else 2
    )


def home_position(v: VesselView) -> mav.MAVLink_home_position_message:
    return mav.MAVLink_home_position_message(
        round(v.home_lat_deg * 1e7),
        round(v.home_lon_deg * 1e7),
        round(v.home_alt_m * 1000),
        0.0,
        0.0,
        0.0,
        [1.0, 0.0, 0.0, 0.0],
        0.0,
        0.0,
        0.0,
        0,
    )


def extended_sys_state() -> mav.MAVLink_extended_sys_state_message:
    return mav.MAVLink_extended_sys_state_message(
        mav.MAV_VTOL_STATE_UNDEFINED, mav.MAV_LANDED_STATE_ON_GROUND
    )


def autopilot_version(v: VesselView) -> mav.MAVLink_autopilot_version_message:
    return mav.MAVLink_autopilot_version_message(
        CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, v.vid, [0] * 18
    )


#: Message id -> builder, for streams and MAV_CMD_REQUEST_MESSAGE.
BUILDERS = {
    mav.MAVLINK_MSG_ID_HEARTBEAT: lambda v, ms: heartbeat(v),
    mav.MAVLINK_MSG_ID_SYS_STATUS: lambda v, ms: sys_status(v),
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: global_position_int,
    mav.MAVLINK_MSG_ID_ATTITUDE: attitude,
    mav.MAVLINK_MSG_ID_VFR_HUD: lambda v, ms: vfr_hud(v),
    mav.MAVLINK_MSG_ID_GPS_RAW_INT: gps_raw_int,
    mav.MAVLINK_MSG_ID_MISSION_CURRENT: lambda v, ms: mission_current(v),
    mav.MAVLINK_MSG_ID_HOME_POSITION: lambda v, ms: home_position(v),
    mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: lambda v, ms: extended_sys_state(),
    mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION: lambda v, ms: autopilot_version(v),
    PROTOCOL_VERSION_ID: lambda v, ms: ProtocolVersion(),
}
#: Messages that need a position: not sent before the GCS has fused one.
NEEDS_FIX = frozenset(
    {
        mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
        mav.MAVLINK_MSG_ID_ATTITUDE,
        mav.MAVLINK_MSG_ID_VFR_HUD,
    }
)


def build(msgid: int, v: VesselView, boot_ms: int):
    """The message ``msgid`` of ``v``, or None (unknown id, or no position yet)."""
    fn = BUILDERS.get(msgid)
    if fn is None or (msgid in NEEDS_FIX and v.lat_deg is None):
        return None
    return fn(v, boot_ms)


__all__ = ["BUILDERS", "CAPABILITIES", "SENSORS", "VesselView", "build"]
