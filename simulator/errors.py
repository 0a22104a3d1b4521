"""Errors of the simulator; the root is :class:`SimulatorError`.

Every subclass also inherits the built-in exception that matches its meaning, so callers
can catch either the package root or the familiar built-in.
"""

from __future__ import annotations


class SimulatorError(Exception):
    """Root of every error the simulator raises on purpose."""


class SimulatorParameterError(SimulatorError, ValueError):
    """A parameter (boat, sensor, radio, controller) is outside its allowed range."""


class SimulatorShapeError(SimulatorError, ValueError):
    """An array argument does not have the documented shape."""


class ClockError(SimulatorError, ValueError):
    """Time was asked to run backwards, or a clock was used outside its contract."""


class WindowError(SimulatorError, ValueError):
    """A sub-waypoint window cannot be loaded (gap in indices, bad arrays)."""


class RadioError(SimulatorError, ValueError):
    """The radio channel was used outside its contract (time order, side, frame)."""


class RelayError(SimulatorError, OSError):
    """The UDP relay could not open or use an endpoint."""


class SeabedFileError(SimulatorError, ValueError):
    """A seabed file cannot be read as a seabed (format, variable, grid or CRS)."""


class SoundingLogError(SimulatorError, ValueError):
    """A sounding log is not one (magic, version, header) or was used outside its contract."""
