"""The GCS protocol core: link bytes in, fused states and uplink frames out (sans-IO).

:class:`GcsCore` owns the fleet's picture and the channel's airtime. Transports hand it the
bytes they received (``receive``) and call ``tick`` often; both return :class:`Action` values
for the service to carry out: frames to send, payloads to publish, liveliness changes,
notices. Operator commands (``command``) take and return plain dicts. Nothing here touches a
socket, a clock or Zenoh, so every rule is testable on a simulated clock. One responsibility:
routing each input (a frame, a registry event, a timer, a command) to the part it concerns, and
keeping the tables of vessels and channels those parts share. The parts: one
:class:`~gcs.core.channel.Channel` per network and their plans (``replanner``, a
:class:`~gcs.core.replan.Replanner`), the payload builders (:mod:`gcs.core.payloads`), the path
checks (:mod:`gcs.core.paths`), the durable records (:mod:`gcs.core.durability`), the verbs
(:mod:`gcs.core.commands`, :mod:`gcs.core.verbs`), the signing keys (:mod:`gcs.core.keys`), the
GCS's turn on the air (:mod:`gcs.core.transmit`), a :class:`~gcs.core.mission.MissionUplink` per
vessel with a path.

The channel is time-divided (:mod:`gcs.core.linkplan`): each cycle starts with the GCS HEARTBEAT
beacon, followed by the GCS's uplink (origin, link plans, commands, sub-waypoint windows,
guidance, at most what the GCS slot holds), then every vessel's slot.

Standard vessels (stock autopilots, :mod:`gcs.standard`) share the registry, the fusion and
the payloads; their samples come in through :meth:`GcsCore.ingest_samples` rather than
frames, their link traffic is reserved as contention airtime in the plan, the uplink sends
them nothing (no origin, link plan or windows: they know no oceano dialect), and their
commands and mission windows leave the core as :class:`Drive` actions and a
:class:`gcs.standard.StandardMission` that the MAVSDK shell carries out.
"""

from __future__ import annotations

import dataclasses
import heapq
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

import dialect as mav
from dialect import messages as dm
from dialect.errors import DialectError
from dialect.modes import RoverMode
from dialect.stream import REJECTED_KINDS, BadKind, Encoder, Frame, FrameParser
from dialect.wrap import next_id, unwrap_boot_ms
from planner import Mission, PlannedPath, VehicleLimits, load_mission
from planner.errors import FileRefusedError, PlannerError
from planner.files import TRUSTED, FileAccess

from ..errors import OperatorFileError
from ..uplink import CommandUplink, PathUplink
from ..vessel_id import VesselIdError, describe, network_of, vessel_id
from . import downlink, durability, paths, verbs
from .channel import Channel
from .commands import CommandError, validate
from .fusion import Fusion, report_interval_s
from .keys import FleetKeys
from .linkplan import ChannelPlan
from .mission import MissionUplink, mission_type
from .model import Action, Alive, CoreConfig, Drive, Forget, Notice, Publish, Send, Vessel
from .payloads import Payloads
from .radio import RADIO_STATUS_ID, RadioHealth
from .records import ChannelRecord, VesselRecord
from .registry import (
    Registry,
    RegistryEvent,
    VesselFound,
    VesselGone,
    VesselLost,
)
from .replan import PlanTables, Replanner
from .transmit import GcsTransmitter, JoinSettings

if TYPE_CHECKING:
    from shapely.geometry import MultiPolygon, Polygon

MODE_AUTO, MODE_HOLD = int(RoverMode.AUTO), int(RoverMode.HOLD)
SLOT_CHECK_PERIOD_S = 1.0
#: A vessel heard for the first time is not declared lost for this many cycles while it waits for
#: its slot.
JOIN_GRACE_CYCLES = 10
#: The configuration of a core built without one (frozen: one instance serves every such core).
_DEFAULT_CONFIG = CoreConfig()


class GcsCore:
    """Sans-IO GCS: see the module docstring."""

    def __init__(
        self,
        config: CoreConfig = _DEFAULT_CONFIG,
        fusion: Fusion | None = None,
        signing_key: bytes | None = None,
        vessel_keys: Mapping[int, bytes] | None = None,
        wall: Callable[[], float] | None = None,
    ) -> None:
        self.config = config
        self._steps = config.steps  # of every plan the core makes: the telemetry it decodes
        self.registry = Registry(lost_after_s=config.lost_after_s, retain_s=config.retention_s)
        self.vessels: dict[int, Vessel] = {}
        self._parsers: dict[str, FrameParser] = {}
        # With a fleet key (or per-vessel keys) every uplink frame is signed (MAVLink 2 signing),
        # boats with the key refuse anything unsigned, signed with another key, or replayed, and
        # the GCS refuses the same of their telemetry (unless a link accepts unsigned frames).
        self.keys = FleetKeys(signing_key, vessel_keys, wall, config.max_lead_s)
        self._next_path_id = (
            1  # one counter for the fleet: a path id is never reused (gcs.records.store)
        )
        self._link_network: dict[str, int] = {}
        # One radio channel per network, each with its own time-division plan and cycle.
        self.channels: dict[int, Channel] = {}
        #: The channel plans (gcs.core.replan): told only the tables it plans from and what a plan
        #: changes.
        self.replanner = Replanner(
            PlanTables(
                lambda: self.config,
                self.vessels,
                self.registry,
                self.channels,
                self.channel,
                self._queue_plan,
                lambda n: self.dirty_channels.add(n),
            ),
            self._steps,
        )
        self.fusion = fusion or Fusion(
            standard_interval_s=report_interval_s(self.replanner.standard_rates_hz)
        )
        self._next_slot_check_s = -math.inf
        self.payloads = Payloads(config.fleet, config.origin)
        self._link_due: list[tuple[float, int]] = []  # heap of (next link report s, vessel id)
        self._pending: dict[int, list[dm.VesselSample]] = {}
        self.dirty: set[int] = set()  # vessels whose durable state changed (see gcs.records.store)
        self.dirty_channels: set[int] = set()  # networks whose plan or its acknowledgements did
        self._standard_seq: dict[int, int] = {}
        self.stats = {
            "frames": 0,
            "bad_frames": 0,
            "garbage_bytes": 0,
            "flood_bytes": 0,
            "samples": 0,
            "decode_errors": 0,
            "uplink_bytes": 0,
            "uplink_frames": 0,
            "beacons": 0,
            "uplink_failures": 0,
            "duplicates": 0,
            "duplicate_frames": 0,
            "vessels_forgotten": 0,
            "commands": 0,
            "command_errors": 0,
        }
        #: Frames refused before they reached the fleet's picture, by reason: no signature, a
        #: signature of no key we hold, a replay, a timestamp from the future, an unsigned frame
        #: from a vessel that signs, an id outside the roster, system 0 or 255.
        self.refused = {
            "unsigned": 0,
            "bad_signature": 0,
            "replay": 0,
            "future": 0,
            "downgrade": 0,
            "not_in_roster": 0,
            "reserved_sysid": 0,
        }
        self.radios = RadioHealth()  # RADIO_STATUS: the radios' reports, the uplink's gate
        self.transmitter = GcsTransmitter(
            self.registry, self.keys, config.timing, self.stats, self.radios
        )
        #: Reads the files commands name: trusted until a shell serving operators binds it
        #: (gcs.service.shell).
        self.files: FileAccess = TRUSTED
        #: Verbs served outside the core (``survey``: gcs.survey.SurveyDesk): name ->
        #: handler(args, now_s).
        self.verb_handlers: dict[
            str, Callable[[dict[str, Any], float], tuple[dict[str, Any], list[Action]]]
        ] = {}

    # -------------------------------------------------------------------- links
    def add_link(
        self, name: str, datagram: bool = True, network: int = 0, accept_unsigned: bool = False
    ) -> None:
        """A MAVLink link; its system ids are those of ``network`` (see :mod:`gcs.vessel_id`).

        When the GCS holds keys, the link's frames must be signed by the sending vessel's own
        key (the fleet key only for a vessel without one); ``accept_unsigned`` also takes
        unsigned frames (stock boats without signing), but never from a vessel that has signed
        before.
        """
        self._parsers[name] = FrameParser(
            datagram=datagram, verifier=self.keys.verifier(network, accept_unsigned)
        )
        self._link_network[name] = network

    def rekey(
        self,
        signing_key: bytes | None,
        vessel_keys: Mapping[int, bytes] | None = None,
        previous_key: bytes | None = None,
        previous_vessel_keys: Mapping[int, bytes] | None = None,
    ) -> None:
        """Hold new keys while running (a reload after ``oceano keys rotate`` or ``retire``): see
        :meth:`FleetKeys.rekey`, which raises ConfigError when signing would turn on or off."""
        self.keys.rekey(
            signing_key,
            vessel_keys,
            previous_key,
            previous_vessel_keys,
            [ch.encoder for ch in self.channels.values()],
        )

    @property
    def plan(self) -> ChannelPlan | None:
        """Network 0's channel plan (the only one of a single-channel fleet); see :attr:`plans`."""
        ch = self.channels.get(0)
        return None if ch is None else ch.plan

    @property
    def plans(self) -> dict[int, ChannelPlan]:
        """Each network's channel plan (a new dict: change plans through the core)."""
        return {n: ch.plan for n, ch in self.channels.items() if ch.plan is not None}

    def channel(self, network: int) -> Channel:
        """The channel of ``network`` (made on first use)."""
        ch = self.channels.get(network)
        if ch is None:
            # Signed on the clock the telemetry is judged by (``wall``; else the host's UTC).
            ch = self.channels[network] = Channel(
                network,
                Encoder(
                    dm.GCS_SYSTEM_ID,
                    dm.GCS_COMPONENT_ID,
                    signing_key=self.keys.encoder_key,
                    clock=self.keys.wall,
                ),
            )
        return ch

    def parser(self, link: str) -> FrameParser:
        if link not in self._parsers:
            self.add_link(link)
        return self._parsers[link]

    # ------------------------------------------------------------------ receive
    def receive(self, link: str, addr: object, data: bytes, now_s: float) -> list[Action]:
        """Bytes from a link (one datagram, or a serial read): :meth:`parse`, :meth:`handle`,
        :meth:`flush`."""
        return self.handle(link, addr, self.parse(link, data, addr, now_s), now_s) + self.flush()

    def parse(
        self, link: str, data: bytes, addr: object = None, now_s: float | None = None
    ) -> list[Frame]:
        """The verified frames in ``data``; bad and refused ones are counted (the service logs
        the good ones). With the sender's ``addr`` and ``now_s`` (s), a sender that keeps
        sending refused frames is held to one refusal a datagram (see :class:`FrameParser`)."""
        frames = []
        for event in self.parser(link).feed(data, addr, now_s):
            if isinstance(event, Frame):
                frames.append(event)
            elif event.kind in REJECTED_KINDS:
                self.refused[event.kind.value] += 1
            elif event.kind is BadKind.GARBAGE:
                self.stats["garbage_bytes"] += event.nbytes
            else:
                self.stats["bad_frames"] += 1
                if (
                    event.kind is BadKind.FLOOD
                ):  # the rest of a datagram past the parser's work bound
                    self.stats["flood_bytes"] += event.nbytes
        return frames

    def handle(self, link: str, addr: object, frames: list[Frame], now_s: float) -> list[Action]:
        """Process verified frames from one link; samples wait for :meth:`flush`."""
        actions: list[Action] = []
        nbytes = 0
        for frame in frames:
            nbytes += len(frame.raw)
            self._frame(link, addr, frame, now_s, self._pending, actions, nbytes)
        return actions

    def flush(self) -> list[Action]:
        """Fuse every sample handled since the last flush, all vessels in one vectorised pass.

        The service calls it once per event-loop iteration, after every datagram that was ready,
        so a burst from many vessels costs a few fleet steps rather than one step per sample.
        """
        actions = self.replanner.due()
        if not self._pending:
            return actions
        pending, self._pending = self._pending, {}
        return actions + self._fuse(pending)

    def ingest_samples(
        self,
        sysid: int,
        samples: list[dm.VesselSample],
        now_s: float,
        kind: str = "standard",
        link: str = "mavsdk",
        heartbeat: dict[str, Any] | None = None,
        network: int = 0,
    ) -> list[Action]:
        """Samples (and heartbeat facts) of a vessel that did not come in oceano frames.

        Registers system ``sysid`` of ``network`` (under the pseudo link ``link``) as a frame
        would, takes ``heartbeat`` (``mode``, ``armed``, ``system_status``, ``mav_type``), and
        queues the samples for the next :meth:`flush`. A boot clock that went back by more
        than 10 s restarts the vessel's estimate, as for oceano boats.
        """
        try:
            vid = vessel_id(network, sysid)
        except VesselIdError as exc:
            raise CommandError(str(exc)) from None
        if self.config.roster and vid not in self.config.roster:
            self.refused["not_in_roster"] += 1
            return []
        actions: list[Action] = []
        seq = self._standard_seq.get(vid, -1) + 1
        self._standard_seq[vid] = seq
        v = self.vessels.get(vid)
        if v is None:
            v = self.vessels[vid] = Vessel(vid, kind=kind)
        v.kind = kind
        self.fusion.set_kind(vid, kind)
        for ev in self.registry.seen(
            vid, dm.VESSEL_COMPONENT_ID, seq % 256, link, None, now_s, kind=kind
        ):
            actions.extend(self._registry_event(ev, now_s))
        if heartbeat:
            v.mode = heartbeat.get("mode", v.mode)
            v.armed = bool(heartbeat.get("armed", v.armed))
            v.system_status = heartbeat.get("system_status", v.system_status)
            v.mav_type = heartbeat.get("mav_type", v.mav_type)
        if samples:
            self._pending.setdefault(vid, []).extend(self._boot_clock(v, samples, actions))
        return actions + self.replanner.due()  # stock vessels come one at a time: plan now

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
            self.fusion.reset(v.vid)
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
        if f.sysid == dm.GCS_SYSTEM_ID or f.sysid == 0:
            self.refused["reserved_sysid"] += (
                1  # our own beacon echoed, another GCS, a broadcast id
            )
            return None
        vid = vessel_id(self._link_network.get(link, 0), f.sysid)  # system ids 1..254 here
        roster = self.config.roster
        if roster and vid not in roster:
            self.refused["not_in_roster"] += 1
            return None
        if not f.authenticated:
            v = self.vessels.get(vid)
            if v is not None and v.authenticated:
                # it signs: an unsigned frame in its name (on a link that accepts unsigned ones) is
                # forged
                self.refused["downgrade"] += 1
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
        msg = f.message
        msgid = f.msgid
        if msgid == RADIO_STATUS_ID:  # a radio's own report: never a vessel
            net = self._link_network.get(link, 0)
            report = self.radios.report(net, link, f.sysid, f.compid, msg, now_s)
            actions.append(Publish("radio", net, report))  # (vid: the network's number)
            return
        if msgid == mav.MAVLINK_MSG_ID_HEARTBEAT and msg.type == mav.MAV_TYPE_GCS and f.sysid != 0:
            return  # another GCS on the channel
        vid = self._admit(link, f)
        if vid is None:
            return
        self.stats["frames"] += 1
        for ev in self.registry.seen(vid, f.compid, f.seq, link, addr, now_s):
            actions.extend(self._registry_event(ev, now_s))
        v = self.vessels.get(vid)
        if v is None or not v.oceano:
            return  # a standard vessel's frames on an oceano link: MAVSDK reads its own link
        if f.authenticated:
            v.authenticated = True
        # Without keys a signature cannot be checked; it still makes the frames longer.
        if f.signed and not v.signs and (f.authenticated or self.parser(link).verifier is None):
            v.signs = True
            self.channel(v.network).ask_replan(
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
                self.channel(v.network).heard_in_slot(
                    v.sysid, v.plan_id_acked, nbytes, now_s
                )  # (restored: its phase)
                batch: Sequence[dm.VesselSample]
                if msgid == mav.MAVLINK_MSG_ID_OCEANO_TELEMETRY:
                    telemetry = dm.Telemetry.from_mavlink(msg, self._steps)
                    if downlink.apply_status(v, telemetry, now_s):
                        self.dirty.add(vid)
                    batch = telemetry.samples
                elif msgid == mav.MAVLINK_MSG_ID_OCEANO_SAMPLE_BATCH:
                    batch = dm.SampleBatch.from_mavlink(msg).samples
                else:
                    batch = (dm.VesselSample.from_mavlink(msg),)
                samples = self._boot_clock(v, batch, actions)
                pending.setdefault(vid, []).extend(samples)
                if v.ages is None:
                    v.ages = downlink.SampleAges(self.config.sample_age_window)
                v.ages.add(now_s, (s.t_s for s in samples))
            elif msgid == mav.MAVLINK_MSG_ID_OCEANO_DEPTH_CELLS:
                self._depth(v, msg, now_s, actions)
            elif msgid == mav.MAVLINK_MSG_ID_OCEANO_PATH_ACK:
                path_ack = dm.PathAck.from_mavlink(msg)
                if isinstance(v.path, PathUplink):  # an oceano vessel's path is a PathUplink
                    before = (v.path.held_end, v.path.current_index)
                    v.path.on_ack(path_ack, now_s)
                    if (v.path.held_end, v.path.current_index) != before:
                        self.dirty.add(vid)
            elif msgid == mav.MAVLINK_MSG_ID_OCEANO_ACK:
                ack = dm.UplinkAck.from_mavlink(msg)
                for item in v.setup:
                    if item.msgid == ack.msgid and item.ref == ack.ref:
                        item.done = True
                        self.dirty_channels.add(v.network)
                        v.origin_held |= ack.msgid == mav.MAVLINK_MSG_ID_OCEANO_ORIGIN
                        if ack.msgid == mav.MAVLINK_MSG_ID_OCEANO_LINK_PLAN:
                            v.plan_id_acked = ack.ref
                            v.plan_acked = item.message
                            v.plan_acked_s = now_s
                            self.registry.hold(vid, -math.inf)  # joined: it speaks every cycle now
                            if v.join_s is None:
                                v.join_s = round(now_s - self.registry.vessels[vid].first_seen_s, 3)
                v.setup = [i for i in v.setup if not i.done]
            elif msgid == mav.MAVLINK_MSG_ID_OCEANO_ORIGIN:
                origin = dm.Origin.from_mavlink(msg)
                if msg.target_system == 0 and not self._same_origin(origin):
                    self.transmitter.queue_origin(v, self.config.origin)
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
            self.stats["decode_errors"] += 1
            actions.append(Notice("warning", f"{v.name}: {exc}", vid))

    def _depth(self, v: Vessel, msg: Any, now_s: float, actions: list[Action]) -> None:
        """An OCEANO_DEPTH_CELLS frame of ``v`` (admitted and verified as any other frame): a
        :class:`Soundings` action, or a counted refusal (``v.depth["refused"]``, the core's
        ``depth_refused``) with a notice when its contents do not decode."""
        try:
            frame = dm.DepthCells.from_mavlink(msg)
        except DialectError as exc:
            v.depth["refused"] += 1
            self.stats["depth_refused"] = self.stats.get("depth_refused", 0) + 1
            actions.append(Notice("warning", f"{v.name}: depth frame refused: {exc}", v.vid))
            return
        self.stats["depth_frames"] = self.stats.get("depth_frames", 0) + 1
        actions.append(downlink.soundings(v, frame, now_s))

    def _fuse(self, pending: dict[int, list[dm.VesselSample]]) -> list[Action]:
        for vid, samples in pending.items():
            samples.sort(key=lambda s: s.time_boot_ms)
            self.vessels[vid].samples += len(samples)
            self.stats["samples"] += len(samples)
        states = self.fusion.fuse(pending)
        if not states:
            return []
        vessels = [self.vessels[s.vid] for s in states]
        for v, state in zip(vessels, states):
            v.fused = state
        return [
            Publish("state", v.vid, p)
            for v, p in zip(vessels, self.payloads.states(vessels, states))
        ]

    def _same_origin(self, o: dm.Origin) -> bool:
        ref = self.config.origin
        return abs(o.lat_deg - ref.lat_deg) < 1e-6 and abs(o.lon_deg - ref.lon_deg) < 1e-6

    # ----------------------------------------------------------------- registry
    def _registry_event(self, ev: RegistryEvent, now_s: float) -> list[Action]:
        if isinstance(ev, VesselFound):
            v = self.vessels.setdefault(ev.vid, Vessel(ev.vid))
            if not ev.again:  # new in the registry
                self.channel(v.network).members.add(ev.vid)
                # its first link report at the next tick, then a period after its own: the
                # reports of a fleet stay spread over the second instead of leaving in a burst
                heapq.heappush(self._link_due, (now_s, ev.vid))
            self.dirty.add(ev.vid)
            found = "found again" if ev.again else "found"
            ch = self.channel(v.network)
            if not v.oceano:
                out: list[Action] = [
                    Alive(ev.vid, True),
                    Notice("info", f"{v.kind} {v.name} {found}", ev.vid),
                ]
                if ch.plan_key != self.replanner.traffic_key(now_s, v.network):
                    ch.ask_replan(now_s)
                return out
            if v.commands is None:
                v.commands = CommandUplink(v.sysid, timing=self.config.timing)
            if not v.origin_held:  # (a restored vessel that acknowledged ours holds it)
                self.transmitter.queue_origin(v, self.config.origin)
            out = [Alive(ev.vid, True), Notice("info", f"{v.name} {found}", ev.vid)]
            # Joining: silent until its slot comes, not declared lost meanwhile; restored in its
            # slot (it holds it, and beats if it dropped it), it speaks every cycle: a silence is
            # one.
            held = ch.plan is not None and v.plan_id_acked == ch.plan.plan_id
            self.registry.hold(
                ev.vid,
                -math.inf
                if held
                else now_s
                + JOIN_GRACE_CYCLES * max(self.config.cycle_s, ch.plan.cycle_s if ch.plan else 0),
            )
            if ch.plan is None or ch.plan.slot_of(v.sysid) is None:
                # at the next flush or tick: a fleet appearing at once is planned once, not
                # once per vessel (a thousand replans of 250-vessel networks took a second)
                ch.ask_replan(now_s)
            elif not held:
                self._queue_plan(v)  # it kept its slot; it may have rebooted and forgotten it
            return out
        if isinstance(ev, VesselLost):
            # The slot stays reserved for a while: a vessel behind a lossy link comes back, and
            # re-planning the whole channel on every silence would make every vessel re-sync.
            return [
                Alive(ev.vid, False),
                Notice(
                    "warning", f"{describe(ev.vid)} lost: silent for {ev.silent_s:.1f} s", ev.vid
                ),
            ]
        if isinstance(ev, VesselGone):
            return self._forget(ev.vid, ev.silent_s, now_s)
        # The last kind of registry event: a DuplicateSysid.
        self.stats["duplicates"] += 1
        return [Notice("error", ev.detail, ev.vid)]

    def _forget(self, vid: int, silent_s: float, now_s: float) -> list[Action]:
        """A vessel silent for the retention time leaves the plan, the bus and the state DB.

        The path-id counter is the fleet's, so a vessel that comes back later gets a path id it
        has never held.
        """
        v = self.vessels.pop(vid, None)
        self.registry.forget(vid)
        self.fusion.forget(vid)
        self._pending.pop(vid, None)
        self._standard_seq.pop(vid, None)
        self.dirty.discard(vid)
        ch = self.channels.get(network_of(vid))
        if ch is not None:
            ch.members.discard(vid)
            if v is not None and ch.plan is not None:
                ch.ask_replan(now_s)
        self.stats["vessels_forgotten"] += 1
        return [
            Forget(vid),
            Notice(
                "warning",
                f"{describe(vid)} forgotten: silent for {silent_s:.0f} s "
                f"(retention {self.config.retention_s:g} s)",
                vid,
            ),
        ]

    def _heartbeat_in_slot(self, v: Vessel, now_s: float) -> None:
        """A HEARTBEAT from a vessel that holds its slot: it asks for one again (its telemetry
        folds the status in, so a vessel in its slot sends none). It gave its slot up after a
        silence of the GCS, or was told its slot was released: its plan goes again."""
        plan = self.channel(v.network).plan
        if (
            self.config.encoding != "telemetry"
            or plan is None
            or plan.slot_of(v.sysid) is None
            or v.plan_id_acked != plan.plan_id
            or now_s - v.plan_acked_s < plan.cycle_s
        ):
            return  # (a HEARTBEAT queued before the plan may follow its acknowledgement)
        v.plan_id_acked, v.plan_acked = None, None
        self.stats["rejoins"] = self.stats.get("rejoins", 0) + 1
        self._queue_plan(v)

    def _queue_plan(self, v: Vessel) -> None:
        self.transmitter.queue_plan(v, self.channel(v.network).plan)

    # --------------------------------------------------------------------- tick
    def tick(self, now_s: float) -> list[Action]:
        """Timers: lost vessels, each network's cycle (beacon and uplink), link statistics."""
        actions: list[Action] = []
        for ev in self.registry.tick(now_s):
            actions.extend(self._registry_event(ev, now_s))
        actions += self.replanner.due(now_s)
        planned = [ch for ch in self.channels.values() if ch.plan is not None]
        if planned and now_s >= self._next_slot_check_s:
            # Slots are released after tens of seconds of silence: a check a second is plenty.
            self._next_slot_check_s = now_s + SLOT_CHECK_PERIOD_S
            keep = self.config.release_slot_after_s
            for ch in [ch for ch in planned if ch.released(self.registry.vessels, now_s, keep)]:
                actions.extend(
                    self.replanner.pending(now_s, ch.network)
                )  # a vessel silent for long gives its slot back
        for ch in planned:
            if ch.cycle_due(now_s):
                if ch.cycles == 0 and ch.phase_adopted is not None:
                    actions.append(durability.resumed(ch))  # the first cycle of a restored plan
                if ch.replan_due is not None:  # the cycle sends the plan: make it current
                    actions.extend(self.replanner.pending(now_s, ch.network))
                    # This cycle runs on the new plan: the next beacon is its cycle away. (It was
                    # the old cycle's: at the 12-boat demo's 1 s -> 2 s switch the beacon came 1 s
                    # in, on top of the boats that had the new plan, so those that missed it kept
                    # a phase 1 s off, sent over the next beacons, and two were never heard.)
                    ch.restart_cycle()
                actions.extend(self._cycle(now_s, ch.network))
        # Link reports, each vessel a period after its last (a heap of due times: with a
        # thousand vessels a scan of all of them at every tick cost 5 % of a core).
        period = self.config.link_stats_period_s
        while self._link_due and self._link_due[0][0] <= now_s:
            _, vid = heapq.heappop(self._link_due)
            if vid not in self.vessels or vid not in self.registry.vessels:
                continue  # forgotten
            v = self.vessels[vid]
            payload = self.payloads.link(
                v,
                self.registry.vessels[vid],
                self.channel(v.network).plan,
                self.fusion.counts(vid),
                now_s,
            )
            actions.append(Publish("link", vid, payload))
            heapq.heappush(self._link_due, (now_s + period, vid))
        return actions

    def _cycle(self, now_s: float, network: int) -> list[Action]:
        ch = self.channels[network]
        records = self.registry.vessels
        plan = ch.plan
        # A lost vessel still gets the plan its slot moved to: it may be lost only because it
        # sends in the slot it had (into another vessel's, both unheard), and it can keep to
        # the new one only once it holds it (the 12-boat demo's cascade of lost vessels).
        vessels = [
            v
            for v in (self.vessels.get(vid) for vid in sorted(ch.members))
            if v is not None
            and v.oceano
            and records[v.vid].heard
            and (
                not records[v.vid].lost
                or (
                    plan is not None
                    and plan.slot_of(v.sysid) is not None
                    and v.plan_id_acked != plan.plan_id
                )
            )
        ]
        c = self.config
        return self.transmitter.cycle(
            now_s,
            ch,
            vessels,
            JoinSettings(self.replanner.join_minislot_s(ch.network), c.join_every_cycles),
        )

    # ----------------------------------------------------------------- payloads
    def state_payload(self, v: Vessel) -> dict[str, Any]:
        """The ``oceano.state/1`` payload of a vessel's latest fused state."""
        assert v.fused is not None
        return self.payloads.states([v], [v.fused])[0]

    # ------------------------------------------------------------------ missions
    def assign_path(
        self,
        vid: int,
        waypoints_xy_m: np.ndarray,
        *,
        closed: bool = False,
        limits: VehicleLimits | None = None,
        spacing_m: float | None = None,
        geofence: Polygon | MultiPolygon | None = None,
    ) -> list[Action]:
        """Plan ``waypoints_xy_m`` (local ENU) for a vessel and start uplinking it."""
        v = self.vessel(vid)
        return self._install(
            v,
            *paths.plan_waypoints(
                v,
                waypoints_xy_m,
                self.config,
                closed=closed,
                limits=limits,
                spacing_m=spacing_m,
                geofence=geofence,
            ),
        )

    def assign_mission_file(
        self, vid: int, mission_path: str, offset_m: tuple[float, float] = (0.0, 0.0)
    ) -> list[Action]:
        """Plan a mission file (TOML or GeoJSON) for a vessel, in the fleet's local frame."""
        v = self.vessel(vid)
        try:
            held = self.files.loaded("mission", mission_path)  # a Mission a reader read ahead
            mission = held if isinstance(held, Mission) else load_mission(mission_path, self.files)
        except FileRefusedError as exc:
            raise OperatorFileError(str(exc), "assign", "mission") from None
        except (PlannerError, OSError, ValueError) as exc:
            raise CommandError(f"mission {mission_path}: {exc}", "assign", "mission") from exc
        return self._install(
            v, *paths.plan_mission(v, mission, mission_path, self.config, offset_m)
        )

    def _install(self, v: Vessel, path: PlannedPath, note: str | None = None) -> list[Action]:
        points = paths.wire_points(path)
        pid = self._new_path_id(v)
        v.path = mission_type(v.kind).plan(v.sysid, pid, points, self.config.missions)
        self.dirty.add(v.vid)
        v.path_payload = self.payloads.path(v, path, pid, len(points))
        return [
            Publish("path", v.vid, v.path_payload),
            Notice(
                "info",
                f"{v.name}: path {pid}, {len(points)} sub-waypoints, "
                f"{path.length_m:.0f} m" + (f"; {note}" if note else ""),
                v.vid,
            ),
        ]

    def _new_path_id(self, v: Vessel) -> int:
        """A path id this vessel has never held: the fleet's counter, past the vessel's own."""
        pid = max(self._next_path_id, v.next_path_id)
        if (
            next_id(pid) == v.next_path_id
        ):  # over the wrap: 65535 is the id it holds, 1 comes after it
            pid = v.next_path_id
        self._next_path_id = v.next_path_id = next_id(pid)
        return pid

    def path_id_floor(self, floor: int) -> None:
        """Path ids below ``floor`` may be held by a boat (a previous run's): never hand them
        out."""
        self._next_path_id = max(self._next_path_id, int(floor))

    def vessel(self, vid: object) -> Vessel:
        if not isinstance(vid, int) or isinstance(vid, bool):
            raise CommandError(
                f"vessel={vid!r}: expected a vessel id (an integer: the system id on network 0)"
            )
        v = self.vessels.get(vid)
        if v is None:
            known = sorted(self.vessels) or "none yet"
            raise CommandError(f"vessel {vid} is not known (known: {known})")
        return v

    def start(self, vid: int) -> list[Action]:
        """Arm and switch to AUTO (queued; for a standard vessel, :class:`Drive` actions)."""
        v = self.vessel(vid)
        if not v.oceano:
            return [Drive(vid, "arm"), Drive(vid, "mode", MODE_AUTO)]
        assert v.commands is not None
        v.commands.submit(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        v.commands.submit(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MODE_AUTO)
        return []

    def set_mode(self, vid: int, mode: int) -> list[Action]:
        v = self.vessel(vid)
        if not v.oceano:
            return [Drive(vid, "mode", mode)]
        assert v.commands is not None
        v.commands.submit(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode)
        return []

    # ----------------------------------------------------------------- commands
    def command(
        self, request: dict[str, Any], now_s: float, files: FileAccess | None = None
    ) -> tuple[dict[str, Any], list[Action]]:
        """Run an operator command (``{"verb": ..., ...}``); raises :class:`CommandError`.

        The request is validated first (:func:`gcs.core.commands.validate`), and every verb plans
        what it changes before it changes anything: a refused command leaves the configuration,
        the plans and the missions as they were. ``files``: this command's reader
        (:mod:`gcs.operator.files`).
        """
        self.stats["commands"] += 1
        previous, self.files = self.files, files or self.files
        try:
            verb, args = validate(request)
            handler = self.verb_handlers.get(verb.name)
            if handler is not None:
                return handler(args, now_s)
            served = verbs.HANDLERS.get(verb.name)
            if served is None:
                raise CommandError(f"{verb.name}: not served by this GCS", verb.name, "verb")
            return served(self, args, now_s)
        except CommandError:
            self.stats["command_errors"] += 1
            raise
        finally:
            self.files = previous

    def status(self, now_s: float, vid: int | None = None) -> dict[str, Any]:
        """The fleet's status (one vessel's with ``vid``): vessels, plans, every counter."""
        plans = {
            str(n): {
                "plan_id": p.plan_id,
                "cycle_s": p.cycle_s,
                "rate_hz": p.rate_hz,
                "utilisation": round(p.utilisation, 3),
                "vessels": len(p.slots),
            }
            for n, p in sorted(self.plans.items())
        }
        vessels = self.vessels.values() if vid is None else [self.vessel(vid)]
        parsers = {name: p.stats.as_dict() for name, p in self._parsers.items()}
        self.stats["duplicate_frames"] = self.registry.duplicate_frames
        return {
            "vessels": [self.vessel_status(v, now_s) for v in vessels],
            "plan": plans.get("0"),
            "plans": plans,
            "stats": dict(self.stats),
            "refused": dict(self.refused),
            "links": parsers,
            "keys": self.keys.summary(self.vessels),
            "lost_after_s": self.registry.lost_after_s,
            "radios": self.radios.status(now_s),
        }

    def vessel_status(self, v: Vessel, now_s: float) -> dict[str, Any]:
        """One vessel's entry in :meth:`status`."""
        return self.payloads.status(v, self.registry.vessels.get(v.vid), now_s)

    # -------------------------------------------------------------- durability
    def snapshot(self, vids: Iterable[int]) -> list[VesselRecord]:
        """Durable records of these vessels (see :mod:`gcs.records.store`)."""
        return durability.snapshot(
            [self.vessels[vid] for vid in vids if vid in self.vessels], self.state_payload
        )

    def restore(
        self, records: Iterable[VesselRecord], channels: Iterable[ChannelRecord] = ()
    ) -> list[Action]:
        """Take back what a previous run stored: missions resume where the vessels had got to, each
        network's plan (:mod:`gcs.core.durability`) at the phase its boats keep (heard from the
        first tick)."""
        actions: list[Action] = []
        for r in records:
            v = self.vessels.setdefault(r.vid, Vessel(r.vid, kind=r.kind))
            self.path_id_floor(r.next_path_id)
            actions += durability.restore(v, r, self.config)
        for c in channels:
            actions += durability.restore_channel(
                self.channel(c.network), c, self.vessels, self.registry, self.config.origin
            )
        self.replanner.follow_cycle()
        return actions

    def take_dirty_channels(self) -> list[ChannelRecord]:
        """Durable records of the networks whose plan or its acknowledgements changed since the
        last call."""
        dirty, self.dirty_channels = self.dirty_channels, set()
        return durability.channel_records(self, sorted(dirty))

    def latest(self) -> Iterable[Publish]:
        """The latest state and path of every vessel (for a restart or a late console)."""
        for v in self.vessels.values():
            if v.fused is not None:
                yield Publish("state", v.vid, self.state_payload(v))
            if v.path_payload is not None:
                yield Publish("path", v.vid, v.path_payload)

    # ---------------------------------------------------------- for the service
    def stock_mission(self, vid: int) -> MissionUplink | None:
        """The mission of stock vessel ``vid`` (its MAVSDK shell flies it), or None."""
        v = self.vessels.get(vid)
        return v.path if v is not None and not v.oceano else None

    def has_mission(self, vid: int) -> bool:
        v = self.vessels.get(vid)
        return v is not None and v.path is not None

    def is_lost(self, vid: int) -> bool:
        """Whether vessel ``vid`` is silent (or not in the registry)."""
        rec = self.registry.vessels.get(vid)
        return rec.lost or not rec.heard if rec else True

    def mark_dirty(self, vids: Iterable[int]) -> None:
        """These vessels' durable state changed (their progress moved outside the core)."""
        self.dirty.update(vids)

    def mark_estimates_dirty(self) -> None:
        """Every vessel with an estimate is to be stored again (the service does so about once a
        second)."""
        self.dirty.update(s for s, v in self.vessels.items() if v.fused is not None)

    def take_dirty(self) -> set[int]:
        """The vessels whose durable state changed since the last call (give them back with
        :meth:`mark_dirty` if storing them failed)."""
        dirty, self.dirty = self.dirty, set()
        return dirty


__all__ = [
    "Action",
    "Alive",
    "CoreConfig",
    "Drive",
    "Forget",
    "GcsCore",
    "Notice",
    "Publish",
    "Send",
    "Vessel",
]
