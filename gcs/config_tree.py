"""The tables of the GCS's configuration: the typed, immutable tree a ``gcs.toml`` is read into.

One msgspec struct a table (``[radio]``, ``[[link]]``, ``[survey]``, …), frozen and refusing
unknown fields, each key typed with its range (``Meta(ge=…, le=…)``), so that msgspec checks every
table and key at any depth; :class:`GcsConfig` is the root. The defaults of the core's tuning are
the core's own (:class:`gcs.core.CoreConfig`), referenced here, never restated, and
:meth:`GcsConfig.core` hands the core its part. A table's docstring is its heading in the file
``oceano gcs --print-config`` writes (:mod:`gcs.cli._toml`).

The seam with :mod:`gcs.config`: this module says what a file may hold (shapes, ranges, defaults)
and nothing about reading one; no file is opened and no path resolved here. :mod:`gcs.config`
reads the TOML (or the document the CLI lays its flags over), names the key a refused document
fails at, checks what types cannot say (URLs, names, ids, files that must exist), and re-exports
every table, so ``from gcs.config import GcsConfig`` stays the one import. Its docstring keeps the
example ``gcs.toml``.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

import msgspec
from msgspec import Meta

from dialect.codec import WINDOW_MAX_POINTS
from planner import GeoOrigin

from .bus.gate import LOOPBACK
from .core import CoreConfig
from .core.linkplan import SURVEY_DEPTH_BYTES_PER_S
from .core.radioplan import MAX_SIK_NODES, ProfileName, RadioProfile
from .errors import ConfigError
from .link.urls import LinkUrlError, parse_url
from .vessel_id import MAX_NETWORK

__all__ = [
    "AdmissionConfig",
    "CommandLimits",
    "GcsConfig",
    "LinkConfig",
    "MavlinkOutConfig",
    "MeshConfig",
    "MissionConfig",
    "OriginConfig",
    "PathsConfig",
    "PlannerConfig",
    "RadioConfig",
    "RegistryConfig",
    "SurveyConfig",
    "TlogConfig",
    "ZenohConfig",
    "replace",
]

_CORE = CoreConfig()
Positive = Annotated[float, Meta(gt=0)]


class _Table(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """A table of the configuration: typed, immutable, no unknown keys.

    Its tables inherit all three, and say ``frozen=True`` again only for mypy, which reads a
    dataclass-like base's frozenness class by class."""


class OriginConfig(_Table, frozen=True):
    """The mission origin of the fleet's local ENU frame (WGS-84 degrees, metres)."""

    lat_deg: Annotated[float, Meta(ge=-90, le=90)]
    lon_deg: Annotated[float, Meta(ge=-180, le=180)]
    alt_m: float = 0.0

    @property
    def geo(self) -> GeoOrigin:
        return GeoOrigin(self.lat_deg, self.lon_deg, self.alt_m)


class LinkConfig(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """One MAVLink endpoint; its system ids belong to ``network`` (see :mod:`gcs.vessel_id`)."""

    url: str
    kind: Literal["oceano", "standard"] = "oceano"
    network: Annotated[int, Meta(ge=0, le=MAX_NETWORK)] = 0
    #: Take unsigned telemetry on this link although the GCS holds keys (stock boats without
    #: signing): an explicit, per-link choice. Signed frames are still checked.
    accept_unsigned: bool = False

    @classmethod
    def from_arg(cls, text: str, kind: str = "oceano") -> LinkConfig:
        """``URL``, ``URL?network=N`` or ``URL?network=N&accept_unsigned=1`` as the command line
        writes it; raises :class:`ConfigError`."""
        url, _, query = text.partition("?")
        network, unsigned = 0, False
        for part in query.split("&") if query else ():
            key, _, value = part.partition("=")
            if key == "network" and value.isdigit() and 0 <= int(value) <= MAX_NETWORK:
                network = int(value)
            elif key == "accept_unsigned" and value in ("0", "1"):
                unsigned = value == "1"
            else:
                raise ConfigError(
                    f"link {text!r}: expected URL?network=N (N in 0..{MAX_NETWORK}) "
                    "and/or &accept_unsigned=0|1"
                )
        try:
            parse_url(url)
        except LinkUrlError as exc:
            raise ConfigError(str(exc)) from exc
        return cls(url, kind, network, unsigned)


class MissionConfig(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """A mission file assigned to a vessel when it appears (``vessel``, or ``sysid`` on network
    0)."""

    vid: int = msgspec.field(name="vessel")
    file: str
    offset_m: tuple[float, float] = (0.0, 0.0)
    start: bool = True


class ZenohConfig(_Table, frozen=True):
    """The GCS's Zenoh session (see :class:`gcs.bus.BusConfig`)."""

    enabled: bool = True
    mode: Literal["router", "peer", "client"] = "router"
    listen: tuple[str, ...] = ("tcp/127.0.0.1:7447",)
    connect: tuple[str, ...] = ()
    overrides: tuple[str, ...] = ()
    users_file: str | None = None  # user:password lines; with it, commands need an operator login
    operators: tuple[str, ...] = ("operator",)
    #: The GCS's own account: it logs in with it when it joins a mesh (``connect``), and the ACL
    #: of a users file gives only these accounts the GCS's role (put vessel/**, the queryables).
    user: str | None = None
    password_file: str | None = None
    gcs_users: tuple[str, ...] = ("oceano-gcs",)
    #: TLS files (PEM) for ``tls/`` endpoints: the CA, this GCS's certificate and key; ``mtls``:
    #: every session must show a certificate of ``ca`` too (see :class:`gcs.bus.BusConfig`).
    ca: str | None = None
    cert: str | None = None
    key: str | None = None
    mtls: bool = False
    #: With ``users_file``: new sessions (logins) a second per source address, after a burst;
    #: 0: no limit. Loopback (``login_exempt``) is never throttled (see :mod:`gcs.bus.gate`).
    logins_per_s: float = 1.0
    login_burst: int = 5
    login_exempt: tuple[str, ...] = LOOPBACK


class MeshConfig(_Table, frozen=True):
    """This GCS among others on one Zenoh mesh (:mod:`gcs.mesh`)."""

    #: Its name on the bus (``oceano/<fleet>/gcs/<name>``); None: ``gcs-<host>-<pid>``.
    name: str | None = None
    #: The name of the GCS this one stands by for: it listens only, and takes over that GCS's
    #: networks when its liveliness token goes.
    standby_for: str | None = None


class MavlinkOutConfig(_Table, frozen=True):
    """The MAVLink vehicle proxy's endpoint (gcs.proxy): the vessels of one network, by system
    id."""

    url: str
    network: Annotated[int, Meta(ge=0, le=MAX_NETWORK)] = 0
    #: The operators' key file (oceano keys create): clients sign with it, the proxy signs its
    #: output with it. Never the fleet key or a boat's (a ConfigError); required when the GCS signs
    #: its links.
    signing_key: str | None = None
    #: With a signing key: unsigned clients still get telemetry and read-only answers.
    read_only_unsigned: bool = False


class TlogConfig(_Table, frozen=True):
    """The tlog as a table (``[tlog]``): its path and its rotation
    (:class:`gcs.records.tlog.TlogWriter`). With rotation ``path`` is the base name: files
    ``<stem>-<UTC start>.tlog`` and ``<path>.index``."""

    path: str
    rotate_mb: Annotated[float, Meta(ge=0, le=1 << 20)] = (
        0.0  # megabytes (10^6 bytes) a file; 0: no limit
    )
    rotate_s: Annotated[float, Meta(ge=0)] = 0.0  # seconds of records a file; 0: no limit

    @property
    def rotate_bytes(self) -> int:
        return int(self.rotate_mb * 1e6)


class RadioConfig(_Table, frozen=True):
    """The channel: 8N1 baud, telemetry rate and time-division cycle, the GCS's share (s, Hz);
    the radio's profile (``transparent``, ``sik``, ``sik-multipoint``, ``xbee``) and, on SiK,
    its air rate (kbit/s), ECC, duty cycle (%) and node count (radios, the master included)."""

    baud: Annotated[int, Meta(ge=1)] = _CORE.baud
    rate_hz: Positive = _CORE.rate_hz
    cycle_s: Positive = _CORE.cycle_s
    uplink_reserve: Annotated[float, Meta(ge=0, lt=1)] = _CORE.uplink_reserve
    guard_s: Annotated[float, Meta(ge=0, lt=1)] = (
        _CORE.guard_s
    )  # the radio's turnaround between slots
    # The boats' depth summaries (OCEANO_DEPTH_CELLS) the plan's depth slot carries, B/s a boat;
    # none: the survey's 8 B/s with a [survey] area, else 0 (no depth slot).
    depth_bytes_per_s: Annotated[float, Meta(ge=0, le=960)] | None = None
    # The share of the depth slot's turns the GCS may take for its uplink when it has more waiting
    # than its own slot holds (0: never): at most every other cycle over a long burst by default.
    depth_lend_share: Annotated[float, Meta(ge=0, le=1)] = _CORE.depth_lend_share
    # The radio's packet (B): no uplink frame longer (SiK 250, 118 with ECC; XBee 256); none: the
    # profile's (none on a transparent pipe).
    max_frame_bytes: Annotated[int, Meta(ge=64, le=280)] | None = None
    # The radio under the links (gcs.core.radioplan): transparent and xbee run our own TDMA; on
    # sik (one boat per radio pair: a network a pair) and sik-multipoint the radio's own TDM is
    # the channel and the plan budgets each boat's rate by what its windows carry.
    profile: ProfileName = _CORE.radio.name
    air_rate_kbps: int = _CORE.radio.air_rate_kbps  # SiK AIR_SPEED: 2, 4, 8, 16, ... 250
    ecc: bool = _CORE.radio.ecc  # SiK Golay ECC (118 B packets, twice the airtime)
    duty_cycle_pct: Annotated[int, Meta(ge=1, le=100)] = _CORE.radio.duty_cycle_pct
    # sik-multipoint: radios in the network, the master included; none: the boats heard and one.
    node_count: Annotated[int, Meta(ge=2, le=MAX_SIK_NODES)] | None = _CORE.radio.node_count

    def __post_init__(self) -> None:
        self.radio_profile()  # an air rate SiK does not offer is refused here, naming the key

    def radio_profile(self) -> RadioProfile:
        """The core's :class:`~gcs.core.radioplan.RadioProfile` of this table."""
        try:
            return RadioProfile(
                self.profile, self.air_rate_kbps, self.ecc, self.duty_cycle_pct, self.node_count
            )
        except ValueError as exc:  # LinkPlanError: msgspec names the table
            raise ValueError(str(exc).removeprefix("radio ")) from None


class RegistryConfig(_Table, frozen=True):
    lost_after_s: Positive = _CORE.lost_after_s


class PlannerConfig(_Table, frozen=True):
    spacing_m: Positive = _CORE.spacing_m
    window_points: Annotated[int, Meta(ge=1, le=WINDOW_MAX_POINTS)] = _CORE.window_points


class AdmissionConfig(_Table, frozen=True):
    """Who gets a slot, and for how long a silent vessel is kept (seconds).

    ``roster`` empty: every vessel heard gets one, but only authenticated ones when the GCS holds
    a key. A vessel silent for ``retention_s`` leaves the plan, the bus and the state DB.
    ``max_lead_s``: how far a signed telemetry timestamp may lead the GCS's clock.
    """

    roster: tuple[int, ...] = ()  # vessel ids (gcs.vessel_id)
    retention_s: Positive = _CORE.retention_s
    max_lead_s: Annotated[float, Meta(ge=0, le=3600)] = _CORE.max_lead_s


class CommandLimits(_Table, frozen=True):
    """What an operator's ``assign`` may ask for: longer paths are refused before planning."""

    max_path_m: Annotated[float, Meta(gt=0, le=1e6)] = _CORE.max_path_m
    max_points: Annotated[int, Meta(ge=1, le=1_000_000)] = _CORE.max_points


class KeelConfig(_Table, frozen=True):
    """One vessel's own under-keel limit (``[[survey.keel]]``: ``vessel``, ``min_depth_m``), in
    place of ``[survey] min_depth_m``: a boat of deeper draft needs more water."""

    vessel: Annotated[int, Meta(ge=1)]
    min_depth_m: Annotated[float, Meta(gt=0, le=100)]


class SurveyConfig(_Table, frozen=True):
    """A fleet survey the GCS runs (``[survey]``, :mod:`gcs.survey`): started once every vessel
    listed has a position; ``policy`` ``auto`` gives a lost boat's lines to the others (``manual``:
    on ``oceano command survey action=reallocate``); coverage updated every ``update_period_s``."""

    area: str | None = (
        None  # a GeoJSON area file (relative to this file) or a bundled area (limfjord)
    )
    vessels: tuple[int, ...] = ()
    id: str = "survey"
    swath_m: Annotated[float, Meta(ge=0.5, le=2000)] = 40.0
    overlap: Annotated[float, Meta(ge=0, le=0.9)] = 0.1
    line_heading_deg: Annotated[float, Meta(ge=-360, le=360)] | None = None
    policy: Literal["auto", "manual"] = "auto"
    update_period_s: Annotated[float, Meta(ge=0.1, le=600)] = 2.0
    reallocate_after_s: Annotated[float, Meta(ge=0, le=3600)] = (
        10.0  # lost this long before its lines move
    )
    # The live bathymetry (gcs.survey.grid): the IHO S-44 order its cells are judged against,
    # the compliant share of the area that completes it, and how long a boat at the end of its
    # route waits before it is given infill (its last cells are still on the way).
    order: Literal["exclusive", "special", "1a", "1b", "2"] = "1a"
    target_coverage: Annotated[float, Meta(gt=0, le=1)] = 0.99
    infill_settle_s: Annotated[float, Meta(ge=0, le=3600)] = 10.0
    # Under-keel safety (gcs.survey.keel): a survey boat whose nadir depth or the grid on its path
    # ahead is shallower than this is held, with an alert (m; none: no check).
    min_depth_m: Annotated[float, Meta(gt=0, le=100)] | None = None
    # ... a vessel's own limit in place of that one (its routes: the deepest of the survey's boats)
    keel: tuple[KeelConfig, ...] = ()
    # A boat held for shallow water ahead gets its remaining work replanned round the shoal
    # (gcs.survey.shoals); false: it stays held for the operator.
    keel_replan: bool = True


class PathsConfig(_Table, frozen=True):
    """Where the files operators name may be (``[paths]``, :mod:`gcs.operator.files`):
    ``missions`` lists the folders (relative to this file) that ``assign mission=`` and
    ``survey area= lines=`` may point into; without it, the folders of the GCS's own mission and
    survey files. Bundled names (``limfjord``) always work. ``max_file_bytes`` caps one file;
    ``read_timeout_s`` one command's reads."""

    missions: tuple[str, ...] | None = None
    max_file_bytes: Annotated[int, Meta(ge=1024, le=1 << 30)] = 4 * 1024 * 1024
    read_timeout_s: Annotated[float, Meta(gt=0, le=60)] = 2.0


class GcsConfig(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """The whole configuration. ``origin`` and ``links`` have defaults for a quick start."""

    fleet: str = _CORE.fleet
    origin: OriginConfig = OriginConfig(
        lat_deg=_CORE.origin.lat_deg, lon_deg=_CORE.origin.lon_deg, alt_m=_CORE.origin.alt_m
    )
    links: tuple[LinkConfig, ...] = msgspec.field(
        default=(LinkConfig("udpin:0.0.0.0:14550"),), name="link"
    )
    zenoh: ZenohConfig = ZenohConfig()
    #: The vehicle proxy's endpoints: a URL, one table, or several (``[[mavlink_out]]``, e.g. one
    #: per network).
    mavlink_out: str | MavlinkOutConfig | tuple[MavlinkOutConfig, ...] | None = None
    tlog: str | TlogConfig | None = None  # a path, or a table with rotation
    states_out: str | None = None  # JSON lines of every published state (for replay checks)
    state_db: str | None = None  # SQLite file of what must survive a restart (gcs.records.store)
    #: With a state DB: start with an empty one when the file is empty or not ours (the old file
    #: is set aside); without it such a file is an error.
    fresh_state: bool = False
    signing_key: str | None = (
        None  # key file (oceano keys create): the GCS signs every uplink frame
    )
    #: A folder of per-boat keys, ``<vessel id>.key`` (the boats' layout): each boat's telemetry
    #: is verified with, and its uplink signed with, its own key (the fleet key for the others).
    signing_key_dir: str | None = None
    geofence: str | None = None  # GeoJSON water polygon: operators' paths must stay inside
    radio: RadioConfig = RadioConfig()
    registry: RegistryConfig = RegistryConfig()
    planner: PlannerConfig = PlannerConfig()
    admission: AdmissionConfig = AdmissionConfig()
    limits: CommandLimits = CommandLimits()
    missions: tuple[MissionConfig, ...] = msgspec.field(default=(), name="mission")
    survey: SurveyConfig = SurveyConfig()
    mesh: MeshConfig = MeshConfig()
    paths: PathsConfig = PathsConfig()
    source: str = "<defaults>"

    @property
    def mavlink_outs(self) -> tuple[MavlinkOutConfig, ...]:
        """Every MAVLink-out endpoint, as tables (a bare URL shows network 0)."""
        out = self.mavlink_out
        if out is None:
            return ()
        if isinstance(out, str):
            return (MavlinkOutConfig(out),)
        return (out,) if isinstance(out, MavlinkOutConfig) else tuple(out)

    @property
    def tlog_config(self) -> TlogConfig | None:
        """The tlog as a table (a bare path: no rotation), or None."""
        return TlogConfig(path=self.tlog) if isinstance(self.tlog, str) else self.tlog

    def core(self, geofence: Any = None) -> CoreConfig:
        """The core's part of the tree (``geofence``: the loaded polygon, see
        :func:`load_geofence`)."""
        from dataclasses import replace

        r, p, a, lim = self.radio, self.planner, self.admission, self.limits
        profile = r.radio_profile()
        return replace(
            _CORE,
            fleet=self.fleet,
            origin=self.origin.geo,
            lost_after_s=self.registry.lost_after_s,
            baud=r.baud,
            rate_hz=r.rate_hz,
            cycle_s=r.cycle_s,
            uplink_reserve=r.uplink_reserve,
            depth_lend_share=r.depth_lend_share,
            guard_s=r.guard_s,
            max_frame_bytes=(
                r.max_frame_bytes if r.max_frame_bytes is not None else profile.packet_bytes
            ),
            radio=profile,
            depth_bytes_per_s=(
                r.depth_bytes_per_s
                if r.depth_bytes_per_s is not None
                else SURVEY_DEPTH_BYTES_PER_S
                if self.survey.area
                else 0.0
            ),
            spacing_m=p.spacing_m,
            window_points=p.window_points,
            roster=frozenset(a.roster),
            retention_s=a.retention_s,
            max_lead_s=a.max_lead_s,
            max_path_m=lim.max_path_m,
            max_points=lim.max_points,
            geofence=geofence,
        )


replace = msgspec.structs.replace  # the tree's own replace (flags on top of the file)
