"""Errors raised by the estimator; every one derives from :class:`EstimatorError`.

Each subclass also inherits the built-in exception a caller would expect (``ValueError``
for bad configuration or array shapes, ``KeyError`` for unknown vessel slots), so generic
handlers keep working while ``except EstimatorError`` catches everything of ours.
"""

from __future__ import annotations


class EstimatorError(Exception):
    """Root of every error the estimator raises on purpose."""


class EstimatorConfigError(EstimatorError, ValueError):
    """A configuration value is outside its allowed range."""


class EstimatorShapeError(EstimatorError, ValueError):
    """An array argument has the wrong shape or dtype."""


class EstimatorVesselError(EstimatorError, KeyError):
    """A fleet slot index does not name an active vessel."""
