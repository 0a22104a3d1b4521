"""The GCS protocol core: link bytes in, fused states and uplink frames out (sans-IO).

:class:`GcsCore` owns the fleet's picture and the channel's airtime. Transports hand it the
bytes they received (``receive``) and call ``tick`` often; both return :class:`Action` values
for the service to carry out: frames to send, payloads to publish, liveliness changes,
notices. Operator commands (``command``) take and return plain dicts. Nothing here touches a
socket, a clock or Zenoh, so every rule is testable on a simulated clock.

One responsibility: composing the parts and keeping the tables they share (the vessels, the
registry, the channels, the counters). Each part is a collaborator with one job, handed only what
it reads and changes of those tables (its ``*Tables``), never the core itself:

- ``inbound`` (:class:`~gcs.core.inbound.Inbound`): the links, and each frame admitted and
  dispatched into the fleet's picture; stock vessels' samples too (``ingest_samples``);
- ``membership`` (:class:`~gcs.core.membership.Membership`): what a vessel found, lost or gone
  makes the core do, whether a frame or a timer told the registry;
- ``outbound`` (:class:`~gcs.core.outbound.Outbound`): the timers, each network's cycle (beacon
  and uplink, through the transmitter, :mod:`gcs.core.transmit`) and the link reports;
- ``replanner`` (:class:`~gcs.core.replan.Replanner`): each network's channel plan;
- ``assigner`` (:class:`~gcs.core.assignment.Assigner`): paths planned, given the fleet's path
  ids and installed as missions (:class:`~gcs.core.mission.MissionUplink`);
- ``fusion`` (:class:`~gcs.core.fusion.Fusion`), ``payloads``
  (:class:`~gcs.core.payloads.Payloads`), ``keys`` (:class:`~gcs.core.keys.FleetKeys`),
  ``radios`` (:class:`~gcs.core.radio.RadioHealth`), ``registry``
  (:class:`~gcs.core.registry.Registry`);
- ``ledger`` (:class:`~gcs.core.ledger.Ledger`): the status operators read, the durable records
  (:mod:`gcs.core.durability`) and their restore;
- the verbs (:mod:`gcs.core.commands`, :mod:`gcs.core.verbs`), as functions of the core.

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

from collections.abc import Callable, Iterable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

import dialect as mav
from dialect import messages as dm
from dialect.modes import RoverMode
from dialect.stream import Encoder, Frame, FrameParser
from planner import VehicleLimits
from planner.files import TRUSTED, FileAccess

from . import durability, verbs
from .assignment import Assigner, AssignerTables
from .channel import Channel
from .commands import CommandError, validate
from .fusion import Fusion, report_interval_s
from .inbound import Inbound, InboundTables
from .keys import FleetKeys
from .ledger import Ledger, LedgerTables
from .linkplan import ChannelPlan
from .membership import Membership, MembershipTables
from .mission import MissionUplink
from .model import Action, Alive, CoreConfig, Drive, Forget, Notice, Publish, Send, Vessel
from .outbound import Outbound, OutboundTables
from .payloads import Payloads
from .radio import RadioHealth
from .records import ChannelRecord, VesselRecord
from .registry import Registry
from .replan import PlanTables, Replanner
from .transmit import GcsTransmitter

if TYPE_CHECKING:
    from shapely.geometry import MultiPolygon, Polygon

MODE_AUTO = int(RoverMode.AUTO)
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
        steps = config.steps  # of every plan the core makes: the telemetry it decodes
        self.registry = Registry(lost_after_s=config.lost_after_s, retain_s=config.retention_s)
        self.vessels: dict[int, Vessel] = {}
        # With a fleet key (or per-vessel keys) every uplink frame is signed (MAVLink 2 signing),
        # boats with the key refuse anything unsigned, signed with another key, or replayed, and
        # the GCS refuses the same of their telemetry (unless a link accepts unsigned frames).
        self.keys = FleetKeys(signing_key, vessel_keys, wall, config.max_lead_s)
        # One radio channel per network, each with its own time-division plan and cycle.
        self.channels: dict[int, Channel] = {}
        self.dirty: set[int] = set()  # vessels whose durable state changed (see gcs.records.store)
        self.dirty_channels: set[int] = set()  # networks whose plan or its acknowledgements did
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
                self._channel_changed,
            ),
            steps,
        )
        self.fusion = fusion or Fusion(
            standard_interval_s=report_interval_s(self.replanner.standard_rates_hz)
        )
        self.payloads = Payloads(config.fleet, config.origin)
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
        self.transmitter.max_frame_bytes = config.max_frame_bytes
        self.transmitter.depth_lend_share = config.depth_lend_share
        #: Reads the files commands name: trusted until a shell serving operators binds it
        #: (gcs.service.shell).
        self.files: FileAccess = TRUSTED
        #: Verbs served outside the core (``survey``: gcs.survey.SurveyDesk): name ->
        #: handler(args, now_s).
        self.verb_handlers: dict[
            str, Callable[[dict[str, Any], float], tuple[dict[str, Any], list[Action]]]
        ] = {}
        #: The timers: each network's cycle, released slots, link reports (gcs.core.outbound).
        self.outbound = Outbound(
            OutboundTables(
                lambda: self.config,
                self.vessels,
                self.registry,
                self.channels,
                self.channel,
                self.replanner,
                self.transmitter,
                self.payloads,
                self.fusion,
            )
        )
        #: What the registry's events make the core do (gcs.core.membership).
        self.membership = Membership(
            MembershipTables(
                lambda: self.config,
                self.vessels,
                self.registry,
                self.channels,
                self.channel,
                self.replanner,
                self.transmitter,
                self.fusion,
                self.stats,
                self._queue_plan,
                self.outbound.report_link,
                self._vessel_changed,
                self._forgotten,
            )
        )
        #: The links and the frames they bring (gcs.core.inbound).
        self.inbound = Inbound(
            InboundTables(
                lambda: self.config,
                self.vessels,
                self.registry,
                self.channel,
                self.keys,
                self.fusion,
                self.radios,
                self.transmitter,
                self.stats,
                self.refused,
                steps,
                self.membership.event,
                self._queue_plan,
                self._vessel_changed,
                self._channel_changed,
            )
        )
        #: Paths planned, numbered and installed (gcs.core.assignment).
        self.assigner = Assigner(
            AssignerTables(
                lambda: self.config, lambda: self.files, self.payloads, self._vessel_changed
            )
        )
        #: Status, durable records and their restore (gcs.core.ledger).
        self.ledger = Ledger(
            LedgerTables(
                lambda: self.config,
                self.vessels,
                self.registry,
                self.channel,
                lambda: self.plans,
                self.inbound.parsers,
                self.keys,
                self.radios,
                self.payloads,
                self.stats,
                self.refused,
                self.assigner.id_floor,
                self.replanner.follow_cycle,
            )
        )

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
        self.inbound.add_link(name, datagram, network, accept_unsigned)

    def parser(self, link: str) -> FrameParser:
        return self.inbound.parser(link)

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
        return self.inbound.parse(link, data, addr, now_s)

    def handle(self, link: str, addr: object, frames: list[Frame], now_s: float) -> list[Action]:
        """Process verified frames from one link; samples wait for :meth:`flush`."""
        return self.inbound.handle(link, addr, frames, now_s)

    def flush(self) -> list[Action]:
        """Fuse every sample handled since the last flush, all vessels in one vectorised pass.

        The service calls it once per event-loop iteration, after every datagram that was ready,
        so a burst from many vessels costs a few fleet steps rather than one step per sample.
        """
        actions = self.replanner.due()
        pending = self.inbound.take_pending()
        if not pending:
            return actions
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
        actions = self.inbound.ingest(sysid, samples, now_s, kind, link, heartbeat, network)
        return actions + self.replanner.due()  # stock vessels come one at a time: plan now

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

    def _queue_plan(self, v: Vessel) -> None:
        self.transmitter.queue_plan(v, self.channel(v.network).plan)

    def _vessel_changed(self, vid: int) -> None:
        self.dirty.add(vid)

    def _channel_changed(self, network: int) -> None:
        self.dirty_channels.add(network)

    def _forgotten(self, vid: int) -> None:
        self.inbound.forget(vid)
        self.dirty.discard(vid)

    # --------------------------------------------------------------------- tick
    def tick(self, now_s: float) -> list[Action]:
        """Timers: lost vessels, each network's cycle (beacon and uplink), link statistics."""
        actions: list[Action] = []
        for ev in self.registry.tick(now_s):
            actions.extend(self.membership.event(ev, now_s))
        return actions + self.outbound.tick(now_s)

    # ----------------------------------------------------------------- payloads
    def state_payload(self, v: Vessel) -> dict[str, Any]:
        """The ``oceano.state/1`` payload of a vessel's latest fused state."""
        return self.ledger.state_payload(v)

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
        return self.assigner.waypoints(
            self.vessel(vid),
            waypoints_xy_m,
            closed=closed,
            limits=limits,
            spacing_m=spacing_m,
            geofence=geofence,
        )

    def assign_mission_file(
        self, vid: int, mission_path: str, offset_m: tuple[float, float] = (0.0, 0.0)
    ) -> list[Action]:
        """Plan a mission file (TOML or GeoJSON) for a vessel, in the fleet's local frame."""
        return self.assigner.mission_file(self.vessel(vid), mission_path, offset_m)

    def path_id_floor(self, floor: int) -> None:
        """Path ids below ``floor`` may be held by a boat (a previous run's): never hand them
        out."""
        self.assigner.id_floor(floor)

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
        vessels = self.vessels.values() if vid is None else [self.vessel(vid)]
        out = self.ledger.status(now_s, vessels)
        out["radio_refused"] = dict(self.replanner.refused)  # no room on the radio, by reason
        return out

    def vessel_status(self, v: Vessel, now_s: float) -> dict[str, Any]:
        """One vessel's entry in :meth:`status`."""
        return self.ledger.vessel_status(v, now_s)

    # -------------------------------------------------------------- durability
    def snapshot(self, vids: Iterable[int]) -> list[VesselRecord]:
        """Durable records of these vessels (see :mod:`gcs.records.store`)."""
        return self.ledger.snapshot(vids)

    def restore(
        self, records: Iterable[VesselRecord], channels: Iterable[ChannelRecord] = ()
    ) -> list[Action]:
        """Take back what a previous run stored: missions resume where the vessels had got to, each
        network's plan (:mod:`gcs.core.durability`) at the phase its boats keep (heard from the
        first tick)."""
        return self.ledger.restore(records, channels)

    def take_dirty_channels(self) -> list[ChannelRecord]:
        """Durable records of the networks whose plan or its acknowledgements changed since the
        last call."""
        dirty, self.dirty_channels = self.dirty_channels, set()
        return durability.channel_records(self, sorted(dirty))

    def latest(self) -> Iterable[Publish]:
        """The latest state and path of every vessel (for a restart or a late console)."""
        return self.ledger.latest()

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
