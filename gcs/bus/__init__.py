"""The GCS's Zenoh side: fan the fused fleet state out to any number of consoles.

One module a role: :mod:`~gcs.bus.keys` (the key space ``oceano/<fleet>/...``),
:mod:`~gcs.bus.payloads` (the payloads' encoder and the command codec; the schema names are
:mod:`gcs.schemas`),
:mod:`~gcs.bus.acl` (logins and the access control by role), :mod:`~gcs.bus.gate` (logins throttled
per source address), :mod:`~gcs.bus.config` (:class:`BusConfig`, TLS included),
:mod:`~gcs.bus.session` (:class:`FleetBus`, the GCS's session), :mod:`~gcs.bus.client`
(:func:`send_command`, :func:`asyncio_handler` and the console's :class:`FleetWatch`),
:mod:`~gcs.bus.claims` (several GCS processes on one mesh: their claims of networks and the merged
replies), :mod:`~gcs.bus.errors` (the :class:`BusError` tree). The names in ``__all__`` are the
public face: ``from gcs.bus import FleetBus``.
"""

from .acl import (
    ACL_MESSAGES,
    GCS_USER,
    access_control,
    check_private,
    read_credentials,
    read_users_file,
)
from .client import FleetWatch, asyncio_handler, send_command
from .config import (
    ENDPOINT_FORM,
    ENDPOINT_PROTOCOLS,
    MODES,
    BusConfig,
    check_endpoint,
    parse_cfg_override,
    zenoh_reason,
)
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
from .gate import GateStats, LoginGate, LoginThrottle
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
from .payloads import MAX_COMMAND_BYTES, MAX_COMMAND_DEPTH, encode_payload, json_depth
from .session import BusStats, CommandHandler, FleetBus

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
