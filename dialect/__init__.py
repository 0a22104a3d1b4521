"""The Oceano MAVLink dialect: MAVLink common plus our eleven messages (ids 54 000-54 010).

This is the face the rest of the tree imports: ``import dialect as mav`` gives the names below
and no others. The wire format is pymavlink's mavgen output for ``oceano.xml`` (which includes
``common.xml``), committed as ``dialect/_generated/oceano.py``: fenced, never edited by hand,
made again by ``python -m dialect.generate``, checked byte for byte by
``tests/dialect/test_generated.py``. That module is private: its 26 000 lines carry all 220
messages, and the tree needs a few dozen of them. The face re-exports

- the MAVLink object and its message base (``MAVLink``, ``MAVLink_message``, ``mavlink_map``);
- the message classes and ids that the tree sends or dispatches on;
- the enum values it reads or writes (MAV_CMD, MAV_RESULT, MAV_MISSION, the OCEANO_* flags);
- the typed layer of dialect's own modules (:mod:`dialect.messages`, :mod:`dialect.uplink`,
  :mod:`dialect.fields`, :mod:`dialect.stream`, :mod:`dialect.signing`, :mod:`dialect.errors`,
  ...), which stay importable as modules too.

The face is lazy (PEP 562 ``__getattr__``): importing the generated module costs about half a
second, and ``estimator`` and ``planner`` import ``dialect.angles`` without needing a single
message. The first generated name asked of the face loads that module once and binds every
exported name as a global here, so later lookups are plain attribute reads. A name the tree
newly needs is added to the tuples below; ``tests/test_architecture.py`` fails when a module
outside ``dialect/`` imports ``dialect._generated``.
"""

from __future__ import annotations

import importlib
from types import ModuleType
from typing import Any

# The MAVLink object and message base.
_CORE = (
    "MAVLink",
    "MAVLink_message",
    "mavlink_map",
)

# Message ids the tree dispatches on.
_MESSAGE_IDS = (
    "MAVLINK_MSG_ID_ATTITUDE",
    "MAVLINK_MSG_ID_AUTOPILOT_VERSION",
    "MAVLINK_MSG_ID_COMMAND_ACK",
    "MAVLINK_MSG_ID_COMMAND_INT",
    "MAVLINK_MSG_ID_COMMAND_LONG",
    "MAVLINK_MSG_ID_EXTENDED_SYS_STATE",
    "MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL",
    "MAVLINK_MSG_ID_GLOBAL_POSITION_INT",
    "MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN",
    "MAVLINK_MSG_ID_GPS_RAW_INT",
    "MAVLINK_MSG_ID_HEARTBEAT",
    "MAVLINK_MSG_ID_HOME_POSITION",
    "MAVLINK_MSG_ID_MISSION_ACK",
    "MAVLINK_MSG_ID_MISSION_CLEAR_ALL",
    "MAVLINK_MSG_ID_MISSION_COUNT",
    "MAVLINK_MSG_ID_MISSION_CURRENT",
    "MAVLINK_MSG_ID_MISSION_ITEM",
    "MAVLINK_MSG_ID_MISSION_ITEM_INT",
    "MAVLINK_MSG_ID_MISSION_ITEM_REACHED",
    "MAVLINK_MSG_ID_MISSION_REQUEST",
    "MAVLINK_MSG_ID_MISSION_REQUEST_INT",
    "MAVLINK_MSG_ID_MISSION_REQUEST_LIST",
    "MAVLINK_MSG_ID_MISSION_SET_CURRENT",
    "MAVLINK_MSG_ID_OCEANO_ACK",
    "MAVLINK_MSG_ID_OCEANO_DEPTH_CELLS",
    "MAVLINK_MSG_ID_OCEANO_GUIDANCE",
    "MAVLINK_MSG_ID_OCEANO_JOIN_WINDOW",
    "MAVLINK_MSG_ID_OCEANO_LINK_PLAN",
    "MAVLINK_MSG_ID_OCEANO_ORIGIN",
    "MAVLINK_MSG_ID_OCEANO_PATH_ACK",
    "MAVLINK_MSG_ID_OCEANO_PATH_WINDOW",
    "MAVLINK_MSG_ID_OCEANO_SAMPLE",
    "MAVLINK_MSG_ID_OCEANO_SAMPLE_BATCH",
    "MAVLINK_MSG_ID_OCEANO_TELEMETRY",
    "MAVLINK_MSG_ID_PARAM_REQUEST_LIST",
    "MAVLINK_MSG_ID_PARAM_REQUEST_READ",
    "MAVLINK_MSG_ID_PARAM_SET",
    "MAVLINK_MSG_ID_PARAM_VALUE",
    "MAVLINK_MSG_ID_PING",
    "MAVLINK_MSG_ID_REQUEST_DATA_STREAM",
    "MAVLINK_MSG_ID_SET_GPS_GLOBAL_ORIGIN",
    "MAVLINK_MSG_ID_SET_MODE",
    "MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT",
    "MAVLINK_MSG_ID_SYS_STATUS",
    "MAVLINK_MSG_ID_TIMESYNC",
    "MAVLINK_MSG_ID_VFR_HUD",
)

# Message classes the tree builds.
_MESSAGES = (
    "MAVLink_attitude_message",
    "MAVLink_autopilot_version_message",
    "MAVLink_command_ack_message",
    "MAVLink_command_int_message",
    "MAVLink_command_long_message",
    "MAVLink_extended_sys_state_message",
    "MAVLink_file_transfer_protocol_message",
    "MAVLink_global_position_int_message",
    "MAVLink_gps_global_origin_message",
    "MAVLink_gps_raw_int_message",
    "MAVLink_heartbeat_message",
    "MAVLink_home_position_message",
    "MAVLink_mission_ack_message",
    "MAVLink_mission_clear_all_message",
    "MAVLink_mission_count_message",
    "MAVLink_mission_current_message",
    "MAVLink_mission_item_int_message",
    "MAVLink_mission_item_message",
    "MAVLink_mission_item_reached_message",
    "MAVLink_mission_request_int_message",
    "MAVLink_mission_request_list_message",
    "MAVLink_mission_request_message",
    "MAVLink_mission_set_current_message",
    "MAVLink_oceano_depth_cells_message",
    "MAVLink_oceano_origin_message",
    "MAVLink_oceano_telemetry_message",
    "MAVLink_param_error_message",
    "MAVLink_param_request_list_message",
    "MAVLink_param_request_read_message",
    "MAVLink_param_set_message",
    "MAVLink_param_value_message",
    "MAVLink_ping_message",
    "MAVLink_request_data_stream_message",
    "MAVLink_set_mode_message",
    "MAVLink_set_position_target_global_int_message",
    "MAVLink_statustext_message",
    "MAVLink_sys_status_message",
    "MAVLink_timesync_message",
    "MAVLink_vfr_hud_message",
)

# Enum values (MAVLink common's and the Oceano dialect's).
_ENUMS = (
    "GPS_FIX_TYPE_3D_FIX",
    "GPS_FIX_TYPE_NO_FIX",
    "MAV_AUTOPILOT_ARDUPILOTMEGA",
    "MAV_AUTOPILOT_INVALID",
    "MAV_CMD_COMPONENT_ARM_DISARM",
    "MAV_CMD_DO_CHANGE_SPEED",
    "MAV_CMD_DO_REPOSITION",
    "MAV_CMD_DO_SET_HOME",
    "MAV_CMD_DO_SET_MISSION_CURRENT",
    "MAV_CMD_DO_SET_MODE",
    "MAV_CMD_DO_TRIGGER_CONTROL",
    "MAV_CMD_GET_HOME_POSITION",
    "MAV_CMD_MISSION_START",
    "MAV_CMD_NAV_RETURN_TO_LAUNCH",
    "MAV_CMD_NAV_WAYPOINT",
    "MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES",
    "MAV_CMD_REQUEST_MESSAGE",
    "MAV_CMD_REQUEST_PROTOCOL_VERSION",
    "MAV_CMD_SET_MESSAGE_INTERVAL",
    "MAV_COMP_ID_AUTOPILOT1",
    "MAV_COMP_ID_MISSIONPLANNER",
    "MAV_DATA_STREAM_EXTRA1",
    "MAV_DATA_STREAM_POSITION",
    "MAV_FRAME_GLOBAL",
    "MAV_FRAME_GLOBAL_INT",
    "MAV_FRAME_GLOBAL_RELATIVE_ALT",
    "MAV_FRAME_GLOBAL_RELATIVE_ALT_INT",
    "MAV_FRAME_GLOBAL_TERRAIN_ALT",
    "MAV_FRAME_GLOBAL_TERRAIN_ALT_INT",
    "MAV_FRAME_LOCAL_NED",
    "MAV_LANDED_STATE_ON_GROUND",
    "MAV_MISSION_ACCEPTED",
    "MAV_MISSION_ERROR",
    "MAV_MISSION_INVALID_PARAM5_X",
    "MAV_MISSION_INVALID_SEQUENCE",
    "MAV_MISSION_OPERATION_CANCELLED",
    "MAV_MISSION_TYPE_ALL",
    "MAV_MISSION_TYPE_FENCE",
    "MAV_MISSION_TYPE_MISSION",
    "MAV_MISSION_TYPE_RALLY",
    "MAV_MISSION_UNSUPPORTED",
    "MAV_MISSION_UNSUPPORTED_FRAME",
    "MAV_MODE_FLAG_AUTO_ENABLED",
    "MAV_MODE_FLAG_CUSTOM_MODE_ENABLED",
    "MAV_MODE_FLAG_GUIDED_ENABLED",
    "MAV_MODE_FLAG_MANUAL_INPUT_ENABLED",
    "MAV_MODE_FLAG_SAFETY_ARMED",
    "MAV_MODE_FLAG_STABILIZE_ENABLED",
    "MAV_PARAM_ERROR_DOES_NOT_EXIST",
    "MAV_PARAM_ERROR_READ_ONLY",
    "MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE",
    "MAV_PARAM_TYPE_INT16",
    "MAV_PARAM_TYPE_INT32",
    "MAV_PARAM_TYPE_INT8",
    "MAV_PARAM_TYPE_REAL32",
    "MAV_PROTOCOL_CAPABILITY_COMMAND_INT",
    "MAV_PROTOCOL_CAPABILITY_MAVLINK2",
    "MAV_PROTOCOL_CAPABILITY_MISSION_FENCE",
    "MAV_PROTOCOL_CAPABILITY_MISSION_INT",
    "MAV_PROTOCOL_CAPABILITY_MISSION_RALLY",
    "MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT",
    "MAV_RESULT_ACCEPTED",
    "MAV_RESULT_DENIED",
    "MAV_RESULT_FAILED",
    "MAV_RESULT_IN_PROGRESS",
    "MAV_RESULT_UNSUPPORTED",
    "MAV_SEVERITY_ERROR",
    "MAV_SEVERITY_INFO",
    "MAV_SEVERITY_WARNING",
    "MAV_STATE_ACTIVE",
    "MAV_STATE_CRITICAL",
    "MAV_STATE_STANDBY",
    "MAV_SYS_STATUS_AHRS",
    "MAV_SYS_STATUS_GEOFENCE",
    "MAV_SYS_STATUS_SENSOR_3D_ACCEL",
    "MAV_SYS_STATUS_SENSOR_3D_GYRO",
    "MAV_SYS_STATUS_SENSOR_3D_MAG",
    "MAV_SYS_STATUS_SENSOR_GPS",
    "MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS",
    "MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL",
    "MAV_SYS_STATUS_SENSOR_YAW_POSITION",
    "MAV_TYPE_GCS",
    "MAV_TYPE_SURFACE_BOAT",
    "MAV_VTOL_STATE_UNDEFINED",
    "MISSION_STATE_ACTIVE",
    "MISSION_STATE_COMPLETE",
    "MISSION_STATE_NOT_STARTED",
    "MISSION_STATE_NO_MISSION",
    "MISSION_STATE_PAUSED",
)

_GENERATED = frozenset(_CORE + _MESSAGE_IDS + _MESSAGES + _ENUMS)

# The public names of dialect's own modules, by module.
_OWN = {
    "angles": ("wrap_angle",),
    "errors": ("BatchOverflowError", "DialectDecodeError", "DialectError", "DialectRangeError"),
    "fields": ("GCS_COMPONENT_ID", "GCS_SYSTEM_ID", "VESSEL_COMPONENT_ID", "Result", "Valid"),
    "messages": (
        "DepthCells",
        "PathAck",
        "SampleBatch",
        "Telemetry",
        "VesselSample",
        "from_mavlink",
    ),
    "modes": ("RoverMode", "mode_name"),
    "soundings": ("CellSummary", "DepthReport"),
    "signing": ("SignatureVerifier", "SigningKeyError", "load_key"),
    "stream": ("BadFrame", "BadKind", "Encoder", "Frame", "FrameParser"),
    "uplink": ("JoinWindow", "PathWindow"),
}
_OWN_MODULE = {name: module for module, names in _OWN.items() for name in names}

__all__ = [*_CORE, *_MESSAGE_IDS, *_MESSAGES, *_ENUMS, *tuple(_OWN_MODULE), "pymavlink_module"]


def pymavlink_module() -> ModuleType:
    """The generated module whole, for pymavlink's own tools (mavlogdump, mavgraph), which load a
    dialect as one module of every message; our code asks the face for names instead."""
    return importlib.import_module("._generated.oceano", __name__)


def __getattr__(name: str) -> Any:
    if name in _GENERATED:
        generated = pymavlink_module()
        globals().update({n: getattr(generated, n) for n in _GENERATED})
        return globals()[name]
    if name in _OWN_MODULE:
        value = getattr(importlib.import_module(f".{_OWN_MODULE[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
