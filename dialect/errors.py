"""Errors of the dialect package; the root is :class:`DialectError`.

Each subclass also inherits the built-in it refines, so callers that only know Python's own
exceptions (``ValueError``) still catch them.
"""

from __future__ import annotations


class DialectError(Exception):
    """Root of every error the dialect raises on purpose."""


class DialectRangeError(DialectError, ValueError):
    """A value cannot be encoded: out of range, not finite, or not at a representable step.

    Attributes
    ----------
    field : str
        Name of the field (``"x_m"``, ``"points[3].dx_m"``, ...).
    value : object
        The offending value.
    allowed : str
        Human-readable description of what is allowed.
    """

    def __init__(self, field: str, value: object, allowed: str) -> None:
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"{field}={value!r} cannot be encoded: allowed {allowed}")


class BatchOverflowError(DialectRangeError):
    """The samples of a batch do not fit in one OCEANO_SAMPLE_BATCH frame."""


class DialectDecodeError(DialectError, ValueError):
    """A message passed its checksum but its packed contents are inconsistent."""

    def __init__(self, message: str, detail: str) -> None:
        self.message_name = message
        self.detail = detail
        super().__init__(f"{message}: {detail}")
