"""ArduPilot Rover's habits that stock ground stations rely on, kept by the proxy.

Small rules, each a pure function the proxy core (:mod:`gcs.proxy.core`) applies:

- :class:`ProtocolVersion`: the PROTOCOL_VERSION message (id 300), which no dialect pymavlink
  generates (ours included), so clients asking for it (MAV_CMD_REQUEST_PROTOCOL_VERSION, or
  REQUEST_MESSAGE 300) get it instead of a refusal. Its wire format is MAVLink's definition:
  version, min_version, max_version (uint16, MAVLink version x 100), then the 8-byte spec and
  library hashes (zero: not known), CRC extra 217.
- :func:`ends_in_hold`: at the end of a mission uploaded through the proxy the GCS puts the boat
  in HOLD (still armed), as Rover does with ``MIS_DONE_BEHAVE`` 0, instead of leaving it in AUTO.
- :func:`change_speed`: DO_CHANGE_SPEED. The GCS plans every speed itself (the path's speed
  profile within the vessel's limits), so a speed within the limits becomes the cruise speed of
  the uploaded mission: the GCS re-plans it from the boat over the waypoints not yet reached (and
  plans the next upload at it). Speed -1 (or 0) asks for no change; a speed over the limit, or
  one the planner refuses when it re-plans (under its ``min_speed_mps``), is DENIED with the
  reason, never pretended. (With no mission under way a speed under that least is kept, and the
  next upload is refused with it: the proxy does not know the planner's least itself.)
"""

from __future__ import annotations

import math
import struct
from typing import ClassVar

import dialect as mav
from dialect.modes import RoverMode

PROTOCOL_VERSION_ID = 300
SPEED_TOLERANCE_MPS = 0.01  # a DO_CHANGE_SPEED this far over the limit is taken as the limit


class ProtocolVersion(mav.MAVLink_message):
    """PROTOCOL_VERSION (300): the MAVLink versions this endpoint speaks (MAVLink 2 only: 200)."""

    id = PROTOCOL_VERSION_ID
    msgname = "PROTOCOL_VERSION"
    fieldnames: ClassVar[list[str]] = [
        "version",
        "min_version",
        "max_version",
        "spec_version_hash",
        "library_version_hash",
    ]
    ordered_fieldnames = fieldnames
    fieldtypes: ClassVar[list[str]] = ["uint16_t", "uint16_t", "uint16_t", "uint8_t", "uint8_t"]
    orders: ClassVar[list[int]] = [0, 1, 2, 3, 4]
    lengths: ClassVar[list[int]] = [1, 1, 1, 8, 8]
    array_lengths: ClassVar[list[int]] = [0, 0, 0, 8, 8]
    crc_extra = 217
    unpacker = struct.Struct("<HHH8s8s")

    def __init__(self, version: int = 200, min_version: int = 200, max_version: int = 200) -> None:
        mav.MAVLink_message.__init__(self, PROTOCOL_VERSION_ID, self.msgname)
        self._fieldnames = self.fieldnames
        self.version, self.min_version, self.max_version = version, min_version, max_version
        self.spec_version_hash = self.library_version_hash = bytes(8)

    def pack(self, mav_: mav.MAVLink, force_mavlink1: bool = False) -> bytes:
        payload = self.unpacker.pack(
            self.version,
            self.min_version,
            self.max_version,
            self.spec_version_hash,
            self.library_version_hash,
        )
        return self._pack(mav_, self.crc_extra, payload, force_mavlink1=force_mavlink1)


def ends_in_hold(
    path: tuple[int, int, int, bool] | None,
    mission_path_id: int | None,
    mode: int | None,
    held_path_id: int | None,
) -> bool:
    """Whether the GCS should now put the vessel in HOLD: its uploaded mission's path is finished in
    AUTO.

    ``path`` is ``(path_id, current_index, total, finished)`` of the vessel's path,
    ``mission_path_id`` the path the uploaded mission became, ``held_path_id`` the path already
    ended so (once each: an operator who switches back to AUTO at the end is obeyed)."""
    return (
        path is not None
        and mission_path_id is not None
        and path[0] == mission_path_id
        and bool(path[3])
        and mode == int(RoverMode.AUTO)
        and held_path_id != mission_path_id
    )


def change_speed(p: tuple[float, ...], limit_mps: float) -> tuple[int, str | None, float | None]:
    """DO_CHANGE_SPEED (param2 the speed, m/s) against the vessel's speed limit.

    Returns the MAV_RESULT, why it is denied (or None), and the speed to plan (None: no change)."""
    speed_mps = p[1]
    if not math.isfinite(speed_mps):
        return mav.MAV_RESULT_DENIED, "DO_CHANGE_SPEED: speed is not a number", None
    if speed_mps <= 0:  # -1: no change, as ArduPilot reads it
        return mav.MAV_RESULT_ACCEPTED, None, None
    if not speed_mps <= limit_mps + SPEED_TOLERANCE_MPS:
        return mav.MAV_RESULT_DENIED, f"speed {speed_mps:.2f}: at most {limit_mps:.2f} m/s", None
    return mav.MAV_RESULT_ACCEPTED, None, min(float(speed_mps), limit_mps)


__all__ = ["PROTOCOL_VERSION_ID", "ProtocolVersion", "change_speed", "ends_in_hold"]
