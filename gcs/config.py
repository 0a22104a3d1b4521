"""The GCS's configuration: one typed, immutable tree, read from a TOML file, then flags on top.

Example ``gcs.toml``::

    fleet = "limfjord"
    tlog = "gcs.tlog"                      # every received frame, before processing
    # [tlog]                               # or as a table, rotated (README: "Disk."):
    # path = "gcs.tlog"                    # files gcs-<UTC start>.tlog beside gcs.tlog.index
    # rotate_mb = 100                      # a new file before one passes 100 MB
    # rotate_s = 3600                      # and an hour after a file's start (0: no limit)
    state_db = "gcs.db"                    # missions and uplink progress survive a restart
    signing_key = "fleet.key"              # oceano keys create: every uplink frame is signed,
                                           # and telemetry must be signed (see [admission])
    signing_key_dir = "keys"               # per-boat keys keys/<vessel id>.key
    geofence = "water.geojson"             # operators' paths must stay inside (GeoJSON polygon)

    [origin]                               # the mission origin of the fleet's local ENU frame
    lat_deg = 57.0525
    lon_deg = 9.9270

    [[link]]                               # one or more MAVLink endpoints
    url = "udpin:0.0.0.0:14550"            # udpin / udpout / serial:/dev/ttyUSB0:57600
    kind = "oceano"                        # or "standard" (stock autopilots)
    network = 0                            # a fleet of more than 254 boats: one network per radio
                                           # channel; vessel id = network * 1000 + system id
    accept_unsigned = false                # with a key: take unsigned telemetry here too

    [zenoh]
    mode = "router"                        # embedded router; or "peer" / "client"
    listen = ["tcp/127.0.0.1:7447"]
    connect = []                           # an existing zenohd mesh
    users_file = "zenoh-users.txt"         # user:password lines: every session must log in,
    operators = ["operator"]               # and only these accounts may send commands
    gcs_users = ["oceano-gcs"]             # accounts in the GCS's role (put vessel/**, queryables)
    user = "oceano-gcs"                    # this GCS's own login, when it joins a mesh
    password_file = "gcs.password"
    # listen = ["tls/0.0.0.0:7447"]        # the ship's network encrypted (README: "TLS"):
    # ca = "ca.pem"                        # the CA of every certificate on the bus
    # cert = "router.pem"                  # this GCS's certificate and its key (mode 0600)
    # key = "router.key"
    # mtls = true                          # consoles must show a certificate of the CA too
    # logins_per_s = 1.0                   # with users_file: logins a second per source address
    # login_burst = 5                      # after this many at once (0/s: no limit; loopback: none)

    [mavlink_out]
    url = "udpout:127.0.0.1:14551"         # the vehicle proxy: where QGroundControl/MAVProxy listen
    network = 0                            # whose vessels it shows (one endpoint per network)
    read_only_unsigned = false             # with signing_key: unsigned clients may still read

    [mesh]                                 # several GCS processes on one Zenoh mesh
    name = "mothership"                    # this GCS's name on the bus (default gcs-<host>-<pid>)
    # standby_for = "shore"                # listen only; take shore's networks over when it goes

    [radio]
    baud = 9600
    rate_hz = 5.0
    cycle_s = 1.0
    uplink_reserve = 0.15
    guard_s = 0.005                        # the radio's turnaround between slots (s)
    # depth_bytes_per_s = 8                # the depth slot's share a boat (default 8 with a survey)
    # depth_lend_share = 0.0               # depth turns the GCS may take for a waiting uplink
    # max_frame_bytes = 118                # the radio's packet: SiK 250 (118 with ECC), XBee 256
                                           # (default: the profile's)
    profile = "transparent"                # the radio: transparent | xbee (our own TDMA) |
                                           # sik (its own TDM; one boat per pair, a network each)
                                           # | sik-multipoint (the master's slots)
    # air_rate_kbps = 64                   # SiK AIR_SPEED (2, 4, 8, 16, 19, 24, 32, 48, 64, ...)
    # ecc = false                          # SiK Golay ECC: 118 B packets at twice the airtime
    # duty_cycle_pct = 100                 # SiK DUTY_CYCLE (%)
    # node_count = 4                       # sik-multipoint: radios, the master included

    [registry]
    lost_after_s = 3.0

    [planner]
    spacing_m = 2.0
    window_points = 20

    [admission]                            # who gets a slot
    roster = [1, 2, 3]                     # the fleet's vessel ids (empty: anyone authenticated)
    retention_s = 600                      # a vessel silent this long leaves plan, bus and DB
    max_lead_s = 10                        # how far a signed timestamp may lead our clock

    [limits]                               # what an operator's assign may ask for
    max_path_m = 50000
    max_points = 50000

    [survey]                               # a fleet survey, started once its vessels are found
    area = "limfjord"                      # a GeoJSON area file or a bundled area
    vessels = [1, 2, 3]
    swath_m = 40.0
    overlap = 0.1
    policy = "auto"                        # reallocate when a boat is lost ("manual": by command)
    order = "1a"                           # IHO S-44 order of the live bathymetry's cells

    [[mission]]                            # missions assigned when a vessel appears
    vessel = 1                             # vessel id (or sysid = N: the system id on network 0)
    file = "planner/data/limfjord_mission.toml"   # relative to this file
    offset_m = [0.0, 0.0]
    start = true

The tables are msgspec structs that refuse unknown fields (:mod:`gcs.config_tree`, re-exported
here): msgspec checks every table and key, at any depth, against the types and ranges written
there, so a typo (``[planner] spacing``, ``[[link]] netwrok = 1``) is an error naming the file, the
table and the key instead of a silent default. This module reads: a file (:func:`load_config`) or
a parsed document (:func:`config_from_dict`, the one ``oceano gcs`` lays its flags over), a refused
document walked against the tree so that the error names its key from the walk, not from
msgspec's message text, then what the types cannot say: URLs, names, vessel ids, and the files
named in the config, relative to it and checked before anything starts. Every error is a
:class:`ConfigError`.
"""

from __future__ import annotations

import tomllib
import types
import typing
from pathlib import Path
from typing import Annotated, Any

import msgspec

from .config_tree import (
    AdmissionConfig,
    CommandLimits,
    GcsConfig,
    LinkConfig,
    MavlinkOutConfig,
    MeshConfig,
    MissionConfig,
    OriginConfig,
    PathsConfig,
    PlannerConfig,
    RadioConfig,
    RegistryConfig,
    SurveyConfig,
    TlogConfig,
    ZenohConfig,
    replace,
)
from .errors import ConfigError
from .link.urls import LinkUrlError, parse_url
from .vessel_id import VesselIdError
from .vessel_id import check as check_vessel


def read_toml(path: str | Path) -> dict:
    """The parsed document of a ``gcs.toml``; raises :class:`ConfigError` naming the file and
    line."""
    p = Path(path)
    try:
        return tomllib.loads(p.read_text())
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read: {exc.strerror or exc}") from exc
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p}: {exc}") from exc


def load_config(path: str | Path) -> GcsConfig:
    """Read a ``gcs.toml``; raises :class:`ConfigError` naming the file, line or key."""
    return config_from_dict(read_toml(path), str(path), base=Path(path).parent)


class _Fault(msgspec.Struct, frozen=True):
    """Where a document fails the tree: the key path, what is wrong, and the value found there."""

    path: tuple[str | int, ...]
    what: str
    value: Any = ...
    unknown: str | None = None  # an unknown key of the table at ``path``
    known: tuple[str, ...] = ()  # the keys that table may have


def _where(path: tuple[str | int, ...]) -> str:
    """``link[0].network`` for ``("link", 0, "network")``."""
    return "".join(f"[{k}]" if isinstance(k, int) else f".{k}" for k in path).lstrip(".")


def _members(t: Any) -> tuple[Any, ...]:
    """The types a field accepts: the members of a union, else the type itself (Annotated
    unwrapped)."""
    if typing.get_origin(t) is Annotated:
        t = typing.get_args(t)[0]
    if typing.get_origin(t) in (typing.Union, types.UnionType):
        return tuple(m for a in typing.get_args(t) for m in _members(a))
    return (t,)


def _is_struct(t: Any) -> bool:
    return isinstance(t, type) and issubclass(t, msgspec.Struct)


def _fault(value: Any, t: Any, path: tuple[str | int, ...] = ()) -> _Fault | None:
    """The first place where ``value`` fails type ``t``, walking tables and arrays so that the path
    is known from the walk (msgspec's error carries its path only inside its message text)."""
    members = _members(t)
    if isinstance(value, dict):
        struct = next((m for m in members if _is_struct(m)), None)
        if struct is not None:
            return _struct_fault(value, struct, path)
    if isinstance(value, list):
        item = next(
            (
                typing.get_args(m)[0]
                for m in members
                if typing.get_origin(m) is tuple
                and len(typing.get_args(m)) == 2
                and typing.get_args(m)[1] is Ellipsis
            ),
            None,
        )
        if item is not None:
            for i, v in enumerate(value):
                if (f := _fault(v, item, (*path, i))) is not None:
                    return f
    try:
        msgspec.convert(value, t)
    except msgspec.ValidationError as exc:
        return _Fault(path, str(exc), value)
    return None


def _struct_fault(doc: dict, struct: type, path: tuple[str | int, ...]) -> _Fault | None:
    fields = {
        f.encode_name: f
        for f in msgspec.structs.fields(struct)
        if not (struct is GcsConfig and f.name == "source")
    }
    for key in doc:
        if key not in fields:
            return _Fault(path, "unknown key", unknown=key, known=tuple(sorted(fields)))
    for name, f in fields.items():
        if name in doc:
            if (fault := _fault(doc[name], f.type, (*path, name))) is not None:
                return fault
        elif f.required:
            return _Fault((*path, name), "missing: the table needs it")
    try:  # every key is right on its own: what is left is the table's own check (__post_init__)
        msgspec.convert(doc, struct)
    except msgspec.ValidationError as exc:
        return _Fault(path, str(exc), doc)
    return None


def _config_error(doc: dict, source: str) -> ConfigError:
    """The :class:`ConfigError` of a document the tree refuses, naming the key from the walk."""
    f = _fault(doc, GcsConfig) or _Fault((), "not a configuration")
    where = _where(f.path)
    if f.unknown is not None:
        return ConfigError(
            f"{source}: {where + ': ' if where else ''}unknown key {f.unknown!r}"
            + (f" (known: {', '.join(f.known)})" if f.known else ""),
            _where((*f.path, f.unknown)),
        )
    shown = "" if f.value is ... or isinstance(f.value, dict) else f" = {f.value!r}"
    return ConfigError(f"{source}: {where}{shown}: {f.what[0].lower() + f.what[1:]}", where)


def config_from_dict(doc: dict, source: str = "<dict>", base: Path | None = None) -> GcsConfig:
    """The configuration of a parsed TOML document; paths relative to ``base``."""
    if not isinstance(doc, dict):
        raise ConfigError(f"{source}: expected a table of keys")
    doc = dict(doc)
    if "source" in doc:  # where the tree came from: not a key of the file
        raise _config_error(doc, source)
    missions = doc.get("mission")
    if isinstance(missions, list):  # `sysid = N` is the vessel id on network 0
        doc["mission"] = [
            ({k: v for k, v in m.items() if k != "sysid"} | {"vessel": m["sysid"]})
            if isinstance(m, dict) and "sysid" in m and "vessel" not in m
            else m
            for m in missions
        ]
    try:
        cfg = msgspec.convert(doc, GcsConfig)
    except msgspec.ValidationError:
        raise _config_error(doc, source) from None
    return _checked(cfg, source, base)


def _checked(cfg: GcsConfig, w: str, base: Path | None) -> GcsConfig:
    """What the types cannot say: URLs, names, ids, and files that must exist (resolved)."""
    from .bus import BusKeyError, check_fleet
    from .bus.keys import check_gcs_name

    try:
        check_fleet(cfg.fleet)
    except BusKeyError as exc:
        raise ConfigError(f"{w}: fleet = {cfg.fleet!r}: {exc}", "fleet") from None
    for key in ("name", "standby_for"):
        try:
            if (value := getattr(cfg.mesh, key)) is not None:
                check_gcs_name(value)
        except BusKeyError as exc:
            raise ConfigError(f"{w}: mesh.{key} = {value!r}: {exc}", f"mesh.{key}") from None
    if cfg.mesh.standby_for is not None and cfg.mesh.standby_for == cfg.mesh.name:
        raise ConfigError(
            f"{w}: mesh.standby_for = {cfg.mesh.standby_for!r}: a GCS cannot stand by for itself",
            "mesh.standby_for",
        )
    for i, lc in enumerate(cfg.links):
        try:
            parse_url(lc.url)
        except LinkUrlError as exc:
            raise ConfigError(f"{w}: link[{i}].url: {exc}", f"link[{i}].url") from exc
    if not cfg.links:
        raise ConfigError(f"{w}: link: at least one link is needed", "link")
    outs = []
    for i, out in enumerate(cfg.mavlink_outs):
        where = "mavlink_out" if len(cfg.mavlink_outs) == 1 else f"mavlink_out[{i}]"
        try:
            parse_url(out.url)
        except LinkUrlError as exc:
            raise ConfigError(f"{w}: {where}.url: {exc}", f"{where}.url") from exc
        if out.signing_key is not None:
            path = _resolve(base, out.signing_key)
            if not path.exists():
                raise ConfigError(
                    f"{w}: {where}.signing_key = {out.signing_key!r}: no such file ({path})",
                    f"{where}.signing_key",
                )
            out = replace(out, signing_key=str(path))
        outs.append(out)
    try:
        roster = tuple(check_vessel(v) for v in cfg.admission.roster)
    except VesselIdError as exc:
        raise ConfigError(
            f"{w}: admission.roster = {list(cfg.admission.roster)}: expected vessel ids ({exc})",
            "admission.roster",
        ) from None
    seen: set[int] = set()
    for i, k in enumerate(cfg.survey.keel):
        kw = f"survey.keel[{i}].vessel"
        try:
            check_vessel(k.vessel)
        except VesselIdError as exc:
            raise ConfigError(f"{w}: {kw}: {exc}", kw) from None
        if k.vessel in seen:
            raise ConfigError(f"{w}: {kw} = {k.vessel}: that vessel has a limit already", kw)
        seen.add(k.vessel)
    changes: dict[str, Any] = {"source": w}
    if any(o.signing_key for o in outs):  # the operators' key files, resolved
        changes["mavlink_out"] = (
            outs[0] if isinstance(cfg.mavlink_out, MavlinkOutConfig) else tuple(outs)
        )
    if isinstance(cfg.tlog, TlogConfig):
        changes["tlog"] = replace(cfg.tlog, path=str(_resolve(base, cfg.tlog.path)))
    for name in ("tlog", "states_out", "state_db"):
        if isinstance(getattr(cfg, name), str):
            changes[name] = str(_resolve(base, getattr(cfg, name)))
    for name, kind in (
        ("signing_key", "file"),
        ("geofence", "file"),
        ("signing_key_dir", "directory"),
    ):
        value = getattr(cfg, name)
        if value is None:
            continue
        path = _resolve(base, value)
        if not (path.is_dir() if kind == "directory" else path.exists()):
            raise ConfigError(f"{w}: {name} = {value!r}: no such {kind} ({path})", name)
        changes[name] = str(path)
    z = cfg.zenoh
    zfiles = {
        k: str(_resolve(base, getattr(z, k)))
        for k in ("users_file", "password_file", "ca", "cert", "key")
        if getattr(z, k)
    }
    if zfiles:
        changes["zenoh"] = replace(z, **zfiles)
    from planner.mission import BUNDLED_MISSIONS

    missions = []
    for i, m in enumerate(cfg.missions):
        mw = f"{w}: mission[{i}]"
        mp = f"mission[{i}]"
        try:
            check_vessel(m.vid)
        except VesselIdError as exc:
            raise ConfigError(f"{mw}.vessel: {exc}", f"{mp}.vessel") from None
        path = _resolve(base, m.file)
        if not path.exists() and m.file in BUNDLED_MISSIONS:
            missions.append(m)  # a bundled name, read as every command reads it (planner.files)
            continue
        if not path.exists():
            raise ConfigError(
                f"{mw}.file = {m.file!r}: no such file ({path}), and not a bundled mission",
                f"{mp}.file",
            )
        missions.append(replace(m, file=str(path)))
    changes["missions"] = tuple(missions)
    sv = cfg.survey
    if sv.area is not None:
        from planner.survey_io import BUNDLED_AREAS

        if sv.area not in BUNDLED_AREAS:
            path = _resolve(base, sv.area)
            if not path.exists():
                raise ConfigError(
                    f"{w}: survey.area = {sv.area!r}: no such file ({path}), "
                    "and not a bundled area",
                    "survey.area",
                )
            sv = replace(sv, area=str(path))
        if not sv.vessels:
            raise ConfigError(
                f"{w}: survey.vessels: a survey with an area needs the vessel ids that sail it",
                "survey.vessels",
            )
        for v in sv.vessels:
            try:
                check_vessel(v)
            except VesselIdError as exc:
                raise ConfigError(f"{w}: survey.vessels: {exc}", "survey.vessels") from None
        changes["survey"] = sv
    if cfg.paths.missions is not None:
        folders = tuple(str(_resolve(base, f)) for f in cfg.paths.missions)
        for f in folders:
            if not Path(f).is_dir():
                raise ConfigError(
                    f"{w}: paths.missions: {f!r} is not a directory", "paths.missions"
                )
        changes["paths"] = replace(cfg.paths, missions=folders)
    changes["admission"] = replace(cfg.admission, roster=roster)
    return replace(cfg, **changes)


def _resolve(base: Path | None, value: str) -> Path:
    p = Path(value)
    return p if p.is_absolute() or base is None else base / p


__all__ = [
    "AdmissionConfig",
    "CommandLimits",
    "ConfigError",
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
    "config_from_dict",
    "load_config",
    "replace",
]
