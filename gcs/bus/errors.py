"""The errors of the GCS's Zenoh side: defined in :mod:`gcs.errors` (the whole tree), named here
for the bus's own modules and its public face."""

from __future__ import annotations

from gcs.errors import (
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

__all__ = [
    "BusClosedError",
    "BusConfigError",
    "BusError",
    "BusKeyError",
    "BusOpenError",
    "BusPayloadError",
    "CommandPayloadError",
    "CommandRefused",
    "CommandReplyError",
    "CommandTimeout",
    "NetworkClaimed",
    "NotOwner",
]
