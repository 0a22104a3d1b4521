"""The GCS protocol core: link bytes in, fused states and uplink frames out (sans-IO).

:class:`GcsCore` owns the fleet's picture and the channel's airtime. Transports hand it the
bytes they received (``receive``) and call ``tick`` often; both return :class:`Action` values
for the service to carry out: frames to send, payloads to publish, liveliness changes,
notices. Operator commands (``command``) take and return plain dicts. Nothing here touches a
socket, a clock or Zenoh, so every rule is testable on a simulated clock.

The channel is time-divided (:mod:`gcs.linkplan`): each cycle starts with the GCS HEARTBEAT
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

import functools
import heapq
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from dialect import messages as dm
from dialect._generated import oceano as mav
from dialect.errors import DialectError
from dialect.modes import RoverMode, mode_name
from dialect.signing import SignatureVerifier
from dialect.stream import REJECTED_KINDS, BadFrame, BadKind, Encoder, Frame, FrameParser
from planner import GeoOrigin, VehicleLimits, load_mission, plan_path
from planner.errors import PlannerError

from ._display import display_rows
from .commands import MAX_OFFSET_M, CommandError, validate
from .fusion import FusedState, Fusion
from .linkplan import ChannelPlan, LinkPlanError, VesselTraffic, plan_channel
from .registry import DuplicateSysid, Registry, VesselFound, VesselGone, VesselLost
from .uplink import CommandUplink, PathUplink, UplinkTiming
from .vessel_id import STRIDE, VesselIdError, describe, vessel_id

SCHEMA_STATE = "oceano.state/1"
SCHEMA_PATH = "oceano.path/1"
SCHEMA_LINK = "oceano.link/1"
MODE_AUTO, MODE_HOLD = int(RoverMode.AUTO), int(RoverMode.HOLD)
SLOT_CHECK_PERIOD_S = 1.0
REPLAN_MIN_INTERVAL_S = 0.25
MIN_FRAME_BYTES = 12  # a MAVLink 2 frame with a one-byte payload: below this the GCS slot is full
#: A vessel is lost after this many of its network's cycles of silence at the least: a plan that
#: lengthens the cycle lengthens the lost timeout with it, so a slow cycle never reads as loss.
LOST_CYCLES = 2.5
#: The dialect codes positions within ±20 971.51 m of the origin: a planned point outside is refused.
MAX_POSITION_M = 20_971.0


# ------------------------------------------------------------------------------ actions
@dataclass(frozen=True)
class Send:
    link: str
    addr: object
    data: bytes


@dataclass(frozen=True)
class Publish:
    what: str  # "state" | "path" | "link"
    vid: int  # vessel id (gcs.vessel_id)
    payload: dict


@dataclass(frozen=True)
class Alive:
    vid: int
    alive: bool


@dataclass(frozen=True)
class Drive:
    """An operation for a standard vessel's MAVSDK shell: ``arm``, or ``mode`` (arg: Rover custom mode)."""

    vid: int
    op: str
    arg: int = 0


@dataclass(frozen=True)
class Forget:
    """A vessel silent for the retention time: drop its bus keys and stored rows."""

    vid: int


@dataclass(frozen=True)
class Notice:
    level: str  # "info" | "warning" | "error"
    text: str
    vid: int | None = None


Action = Send | Publish | Alive | Notice | Drive | Forget


@dataclass(frozen=True)
class CoreConfig:
    """Tuning of the core; every time is seconds, every distance metres."""

    fleet: str = "default"
    origin: GeoOrigin = GeoOrigin(57.0525, 9.9270, 0.0)
    lost_after_s: float = 3.0
    baud: int = 9600
    rate_hz: float = 5.0
    cycle_s: float = 1.0
    uplink_reserve: float = 0.15
    spacing_m: float = 2.0
    window_points: int = 20
    lookahead_points: int = 30
    limits: VehicleLimits = VehicleLimits()
    timing: UplinkTiming = UplinkTiming()
    link_stats_period_s: float = 1.0
    release_slot_after_s: float = 30.0
    join_distance_m: float = 5.0
    #: Stream traffic reserved per standard vessel (B/s); None: priced by
    #: :func:`dialect.budget.standard_boat` at the rates the GCS sets (``standard_rates_hz``).
    standard_bytes_per_s: float | None = None
    standard_rates_hz: tuple[tuple[str, float], ...] = ()  # () = dialect.budget.REDUCED_STREAM_HZ
    standard_window_items: int = 8
    standard_refill_items: int = 2
    standard_every: int = 10  # a mission item every N sub-waypoints on a straight
    #: Admission: the fleet's vessel ids (empty: anyone who passes the signature check).
    roster: frozenset[int] = frozenset()
    retention_s: float = 600.0  # a vessel silent this long is forgotten (plan, bus, state DB)
    max_lead_s: float = 10.0  # how far a signed telemetry timestamp may lead the wall clock
    max_path_m: float = 50_000.0  # an operator's path, at most (m)
    max_points: int = 50_000  # sub-waypoints of one path, at most
    geofence: object = None  # shapely (Multi)Polygon in the local frame: paths must stay inside


@dataclass
class Acked:
    """An uplink message retried until an OCEANO_ACK names its id and reference."""

    message: object
    msgid: int
    ref: int
    sent_at: float = -math.inf
    retries: int = 0
    done: bool = False


@dataclass
class Vessel:
    """One vessel as the core knows it, keyed by its vessel id (:mod:`gcs.vessel_id`)."""

    vid: int
    kind: str = "oceano"
    mode: int | None = None
    armed: bool = False
    system_status: int = 0
    mav_type: int = 0
    fused: FusedState | None = None
    samples: int = 0
    setup: list[Acked] = field(default_factory=list)
    commands: CommandUplink | None = None
    path: PathUplink | None = None
    path_payload: dict | None = None
    next_path_id: int = 1
    plan_id_acked: int = -1
    reached: int = -1
    bad_decode: int = 0
    last_boot_ms: int = -1
    signs: bool = False  # it signs its telemetry: its slot must hold the 13 signature bytes
    authenticated: bool = False  # a frame of it passed the signature check: unsigned ones are refused

    @property
    def sysid(self) -> int:
        """MAVLink system id on the vessel's network (the target of its uplink frames)."""
        return self.vid % STRIDE

    @property
    def network(self) -> int:
        return self.vid // STRIDE

    @property
    def name(self) -> str:
        return describe(self.vid)


class GcsCore:
    """Sans-IO GCS: see the module docstring."""

    def __init__(self, config: CoreConfig = CoreConfig(), fusion: Fusion | None = None,
                 signing_key: bytes | None = None, vessel_keys: Mapping[int, bytes] | None = None,
                 wall: Callable[[], float] | None = None) -> None:
        self.config = config
        self.registry = Registry(lost_after_s=config.lost_after_s, retain_s=config.retention_s)
        self.fusion = fusion or Fusion()
        self.vessels: dict[int, Vessel] = {}
        self._parsers: dict[str, FrameParser] = {}
        # With a fleet key (or per-vessel keys) every uplink frame is signed (MAVLink 2 signing),
        # boats with the key refuse anything unsigned, signed with another key, or replayed, and
        # the GCS refuses the same of their telemetry (unless a link accepts unsigned frames).
        # ``wall`` (Unix s) bounds how far a signed timestamp may lead and how old a new stream
        # may start; without it (a simulated clock) only the order within a stream is checked.
        self._signing_key = signing_key
        self._vessel_keys = dict(vessel_keys or {})
        self._wall = wall
        self._next_path_id = 1  # one counter for the fleet: a path id is never reused (gcs.store)
        self._encoders: dict[int, Encoder] = {}  # per network: each channel sees its own sequence
        self._link_network: dict[str, int] = {}
        # One radio channel per network, each with its own time-division plan and cycle.
        self.plans: dict[int, ChannelPlan] = {}
        self._plan_ids: dict[int, int] = {}
        self._plan_keys: dict[int, tuple] = {}
        self._next_cycle_s: dict[int, float] = {}
        self._rr: dict[int, int] = {}  # round-robin start of each network's uplink
        self._next_slot_check_s = -math.inf
        self._replan_due: dict[int, float] = {}  # network -> time of the latest reason to replan
        self._last_replan_s: dict[int, float] = {}
        self._members: dict[int, set[int]] = {}  # network -> vessel ids in the registry
        self._link_due: list[tuple[float, int]] = []  # heap of (next link report s, vessel id)
        self._pending: dict[int, list[dm.VesselSample]] = {}
        self.dirty: set[int] = set()  # vessels whose durable state changed (see gcs.store)
        self._standard_seq: dict[int, int] = {}
        self.stats = {"frames": 0, "bad_frames": 0, "garbage_bytes": 0, "flood_bytes": 0, "samples": 0, "decode_errors": 0,
                      "uplink_bytes": 0, "uplink_frames": 0, "beacons": 0, "uplink_failures": 0, "duplicates": 0,
                      "duplicate_frames": 0, "vessels_forgotten": 0, "commands": 0, "command_errors": 0}
        #: Frames refused before they reached the fleet's picture, by reason: no signature, a
        #: signature of no key we hold, a replay, a timestamp from the future, an unsigned frame
        #: from a vessel that signs, an id outside the roster, system 0 or 255.
        self.refused = {"unsigned": 0, "bad_signature": 0, "replay": 0, "future": 0, "downgrade": 0,
                        "not_in_roster": 0, "reserved_sysid": 0}

    # -------------------------------------------------------------------- links
    def add_link(self, name: str, datagram: bool = True, network: int = 0, accept_unsigned: bool = False) -> None:
        """A MAVLink link; its system ids are those of ``network`` (see :mod:`gcs.vessel_id`).

        When the GCS holds keys, the link's frames must be signed by the fleet key or the
        sending vessel's own key; ``accept_unsigned`` also takes unsigned frames (stock boats
        without signing), but never from a vessel that has signed before.
        """
        self._parsers[name] = FrameParser(datagram=datagram, verifier=self._verifier(network, accept_unsigned))
        self._link_network[name] = network

    def _verifier(self, network: int, accept_unsigned: bool) -> SignatureVerifier | None:
        fleet = () if self._signing_key is None else (self._signing_key,)
        keys: dict[int | None, tuple[bytes, ...]] = {None: fleet}
        for vid, key in self._vessel_keys.items():
            if vid // STRIDE == network:
                keys[vid % STRIDE] = (key, *fleet)
        if not any(keys.values()):
            return None
        return SignatureVerifier(keys, accept_unsigned=accept_unsigned, clock=self._wall,
                                 max_lead_s=self.config.max_lead_s)

    def verifying(self, link: str) -> bool:
        """Whether ``link``'s frames are checked against keys."""
        return self.parser(link).verifier is not None

    @property
    def plan(self) -> ChannelPlan | None:
        """Network 0's channel plan (the only one of a single-channel fleet); see :attr:`plans`."""
        return self.plans.get(0)

    def _encoder(self, network: int) -> Encoder:
        enc = self._encoders.get(network)
        if enc is None:
            key = self._signing_key
            if key is None and self._vessel_keys:
                key = next(iter(self._vessel_keys.values()))  # replaced per frame (key_for)
            enc = self._encoders[network] = Encoder(dm.GCS_SYSTEM_ID, dm.GCS_COMPONENT_ID, signing_key=key)
        return enc

    def key_for(self, vid: int) -> bytes | None:
        """The key that signs frames for vessel ``vid``: its own, else the fleet's."""
        return self._vessel_keys.get(vid, self._signing_key)

    def _encode_for(self, v: Vessel, message) -> bytes:
        return self._encoder(v.network).encode(message, key=self.key_for(v.vid))

    def parser(self, link: str) -> FrameParser:
        if link not in self._parsers:
            self.add_link(link)
        return self._parsers[link]

    # ------------------------------------------------------------------ receive
    def receive(self, link: str, addr: object, data: bytes, now_s: float) -> list[Action]:
        """Bytes from a link (one datagram, or a serial read): :meth:`parse`, :meth:`handle`, :meth:`flush`."""
        return self.handle(link, addr, self.parse(link, data), now_s) + self.flush()

    def parse(self, link: str, data: bytes) -> list[Frame]:
        """The verified frames in ``data``; bad and refused ones are counted (the service logs
        the good ones)."""
        frames = []
        for event in self.parser(link).feed(data):
            if isinstance(event, Frame):
                frames.append(event)
            elif event.kind in REJECTED_KINDS:
                self.refused[event.kind.value] += 1
            elif event.kind is BadKind.GARBAGE:
                self.stats["garbage_bytes"] += event.nbytes
            else:
                self.stats["bad_frames"] += 1
                if event.kind is BadKind.FLOOD:  # the rest of a datagram past the parser's work bound
                    self.stats["flood_bytes"] += event.nbytes
        return frames

    def handle(self, link: str, addr: object, frames: list[Frame], now_s: float) -> list[Action]:
        """Process verified frames from one link; samples wait for :meth:`flush`."""
        actions: list[Action] = []
        for frame in frames:
            self._frame(link, addr, frame, now_s, self._pending, actions)
        return actions

    def flush(self) -> list[Action]:
        """Fuse every sample handled since the last flush, all vessels in one vectorised pass.

        The service calls it once per event-loop iteration, after every datagram that was ready,
        so a burst from many vessels costs a few fleet steps rather than one step per sample.
        """
        actions = self._due_replans()
        if not self._pending:
            return actions
        pending, self._pending = self._pending, {}
        return actions + self._fuse(pending)

    def _due_replans(self, now_s: float | None = None) -> list[Action]:
        """Replan the networks that asked for it, each at most every :data:`REPLAN_MIN_INTERVAL_S`.

        A plan goes out in its network's next cycle, so planning more often than a few times a
        cycle changes nothing on the air; a fleet found at once (a thousand vessels within a
        second) then costs a few replans, not one per vessel. ``now_s`` None (a flush): the time
        of the request.
        """
        actions: list[Action] = []
        for network, asked_s in list(self._replan_due.items()):
            t = asked_s if now_s is None else max(now_s, asked_s)
            if t - self._last_replan_s.get(network, -math.inf) >= REPLAN_MIN_INTERVAL_S:
                actions += self._replan_pending(t, network)
        return actions

    def _replan_pending(self, now_s: float, network: int) -> list[Action]:
        self._replan_due.pop(network, None)
        self._last_replan_s[network] = now_s
        return self._replan(now_s, network)

    @property
    def standard_rates_hz(self) -> tuple[tuple[str, float], ...]:
        from dialect.budget import REDUCED_STREAM_HZ

        return self.config.standard_rates_hz or REDUCED_STREAM_HZ

    @property
    def standard_bytes_per_s(self) -> float:
        """Stream traffic one standard vessel puts on the channel (B/s)."""
        if self.config.standard_bytes_per_s is None:
            from dialect.budget import LinkParams, standard_boat

            self.config = replace(self.config, standard_bytes_per_s=standard_boat(
                LinkParams(baud=self.config.baud), self.standard_rates_hz).bytes_per_boat_s)
        return self.config.standard_bytes_per_s

    def ingest_samples(self, sysid: int, samples: list[dm.VesselSample], now_s: float, kind: str = "standard",
                       link: str = "mavsdk", heartbeat: dict | None = None, network: int = 0) -> list[Action]:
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
        for ev in self.registry.seen(vid, dm.VESSEL_COMPONENT_ID, seq % 256, link, None, now_s, kind=kind):
            actions.extend(self._registry_event(ev, now_s))
        if heartbeat:
            v.mode = heartbeat.get("mode", v.mode)
            v.armed = bool(heartbeat.get("armed", v.armed))
            v.system_status = heartbeat.get("system_status", v.system_status)
            v.mav_type = heartbeat.get("mav_type", v.mav_type)
        if samples:
            first = min(s.time_boot_ms for s in samples)
            if v.last_boot_ms >= 0 and first + 10_000 < v.last_boot_ms:
                self.fusion.reset(vid)
                actions.append(Notice("warning", f"{v.name} clock went back: estimate restarted", vid))
            v.last_boot_ms = max(s.time_boot_ms for s in samples)
            self._pending.setdefault(vid, []).extend(samples)
        return actions + self._due_replans()  # stock vessels come one at a time: plan now

    def _admit(self, link: str, f: Frame) -> int | None:
        """The vessel id of a verified frame, or None (counted) when it may not join the fleet.

        Before the registry sees it: a refused frame gets no slot, no state, no stored row, and
        does not move the address the vessel's uplink goes to.
        """
        if f.sysid == dm.GCS_SYSTEM_ID or f.sysid == 0:
            self.refused["reserved_sysid"] += 1  # our own beacon echoed, another GCS, a broadcast id
            return None
        vid = self._link_network.get(link, 0) * STRIDE + f.sysid  # system ids 1..254 here
        roster = self.config.roster
        if roster and vid not in roster:
            self.refused["not_in_roster"] += 1
            return None
        if not f.authenticated:
            v = self.vessels.get(vid)
            if v is not None and v.authenticated:
                # it signs: an unsigned frame in its name (on a link that accepts unsigned ones) is forged
                self.refused["downgrade"] += 1
                return None
        return vid

    def _frame(self, link: str, addr: object, f: Frame, now_s: float, pending: dict, actions: list) -> None:
        msg = f.message
        msgid = f.msgid
        if msgid == mav.MAVLINK_MSG_ID_HEARTBEAT and msg.type == mav.MAV_TYPE_GCS and f.sysid != 0:
            return  # another GCS on the channel
        vid = self._admit(link, f)
        if vid is None:
            return
        self.stats["frames"] += 1
        for ev in self.registry.seen(vid, f.compid, f.seq, link, addr, now_s):
            actions.extend(self._registry_event(ev, now_s))
        v = self.vessels.get(vid)
        if v is None or v.kind != "oceano":
            return  # a standard vessel's frames on an oceano link: MAVSDK reads its own link
        if f.authenticated:
            v.authenticated = True
        # Without keys a signature cannot be checked; it still makes the frames longer.
        if f.signed and not v.signs and (f.authenticated or not self.verifying(link)):
            v.signs = True
            self._replan_due[v.network] = now_s  # its frames are longer than its slot was planned for
        try:
            if msgid == mav.MAVLINK_MSG_ID_HEARTBEAT:
                v.mode = msg.custom_mode
                v.armed = bool(msg.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
                v.system_status = msg.system_status
                v.mav_type = msg.type
            elif msgid in (mav.MAVLINK_MSG_ID_OCEANO_SAMPLE, mav.MAVLINK_MSG_ID_OCEANO_SAMPLE_BATCH):
                value = dm.from_mavlink(msg)
                samples = value.samples if isinstance(value, dm.SampleBatch) else (value,)
                first = samples[0].time_boot_ms
                if v.last_boot_ms >= 0 and first + 10_000 < v.last_boot_ms:
                    self.fusion.reset(vid)  # the vessel rebooted: its clock started again
                    actions.append(Notice("warning", f"{v.name} clock went back: estimate restarted", vid))
                v.last_boot_ms = samples[-1].time_boot_ms
                pending.setdefault(vid, []).extend(samples)
            elif msgid == mav.MAVLINK_MSG_ID_OCEANO_PATH_ACK:
                ack = dm.PathAck.from_mavlink(msg)
                if v.path is not None:
                    before = (v.path.held_end, v.path.current_index)
                    v.path.on_ack(ack, now_s)
                    if (v.path.held_end, v.path.current_index) != before:
                        self.dirty.add(vid)
            elif msgid == mav.MAVLINK_MSG_ID_OCEANO_ACK:
                ack = dm.UplinkAck.from_mavlink(msg)
                for item in v.setup:
                    if item.msgid == ack.msgid and item.ref == ack.ref:
                        item.done = True
                        if ack.msgid == mav.MAVLINK_MSG_ID_OCEANO_LINK_PLAN:
                            v.plan_id_acked = ack.ref
                v.setup = [i for i in v.setup if not i.done]
            elif msgid == mav.MAVLINK_MSG_ID_OCEANO_ORIGIN:
                origin = dm.Origin.from_mavlink(msg)
                if msg.target_system == 0 and not self._same_origin(origin):
                    self._queue_origin(v)
            elif msgid == mav.MAVLINK_MSG_ID_COMMAND_ACK:
                if v.commands is not None and v.commands.on_ack(msg.command, msg.result):
                    if msg.result != mav.MAV_RESULT_ACCEPTED:
                        actions.append(Notice("warning", f"{v.name} refused command {msg.command}: "
                                                         f"result {msg.result}", vid))
            elif msgid == mav.MAVLINK_MSG_ID_MISSION_ITEM_REACHED:
                v.reached = max(v.reached, msg.seq)
        except DialectError as exc:
            v.bad_decode += 1
            self.stats["decode_errors"] += 1
            actions.append(Notice("warning", f"{v.name}: {exc}", vid))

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
        return [Publish("state", v.vid, p) for v, p in zip(vessels, self._state_payloads(vessels, states))]

    def _same_origin(self, o: dm.Origin) -> bool:
        ref = self.config.origin
        return abs(o.lat_deg - ref.lat_deg) < 1e-6 and abs(o.lon_deg - ref.lon_deg) < 1e-6

    # ----------------------------------------------------------------- registry
    def _registry_event(self, ev, now_s: float) -> list[Action]:
        if isinstance(ev, VesselFound):
            v = self.vessels.setdefault(ev.vid, Vessel(ev.vid))
            if not ev.again:  # new in the registry
                self._members.setdefault(v.network, set()).add(ev.vid)
                # its first link report at the next tick, then a period after its own: the
                # reports of a fleet stay spread over the second instead of leaving in a burst
                heapq.heappush(self._link_due, (now_s, ev.vid))
            self.dirty.add(ev.vid)
            found = "found again" if ev.again else "found"
            if v.kind != "oceano":
                out = [Alive(ev.vid, True), Notice("info", f"{v.kind} {v.name} {found}", ev.vid)]
                if self._plan_keys.get(v.network) != self._traffic_key(now_s, v.network):
                    self._replan_due[v.network] = now_s
                return out
            if v.commands is None:
                v.commands = CommandUplink(v.sysid, timing=self.config.timing)
            self._queue_origin(v)
            out: list[Action] = [Alive(ev.vid, True), Notice("info", f"{v.name} {found}", ev.vid)]
            plan = self.plans.get(v.network)
            if plan is None or plan.slot_of(v.sysid) is None:
                # at the next flush or tick: a fleet appearing at once is planned once, not
                # once per vessel (a thousand replans of 250-vessel networks took a second)
                self._replan_due[v.network] = now_s
            else:
                self._queue_plan(v)  # it kept its slot; it may have rebooted and forgotten it
            return out
        if isinstance(ev, VesselLost):
            # The slot stays reserved for a while: a vessel behind a lossy link comes back, and
            # re-planning the whole channel on every silence would make every vessel re-sync.
            return [Alive(ev.vid, False),
                    Notice("warning", f"{describe(ev.vid)} lost: silent for {ev.silent_s:.1f} s", ev.vid)]
        if isinstance(ev, VesselGone):
            return self._forget(ev.vid, ev.silent_s, now_s)
        if isinstance(ev, DuplicateSysid):
            self.stats["duplicates"] += 1
            return [Notice("error", ev.detail, ev.vid)]
        return []

    def _forget(self, vid: int, silent_s: float, now_s: float) -> list[Action]:
        """A vessel silent for the retention time leaves the plan, the bus and the state DB.

        The path-id counter is the fleet's, so a vessel that comes back later gets a path id it
        has never held.
        """
        v = self.vessels.pop(vid, None)
        self.registry.forget(vid)
        self.fusion.reset(vid)
        self._pending.pop(vid, None)
        self._standard_seq.pop(vid, None)
        self.dirty.discard(vid)
        network = vid // STRIDE
        self._members.get(network, set()).discard(vid)
        if v is not None and network in self.plans:
            self._replan_due[network] = now_s
        self.stats["vessels_forgotten"] += 1
        return [Forget(vid), Notice("warning", f"{describe(vid)} forgotten: silent for {silent_s:.0f} s "
                                               f"(retention {self.config.retention_s:g} s)", vid)]

    def _queue_origin(self, v: Vessel) -> None:
        if any(i.msgid == mav.MAVLINK_MSG_ID_OCEANO_ORIGIN for i in v.setup):
            return
        o = self.config.origin
        v.setup.append(Acked(dm.Origin(o.lat_deg, o.lon_deg, o.alt_m, v.sysid, dm.VESSEL_COMPONENT_ID),
                             mav.MAVLINK_MSG_ID_OCEANO_ORIGIN, 0))

    def _queue_plan(self, v: Vessel) -> None:
        plan = self.plans.get(v.network)
        if plan is None or plan.slot_of(v.sysid) is None:
            return
        v.setup = [i for i in v.setup if i.msgid != mav.MAVLINK_MSG_ID_OCEANO_LINK_PLAN]
        v.setup.append(Acked(plan.message_for(v.sysid), mav.MAVLINK_MSG_ID_OCEANO_LINK_PLAN, plan.plan_id))

    def _traffic(self, now_s: float, network: int | None = None) -> dict[int, list[VesselTraffic]]:
        """Per network (or of one), the vessels that hold a slot: those heard within
        ``release_slot_after_s``."""
        keep = self.config.release_slot_after_s
        out: dict[int, list[VesselTraffic]] = {}
        records = self.registry.vessels
        vids = records if network is None else self._members.get(network, ())
        for vid in sorted(v for v in vids if now_s - records[v].last_seen_s <= keep):
            net, sysid = divmod(vid, STRIDE)
            v = self.vessels.get(vid)
            if v is not None and v.kind != "oceano":
                out.setdefault(net, []).append(VesselTraffic(sysid, "standard", self.standard_bytes_per_s))
            else:
                out.setdefault(net, []).append(VesselTraffic(sysid))
        return out

    def _slot_released(self, now_s: float, network: int) -> bool:
        """Whether a vessel of ``network``'s plan has been silent for ``release_slot_after_s``.

        Vessels that join are replanned for when they are found; leaving is the only change
        this looks for, without building the traffic of the whole fleet (1 ms a second).
        """
        keep = self.config.release_slot_after_s
        records = self.registry.vessels
        base = network * STRIDE
        for sysid, _ in self._plan_keys.get(network, ()):
            r = records.get(base + sysid)
            if r is None or now_s - r.last_seen_s > keep:
                return True
        return False

    def _traffic_key(self, now_s: float, network: int) -> tuple:
        return tuple((t.sysid, t.kind) for t in self._traffic(now_s, network).get(network, []))

    def _network_signs(self, network: int, active: list[VesselTraffic]) -> bool:
        """One slot length for every vessel of the network: signed if any of them signs."""
        return any(v is not None and v.signs for v in (self.vessels.get(network * STRIDE + t.sysid)
                                                       for t in active if t.kind == "oceano"))

    def _replan(self, now_s: float, network: int) -> list[Action]:
        active = self._traffic(now_s, network).get(network, [])
        self._plan_keys[network] = tuple((t.sysid, t.kind) for t in active)
        plan_id = self._plan_ids[network] = self._plan_ids.get(network, 0) % 65535 + 1
        where = f" on network {network}" if network else ""
        try:
            # One slot length for every vessel of the network: signed if any of them signs.
            signed = self._network_signs(network, active)
            plan = plan_channel(active, baud=self.config.baud, rate_hz=self.config.rate_hz,
                                cycle_s=self.config.cycle_s, uplink_reserve=self.config.uplink_reserve,
                                signed=signed, plan_id=plan_id)
        except LinkPlanError as exc:
            return [Notice("error", f"{exc}{where}")]
        self.plans[network] = plan
        # The lost timeout follows the longest cycle (a vessel speaks once a cycle).
        self.registry.lost_after_s = max(self.config.lost_after_s,
                                         LOST_CYCLES * max(p.cycle_s for p in self.plans.values()))
        self._next_cycle_s.setdefault(network, now_s)
        for slot in plan.slots:
            self._queue_plan(self.vessels[network * STRIDE + slot.sysid])
        std = len(active) - len(plan.slots)
        return [Notice("info", f"link plan {plan.plan_id}{where}: {len(plan.slots)} vessels"
                               + (f" and {std} standard ({plan.contention_s:.2f} s contention)" if std else "")
                               + f", {plan.rate_hz:g} Hz, "
                               f"{plan.cycle_s:g} s cycle, {plan.utilisation:.0%} of the channel"
                               + (f" ({'; '.join(plan.notes)})" if plan.notes else ""))]

    # --------------------------------------------------------------------- tick
    def tick(self, now_s: float) -> list[Action]:
        """Timers: lost vessels, each network's cycle (beacon and uplink), link statistics."""
        actions: list[Action] = []
        for ev in self.registry.tick(now_s):
            actions.extend(self._registry_event(ev, now_s))
        actions += self._due_replans(now_s)
        if self.plans and now_s >= self._next_slot_check_s:
            # Slots are released after tens of seconds of silence: a check a second is plenty.
            self._next_slot_check_s = now_s + SLOT_CHECK_PERIOD_S
            for network in [n for n in self.plans if self._slot_released(now_s, n)]:
                actions.extend(self._replan_pending(now_s, network))  # a vessel silent for long gives its slot back
        for network, plan in self.plans.items():
            due = self._next_cycle_s.get(network)
            if due is not None and now_s >= due:
                # Keep the cycle's phase; skip whole cycles if the caller was late.
                missed = math.floor((now_s - due) / plan.cycle_s)
                self._next_cycle_s[network] = due + (missed + 1) * plan.cycle_s
                if network in self._replan_due:  # the cycle sends the plan: make it current
                    actions.extend(self._replan_pending(now_s, network))
                actions.extend(self._cycle(now_s, network))
        # Link reports, each vessel a period after its last (a heap of due times: with a
        # thousand vessels a scan of all of them at every tick cost 5 % of a core).
        period = self.config.link_stats_period_s
        while self._link_due and self._link_due[0][0] <= now_s:
            _, vid = heapq.heappop(self._link_due)
            if vid not in self.vessels or vid not in self.registry.vessels:
                continue  # forgotten
            actions.append(Publish("link", vid, self.link_payload(self.vessels[vid], now_s)))
            heapq.heappush(self._link_due, (now_s + period, vid))
        return actions

    def _destinations(self, network: int) -> list[tuple[str, object]]:
        seen: dict[tuple[str, str], tuple[str, object]] = {}
        records = self.registry.vessels
        for vid in self._members.get(network, ()):
            r = records[vid]
            if r.kind == "oceano" and not r.lost:
                seen.setdefault((r.link, repr(r.addr)), (r.link, r.addr))
        return list(seen.values())

    def _send_to(self, v: Vessel, data: bytes) -> Send | None:
        rec = self.registry.vessels.get(v.vid)
        if rec is None:
            return None
        self.stats["uplink_bytes"] += len(data)
        self.stats["uplink_frames"] += 1
        return Send(rec.link, rec.addr, data)

    def _cycle(self, now_s: float, network: int) -> list[Action]:
        plan = self.plans[network]
        actions: list[Action] = []
        heartbeat = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0,
                                                  mav.MAV_STATE_ACTIVE, 3)
        budget = plan.uplink_bytes_per_cycle
        bps = plan.bytes_per_s
        records = self.registry.vessels
        vessels = [v for v in (self.vessels.get(vid) for vid in sorted(self._members.get(network, ()))
                               if not records[vid].lost) if v is not None and v.kind == "oceano"]
        self.stats["beacons"] += 1
        if self._signing_key is None and self._vessel_keys:
            # No fleet key: each boat holds only its own, so the beacon goes once per vessel,
            # signed for it; the extra beacons come out of the GCS's uplink slot.
            for i, v in enumerate(vessels):
                beacon = self._encode_for(v, heartbeat)
                budget -= len(beacon) if i else 0
                actions.append(Send(records[v.vid].link, records[v.vid].addr, beacon))
        else:
            beacon = self._encoder(network).encode(heartbeat)
            for link, addr in self._destinations(network):
                actions.append(Send(link, addr, beacon))
        if not vessels:
            return actions
        # Round robin, one frame per vessel per pass, until the slot is full or nobody has anything.
        rr = self._rr.get(network, 0)
        start = rr % len(vessels)
        self._rr[network] = rr + 1
        order = vessels[start:] + vessels[:start]
        progress = True
        while progress and budget >= MIN_FRAME_BYTES:
            progress = False
            for v in order:
                frame, events = self._next_uplink(v, now_s, budget, bps)
                for e in events:
                    self.stats["uplink_failures"] += 1
                    actions.append(Notice("warning", f"{v.name}: {e.what}", v.vid))
                if frame is None:
                    continue
                budget -= len(frame)
                send = self._send_to(v, frame)
                if send is not None:
                    actions.append(send)
                progress = True
                if budget < MIN_FRAME_BYTES:
                    break
        return actions

    def _next_uplink(self, v: Vessel, now_s: float, budget: int, bps: float) -> tuple[bytes | None, list]:
        plan = self.plans.get(v.network)
        cycle = plan.cycle_s if plan else self.config.cycle_s
        timing = self.config.timing
        encoder = self._encoder(v.network)
        for item in v.setup:
            if now_s - item.sent_at >= timing.timeout(cycle, 0.05):
                if encoder.max_frame_len(item.msgid) > budget:
                    return None, []  # checked before encoding: an unsent frame must not take a seq
                data = encoder.encode(item.message, key=self.key_for(v.vid))
                item.sent_at = now_s
                item.retries += 1
                return data, []
        if plan is not None and v.plan_id_acked != plan.plan_id:
            # Until the vessel keeps to its slot the channel is contended: only the setup goes.
            return None, []
        if v.commands is not None:
            msg, events = v.commands.next_frame(now_s, cycle, 0.05)
            if msg is not None:
                return encoder.encode(msg, key=self.key_for(v.vid)), events
            if events:
                return None, events
        origin_pending = any(i.msgid == mav.MAVLINK_MSG_ID_OCEANO_ORIGIN for i in v.setup)
        if v.path is not None and not origin_pending:  # local points mean nothing without our origin
            window, events = v.path.next_frame(now_s, cycle, 128 / bps)
            if window is not None:
                return encoder.encode(window, key=self.key_for(v.vid)), events
            return None, events
        return None, []

    # ----------------------------------------------------------------- payloads
    def state_payload(self, v: Vessel) -> dict:
        """The ``oceano.state/1`` payload of a vessel's latest fused state."""
        assert v.fused is not None
        return self._state_payloads([v], [v.fused])[0]

    def _state_payloads(self, vessels: list[Vessel], states: list[FusedState]) -> list[dict]:
        """One ``oceano.state/1`` payload per state (of ``vessels[i]``), rounded for display.

        The numbers of all states are rounded and converted together (a flush publishes
        thousands a second; per value, ``round`` was a third of a payload's cost).
        """
        rows = display_rows(np.array(states, dtype=float), self._geo).tolist()
        fleet = self.config.fleet
        out = []
        for v, s, (t, x, y, vx, vy, speed, sx, sy, spos, hdg, yaw, shdg, la, lo) in zip(vessels, states, rows):
            payload = {
                "schema": SCHEMA_STATE, "fleet": fleet, "vessel": v.vid, "network": v.network,
                "sysid": v.sysid, "kind": v.kind, "t_s": t, "x_m": x, "y_m": y, "lat_deg": la, "lon_deg": lo,
                "vx_mps": vx, "vy_mps": vy, "speed_mps": speed, "heading_rad": hdg, "yaw_rate_radps": yaw,
                "sigma_x_m": sx, "sigma_y_m": sy, "sigma_pos_m": spos, "sigma_heading_rad": shdg,
                "masked": s.masked, "mode": mode_name(v.mode),
                "armed": v.armed,
            }
            if v.path is not None:
                path = v.path
                payload["mission"] = {"path_id": path.path_id, "current_index": path.current_index,
                                      "total": path.total, "held_end": path.held_end,
                                      "progress": round(path.current_index / max(1, path.total - 1), 4),
                                      "finished": path.finished}
            out.append(payload)
        return out

    def link_payload(self, v: Vessel, now_s: float) -> dict:
        rec = self.registry.vessels[v.vid]
        plan = self.plans.get(v.network)
        slot = plan.slot_of(v.sysid) if plan else None
        counts = self.fusion.counts(v.vid)
        out = {
            "schema": SCHEMA_LINK, "fleet": self.config.fleet, "vessel": v.vid, "network": v.network,
            "sysid": v.sysid, "kind": v.kind,
            "frames": rec.frames, "frames_missing": rec.seq_lost, "loss": round(rec.loss, 4),
            "last_seen_s": round(now_s - rec.last_seen_s, 3), "lost": rec.lost, "duplicate_id": rec.duplicate,
            "samples": v.samples, "decode_errors": v.bad_decode,
            "masked": {k: counts[k] for k in ("lost", "invalid", "nonfinite", "no_heading", "gate") if k in counts},
            "late_samples": counts.get("late", 0),
            "slot": None if slot is None else {"start_s": slot.start_s, "len_s": slot.len_s,
                                               "cycle_s": plan.cycle_s,
                                               "airtime_share": round(slot.len_s / plan.cycle_s, 4)},
            "plan_acked": v.plan_id_acked == (plan.plan_id if plan else -2),
        }
        if v.path is not None:
            out["uplink"] = {"windows_sent": v.path.windows_sent, "windows_acked": v.path.windows_acked,
                             "retries": v.path.retries_total, "failures": v.path.failures,
                             "last_ack_delay_s": v.path.last_ack_delay_s}
        return out

    def _geodetic(self, x_m: float, y_m: float) -> tuple[float, float]:
        """WGS-84 (degrees, to 1e-8) of a local ENU point, as state payloads place it."""
        state = np.zeros((1, 14))
        state[0, 2:4] = x_m, y_m  # FusedState's x_m, y_m
        lat, lon = display_rows(state, self._geo)[0, -2:].tolist()
        return lat, lon

    @functools.cached_property
    def _geo(self) -> np.ndarray:
        """Constants of the linearised geodetic position of states (:func:`gcs._display.display_rows`).

        The degrees per metre come from the same pymap3d conversion the paths use, so states
        and paths agree; with the two second-order terms (the tangent plane's east axis leaving
        the parallel by x² tan φ / 2R, a degree of longitude shrinking with the cosine of the
        point's latitude) the error is under 1 mm at 1 km from the origin and about 1 cm at
        4 km (a full conversion costs 0.1 ms).
        """
        lat0 = math.radians(self.config.origin.lat_deg)
        return np.array([self.config.origin.lat_deg, self.config.origin.lon_deg, self._deg_per_m[1],
                         self._deg_per_m[0], math.tan(lat0) / (2 * 6_371_000.0), math.cos(lat0)])

    @functools.cached_property
    def _deg_per_m(self) -> tuple[float, float]:
        from planner import to_geodetic

        lat_n, _ = to_geodetic(0.0, 1.0, self.config.origin)
        _, lon_e = to_geodetic(1.0, 0.0, self.config.origin)
        o = self.config.origin
        return float(lon_e) - o.lon_deg, float(lat_n) - o.lat_deg

    # ------------------------------------------------------------------ missions
    def assign_path(self, vid: int, waypoints_xy_m: np.ndarray, *, closed: bool = False,
                    limits: VehicleLimits | None = None, spacing_m: float | None = None,
                    geofence=None) -> list[Action]:
        """Plan ``waypoints_xy_m`` (local ENU) for a vessel and start uplinking it."""
        v = self._vessel(vid)
        spacing = spacing_m or self.config.spacing_m
        wps = self._join(v, np.asarray(waypoints_xy_m, float))
        self._check_extent(vid, wps, spacing, closed)
        try:
            path = plan_path(wps, limits or self.config.limits, spacing_m=spacing, closed=closed)
        except PlannerError as exc:
            raise CommandError(f"vessel {vid}: mission cannot be flown: {exc}", "assign", "waypoints") from exc
        self._check_path(vid, path, geofence)
        return self._install(v, path)

    def _check_extent(self, vid: int, wps: np.ndarray, spacing_m: float, closed: bool) -> None:
        """Refuse, before planning, waypoints the wire cannot code and paths over the limits.

        The planner's work grows with the path's length over its spacing: a 2 000 km leg asked
        for a million sub-waypoints. The straight legs' length bounds the path's (a turn is
        never longer than the corner it cuts by more than a few metres).
        """
        if wps.ndim != 2 or wps.shape[1] != 2 or not np.all(np.isfinite(wps)):
            raise CommandError(f"vessel {vid}: waypoints: expected finite [[x_m, y_m], ...]", "assign", "waypoints")
        far = np.abs(wps).max(initial=0.0)
        if far > MAX_OFFSET_M:
            i = int(np.argmax(np.abs(wps).max(axis=1)))
            raise CommandError(f"vessel {vid}: waypoint {i} at ({wps[i, 0]:.0f}, {wps[i, 1]:.0f}) m: the dialect codes "
                               f"positions within {MAX_OFFSET_M:g} m of the origin", "assign", "waypoints")
        legs = np.vstack((wps, wps[:1])) if closed else wps
        length = float(np.hypot(*np.diff(legs, axis=0).T).sum()) if len(legs) > 1 else 0.0
        c = self.config
        if length > c.max_path_m:
            raise CommandError(f"vessel {vid}: path of {length / 1000:.1f} km: at most {c.max_path_m / 1000:g} km "
                               "(limits.max_path_m)", "assign", "waypoints")
        if length / spacing_m > c.max_points:
            raise CommandError(f"vessel {vid}: {length:.0f} m at {spacing_m:g} m spacing is {length / spacing_m:.0f} "
                               f"sub-waypoints: at most {c.max_points} (limits.max_points)", "assign", "waypoints")

    def _check_path(self, vid: int, path, geofence=None) -> None:
        """The planned path: inside the dialect's range, under the point limit, inside the fences."""
        if len(path.x_m) > self.config.max_points:
            raise CommandError(f"vessel {vid}: {len(path.x_m)} sub-waypoints: at most {self.config.max_points} "
                               "(limits.max_points)", "assign", "waypoints")
        far = float(max(np.abs(path.x_m).max(initial=0.0), np.abs(path.y_m).max(initial=0.0)))
        if far > MAX_POSITION_M:
            raise CommandError(f"vessel {vid}: the planned path reaches {far:.0f} m from the origin: the dialect codes "
                               f"at most {MAX_POSITION_M:g} m", "assign", "waypoints")
        from planner import check_geofence

        for fence in (geofence, self.config.geofence):
            if fence is None:
                continue
            try:
                check_geofence(path, fence)
            except PlannerError as exc:
                raise CommandError(f"vessel {vid}: {exc}", "assign", "waypoints") from exc

    def assign_mission_file(self, vid: int, mission_path: str, offset_m: tuple[float, float] = (0.0, 0.0)
                            ) -> list[Action]:
        """Plan a mission file (TOML or GeoJSON) for a vessel, in the fleet's local frame."""
        v = self._vessel(vid)
        try:
            mission = load_mission(mission_path)
        except (PlannerError, OSError, ValueError) as exc:
            raise CommandError(f"mission {mission_path}: {exc}", "assign", "mission") from exc
        from planner import to_geodetic, to_local

        lat, lon = to_geodetic(mission.waypoints_xy_m[:, 0], mission.waypoints_xy_m[:, 1], mission.origin)
        x, y = to_local(lat, lon, self.config.origin)
        wps = self._join(v, np.column_stack((x, y)) + np.asarray(offset_m, float))
        self._check_extent(vid, wps, self.config.spacing_m, mission.closed)
        try:
            path = plan_path(wps, mission.limits, spacing_m=self.config.spacing_m, closed=mission.closed)
        except PlannerError as exc:
            raise CommandError(f"vessel {vid}: mission {mission_path} cannot be flown: {exc}", "assign",
                               "mission") from exc
        fence = None
        if mission.geofence is not None and offset_m == (0.0, 0.0) and self._same_frame(mission.origin):
            fence = mission.geofence  # the mission's own water, when it is in the fleet's frame
        self._check_path(vid, path, fence)
        return self._install(v, path)

    def _same_frame(self, origin: GeoOrigin) -> bool:
        ref = self.config.origin
        return abs(origin.lat_deg - ref.lat_deg) < 1e-9 and abs(origin.lon_deg - ref.lon_deg) < 1e-9

    def _join(self, v: Vessel, waypoints: np.ndarray) -> np.ndarray:
        """Start the plan from where the vessel is, when it is away from the first waypoint.

        A path that began elsewhere would make the boat cut in part-way along it; a transit leg
        from its fused position keeps the whole mission flown as planned.
        """
        if v.fused is None or waypoints.ndim != 2 or len(waypoints) < 1:
            return waypoints
        here = np.array([float(v.fused.x_m), float(v.fused.y_m)])
        if np.hypot(*(waypoints[0] - here)) <= self.config.join_distance_m:
            return waypoints
        return np.vstack((here, waypoints))

    def _standard_mission(self, sysid: int, pid: int, points: np.ndarray):
        from .standard import StandardMission

        c = self.config
        return StandardMission(sysid, pid, points, c.origin, window_items=c.standard_window_items,
                               refill_items=c.standard_refill_items, every=c.standard_every)

    def _install(self, v: Vessel, path) -> list[Action]:
        points = np.column_stack((path.x_m, path.y_m, np.clip(path.speed_mps, 0, 12.75)))
        # The planner's last step is whatever is left of the path (possibly millimetres); on the
        # wire's 1 cm grid two such points coincide and a boat refuses the window. Merge it.
        if len(points) >= 3 and np.hypot(*(points[-1, :2] - points[-2, :2])) < 0.5 * path.spacing_m:
            points = np.delete(points, -2, axis=0)
        pid = self._new_path_id(v)
        if v.kind != "oceano":
            v.path = self._standard_mission(v.sysid, pid, points)
        else:
            v.path = PathUplink(v.sysid, pid, points, window_points=self.config.window_points,
                                lookahead_points=self.config.lookahead_points, timing=self.config.timing)
        self.dirty.add(v.vid)
        lat, lon = self._geodetic_arrays(path.x_m, path.y_m)
        v.path_payload = {
            "schema": SCHEMA_PATH, "fleet": self.config.fleet, "vessel": v.vid, "network": v.network,
            "sysid": v.sysid, "path_id": pid,
            "spacing_m": path.spacing_m, "length_m": round(float(path.length_m), 2), "points": len(points),
            "x_m": np.round(path.x_m, 2).tolist(), "y_m": np.round(path.y_m, 2).tolist(),
            "lat_deg": np.round(lat, 7).tolist(), "lon_deg": np.round(lon, 7).tolist(),
            "speed_mps": np.round(path.speed_mps, 2).tolist(), "notes": list(path.notes),
        }
        return [Publish("path", v.vid, v.path_payload),
                Notice("info", f"{v.name}: path {pid}, {len(points)} sub-waypoints, "
                               f"{path.length_m:.0f} m", v.vid)]

    def _new_path_id(self, v: Vessel) -> int:
        """A path id this vessel has never held: the fleet's counter, past the vessel's own."""
        pid = max(self._next_path_id, v.next_path_id)
        if pid > 65535:
            pid = 1
        self._next_path_id = v.next_path_id = pid % 65535 + 1
        return pid

    def path_id_floor(self, floor: int) -> None:
        """Path ids below ``floor`` may be held by a boat (a previous run's): never hand them out."""
        self._next_path_id = max(self._next_path_id, int(floor))

    def _geodetic_arrays(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        from planner import to_geodetic

        lat, lon = to_geodetic(np.asarray(x), np.asarray(y), self.config.origin)
        return np.asarray(lat), np.asarray(lon)

    def _vessel(self, vid: object) -> Vessel:
        if not isinstance(vid, int) or isinstance(vid, bool):
            raise CommandError(f"vessel={vid!r}: expected a vessel id (an integer: the system id on network 0)")
        v = self.vessels.get(vid)
        if v is None:
            known = sorted(self.vessels) or "none yet"
            raise CommandError(f"vessel {vid} is not known (known: {known})")
        return v

    def start(self, vid: int) -> list[Action]:
        """Arm and switch to AUTO (queued; for a standard vessel, :class:`Drive` actions)."""
        v = self._vessel(vid)
        if v.kind != "oceano":
            return [Drive(vid, "arm"), Drive(vid, "mode", MODE_AUTO)]
        assert v.commands is not None
        v.commands.submit(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        v.commands.submit(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MODE_AUTO)
        return []

    def set_mode(self, vid: int, mode: int) -> list[Action]:
        v = self._vessel(vid)
        if v.kind != "oceano":
            return [Drive(vid, "mode", mode)]
        assert v.commands is not None
        v.commands.submit(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode)
        return []

    # ----------------------------------------------------------------- commands
    def command(self, request: dict, now_s: float) -> tuple[dict, list[Action]]:
        """Run an operator command (``{"verb": ..., ...}``); raises :class:`CommandError`.

        The request is validated first (:func:`gcs.commands.validate`), and every verb plans
        what it changes before it changes anything: a refused command leaves the configuration,
        the plans and the missions as they were.
        """
        self.stats["commands"] += 1
        try:
            verb, args = validate(request)
            return getattr(self, f"_cmd_{verb.name}")(args, now_s)
        except CommandError:
            self.stats["command_errors"] += 1
            raise

    def status(self, now_s: float, vid: int | None = None) -> dict:
        """The fleet's status (one vessel's with ``vid``): vessels, plans, every counter."""
        plans = {str(n): {"plan_id": p.plan_id, "cycle_s": p.cycle_s, "rate_hz": p.rate_hz,
                          "utilisation": round(p.utilisation, 3), "vessels": len(p.slots)}
                 for n, p in sorted(self.plans.items())}
        vessels = self.vessels.values() if vid is None else [self._vessel(vid)]
        parsers = {name: p.stats.as_dict() for name, p in self._parsers.items()}
        self.stats["duplicate_frames"] = self.registry.duplicate_frames
        return {"vessels": [self.vessel_status(v, now_s) for v in vessels], "plan": plans.get("0"), "plans": plans,
                "stats": dict(self.stats), "refused": dict(self.refused), "links": parsers,
                "lost_after_s": self.registry.lost_after_s}

    def _cmd_status(self, args: dict, now_s: float) -> tuple[dict, list[Action]]:
        return self.status(now_s, args.get("vessel")), []

    def _cmd_assign(self, args: dict, now_s: float) -> tuple[dict, list[Action]]:
        vid = args["vessel"]
        if "mission" in args:
            actions = self.assign_mission_file(vid, args["mission"], args.get("offset_m", (0.0, 0.0)))
        else:
            actions = self.assign_path(vid, np.asarray(args["waypoints"], dtype=float),
                                       closed=args.get("closed", False))
        if args.get("start"):
            actions = list(actions) + self.start(vid)
        v = self.vessels[vid]
        return {"vessel": vid, "sysid": v.sysid, "path_id": v.path.path_id, "points": v.path.total}, actions

    def _cmd_start(self, args: dict, now_s: float) -> tuple[dict, list[Action]]:
        vid = args["vessel"]
        actions = self.start(vid)
        return {"vessel": vid, "sysid": self.vessels[vid].sysid, "queued": ["arm", "mode AUTO"]}, actions

    def _cmd_hold(self, args: dict, now_s: float, mode: int = MODE_HOLD) -> tuple[dict, list[Action]]:
        vid = args["vessel"]
        actions = self.set_mode(vid, mode)
        return {"vessel": vid, "sysid": self.vessels[vid].sysid, "queued": [f"mode {mode_name(mode)}"]}, actions

    def _cmd_resume(self, args: dict, now_s: float) -> tuple[dict, list[Action]]:
        return self._cmd_hold(args, now_s, MODE_AUTO)

    def _cmd_set_rates(self, args: dict, now_s: float) -> tuple[dict, list[Action]]:
        rate = args.get("rate_hz", self.config.rate_hz)
        cycle = args.get("cycle_s", self.config.cycle_s)
        if round(rate * cycle) > 255:
            raise CommandError(f"set_rates: rate_hz={rate:g} x cycle_s={cycle:g} = {rate * cycle:g} samples a batch; "
                               "a batch holds at most 255", "set_rates", "rate_hz")
        before = self.config
        self.config = replace(before, rate_hz=float(rate), cycle_s=float(cycle))
        try:
            plans = self._trial_plans(now_s)
        except CommandError:
            self.config = before  # a refused command changes nothing
            raise
        actions: list[Action] = []
        for network in plans:
            actions += self._replan(now_s, network)
        plan = self.plans.get(0) or next(iter(self.plans.values()), None)
        return {"rate_hz": plan.rate_hz if plan else rate, "cycle_s": plan.cycle_s if plan else cycle,
                "plan_id": plan.plan_id if plan else None,
                "plan_ids": {str(n): p.plan_id for n, p in sorted(self.plans.items())}}, actions

    def _trial_plans(self, now_s: float) -> list[int]:
        """The networks a new rate would replan; raises CommandError when one of them cannot be
        planned, or its link plan could not be sent (the wire's ranges)."""
        networks = sorted({0} | set(self.plans) | set(self._traffic(now_s)))
        for network in networks:
            active = self._traffic(now_s, network).get(network, [])
            try:
                plan = plan_channel(active, baud=self.config.baud, rate_hz=self.config.rate_hz,
                                    cycle_s=self.config.cycle_s, uplink_reserve=self.config.uplink_reserve,
                                    signed=self._network_signs(network, active), plan_id=1)
                for slot in plan.slots:
                    plan.message_for(slot.sysid).to_mavlink()
            except (LinkPlanError, DialectError) as exc:
                where = f" on network {network}" if network else ""
                raise CommandError(f"set_rates: rate_hz={self.config.rate_hz:g}, cycle_s={self.config.cycle_s:g}"
                                   f"{where}: {exc}", "set_rates", "rate_hz") from None
        return networks

    def vessel_status(self, v: Vessel, now_s: float) -> dict:
        rec = self.registry.vessels.get(v.vid)
        out = {"vessel": v.vid, "network": v.network, "sysid": v.sysid, "kind": v.kind,
               "mode": mode_name(v.mode),
               "armed": v.armed, "lost": rec.lost if rec else True, "samples": v.samples,
               "last_seen_s": None if rec is None else round(now_s - rec.last_seen_s, 2)}
        if v.path is not None:
            out["path"] = {"path_id": v.path.path_id, "current_index": v.path.current_index, "total": v.path.total,
                           "held_end": v.path.held_end, "finished": v.path.finished,
                           "lowest_index_sent": getattr(v.path, "lowest_index_sent", None)}
            out["uplink"] = {"windows_sent": v.path.windows_sent, "windows_acked": v.path.windows_acked,
                             "retries": v.path.retries_total, "failures": v.path.failures,
                             "last_ack_delay_s": v.path.last_ack_delay_s}
            if v.kind != "oceano":
                out["uplink"]["mission_items_sent"] = v.path.items_sent
                out["uplink"]["waypoints"] = v.path.waypoints
                out["uplink"]["acks_inferred"] = v.path.acks_inferred
        return out

    # -------------------------------------------------------------- durability
    def snapshot(self, vids: Iterable[int]) -> list:
        """Durable records of these vessels (see :mod:`gcs.store`)."""
        from .store import PathRecord, VesselRecord

        out = []
        for vid in vids:
            v = self.vessels.get(vid)
            if v is None:
                continue
            path = None
            if v.path is not None and v.path_payload is not None:
                path = PathRecord(v.path.path_id, v.path.points, v.path.held_first, v.path.held_end,
                                  v.path.current_index, v.path_payload)
            out.append(VesselRecord(vid, v.kind, v.next_path_id,
                                    self.state_payload(v) if v.fused is not None else None, path))
        return out

    def restore(self, records: Iterable) -> list[Action]:
        """Take back what a previous run stored: missions resume where the vessels had got to."""
        actions: list[Action] = []
        for r in records:
            v = self.vessels.setdefault(r.vid, Vessel(r.vid, kind=r.kind))
            sysid = v.sysid
            v.next_path_id = r.next_path_id
            self.path_id_floor(r.next_path_id)
            if v.commands is None:
                v.commands = CommandUplink(sysid, timing=self.config.timing)
            if r.path is not None and v.kind != "oceano":
                v.path = self._standard_mission(sysid, r.path.path_id, r.path.points)
                v.path.current_k = int(np.searchsorted(v.path.keep, r.path.current_index))
                v.path_payload = r.path.payload
                actions.append(Publish("path", r.vid, r.path.payload))
            elif r.path is not None:
                v.path = PathUplink(sysid, r.path.path_id, r.path.points, window_points=self.config.window_points,
                                    lookahead_points=self.config.lookahead_points, timing=self.config.timing,
                                    start_index=r.path.held_first, held_end=r.path.held_end)
                v.path.current_index = r.path.current_index
                v.path.windows_acked = 1 if r.path.held_end > r.path.held_first else 0
                v.path_payload = r.path.payload
                actions.append(Publish("path", r.vid, r.path.payload))
            if r.estimate is not None:
                actions.append(Publish("state", r.vid, r.estimate | {"restored": True}))
            actions.append(Notice("info", f"{v.name}: restored"
                                          + (f" path {r.path.path_id} at {r.path.current_index}/{len(r.path.points)}, "
                                             f"{r.path.held_end} held" if r.path else ""), r.vid))
        return actions

    def latest(self) -> Iterable[Publish]:
        """The latest state and path of every vessel (for a restart or a late console)."""
        for v in self.vessels.values():
            if v.fused is not None:
                yield Publish("state", v.vid, self.state_payload(v))
            if v.path_payload is not None:
                yield Publish("path", v.vid, v.path_payload)
