"""The parameters the proxy shows for each vessel: a small documented set, answered at once.

The GCS does not hold a boat's whole parameter table (the radio could not carry one at
9.6 kbps), so a client sees what the GCS plans and links with, under ArduPilot's names where
there is one. All of them are answered from the GCS, so PARAM_REQUEST_LIST completes in one
burst:

============== ====== ==========================================================================
name           type   meaning
============== ====== ==========================================================================
SYSID_THISMAV  INT16  the vessel's system id on this endpoint (read-only)
FRAME_CLASS    INT8   2: boat (read-only)
CRUISE_SPEED   REAL32 the planner's cruise speed for the vessel (m/s, read-only: GCS config)
WP_SPEED       REAL32 the same speed, as ArduPilot Rover names it for missions (read-only)
TURN_MAX_G     REAL32 the planner's lateral acceleration limit (g, read-only)
OCN_RATE_HZ    REAL32 telemetry samples per second per vessel of the link plan (settable)
OCN_CYCLE_S    REAL32 the time-division cycle of the link plan (s, settable)
============== ====== ==========================================================================

The two ``OCN_`` parameters are fleet-wide: a PARAM_SET of one is the operator verb
``set_rates`` (validated by the verb table, then sent as a new link plan over the radio). A
PARAM_SET of a read-only one is refused honestly: the answer is PARAM_VALUE with the value
unchanged (what ArduPilot does for a refused set) and a STATUSTEXT saying why.
"""

from __future__ import annotations

from dataclasses import dataclass

from dialect._generated import oceano as mav

#: Parameters a PARAM_SET may change, and the verb argument each is.
SETTABLE = {"OCN_RATE_HZ": "rate_hz", "OCN_CYCLE_S": "cycle_s"}
G_MPS2 = 9.80665


@dataclass(frozen=True)
class Param:
    name: str
    value: float
    type: int = mav.MAV_PARAM_TYPE_REAL32


def vessel_params(sysid: int, speed_mps: float, lateral_accel_mps2: float, rate_hz: float,
                  cycle_s: float) -> tuple[Param, ...]:
    """The table of one vessel, in PARAM_VALUE index order."""
    return (Param("SYSID_THISMAV", float(sysid), mav.MAV_PARAM_TYPE_INT16),
            Param("FRAME_CLASS", 2.0, mav.MAV_PARAM_TYPE_INT8),
            Param("CRUISE_SPEED", float(speed_mps)),
            Param("WP_SPEED", float(speed_mps)),
            Param("TURN_MAX_G", float(lateral_accel_mps2) / G_MPS2),
            Param("OCN_RATE_HZ", float(rate_hz)),
            Param("OCN_CYCLE_S", float(cycle_s)))


def param_name(m) -> str:
    name = m.param_id if isinstance(m.param_id, str) else m.param_id.decode("ascii", "replace")
    return name.rstrip("\0")


def value_message(params: tuple[Param, ...], index: int) -> mav.MAVLink_param_value_message:
    p = params[index]
    return mav.MAVLink_param_value_message(p.name.encode("ascii"), p.value, p.type, len(params), index)


def find(params: tuple[Param, ...], name: str, index: int = -1) -> int | None:
    """The index of a parameter by index (when in range) or by name; None when there is none."""
    if 0 <= index < len(params):
        return index
    for i, p in enumerate(params):
        if p.name == name:
            return i
    return None


__all__ = ["Param", "SETTABLE", "find", "param_name", "value_message", "vessel_params"]
