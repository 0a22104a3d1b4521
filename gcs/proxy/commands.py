"""MAVLink commands a client sends a vessel, as the GCS's operator verbs or answers of its own.

:func:`translate` maps one COMMAND_LONG / COMMAND_INT / SET_MODE (or a guided MISSION_ITEM) to
what the proxy does with it: :class:`Answer` (answered by the GCS at once: a MAV_RESULT and the
messages asked for) or :class:`Operate` (an operator verb of :mod:`gcs.core.commands`, so the
same table that validates the Zenoh ``command`` queryable decides; how the command is then
answered, IN_PROGRESS until the boat's result or a mode change ACCEPTED at once, is in
:mod:`gcs.proxy.core`).
Mode numbers are ArduPilot Rover's (:class:`dialect.modes.RoverMode`). :func:`satisfied` says
when a vessel already shows what an :class:`Operate` asks, so that nothing need go up the radio.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import dialect as mav
from dialect.modes import RoverMode
from dialect.units import e7_to_deg

from .habits import PROTOCOL_VERSION_ID
from .telemetry import BUILDERS, VesselView

#: The modes a client may ask for (others are DENIED): what the boats fly.
MODES = {int(m): m.name for m in (RoverMode.HOLD, RoverMode.AUTO, RoverMode.GUIDED, RoverMode.RTL)}


@dataclass(frozen=True)
class Answer:
    """Answered by the GCS now: ``result``, then the messages ``follow_up`` (ids)."""

    result: int
    follow_up: tuple[int, ...] = ()


@dataclass(frozen=True)
class Operate:
    """An operator verb; done when the vessel shows ``mode``/``armed`` (None: not looked at)."""

    request: dict
    mode: int | None = None
    armed: bool | None = None
    radio_command: int | None = (
        None  # the uplink COMMAND_LONG whose COMMAND_ACK is the boat's result
    )


Translation = Answer | Operate
ToLocal = Callable[[float, float], tuple[float, float]]
#: Verbs that only set a state the vessel reports (mode, arming): met when it shows that state.
STATE_VERBS = frozenset({"mode", "arm", "start"})


def op_name(op: Operate) -> str:
    """A verb as a STATUSTEXT names it (``mode HOLD``, ``arm``, ``disarm``, ``goto``)."""
    r = op.request
    return (
        f"{r['verb']} {r['mode']}"
        if "mode" in r
        else ("disarm" if r.get("armed") is False else str(r["verb"]))
    )


def satisfied(v: VesselView, op: Operate, in_flight: list[Operate]) -> bool:
    """Whether ``v`` already shows what ``op`` asks and no operation ``in_flight`` for it may change
    that.

    ArduPilot answers an arm of an armed vehicle, or a change to its own mode, ACCEPTED at once:
    so does the proxy, instead of a radio round trip (2-3 s at 9.6 kbps) queued behind others."""
    if op.request["verb"] not in STATE_VERBS:
        return False
    if op.mode is not None and (v.mode != op.mode or any(o.mode is not None for o in in_flight)):
        return False
    return op.armed is None or (
        v.armed == op.armed and not any(o.armed is not None for o in in_flight)
    )


def _mode(vid: int, custom_mode: int) -> Translation:
    name = MODES.get(int(custom_mode)) if math.isfinite(custom_mode) else None
    if name is None:
        return Answer(mav.MAV_RESULT_DENIED)
    return Operate(
        {"verb": "mode", "vessel": vid, "mode": name},
        mode=int(custom_mode),
        radio_command=mav.MAV_CMD_DO_SET_MODE,
    )


def set_mode(vid: int, base_mode: int, custom_mode: int) -> Translation:
    """SET_MODE (the message): only custom (Rover) modes."""
    if not base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return Answer(mav.MAV_RESULT_DENIED)
    return _mode(vid, custom_mode)


def goto(vid: int, lat_deg: float, lon_deg: float, to_local: ToLocal) -> Translation:
    """A guided goto (DO_REPOSITION, or MISSION_ITEM with current=2): a planned path there, in
    AUTO."""
    if not (
        math.isfinite(lat_deg)
        and math.isfinite(lon_deg)
        and -90 <= lat_deg <= 90
        and -180 <= lon_deg <= 180
    ):
        return Answer(mav.MAV_RESULT_DENIED)
    x_m, y_m = to_local(float(lat_deg), float(lon_deg))
    return Operate(
        {"verb": "goto", "vessel": vid, "point": [x_m, y_m]},
        mode=int(RoverMode.AUTO),
        radio_command=mav.MAV_CMD_DO_SET_MODE,
    )


def translate(
    v: VesselView, command: int, p: tuple[float, ...], is_int: bool, to_local: ToLocal
) -> Translation:
    """One COMMAND_LONG (``is_int`` False) or COMMAND_INT (params 5, 6 as 1e-7 degrees) to ``v``.

    ``to_local(lat_deg, lon_deg) -> (x_m, y_m)``: the fleet's local ENU frame."""
    vid = v.vid
    if command == mav.MAV_CMD_COMPONENT_ARM_DISARM:
        armed = p[0] > 0.5
        return Operate(
            {"verb": "arm", "vessel": vid, "armed": armed},
            armed=armed,
            radio_command=mav.MAV_CMD_COMPONENT_ARM_DISARM,
        )
    if command == mav.MAV_CMD_DO_SET_MODE:
        return set_mode(vid, int(p[0]), p[1])
    if command == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
        return _mode(vid, int(RoverMode.RTL))
    if command == mav.MAV_CMD_MISSION_START:
        if v.armed:  # "start" is arm, then AUTO: one radio command, not two, when armed already
            return _mode(vid, int(RoverMode.AUTO))
        return Operate(
            {"verb": "start", "vessel": vid},
            mode=int(RoverMode.AUTO),
            armed=True,
            radio_command=mav.MAV_CMD_DO_SET_MODE,
        )
    if command == mav.MAV_CMD_DO_REPOSITION:
        lat, lon = (e7_to_deg(p[4]), e7_to_deg(p[5])) if is_int else (p[4], p[5])
        return goto(vid, lat, lon, to_local)
    if command == mav.MAV_CMD_GET_HOME_POSITION:
        return Answer(mav.MAV_RESULT_ACCEPTED, (mav.MAVLINK_MSG_ID_HOME_POSITION,))
    if command == mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
        return Answer(mav.MAV_RESULT_ACCEPTED, (mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION,))
    if command == mav.MAV_CMD_REQUEST_PROTOCOL_VERSION:
        return Answer(mav.MAV_RESULT_ACCEPTED, (PROTOCOL_VERSION_ID,))  # built by gcs.proxy.habits
    if command == mav.MAV_CMD_REQUEST_MESSAGE:
        msgid = int(p[0]) if math.isfinite(p[0]) else -1
        if msgid in BUILDERS:
            return Answer(mav.MAV_RESULT_ACCEPTED, (msgid,))
        return Answer(mav.MAV_RESULT_UNSUPPORTED)
    # The rest: the radio carries no such command to an oceano boat; refused as unsupported
    # rather than pretended (DO_CHANGE_SPEED is answered by the core, see gcs.proxy.habits).
    return Answer(mav.MAV_RESULT_UNSUPPORTED)


__all__ = [
    "MODES",
    "STATE_VERBS",
    "Answer",
    "Operate",
    "Translation",
    "goto",
    "op_name",
    "satisfied",
    "set_mode",
    "translate",
]
