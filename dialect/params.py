"""Onboard parameters as the MAVLink parameter protocol carries them: one record and the name rule.

A :class:`Param` is what a PARAM_VALUE says of one parameter (an ArduPilot name of at most 16
characters, a float value, a ``MAV_PARAM_TYPE``; integers use MAVLink's cast encoding: the integer
value carried as a float). :func:`param_name` reads the name a PARAM_REQUEST_READ or PARAM_SET
names (its ``param_id``: 16 bytes, NUL-padded when shorter). The SITL boat's table
(:mod:`simulator.vehicle.commands`) and the GCS proxy's (:mod:`gcs.proxy.params`) are both made of
these.
"""

from __future__ import annotations

from dataclasses import dataclass

from dialect._generated import oceano as mav


@dataclass(frozen=True)
class Param:
    """An onboard parameter (ArduPilot names; integers use MAVLink's cast encoding)."""

    name: str
    value: float
    type: int = mav.MAV_PARAM_TYPE_REAL32


def param_name(param_id: str | bytes) -> str:
    """The parameter name a message's ``param_id`` field carries (its NUL padding removed)."""
    name = param_id if isinstance(param_id, str) else param_id.decode("ascii", "replace")
    return name.rstrip("\0")


__all__ = ["Param", "param_name"]
