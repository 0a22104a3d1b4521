"""The GCS's Zenoh side: fan the fused fleet state out to any number of consoles.

One module a role: :mod:`~gcs.bus.keys` (the key space ``oceano/<fleet>/...``),
:mod:`~gcs.bus.payloads` (the JSON payloads, their schemas and the command codec),
:mod:`~gcs.bus.acl` (logins and the access control by role), :mod:`~gcs.bus.gate` (logins throttled
per source address), :mod:`~gcs.bus.config` (:class:`BusConfig`, TLS included),
:mod:`~gcs.bus.session` (:class:`FleetBus`, the GCS's session), :mod:`~gcs.bus.client`
(:func:`send_command`, :func:`asyncio_handler` and the console's :class:`FleetWatch`),
:mod:`~gcs.bus.claims` (several GCS processes on one mesh: their claims of networks and the merged
replies), :mod:`~gcs.bus.errors` (the :class:`BusError` tree). The names in ``__all__`` are the
public face: ``from gcs.bus import FleetBus``.
"""

from .errors import (
    BusClosedError,
    BusConfigError,
    BusError,
    BusKeyError,
    BusOpenError,
    BusPayloadError,
    CommandPayloadError,
    CommandRefused,
    CommandReplyError,
    CommandTimeout,
    NetworkClaimed,
    NotOwner,
)
from .keys import (
    ALIVE,
    EVERY_FLEET_ALIVE,
    FLEET_NAME_RULE,
    KEY_ROOT,
    KINDS,
    check_fleet,
    check_vessel,
    command_key,
    every_vessel,
    fleet_prefix,
    is_fleet_name,
    parse_vessel_key,
    vessel_key,
    vessels_key,
)
from .payloads import (
    MAX_COMMAND_BYTES,
    MAX_COMMAND_DEPTH,
    SCHEMA_GNSS,
    SCHEMA_LINK,
    SCHEMA_PATH,
    SCHEMA_SAMPLE,
    SCHEMA_STATE,
    SCHEMAS,
    encode_payload,
    json_depth,
)

# The Zenoh session's modules load on first use (PEP 562): the core imports the payload
# schemas and the key space from here, and stays free of Zenoh (a sans-IO core, a quick replay).
_LAZY = {
    **dict.fromkeys(
        (
            "ACL_MESSAGES",
            "GCS_USER",
            "access_control",
            "check_private",
            "read_credentials",
            "read_users_file",
        ),
        "acl",
    ),
    **dict.fromkeys(("GateStats", "LoginGate", "LoginThrottle"), "gate"),
    **dict.fromkeys(("FleetWatch", "asyncio_handler", "send_command"), "client"),
    **dict.fromkeys(
        (
            "ENDPOINT_FORM",
            "ENDPOINT_PROTOCOLS",
            "MODES",
            "BusConfig",
            "check_endpoint",
            "parse_cfg_override",
            "zenoh_reason",
        ),
        "config",
    ),
    **dict.fromkeys(("BusStats", "CommandHandler", "FleetBus"), "session"),
}


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


__all__ = [
    "ACL_MESSAGES",
    "ALIVE",
    "ENDPOINT_FORM",
    "ENDPOINT_PROTOCOLS",
    "EVERY_FLEET_ALIVE",
    "FLEET_NAME_RULE",
    "GCS_USER",
    "KEY_ROOT",
    "KINDS",
    "MAX_COMMAND_BYTES",
    "MAX_COMMAND_DEPTH",
    "MODES",
    "SCHEMAS",
    "SCHEMA_GNSS",
    "SCHEMA_LINK",
    "SCHEMA_PATH",
    "SCHEMA_SAMPLE",
    "SCHEMA_STATE",
    "BusClosedError",
    "BusConfig",
    "BusConfigError",
    "BusError",
    "BusKeyError",
    "BusOpenError",
    "BusPayloadError",
    "BusStats",
    "CommandHandler",
    "CommandPayloadError",
    "CommandRefused",
    "CommandReplyError",
    "CommandTimeout",
    "FleetBus",
    "FleetWatch",
    "GateStats",
    "LoginGate",
    "LoginThrottle",
    "NetworkClaimed",
    "NotOwner",
    "access_control",
    "asyncio_handler",
    "check_endpoint",
    "check_fleet",
    "check_private",
    "check_vessel",
    "command_key",
    "encode_payload",
    "every_vessel",
    "fleet_prefix",
    "is_fleet_name",
    "json_depth",
    "parse_cfg_override",
    "parse_vessel_key",
    "read_credentials",
    "read_users_file",
    "send_command",
    "vessel_key",
    "vessels_key",
    "zenoh_reason",
]
