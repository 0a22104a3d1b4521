"""What an OCEANO_TELEMETRY frame's status tells the core about a vessel.

The frame folds in what a HEARTBEAT and an OCEANO_PATH_ACK progress report would say (see
:mod:`dialect.telemetry_codec`): the core keeps the vessel's mode, arming and status as a
HEARTBEAT would set them (so the MAVLink output still speaks a HEARTBEAT for each vessel to
standard tools) and hands the path progress to the vessel's window uplink as a PATH_ACK. And
:func:`same_slot`: whether a vessel already keeps to its slot of a new plan.
"""

from __future__ import annotations

from dataclasses import replace

from dialect import messages as dm
from dialect._generated import oceano as mav

from .model import Vessel


def same_slot(acked: object, new: dm.LinkPlan) -> bool:
    """Whether a vessel that acknowledged plan message ``acked`` keeps to ``new`` already (all but the id)."""
    return isinstance(acked, dm.LinkPlan) and replace(acked, plan_id=new.plan_id) == new


def apply_status(v: Vessel, frame: dm.Telemetry, now_s: float) -> bool:
    """Take ``frame``'s status into ``v``; True when the path progress the core shows changed."""
    st = frame.status
    v.mode = st.mode
    v.armed = st.armed
    if st.failsafe:
        v.system_status = mav.MAV_STATE_CRITICAL
    else:
        v.system_status = mav.MAV_STATE_ACTIVE if st.armed else mav.MAV_STATE_STANDBY
    v.mav_type = mav.MAV_TYPE_SURFACE_BOAT  # an oceano vessel is a boat
    ack = frame.path_ack()
    if ack is None or v.path is None:
        return False
    before = (v.path.held_end, v.path.current_index)
    v.path.on_ack(ack, now_s)
    return (v.path.held_end, v.path.current_index) != before


__all__ = ["apply_status", "same_slot"]
