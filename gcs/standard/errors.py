"""Errors of the stock-boat support: one root, :class:`StandardError`, under :class:`gcs.errors.GcsError`."""

from __future__ import annotations

from ..errors import GcsError



class StandardError(GcsError, RuntimeError):
    """A standard boat refused or failed a request (command, mission upload); says which and why."""


class StandardTimeout(StandardError, TimeoutError):
    """A standard boat did not answer within the link-scaled timeout."""
