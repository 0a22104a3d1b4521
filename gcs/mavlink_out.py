"""MAVLink out: every fused vessel as its own MAVLink system, for standard tools.

QGroundControl, MAVProxy or MAVSDK on another machine see one system per boat (the boat's own
system id), with HEARTBEAT, GLOBAL_POSITION_INT and ATTITUDE built from the fused state, in
standard frames (WGS-84, NED velocities, compass yaw). Sans-IO: :class:`MavlinkOut` turns
fused states into frames; the service sends them to a ``udpout`` peer or to every peer that
spoke to a ``udpin`` endpoint.
"""

from __future__ import annotations

import math

from dialect._generated import oceano as mav
from dialect.messages import VESSEL_COMPONENT_ID
from dialect.stream import Encoder

_MODE_FLAGS = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


class MavlinkOut:
    """Frames for one vessel at a time from the GCS's state payloads (``oceano.state/1``)."""

    def __init__(self) -> None:
        self._encoders: dict[int, Encoder] = {}
        self.frames = 0

    def _enc(self, sysid: int) -> Encoder:
        if sysid not in self._encoders:
            self._encoders[sysid] = Encoder(sysid, VESSEL_COMPONENT_ID)
        return self._encoders[sysid]

    def heartbeat(self, sysid: int, mode: int | None, armed: bool, lost: bool) -> bytes:
        base = _MODE_FLAGS | (mav.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
        state = mav.MAV_STATE_CRITICAL if lost else (mav.MAV_STATE_ACTIVE if armed else mav.MAV_STATE_STANDBY)
        self.frames += 1
        return self._enc(sysid).encode(mav.MAVLink_heartbeat_message(
            mav.MAV_TYPE_SURFACE_BOAT, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, base, mode or 0, state, 3))

    def position(self, payload: dict, time_boot_ms: int) -> list[bytes]:
        """GLOBAL_POSITION_INT and ATTITUDE of a state payload."""
        sysid = payload["sysid"]
        compass = (math.pi / 2 - payload["heading_rad"]) % (2 * math.pi)  # NED yaw, clockwise from north
        hdg = round(math.degrees(compass) * 100) % 36000
        gpi = mav.MAVLink_global_position_int_message(
            time_boot_ms & 0xFFFFFFFF, round(payload["lat_deg"] * 1e7), round(payload["lon_deg"] * 1e7), 0, 0,
            _i16(payload["vy_mps"] * 100), _i16(payload["vx_mps"] * 100), 0, hdg)
        att = mav.MAVLink_attitude_message(time_boot_ms & 0xFFFFFFFF, 0.0, 0.0, math.remainder(compass, 2 * math.pi),
                                           0.0, 0.0, -payload["yaw_rate_radps"])
        enc = self._enc(sysid)
        self.frames += 2
        return [enc.encode(gpi), enc.encode(att)]


def _i16(v: float) -> int:
    return max(-32768, min(32767, round(v)))
