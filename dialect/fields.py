"""What every typed message of the dialect is made of: ids, enums and flags, checked integers.

The typed messages live in two modules, by who sends them: :mod:`dialect.messages` what a vessel
sends (samples, telemetry, depth cells, its acks) and the decoding of any oceano message,
:mod:`dialect.uplink` what the GCS sends (origin, path windows, guidance, link plan, join
window). Both need the same few things, which live here so that neither imports the other: the
system and component ids each side sends as, the wire's enums (validity bits, results, guidance
modes) and window flags, and the two conversions every encoder runs a field through
(:func:`check_int`, :func:`quantize_int`), which refuse a value out of the wire's range with a
:class:`~dialect.errors.DialectRangeError` naming the field. Import the names from
:mod:`dialect.messages` (or the face, :mod:`dialect`), which re-exports them.
"""

from __future__ import annotations

import enum
import math

import numpy as np

from ._generated import oceano as mav
from .errors import DialectRangeError

GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = mav.MAV_COMP_ID_MISSIONPLANNER
VESSEL_COMPONENT_ID = mav.MAV_COMP_ID_AUTOPILOT1


class Valid(enum.IntFlag):
    """Validity bits of a sample (``OCEANO_VALID``), in measurement order."""

    X = mav.OCEANO_VALID_X
    Y = mav.OCEANO_VALID_Y
    VX = mav.OCEANO_VALID_VX
    VY = mav.OCEANO_VALID_VY
    AX = mav.OCEANO_VALID_AX
    AY = mav.OCEANO_VALID_AY
    HEADING = mav.OCEANO_VALID_HEADING
    YAW_RATE = mav.OCEANO_VALID_YAW_RATE
    ALL = 0xFF
    NONE = 0


class Result(enum.IntEnum):
    """``OCEANO_RESULT``: the answer to an uplink message."""

    ACCEPTED = mav.OCEANO_RESULT_ACCEPTED
    GAP = mav.OCEANO_RESULT_GAP
    UNKNOWN_PATH = mav.OCEANO_RESULT_UNKNOWN_PATH
    INVALID = mav.OCEANO_RESULT_INVALID
    FULL = mav.OCEANO_RESULT_FULL
    DENIED = mav.OCEANO_RESULT_DENIED


class GuidanceMode(enum.IntEnum):
    """``OCEANO_GUIDANCE_MODE``."""

    PATH = mav.OCEANO_GUIDANCE_MODE_PATH
    DIRECT = mav.OCEANO_GUIDANCE_MODE_DIRECT
    HOLD = mav.OCEANO_GUIDANCE_MODE_HOLD


WINDOW_LAST = mav.OCEANO_WINDOW_FLAGS_LAST
WINDOW_NEW_PATH = mav.OCEANO_WINDOW_FLAGS_NEW_PATH


def check_int(name: str, value: int, lo: int, hi: int) -> int:
    """``value`` as an int; :class:`DialectRangeError` naming ``name`` unless an integer in
    ``[lo, hi]``."""
    if not isinstance(value, (int, np.integer)) or not lo <= value <= hi:
        raise DialectRangeError(name, value, f"an integer in [{lo}, {hi}]")
    return int(value)


def quantize_int(name: str, value: float, step: float, lo: int, hi: int) -> int:
    """``value`` in units of ``step``, rounded half up; :class:`DialectRangeError` naming
    ``name`` unless finite and within ``[lo, hi]`` steps."""
    if not math.isfinite(value):
        raise DialectRangeError(name, value, "a finite number")
    q = math.floor(value / step + 0.5)
    if not lo <= q <= hi:
        raise DialectRangeError(
            name, value, f"[{lo * step:.6g}, {hi * step:.6g}] in steps of {step:.6g}"
        )
    return q


__all__ = [
    "GCS_COMPONENT_ID",
    "GCS_SYSTEM_ID",
    "VESSEL_COMPONENT_ID",
    "WINDOW_LAST",
    "WINDOW_NEW_PATH",
    "GuidanceMode",
    "Result",
    "Valid",
    "check_int",
    "quantize_int",
]
