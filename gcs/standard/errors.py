"""The errors of the stock-boat support, defined in :mod:`gcs.errors` (the whole tree)."""

from __future__ import annotations

from ..errors import StandardError, StandardTimeout

__all__ = ["StandardError", "StandardTimeout"]
