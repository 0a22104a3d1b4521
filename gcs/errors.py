"""Every error the GCS raises on purpose, in one tree (as httpx's ``_exceptions.py``).

Each class is also the built-in it resembles, so a caller may catch either::

    GcsError
    ├── ConfigError(ValueError)          a configuration file or flag: names file, table and key
    ├── VesselIdError(ValueError)        a vessel id, network or system id out of range
    ├── LinkUrlError(ValueError)         a link URL that cannot be parsed
    ├── TransportError(OSError)          a link that cannot be opened or used
    ├── LinkPlanError(ValueError)        the fleet's telemetry does not fit the channel
    ├── UplinkError(RuntimeError)        an uplink gave up after its retries
    ├── CommandError(ValueError)         an operator command refused before anything changed
    │   └── OperatorFileError            a file operators named, refused (folders, kind, size, time)
    ├── CommandFailed(RuntimeError)      a command that broke inside the GCS (a bug): counted
    ├── TlogError(ValueError)            a malformed tlog file
    ├── TlogOpenError(OSError)           a tlog that cannot be opened at start-up
    ├── StoreError(RuntimeError)         a state DB that cannot be used, or a row that is not valid
    ├── StandardError(RuntimeError)      a stock boat refused or failed a request
    │   └── StandardTimeout(TimeoutError)
    ├── DemoError(RuntimeError)          a demo process failed to start or died
    ├── SurveyError(ValueError)          a fleet survey that cannot be planned or restored
    │   ├── GridError                    a bathymetry grid input refused (an S-44 order, a lattice)
    │   │   └── GridRecordError          a survey's grid record that is not valid (corrupt, too big)
    │   └── MergeError                   a sounding log, tlog or live grid the final merge refuses
    ├── ExportError(OSError)             a chart file (GeoTIFF, netCDF, PNG) that cannot be written
    ├── AdoptError(ValueError)           a path from the bus a standby cannot take as a mission
    └── BusError                         the Zenoh side
        ├── BusConfigError(ValueError)
        ├── BusOpenError(ConnectionError)
        ├── BusClosedError(RuntimeError)
        ├── BusPayloadError(TypeError)
        ├── BusKeyError(ValueError)
        ├── CommandTimeout(TimeoutError)
        ├── CommandPayloadError(ValueError)
        │   └── CommandRefused           over a size or depth bound, refused unparsed
        ├── CommandReplyError(ValueError)
        ├── NetworkClaimed(RuntimeError)  another GCS already owns a network this one would serve
        └── NotOwner(ValueError)          a command for a vessel that another GCS owns

A message names the field, the value and what is allowed (or the file, table and row).
"""

from __future__ import annotations


class GcsError(Exception):
    """Root of every error the GCS raises on purpose."""


class ConfigError(GcsError, ValueError):
    """A configuration value is missing, of the wrong type or out of range.

    ``path`` is the key at fault as the file writes it (``link[0].network``), when one is.
    """

    def __init__(self, message: str, path: str | None = None) -> None:
        super().__init__(message)
        self.path = path


class VesselIdError(GcsError, ValueError):
    """A vessel id, network or system id out of range; names the value."""


class LinkUrlError(GcsError, ValueError):
    """A link URL that cannot be parsed; names the URL and what is wrong."""


class TransportError(GcsError, OSError):
    """A link could not be opened or used; names the URL."""


class LinkPlanError(GcsError, ValueError):
    """The fleet's telemetry does not fit the channel."""


class UplinkError(GcsError, RuntimeError):
    """An uplink gave up after its retries; names the vessel and what was not acknowledged."""


class CommandError(GcsError, ValueError):
    """An operator command that cannot be carried out; says which verb, which field and why."""

    def __init__(self, message: str, verb: str | None = None, field: str | None = None) -> None:
        super().__init__(message)
        self.verb = verb
        self.field = field


class OperatorFileError(CommandError):
    """A file an operator named is not read: missing or outside the allowed folders (one message
    for both, no host path), not a regular file, too large, or its read timed out."""


class CommandFailed(GcsError, RuntimeError):
    """A command that broke inside the GCS (a bug, not the operator's input): counted, logged."""


class TlogError(GcsError, ValueError):
    """A tlog file is malformed; names the file and the byte offset."""


class TlogOpenError(GcsError, OSError):
    """The tlog cannot be opened for appending (a directory, no permission, no such device); names
    the path.

    Raised at start-up only: once the service runs, a failing tlog is counted and retried, never
    raised.
    """


class StoreError(GcsError, RuntimeError):
    """The state database cannot be opened, is not ours, or holds a row that is not valid; names
    the file, and the table and row when one is at fault."""


class StandardError(GcsError, RuntimeError):
    """A standard boat refused or failed a request (command, mission upload); says which and why."""


class StandardTimeout(StandardError, TimeoutError):
    """A standard boat did not answer within the link-scaled timeout."""


class DemoError(GcsError, RuntimeError):
    """A demo process failed to start or died; names it and shows its last output."""


class SurveyError(GcsError, ValueError):
    """A fleet survey that cannot be planned, reallocated or restored from its record."""


class GridError(SurveyError):
    """A bathymetry grid's input refused: an unknown S-44 order, a cell size or area out of range,
    a lattice other than the grid's; names the value and what is allowed."""


class GridRecordError(GridError):
    """A survey's live-grid record that is not valid (bad base64, a wrong length, an index out of
    the area, a value not finite): names the survey and the field. A :class:`SurveyError`, so the
    shell counts it with the other records it cannot restore."""


class MergeError(SurveyError):
    """A sounding log, a tlog or a live grid that cannot be merged; names the file and why
    (:mod:`gcs.survey.merge`, :mod:`gcs.survey.regeo`)."""


class ExportError(GcsError, OSError):
    """A chart file (GeoTIFF, netCDF, report PNG) that cannot be written; names the path."""


class AdoptError(GcsError, ValueError):
    """A path payload from the bus that a standby GCS cannot take as a vessel's mission
    (``gcs.mesh.adopt``)."""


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
    """An operator command over a bound (``MAX_COMMAND_BYTES``, ``MAX_COMMAND_DEPTH``), refused
    unparsed."""


class CommandReplyError(BusError, ValueError):
    """A reply to an operator command is not the expected JSON envelope."""


class NetworkClaimed(BusError, RuntimeError):
    """A network this GCS would serve is already owned by another GCS on the bus
    (``gcs.mesh.presence``)."""


class NotOwner(BusError, ValueError):
    """A command for a vessel of a network another GCS owns: it names that GCS."""
