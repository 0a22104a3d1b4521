"""The parameters the proxy shows for each vessel: the vessel's real values, answered at once.

The GCS does not hold a boat's whole parameter table (the radio could not carry one at
9.6 kbps), so a client sees what the GCS plans and links with, under ArduPilot's names, plus
names that stock ground stations read (QGroundControl's ArduPilot airframe page: FRAME_CLASS,
FRAME_TYPE; MAVProxy's battery, arm and fence modules: BATT_MONITOR, ARMING_CHECK, FENCE_TOTAL,
FENCE_ACTION) and the Rover parameters that say what the GCS does (SYSID_MYGCS, MIS_DONE_BEHAVE,
FENCE_ENABLE), each with what is true of an oceano vessel behind the GCS. All are answered from
the GCS, so PARAM_REQUEST_LIST completes in one burst:

=============== ====== =========================================================================
name            type   meaning
=============== ====== =========================================================================
SYSID_THISMAV   INT16  the vessel's system id on this endpoint
SYSID_MYGCS     INT16  255: the GCS's system id, the one ground station the boat obeys
FRAME_CLASS     INT8   2: boat
FRAME_TYPE      INT8   0: undefined (a boat has no Rover frame type)
CRUISE_SPEED    REAL32 the planner's cruise speed for the vessel (m/s, GCS config)
WP_SPEED        REAL32 the same speed, as ArduPilot Rover names it for missions (m/s)
TURN_MAX_G      REAL32 the planner's lateral acceleration limit (g)
MIS_DONE_BEHAVE INT8   0: at a mission's end the GCS puts the boat in HOLD
ARMING_CHECK    INT32  0: the GCS runs no ArduPilot pre-arm checks
BATT_MONITOR    INT8   0: no battery is known to the GCS (SYS_STATUS says "unknown")
FENCE_ENABLE    INT8   0: no fence is enforced (the planner keeps paths in the water polygon)
FENCE_TOTAL     INT8   0: no fence points (the fence list is empty)
FENCE_ACTION    INT8   0: report only
OCN_RATE_HZ     REAL32 telemetry samples per second per vessel of the link plan (settable)
OCN_CYCLE_S     REAL32 the time-division cycle of the link plan (s, settable)
=============== ====== =========================================================================

Only the two ``OCN_`` parameters may be set; they are fleet-wide: a PARAM_SET of one is the
operator verb ``set_rates`` (validated by the verb table, then sent as a new link plan over the
radio). Every other PARAM_SET is refused as the parameter protocol says (:func:`refusal`): a
PARAM_ERROR (READ_ONLY; VALUE_OUT_OF_RANGE for a value the verb refused; DOES_NOT_EXIST for a
name not here), so MAVSDK reports the refusal instead of retrying to a TIMEOUT, then a
STATUSTEXT saying why, then PARAM_VALUE with the value unchanged (what ArduPilot answers, and
what MAVProxy and QGroundControl wait for).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import dialect as mav
from dialect.messages import GCS_SYSTEM_ID
from dialect.params import Param, param_name
from dialect.units import G_MPS2

from ..errors import CommandError

#: Parameters a PARAM_SET may change, and the verb argument each is.
SETTABLE = {"OCN_RATE_HZ": "rate_hz", "OCN_CYCLE_S": "cycle_s"}
MIS_DONE_HOLD = 0  # MIS_DONE_BEHAVE: HOLD at the mission's end (ArduPilot Rover's default)
_I8, _I16, _I32 = mav.MAV_PARAM_TYPE_INT8, mav.MAV_PARAM_TYPE_INT16, mav.MAV_PARAM_TYPE_INT32


def vessel_params(
    sysid: int, speed_mps: float, lateral_accel_mps2: float, rate_hz: float, cycle_s: float
) -> tuple[Param, ...]:
    """The table of one vessel, in PARAM_VALUE index order."""
    return (
        Param("SYSID_THISMAV", float(sysid), _I16),
        Param("SYSID_MYGCS", float(GCS_SYSTEM_ID), _I16),
        Param("FRAME_CLASS", 2.0, _I8),
        Param("FRAME_TYPE", 0.0, _I8),
        Param("CRUISE_SPEED", float(speed_mps)),
        Param("WP_SPEED", float(speed_mps)),
        Param("TURN_MAX_G", float(lateral_accel_mps2) / G_MPS2),
        Param("MIS_DONE_BEHAVE", float(MIS_DONE_HOLD), _I8),
        Param("ARMING_CHECK", 0.0, _I32),
        Param("BATT_MONITOR", 0.0, _I8),
        Param("FENCE_ENABLE", 0.0, _I8),
        Param("FENCE_TOTAL", 0.0, _I8),
        Param("FENCE_ACTION", 0.0, _I8),
        Param("OCN_RATE_HZ", float(rate_hz)),
        Param("OCN_CYCLE_S", float(cycle_s)),
    )


def value_message(params: tuple[Param, ...], index: int) -> mav.MAVLink_param_value_message:
    p = params[index]
    return mav.MAVLink_param_value_message(
        p.name.encode("ascii"), p.value, p.type, len(params), index
    )


def refusal(
    src: tuple[int, int], name: str, index: int, error: int
) -> mav.MAVLink_param_error_message:
    """PARAM_ERROR to the client ``src`` (system, component) about ``name`` (or ``index``, -1: by
    name)."""
    return mav.MAVLink_param_error_message(
        src[0], src[1], name[:16].encode("ascii", "replace"), index, error
    )


def value_of(params: tuple[Param, ...], name: str) -> float:
    """The value of parameter ``name`` (NaN when there is none)."""
    i = find(params, name)
    return params[i].value if i is not None else math.nan


@dataclass(frozen=True)
class ParamAnswer:
    """What the proxy answers to one parameter-protocol message.

    ``messages`` in order; with ``why`` (a refused PARAM_SET) they are the PARAM_ERROR and the
    unchanged PARAM_VALUE, and a STATUSTEXT saying ``why`` goes between them."""

    messages: tuple
    why: str | None = None
    unknown: bool = False  # no parameter of that name or index


def answer(
    params: tuple[Param, ...],
    m,
    msgid: int,
    src: tuple[int, int],
    set_param: Callable[[str, float], tuple[Param, ...]],
) -> ParamAnswer:
    """PARAM_REQUEST_LIST, PARAM_REQUEST_READ or PARAM_SET ``m`` from client ``src`` (system,
    component).

    ``set_param(name, value)`` carries out a set of a :data:`SETTABLE` one and returns the new
    table, or raises :class:`gcs.errors.CommandError` (the value refused)."""
    if msgid == mav.MAVLINK_MSG_ID_PARAM_REQUEST_LIST:
        return ParamAnswer(tuple(value_message(params, i) for i in range(len(params))))
    name = param_name(m.param_id)
    index = m.param_index if msgid == mav.MAVLINK_MSG_ID_PARAM_REQUEST_READ else -1
    i = find(params, name, index)
    if i is None:
        return ParamAnswer(
            (refusal(src, name, index, mav.MAV_PARAM_ERROR_DOES_NOT_EXIST),), unknown=True
        )
    if msgid == mav.MAVLINK_MSG_ID_PARAM_SET:
        name, why, error = params[i].name, None, mav.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
        if name not in SETTABLE:
            why, error = f"{name} is read-only (GCS config)", mav.MAV_PARAM_ERROR_READ_ONLY
        elif not math.isfinite(m.param_value):
            why = f"{name}: not a finite number"
        else:
            try:
                params = set_param(name, float(m.param_value))
            except CommandError as exc:
                why = str(exc)
        if why is not None:
            return ParamAnswer((refusal(src, name, -1, error), value_message(params, i)), why)
    return ParamAnswer((value_message(params, i),))


def find(params: tuple[Param, ...], name: str, index: int = -1) -> int | None:
    """The index of a parameter by index (when in range) or by name; None when there is none."""
    if 0 <= index < len(params):
        return index
    for i, p in enumerate(params):
        if p.name == name:
            return i
    return None


__all__ = [
    "MIS_DONE_HOLD",
    "SETTABLE",
    "ParamAnswer",
    "answer",
    "find",
    "refusal",
    "value_message",
    "value_of",
    "vessel_params",
]
