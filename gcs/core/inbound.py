"""The core's inbound side: what the links and the MAVSDK shell bring in, into the fleet's picture.

:class:`Inbound` is a collaborator the :class:`~gcs.core.core.GcsCore` holds (``core.inbound``). It
holds the links (a :class:`~dialect.stream.FrameParser` per link, and the network each link's
system ids belong to) and the samples waiting for the core's next flush, and does three things
in order for each datagram: it counts what the parser refused or could not read (``parse``), it
admits a verified frame or refuses it before the registry sees it (reserved system ids, the
roster, an unsigned frame in the name of a vessel that signs), and it dispatches an admitted
frame by message id: the heartbeat's facts, samples on the vessel's boot clock, depth cells,
path and uplink acknowledgements, the origin a vessel holds, command results. Stock vessels'
samples come in here too (:meth:`Inbound.ingest`), registered as a frame would register them.

The seam: this side only *reads*; it never sends or plans. What a frame makes the core do on the
way out goes through what :class:`InboundTables` names (queue a plan or an origin, ask a network
to replan, mark durable state dirty, the registry's events), so the outbound cycle
(:mod:`gcs.core.outbound`) and the membership rules (:mod:`gcs.core.membership`) stay apart.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import dialect as mav
from dialect import messages as dm
from dialect.errors import DialectError
from dialect.stream import REJECTED_KINDS, BadKind, Frame, FrameParser
from dialect.wrap import unwrap_boot_ms

from ..uplink import PathUplink
from ..vessel_id import VesselIdError, vessel_id
from . import downlink
from .channel import Channel
from .commands import CommandError
from .fusion import Fusion
from .keys import FleetKeys
from .model import Action, CoreConfig, Notice, Publish, Vessel
from .radio import RADIO_STATUS_ID, RadioHealth
from .registry import Registry, RegistryEvent
from .transmit import GcsTransmitter


@dataclass(frozen=True)
class InboundTables:
    """What the inbound side may see and touch of the core: its tables and counters, its
    current configuration (an operator's ``set_rates`` replaces it), and what a frame makes the
    core do."""

    config: Callable[[], CoreConfig]
    vessels: dict[int, Vessel]
    registry: Registry
    #: The channel of a network, made on first use (:meth:`GcsCore.channel`).
    channel: Callable[[int], Channel]
    keys: FleetKeys
    fusion: Fusion
    radios: RadioHealth
    transmitter: GcsTransmitter
    stats: dict[str, int]
    refused: dict[str, int]
    #: Of every plan the core makes: the telemetry it decodes.
    steps: tuple[int, ...]
    #: What a registry event (a vessel found, lost, gone) makes the core do
    #: (:meth:`gcs.core.membership.Membership.event`).
    registry_event: Callable[[RegistryEvent, float], list[Action]]
    #: Queue a vessel's plan on the uplink.
    queue_plan: Callable[[Vessel], None]
    #: A vessel's durable state changed.
    vessel_changed: Callable[[int], None]
    #: A network's plan acknowledgements changed: its durable record is to be written again.
    channel_changed: Callable[[int], None]


class Inbound:
    """The links and the frames they bring (held by :class:`~gcs.core.core.GcsCore`)."""

    def __init__(self, tables: InboundTables) -> None:
        self._t = tables
        self.parsers: dict[str, FrameParser] = {}
        #: The network each link's system ids belong to (see :mod:`gcs.vessel_id`).
        self.link_network: dict[str, int] = {}
        self._pending: dict[int, list[dm.VesselSample]] = {}
        self._standard_seq: dict[int, int] = {}

    # -------------------------------------------------------------------- links
    def add_link(
        self, name: str, datagram: bool = True, network: int = 0, accept_unsigned: bool = False
    ) -> None:
        """A MAVLink link (see :meth:`gcs.core.core.GcsCore.add_link`)."""
        self.parsers[name] = FrameParser(
            datagram=datagram, verifier=self._t.keys.verifier(network, accept_unsigned)
        )
        self.link_network[name] = network

    def parser(self, link: str) -> FrameParser:
        if link not in self.parsers:
            self.add_link(link)
        return self.parsers[link]

    # ------------------------------------------------------------------ samples
    def take_pending(self) -> dict[int, list[dm.VesselSample]]:
        """The samples handled since the last call, by vessel id (for the core's flush)."""
        pending, self._pending = self._pending, {}
        return pending

    def forget(self, vid: int) -> None:
        """Vessel ``vid`` is forgotten: drop its waiting samples and its pseudo sequence."""
        self._pending.pop(vid, None)
        self._standard_seq.pop(vid, None)

    # ------------------------------------------------------------------ receive
    def parse(
        self, link: str, data: bytes, addr: object = None, now_s: float | None = None
    ) -> list[Frame]:
        """The verified frames in ``data``; bad and refused ones are counted (see
        :meth:`gcs.core.core.GcsCore.parse`)."""
        stats, refused = self._t.stats, self._t.refused
        frames = []
        for event in self.parser(link).feed(data, addr, now_s):
            if isinstance(event, Frame):
                frames.append(event)
            elif event.kind in REJECTED_KINDS:
                refused[event.kind.value] += 1
            elif event.kind is BadKind.GARBAGE:
                stats["garbage_bytes"] += event.nbytes
            else:
                stats["bad_frames"] += 1
                if (
                    event.kind is BadKind.FLOOD
                ):  # the rest of a datagram past the parser's work bound
                    stats["flood_bytes"] += event.nbytes
        return frames

    def handle(self, link: str, addr: object, frames: list[Frame], now_s: float) -> list[Action]:
        """Process verified frames from one link; samples wait for :meth:`take_pending`."""
        actions: list[Action] = []
        nbytes = 0
        for frame in frames:
            nbytes += len(frame.raw)
            self._frame(link, addr, frame, now_s, self._pending, actions, nbytes)
        return actions

    def ingest(
        self,
        sysid: int,
        samples: list[dm.VesselSample],
        now_s: float,
        kind: str,
        link: str,
        heartbeat: dict[str, Any] | None,
        network: int,
    ) -> list[Action]:
        """Samples of a vessel that did not come in oceano frames (see
        :meth:`gcs.core.core.GcsCore.ingest_samples`)."""
        t = self._t
        try:
            vid = vessel_id(network, sysid)
        except VesselIdError as exc:
            raise CommandError(str(exc)) from None
        if t.config().roster and vid not in t.config().roster:
            t.refused["not_in_roster"] += 1
            return []
        actions: list[Action] = []
        seq = self._standard_seq.get(vid, -1) + 1
        self._standard_seq[vid] = seq
        v = t.vessels.get(vid)
        if v is None:
            v = t.vessels[vid] = Vessel(vid, kind=kind)
        v.kind = kind
        t.fusion.set_kind(vid, kind)
        for ev in t.registry.seen(
            vid, dm.VESSEL_COMPONENT_ID, seq % 256, link, None, now_s, kind=kind
        ):
            actions.extend(t.registry_event(ev, now_s))
        if heartbeat:
            v.mode = heartbeat.get("mode", v.mode)
            v.armed = bool(heartbeat.get("armed", v.armed))
            v.system_status = heartbeat.get("system_status", v.system_status)
            v.mav_type = heartbeat.get("mav_type", v.mav_type)
        if samples:
            self._pending.setdefault(vid, []).extend(self._boot_clock(v, samples, actions))
        return actions

    def _boot_clock(
        self, v: Vessel, samples: Sequence[dm.VesselSample], actions: list[Action]
    ) -> list[dm.VesselSample]:
        """``samples`` on ``v``'s boot clock unwrapped past 2**32 ms
        (:func:`dialect.wrap.unwrap_boot_ms`): over the wrap (49.7 days) the estimate goes on; a
        clock that went back (a reboot) restarts it."""
        times, v.last_boot_ms, rebooted = unwrap_boot_ms(
            [s.time_boot_ms for s in samples], v.last_boot_ms
        )
        if rebooted:
            self._t.fusion.reset(v.vid)
            actions.append(
                Notice("warning", f"{v.name} clock went back: estimate restarted", v.vid)
            )
        return [
            s if s.time_boot_ms == t else dataclasses.replace(s, time_boot_ms=t)
            for s, t in zip(samples, times)
        ]

    def _admit(self, link: str, f: Frame) -> int | None:
        """The vessel id of a verified frame, or None (counted) when it may not join the fleet.

        Before the registry sees it: a refused frame gets no slot, no state, no stored row, and
        does not move the address the vessel's uplink goes to.
        """
        refused = self._t.refused
        if f.sysid == dm.GCS_SYSTEM_ID or f.sysid == 0:
            refused["reserved_sysid"] += 1  # our own beacon echoed, another GCS, a broadcast id
            return None
        vid = vessel_id(self.link_network.get(link, 0), f.sysid)  # system ids 1..254 here
        roster = self._t.config().roster
        if roster and vid not in roster:
            refused["not_in_roster"] += 1
            return None
        if not f.authenticated:
            v = self._t.vessels.get(vid)
            if v is not None and v.authenticated:
                # it signs: an unsigned frame in its name (on a link that accepts unsigned ones) is
                # forged
                refused["downgrade"] += 1
                return None
        return vid

    def _frame(
        self,
        link: str,
        addr: object,
        f: Frame,
        now_s: float,
        pending: dict[int, list[dm.VesselSample]],
        actions: list[Action],
        nbytes: int = 0,
    ) -> None:
        t = self._t
        msg = f.message
        msgid = f.msgid
        if msgid == RADIO_STATUS_ID:  # a radio's own report: never a vessel
            net = self.link_network.get(link, 0)
            report = t.radios.report(net, link, f.sysid, f.compid, msg, now_s)
            actions.append(Publish("radio", net, report))  # (vid: the network's number)
            return
        if msgid == mav.MAVLINK_MSG_ID_HEARTBEAT and msg.type == mav.MAV_TYPE_GCS and f.sysid != 0:
            return  # another GCS on the channel
        vid = self._admit(link, f)
        if vid is None:
            return
        t.stats["frames"] += 1
        for ev in t.registry.seen(vid, f.compid, f.seq, link, addr, now_s):
            actions.extend(t.registry_event(ev, now_s))
        v = t.vessels.get(vid)
        if v is None or not v.oceano:
            return  # a standard vessel's frames on an oceano link: MAVSDK reads its own link
        if f.authenticated:
            v.authenticated = True
        # Without keys a signature cannot be checked; it still makes the frames longer.
        if f.signed and not v.signs and (f.authenticated or self.parser(link).verifier is None):
            v.signs = True
            t.channel(v.network).ask_replan(
                now_s
            )  # its frames are longer than its slot was planned for
        try:
            if msgid == mav.MAVLINK_MSG_ID_HEARTBEAT:
                v.mode = msg.custom_mode
                v.armed = bool(msg.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
                v.system_status = msg.system_status
                v.mav_type = msg.type
                self._heartbeat_in_slot(v, now_s)
            elif msgid in (
                mav.MAVLINK_MSG_ID_OCEANO_SAMPLE,
                mav.MAVLINK_MSG_ID_OCEANO_SAMPLE_BATCH,
                mav.MAVLINK_MSG_ID_OCEANO_TELEMETRY,
            ):
                t.channel(v.network).heard_in_slot(
                    v.sysid, v.plan_id_acked, nbytes, now_s
                )  # (restored: its phase)
                v.telemetry_s = now_s
                batch: Sequence[dm.VesselSample]
                if msgid == mav.MAVLINK_MSG_ID_OCEANO_TELEMETRY:
                    telemetry = dm.Telemetry.from_mavlink(msg, t.steps)
                    if downlink.apply_status(v, telemetry, now_s):
                        t.vessel_changed(vid)
                    batch = telemetry.samples
                elif msgid == mav.MAVLINK_MSG_ID_OCEANO_SAMPLE_BATCH:
                    batch = dm.SampleBatch.from_mavlink(msg).samples
                else:
                    batch = (dm.VesselSample.from_mavlink(msg),)
                samples = self._boot_clock(v, batch, actions)
                pending.setdefault(vid, []).extend(samples)
                if v.ages is None:
                    v.ages = downlink.SampleAges(t.config().sample_age_window)
                v.ages.add(now_s, (s.t_s for s in samples))
            elif msgid == mav.MAVLINK_MSG_ID_OCEANO_DEPTH_CELLS:
                self._depth(v, msg, now_s, actions)
            elif msgid == mav.MAVLINK_MSG_ID_OCEANO_PATH_ACK:
                path_ack = dm.PathAck.from_mavlink(msg)
                if isinstance(v.path, PathUplink):  # an oceano vessel's path is a PathUplink
                    before = (v.path.held_end, v.path.current_index)
                    v.path.on_ack(path_ack, now_s)
                    if (v.path.held_end, v.path.current_index) != before:
                        t.vessel_changed(vid)
            elif msgid == mav.MAVLINK_MSG_ID_OCEANO_ACK:
                ack = dm.UplinkAck.from_mavlink(msg)
                for item in v.setup:
                    if item.msgid == ack.msgid and item.ref == ack.ref:
                        item.done = True
                        t.channel_changed(v.network)
                        v.origin_held |= ack.msgid == mav.MAVLINK_MSG_ID_OCEANO_ORIGIN
                        if ack.msgid == mav.MAVLINK_MSG_ID_OCEANO_LINK_PLAN:
                            v.plan_id_acked = ack.ref
                            v.plan_acked = item.message
                            v.plan_acked_s = now_s
                            t.registry.hold(vid, -math.inf)  # joined: it speaks every cycle now
                            if v.join_s is None:
                                v.join_s = round(now_s - t.registry.vessels[vid].first_seen_s, 3)
                v.setup = [i for i in v.setup if not i.done]
            elif msgid == mav.MAVLINK_MSG_ID_OCEANO_ORIGIN:
                origin = dm.Origin.from_mavlink(msg)
                if msg.target_system == 0 and not self._same_origin(origin):
                    t.transmitter.queue_origin(v, t.config().origin)
                elif msg.target_system == 0:  # it holds ours already: one setup frame less to send
                    v.origin_held = True
                    v.setup = [i for i in v.setup if i.msgid != mav.MAVLINK_MSG_ID_OCEANO_ORIGIN]
            elif msgid == mav.MAVLINK_MSG_ID_COMMAND_ACK:
                if (
                    v.commands is not None
                    and v.commands.on_ack(msg.command, msg.result)
                    and msg.result != mav.MAV_RESULT_ACCEPTED
                ):
                    actions.append(
                        Notice(
                            "warning",
                            f"{v.name} refused command {msg.command}: result {msg.result}",
                            vid,
                        )
                    )
            elif msgid == mav.MAVLINK_MSG_ID_MISSION_ITEM_REACHED:
                v.reached = max(v.reached, msg.seq)
        except DialectError as exc:
            v.bad_decode += 1
            t.stats["decode_errors"] += 1
            actions.append(Notice("warning", f"{v.name}: {exc}", vid))

    def _depth(self, v: Vessel, msg: Any, now_s: float, actions: list[Action]) -> None:
        """An OCEANO_DEPTH_CELLS frame of ``v`` (admitted and verified as any other frame): a
        :class:`Soundings` action, or a counted refusal (``v.depth["refused"]``, the core's
        ``depth_refused``) with a notice when its contents do not decode."""
        stats = self._t.stats
        try:
            frame = dm.DepthCells.from_mavlink(msg)
        except DialectError as exc:
            v.depth["refused"] += 1
            stats["depth_refused"] = stats.get("depth_refused", 0) + 1
            actions.append(Notice("warning", f"{v.name}: depth frame refused: {exc}", v.vid))
            return
        stats["depth_frames"] = stats.get("depth_frames", 0) + 1
        actions.append(downlink.soundings(v, frame, now_s))

    def _same_origin(self, o: dm.Origin) -> bool:
        ref = self._t.config().origin
        return abs(o.lat_deg - ref.lat_deg) < 1e-6 and abs(o.lon_deg - ref.lon_deg) < 1e-6

    def _heartbeat_in_slot(self, v: Vessel, now_s: float) -> None:
        """A HEARTBEAT from a vessel that holds its slot: it asks for one again (its telemetry
        folds the status in, so a vessel in its slot sends none). It gave its slot up after a
        silence of the GCS, or was told its slot was released: its plan goes again. One whose
        telemetry came since its last HEARTBEAT still holds its slot: it beats for its radio's
        report (a SiK radio reports after HEARTBEATs, :mod:`simulator.vehicle.radioflow`)."""
        beat_before, v.heartbeat_s = v.heartbeat_s, now_s
        plan = self._t.channel(v.network).plan
        if (
            self._t.config().encoding != "telemetry"
            or plan is None
            or plan.slot_of(v.sysid) is None
            or v.plan_id_acked != plan.plan_id
            or now_s - v.plan_acked_s < plan.cycle_s
            or v.telemetry_s > beat_before  # telemetry since its last: a beat for its radio
        ):
            return  # (a HEARTBEAT queued before the plan may follow its acknowledgement)
        v.plan_id_acked, v.plan_acked = None, None
        self._t.stats["rejoins"] = self._t.stats.get("rejoins", 0) + 1
        self._t.queue_plan(v)
