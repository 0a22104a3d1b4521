"""The oceano uplink as the boat takes it: origin, path windows, guidance, the link plan, join
windows.

:class:`OceanoUplink` decodes each of the four oceano uplink messages, checks it against what
the boat holds and answers it: OCEANO_PATH_WINDOW with a PATH_ACK (ACCEPTED, GAP, UNKNOWN_PATH
or INVALID, and what is held after it), the others with an OCEANO_ACK. A window's points are in
the reported frame and are moved into the physics frame before the helm loads them; a link
plan's times are stretched by ``link_time_scale`` before the transmitter keeps to its slots.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

import dialect as mav
from dialect.errors import DialectError
from dialect.messages import (
    WINDOW_NEW_PATH,
    Guidance,
    GuidanceMode,
    JoinWindow,
    LinkPlan,
    Origin,
    PathWindow,
    Result,
    UplinkAck,
)
from dialect.stream import Frame
from planner import GeoOrigin, PlannerError
from simulator.vehicle.config import VehicleConfig
from simulator.vehicle.helm import Helm
from simulator.vehicle.state import Following, ReportedFrame
from simulator.vehicle.telemetry import TelemetryStreams
from simulator.vehicle.transmitter import LinkSchedule, Transmitter

MSG_ORIGIN = mav.MAVLINK_MSG_ID_OCEANO_ORIGIN
MSG_GUIDANCE = mav.MAVLINK_MSG_ID_OCEANO_GUIDANCE
MSG_LINK_PLAN = mav.MAVLINK_MSG_ID_OCEANO_LINK_PLAN

MSG_JOIN_WINDOW = mav.MAVLINK_MSG_ID_OCEANO_JOIN_WINDOW

#: The messages :meth:`OceanoUplink.handle` takes.
UPLINK_MESSAGES = frozenset(
    {
        MSG_ORIGIN,
        mav.MAVLINK_MSG_ID_OCEANO_PATH_WINDOW,
        MSG_GUIDANCE,
        MSG_LINK_PLAN,
        MSG_JOIN_WINDOW,
    }
)


class OceanoUplink:
    """Handlers of the oceano uplink (see the module).

    Parameters
    ----------
    config : VehicleConfig
        ``gcs_sysid`` (whose origin broadcasts count) and ``link_time_scale``.
    helm : Helm
    frame : ReportedFrame
    schedule : LinkSchedule
        Where a new link plan goes.
    telemetry : TelemetryStreams
        Builds PATH_ACK; restarts its streams on a new plan.
    tx : Transmitter
    """

    def __init__(
        self,
        config: VehicleConfig,
        helm: Helm,
        frame: ReportedFrame,
        schedule: LinkSchedule,
        telemetry: TelemetryStreams,
        tx: Transmitter,
    ) -> None:
        self.config = config
        self.helm = helm
        self.frame = frame
        self.schedule = schedule
        self.telemetry = telemetry
        self.tx = tx

    def handle(self, ev: Frame, now_s: float) -> None:
        """One message of :data:`UPLINK_MESSAGES` (already addressed to this boat)."""
        msgid = ev.msgid
        if msgid == MSG_ORIGIN:
            self._on_origin(ev)
        elif msgid == mav.MAVLINK_MSG_ID_OCEANO_PATH_WINDOW:
            self._on_window(ev)
        elif msgid == MSG_GUIDANCE:
            self._on_guidance(ev, now_s)
        elif msgid == MSG_LINK_PLAN:
            self._on_link_plan(ev)
        elif msgid == MSG_JOIN_WINDOW:
            self._on_join_window(ev, now_s)

    def _ack(self, ev: Frame, msgid: int, ref: int, result: Result) -> None:
        self.tx.queue(UplinkAck(msgid, ref, result, ev.sysid, ev.compid).to_mavlink(), ack=True)

    def _path_ack(self, ev: Frame, result: Result) -> None:
        if result is Result.ACCEPTED and self.telemetry.folds_status:
            return  # the next telemetry frame's status answers it, in the boat's slot
        self.tx.queue(self.telemetry.path_ack(result, ev).to_mavlink(), ack=True)

    def _on_origin(self, ev: Frame) -> None:
        m = ev.message
        if m.target_system == 0 and ev.sysid != self.config.gcs_sysid:
            return  # another boat's report
        try:
            o = Origin.from_mavlink(m)
            self.frame.set_origin(GeoOrigin(o.lat_deg, o.lon_deg, o.alt_m), from_gcs=True)
        except (DialectError, PlannerError, ValueError):
            self._ack(ev, MSG_ORIGIN, 0, Result.INVALID)
            return
        self._ack(ev, MSG_ORIGIN, 0, Result.ACCEPTED)

    def _on_window(self, ev: Frame) -> None:
        try:
            w = PathWindow.from_mavlink(ev.message)
        except DialectError:
            self._path_ack(ev, Result.INVALID)
            return
        prog = self.helm.follower.progress
        held = (
            self.helm.following is Following.PATH
            and prog.path_id == w.path_id
            and prog.first_index >= 0
        )
        new = bool(w.flags & WINDOW_NEW_PATH)
        if not new:
            if not held:
                self._path_ack(ev, Result.UNKNOWN_PATH)
                return
            if w.first_index > prog.last_index + 1:
                self._path_ack(ev, Result.GAP)
                return
        pts = np.asarray(w.points, float)
        offset = self.frame.offset
        ok = self.helm.follow_window(
            w.path_id,
            w.first_index,
            pts[:, 0] + offset[0],
            pts[:, 1] + offset[1],
            pts[:, 2],
            new=new,
            last=w.last,
        )
        self._path_ack(ev, Result.ACCEPTED if ok else Result.INVALID)

    def _on_guidance(self, ev: Frame, now_s: float) -> None:
        try:
            gd = Guidance.from_mavlink(ev.message)
        except DialectError:
            self._ack(ev, MSG_GUIDANCE, 0, Result.INVALID)
            return
        if gd.mode is GuidanceMode.HOLD:
            self.helm.guidance_hold_station()
        elif gd.mode is GuidanceMode.DIRECT:
            if gd.speed_mps < 0:
                self._ack(ev, MSG_GUIDANCE, 0, Result.INVALID)
                return
            self.helm.guidance_direct(gd.speed_mps, gd.heading_rad, now_s + gd.valid_s)
        else:
            self.helm.guidance_path(
                (max(gd.speed_mps, 0.0), now_s + gd.valid_s) if gd.valid_s > 0 else None
            )
        self._ack(ev, MSG_GUIDANCE, 0, Result.ACCEPTED)

    def _on_link_plan(self, ev: Frame) -> None:
        try:
            plan = LinkPlan.from_mavlink(ev.message)
        except DialectError:
            if (
                ev.message.target_system != 0
            ):  # a plan for several vessels is not this one's to refuse
                self._ack(ev, MSG_LINK_PLAN, ev.message.plan_id, Result.INVALID)
            return
        if plan.target_system == 0 and ev.sysid != self.config.gcs_sysid:
            return  # only the GCS plans for several vessels
        plan = plan.for_vessel(
            self.tx.sysid
        )  # a plan for several vessels (a fleet that joins): our slot
        if plan is None:
            return
        ok = (
            plan.cycle_s > 0
            and plan.slot_len_s > 0
            and plan.sample_rate_hz > 0
            and plan.batch_len >= 1
            and plan.slot_start_s + plan.slot_len_s <= plan.cycle_s + 1e-9
            and plan.depth_slot_start_s + plan.depth_slot_len_s <= plan.cycle_s + 1e-9
        )
        if not ok:
            self._ack(ev, MSG_LINK_PLAN, plan.plan_id, Result.INVALID)
            return
        k = self.config.link_time_scale
        self.schedule.plan = replace(
            plan,
            cycle_s=plan.cycle_s * k,
            slot_start_s=plan.slot_start_s * k,
            slot_len_s=plan.slot_len_s * k,
            std_interval_s=plan.std_interval_s * k,
            depth_slot_start_s=plan.depth_slot_start_s * k,
            depth_slot_len_s=plan.depth_slot_len_s * k,
        )
        self.telemetry.restart_streams()
        if self.schedule.joining is not None:
            self.schedule.joining.slotted()
        self._ack(ev, MSG_LINK_PLAN, plan.plan_id, Result.ACCEPTED)

    def _on_join_window(self, ev: Frame, now_s: float) -> None:
        """Without a slot: ask in one of its minislots (with backoff); the HEARTBEAT is the
        request."""
        joining = self.schedule.joining
        if ev.sysid != self.config.gcs_sysid or joining is None:
            return
        try:
            w = JoinWindow.from_mavlink(ev.message)
        except DialectError:
            return
        if self.schedule.plan is not None:
            if self.tx.sysid not in w.released:
                return
            # The GCS released our slot (it did not hear us for long): another vessel may hold
            # it now. Drop it and ask again, from this window on.
            self.schedule.drop_plan("released")
        k = self.config.link_time_scale
        cycle_start = self.schedule.beacon_s
        if cycle_start is None or now_s - cycle_start > w.start_s * k:
            # This cycle's beacon was lost (the window follows it in the GCS's burst, and the
            # window's start is after the burst): the beacon ended as this frame began. Timing
            # from an older beacon put every request in the past (10 boats' in one cycle).
            cycle_start = now_s - self.tx.airtime_s(len(ev.raw)) * k
        if joining.window(w, cycle_start, now_s, k):
            # The request: the origin report while the GCS has not set one (then the GCS need
            # not send the origin it already holds), else the HEARTBEAT.
            self.tx.queue_request(self.telemetry.join_request())


__all__ = ["UPLINK_MESSAGES", "OceanoUplink"]
