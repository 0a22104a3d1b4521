"""The errors of the GCS's Zenoh side, in one tree under :class:`BusError`.

Every error the bus raises is a :class:`BusError` (itself a :class:`gcs.errors.GcsError`)
and also the built-in it resembles, so callers may catch either. They stay here, grouped,
until all the GCS's errors move into :mod:`gcs.errors`.
"""

from __future__ import annotations

from gcs.errors import GcsError


class BusError(GcsError):
    """Root of the errors raised by the Zenoh side of the GCS."""


class BusConfigError(BusError, ValueError):
    """A bus configuration field or ``--cfg`` override is invalid."""


class BusOpenError(BusError, ConnectionError):
    """The zenoh session could not be opened (endpoint busy, router unreachable...)."""


class BusClosedError(BusError, RuntimeError):
    """The bus is used before :meth:`FleetBus.open` or after :meth:`FleetBus.close`."""


class BusPayloadError(BusError, TypeError):
    """A payload cannot be encoded as a JSON object of the expected schema."""


class BusKeyError(BusError, ValueError):
    """A vessel id, kind or fleet name cannot form a key of the Oceano key space."""


class CommandTimeout(BusError, TimeoutError):
    """No reply to an operator command arrived within the timeout."""


class CommandPayloadError(BusError, ValueError):
    """An operator command is not a JSON object with a non-empty string ``verb``."""


class CommandRefused(CommandPayloadError):
    """An operator command over a bound (``MAX_COMMAND_BYTES``, ``MAX_COMMAND_DEPTH``), refused unparsed."""


class CommandReplyError(BusError, ValueError):
    """A reply to an operator command is not the expected JSON envelope."""
