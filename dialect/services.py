"""Small MAVLink microservice facts both sides of the GCS use: stream groups and the MAVFTP NAK.

:data:`STREAM_GROUPS` is ArduPilot's membership of the REQUEST_DATA_STREAM groups
(``GCS_MAVLINK::STREAM_*``), for the messages the oceano boat and the GCS proxy send.
:func:`ftp_nak` answers any MAVFTP request with a NAK (``UnknownCommand``): neither side serves
files, and a prompt NAK lets a client (MAVProxy's ftp module, MAVSDK) fall back at once
instead of waiting for its timeout.
"""

from __future__ import annotations

from ._generated import oceano as mav

STREAM_GROUPS: dict[int, tuple[int, ...]] = {
    mav.MAV_DATA_STREAM_EXTENDED_STATUS: (
        mav.MAVLINK_MSG_ID_SYS_STATUS,
        mav.MAVLINK_MSG_ID_GPS_RAW_INT,
        mav.MAVLINK_MSG_ID_MISSION_CURRENT,
    ),
    mav.MAV_DATA_STREAM_POSITION: (mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,),
    mav.MAV_DATA_STREAM_EXTRA1: (mav.MAVLINK_MSG_ID_ATTITUDE,),
    mav.MAV_DATA_STREAM_EXTRA2: (mav.MAVLINK_MSG_ID_VFR_HUD,),
    mav.MAV_DATA_STREAM_EXTRA3: (
        mav.MAVLINK_MSG_ID_HOME_POSITION,
        mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
        mav.MAVLINK_MSG_ID_BATTERY_STATUS,
    ),
}
STREAM_GROUPS[mav.MAV_DATA_STREAM_ALL] = tuple(m for g in list(STREAM_GROUPS.values()) for m in g)

FTP_NAK = 129  # MAVFTP opcode of a NAK
FTP_ERR_UNKNOWN_COMMAND = 7
_FTP_PAYLOAD = 251


def ftp_nak(
    request: bytes | list[int], target_system: int, target_component: int
) -> mav.MAVLink_file_transfer_protocol_message:
    """The NAK of a MAVFTP request payload: its sequence + 1, session and opcode, UnknownCommand."""
    req = bytes(request)[:_FTP_PAYLOAD].ljust(12, b"\0")
    seq = (int.from_bytes(req[0:2], "little") + 1) & 0xFFFF
    payload = seq.to_bytes(2, "little") + bytes([req[2], FTP_NAK, 1, req[3], 0, 0]) + bytes(4)
    payload += bytes([FTP_ERR_UNKNOWN_COMMAND])
    payload += bytes(_FTP_PAYLOAD - len(payload))
    return mav.MAVLink_file_transfer_protocol_message(
        0, target_system, target_component, list(payload)
    )


__all__ = ["FTP_ERR_UNKNOWN_COMMAND", "FTP_NAK", "STREAM_GROUPS", "ftp_nak"]
