"""The GCS core's vocabulary: its configuration, what it knows of a vessel, the actions it returns.

Plain data only. :class:`CoreConfig` tunes the core (every time in seconds, every distance in
metres); :class:`Vessel` is one vessel as the core knows it, keyed by its vessel id
(:mod:`gcs.vessel_id`), with its mission uplink (:class:`gcs.core.mission.MissionUplink`);
the frozen actions (:data:`Action`) are what :class:`gcs.core.GcsCore` hands the service to
carry out: frames to send, payloads to publish, liveliness changes, operations for a stock
boat's MAVSDK shell, vessels to forget, notices.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, Protocol

from dialect.soundings import DEFAULT_CELL_M, DepthReport
from dialect.telemetry_codec import FULL_STEPS, steps_for_sigma
from dialect.units import BAUD
from planner import GeoOrigin
from planner.limits import VehicleLimits

from ..errors import ConfigError
from ..uplink import CommandUplink, UplinkTiming
from ..vessel_id import describe, network_of, sysid_of
from .fusion import FusedState
from .linkplan import DEFAULT_GUARD_S, DEFAULT_SIGMAS
from .mission import MissionSettings, MissionUplink
from .radioplan import RadioProfile


@dataclass(frozen=True)
class Send:
    link: str
    addr: object
    data: bytes


@dataclass(frozen=True)
class Publish:
    what: str  # "state" | "path" | "link"
    vid: int  # vessel id (gcs.vessel_id)
    payload: dict[str, Any]


@dataclass(frozen=True)
class Alive:
    vid: int
    alive: bool


@dataclass(frozen=True)
class Drive:
    """An operation for a standard vessel's MAVSDK shell: ``arm``, ``disarm``, or ``mode`` (arg:
    Rover custom mode)."""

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


@dataclass(frozen=True)
class Soundings:
    """A vessel's depth report (an OCEANO_DEPTH_CELLS frame) for the survey's live grid.

    ``t_s`` is the GCS time the report's ``time_boot_ms`` maps to (the vessel's boot clock as
    the core aligned it); ``horizontal_sigma_m`` the fused 1σ horizontal position uncertainty
    of the vessel then (m, the larger axis), which the grid takes into each cell's THU.
    """

    vid: int
    report: DepthReport
    t_s: float
    horizontal_sigma_m: float


Action = Send | Publish | Alive | Notice | Drive | Forget | Soundings

#: Defaults of :class:`CoreConfig` (frozen: one instance is shared by every configuration).
_DEFAULT_ORIGIN = GeoOrigin(57.0525, 9.9270, 0.0)
_DEFAULT_TIMING = UplinkTiming()
_DEFAULT_RADIO = RadioProfile()


@dataclass(frozen=True)
class CoreConfig:
    """Tuning of the core; every time is seconds, every distance metres."""

    fleet: str = "default"
    origin: GeoOrigin = _DEFAULT_ORIGIN
    lost_after_s: float = 3.0
    baud: int = BAUD
    rate_hz: float = 5.0
    cycle_s: float = 1.0
    uplink_reserve: float = 0.15
    spacing_m: float = 2.0
    window_points: int = 20
    lookahead_points: int = 30
    limits: VehicleLimits = VehicleLimits()
    timing: UplinkTiming = _DEFAULT_TIMING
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
    #: The channel: the radio's turnaround between slots (s), the boats' sensor noise (1 sigma,
    #: sample order: m, m/s, m/s^2, rad, rad/s) that sets the telemetry's steps (``step_fraction``
    #: of it; 0: full resolution), and the downlink encoding planned for ("telemetry", or "batch"
    #: as before).
    guard_s: float = DEFAULT_GUARD_S
    sensor_sigmas: tuple[float, ...] = DEFAULT_SIGMAS
    step_fraction: float = 0.25
    encoding: str = "telemetry"
    #: Joining: the minislot a vessel without a slot asks in (s; a HEARTBEAT and the guard), and how
    #: often a window is offered while nobody is joining (every so many cycles).
    join_minislot_s: float = 0.03
    join_every_cycles: int = 3
    #: Samples per vessel whose age the sample-age percentile is taken over (a fixed ring: 8 B
    #: each).
    sample_age_window: int = 1024
    #: The depth summaries (OCEANO_DEPTH_CELLS) each oceano vessel's slot holds (B/s; 0: none, no
    #: survey; :data:`gcs.core.linkplan.SURVEY_DEPTH_BYTES_PER_S` for the issue's) and the survey
    #: lattice's cell size (m) the plan tells the boats.
    depth_bytes_per_s: float = 0.0
    cell_m: float = DEFAULT_CELL_M
    #: The share of the depth slot's turns the GCS may take for its uplink when it has more waiting
    #: than its own slot holds (:meth:`gcs.core.channel.Channel.lend_depth`; 0: never).
    depth_lend_share: float = 0.0
    #: The radio's packet (B): no uplink frame is longer (None: the slot is the only bound).
    max_frame_bytes: int | None = None
    #: The radio under every network (:mod:`gcs.core.radioplan`): ``transparent`` (our TDMA, the
    #: default), ``xbee`` (our TDMA), ``sik`` / ``sik-multipoint`` (the radio's TDM, whose air rate,
    #: ECC, duty cycle and node count set each boat's rate).
    radio: RadioProfile = _DEFAULT_RADIO

    def __post_init__(self) -> None:
        w = self.sample_age_window
        if isinstance(w, bool) or not isinstance(w, int) or w < 1:
            raise ConfigError(f"sample_age_window={w!r}: must be a whole number of samples >= 1")

    @property
    def steps(self) -> tuple[int, ...]:
        """Step multiples of the coarse telemetry
        (:func:`dialect.telemetry_codec.steps_for_sigma`)."""
        if not self.step_fraction:
            return FULL_STEPS
        return steps_for_sigma(self.sensor_sigmas, self.step_fraction)

    @property
    def missions(self) -> MissionSettings:
        """What a mission uplink is built with."""
        return MissionSettings(
            self.origin,
            self.timing,
            self.window_points,
            self.lookahead_points,
            self.standard_window_items,
            self.standard_refill_items,
            self.standard_every,
        )


@dataclass
class Acked:
    """An uplink message retried until an OCEANO_ACK names its id and reference."""

    message: object
    msgid: int
    ref: int
    sent_at: float = -math.inf
    retries: int = 0
    done: bool = False


class SampleAgeRing(Protocol):
    """How old a vessel's samples are on arrival: a :class:`gcs.core.downlink.SampleAges` (not
    imported: that module imports this one)."""

    def add(self, arrival_s: float, sample_times_s: Iterable[float]) -> None: ...

    def percentile(self, q: float) -> float | None: ...

    def gcs_time_s(self, boot_s: float) -> float | None: ...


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
    path: MissionUplink | None = None
    path_payload: dict[str, Any] | None = None
    next_path_id: int = 1
    plan_id_acked: int | None = -1  # None: it gave its slot up and beat for a new one
    plan_acked: object = None  # the OCEANO_LINK_PLAN (dialect LinkPlan) it acknowledged last
    plan_acked_s: float = -math.inf  # when (s)
    telemetry_s: float = -math.inf  # its last telemetry frame's arrival (s)
    heartbeat_s: float = -math.inf  # its last HEARTBEAT's (s)
    origin_held: bool = False  # it acknowledged (or reported) the GCS's origin
    join_s: float | None = None  # from its first frame to its first slot confirmed (s)
    ages: SampleAgeRing | None = None  # of its oceano samples, once it sends some
    reached: int = -1
    bad_decode: int = 0
    last_boot_ms: int = -1
    #: OCEANO_DEPTH_CELLS: frames and cells taken, frames refused (malformed, or out of order).
    depth: dict[str, int] = field(default_factory=lambda: {"frames": 0, "cells": 0, "refused": 0})
    signs: bool = False  # it signs its telemetry: its slot must hold the 13 signature bytes
    authenticated: bool = (
        False  # a frame of it passed the signature check: unsigned ones are refused
    )

    @property
    def sysid(self) -> int:
        """MAVLink system id on the vessel's network (the target of its uplink frames)."""
        return sysid_of(self.vid)

    @property
    def network(self) -> int:
        return network_of(self.vid)

    @property
    def name(self) -> str:
        return describe(self.vid)

    @property
    def oceano(self) -> bool:
        """It speaks the oceano dialect (a stock boat is driven through its MAVSDK shell
        instead)."""
        return self.kind == "oceano"
