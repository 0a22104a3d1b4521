"""Typed, immutable GCS configuration: a TOML file, then command-line flags on top.

Example ``gcs.toml``::

    fleet = "limfjord"
    tlog = "gcs.tlog"                      # every received frame, before processing
    state_db = "gcs.db"                    # missions and uplink progress survive a restart

    [origin]                               # the mission origin of the fleet's local ENU frame
    lat_deg = 57.0525
    lon_deg = 9.9270

    [[link]]                               # one or more MAVLink endpoints
    url = "udpin:0.0.0.0:14550"            # udpin / udpout / serial:/dev/ttyUSB0:57600
    kind = "oceano"                        # or "standard" (stock autopilots)
    accept_unsigned = false                # with a key: take unsigned telemetry here too
    network = 0                            # a fleet of more than 254 boats: one network per radio
                                           # channel; vessel id = network * 1000 + system id

    signing_key = "fleet.key"              # oceano keys create: every uplink frame is signed,
                                           # and telemetry must be signed (see [admission])
    signing_key_dir = "keys"               # per-boat keys keys/<vessel id>.key
    geofence = "water.geojson"             # operators' paths must stay inside (GeoJSON polygon)

    [admission]                            # who gets a slot
    roster = [1, 2, 3]                     # the fleet's vessel ids (empty: anyone authenticated)
    retention_s = 600                      # a vessel silent this long leaves plan, bus and DB
    max_lead_s = 10                        # how far a signed timestamp may lead our clock

    [limits]                               # what an operator's assign may ask for
    max_path_m = 50000
    max_points = 50000

    [zenoh]
    mode = "router"                        # embedded router; or "peer" / "client"
    listen = ["tcp/127.0.0.1:7447"]
    connect = []                           # an existing zenohd mesh
    users_file = "zenoh-users.txt"         # user:password lines: every session must log in,
    operators = ["operator"]               # and only these accounts may send commands
    gcs_users = ["oceano-gcs"]             # accounts with the GCS's role (put vessel/**, queryables)
    user = "oceano-gcs"                    # this GCS's own login, when it joins a mesh
    password_file = "gcs.password"

    [mavlink_out]
    url = "udpout:127.0.0.1:14551"         # where QGroundControl / MAVProxy listen

    [radio]
    baud = 9600
    rate_hz = 5.0
    cycle_s = 1.0
    uplink_reserve = 0.15

    [registry]
    lost_after_s = 3.0

    [planner]
    spacing_m = 2.0
    window_points = 20

    [[mission]]                            # missions assigned when a vessel appears
    vessel = 1                             # vessel id (or sysid = N: the system id on network 0)
    file = "planner/data/limfjord_mission.toml"   # relative to this file
    offset_m = [0.0, 0.0]
    start = true

Every error names the file and the key (:class:`ConfigError`), before anything starts; an
unknown key at any depth is an error (a typo never silently falls back to a default).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from planner import GeoOrigin

from .errors import GcsError
from .link.urls import LinkUrlError, parse_url
from .vessel_id import MAX_NETWORK, VesselIdError
from .vessel_id import check as check_vessel


class ConfigError(GcsError, ValueError):
    """A configuration value is missing, of the wrong type or out of range."""


@dataclass(frozen=True)
class LinkConfig:
    """One MAVLink endpoint; its system ids belong to ``network`` (see :mod:`gcs.vessel_id`)."""

    url: str
    kind: str = "oceano"
    network: int = 0
    #: Take unsigned telemetry on this link although the GCS holds keys (stock boats without
    #: signing): an explicit, per-link choice. Signed frames are still checked.
    accept_unsigned: bool = False

    @classmethod
    def from_arg(cls, text: str, kind: str = "oceano") -> "LinkConfig":
        """``URL`` or ``URL?network=N`` as the command line writes it; raises :class:`ConfigError`."""
        url, _, query = text.partition("?")
        network, unsigned = 0, False
        for part in query.split("&") if query else ():
            key, _, value = part.partition("=")
            if key == "network" and value.isdigit() and 0 <= int(value) <= MAX_NETWORK:
                network = int(value)
            elif key == "accept_unsigned" and value in ("0", "1"):
                unsigned = value == "1"
            else:
                raise ConfigError(f"link {text!r}: expected URL?network=N (N in 0..{MAX_NETWORK}) "
                                  "and/or &accept_unsigned=0|1")
        try:
            parse_url(url)
        except LinkUrlError as exc:
            raise ConfigError(str(exc)) from exc
        return cls(url, kind, network, unsigned)


@dataclass(frozen=True)
class MissionConfig:
    vid: int  # vessel id
    file: str
    offset_m: tuple[float, float] = (0.0, 0.0)
    start: bool = True


@dataclass(frozen=True)
class ZenohConfig:
    enabled: bool = True
    mode: str = "router"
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


@dataclass(frozen=True)
class AdmissionConfig:
    """Who gets a slot, and for how long a silent vessel is kept (seconds).

    ``roster`` empty: every vessel heard gets one, but only authenticated ones when the GCS holds
    a key. A vessel silent for ``retention_s`` leaves the plan, the bus and the state DB.
    ``max_lead_s``: how far a signed telemetry timestamp may lead the GCS's clock.
    """

    roster: tuple[int, ...] = ()  # vessel ids (gcs.vessel_id)
    retention_s: float = 600.0
    max_lead_s: float = 10.0


@dataclass(frozen=True)
class CommandLimits:
    """What an operator's ``assign`` may ask for: longer paths are refused before planning."""

    max_path_m: float = 50_000.0
    max_points: int = 50_000


@dataclass(frozen=True)
class GcsConfig:
    fleet: str = "default"
    origin: GeoOrigin = GeoOrigin(57.0525, 9.9270, 0.0)
    links: tuple[LinkConfig, ...] = (LinkConfig("udpin:0.0.0.0:14550"),)
    zenoh: ZenohConfig = ZenohConfig()
    mavlink_out: str | None = None
    tlog: str | None = None
    baud: int = 9600
    rate_hz: float = 5.0
    cycle_s: float = 1.0
    uplink_reserve: float = 0.15
    lost_after_s: float = 3.0
    spacing_m: float = 2.0
    window_points: int = 20
    missions: tuple[MissionConfig, ...] = ()
    states_out: str | None = None  # JSON lines of every published state (for replay checks)
    state_db: str | None = None  # SQLite file of what must survive a restart (gcs.store)
    signing_key: str | None = None  # key file (oceano keys create): the GCS signs every uplink frame
    #: A folder of per-boat keys, ``<vessel id>.key`` (the boats' layout): each boat's telemetry
    #: is verified with, and its uplink signed with, its own key (the fleet key for the others).
    signing_key_dir: str | None = None
    geofence: str | None = None  # GeoJSON water polygon: operators' paths must stay inside
    #: With a state DB: start with an empty one when the file is empty, missing or not ours
    #: (without it such a file is an error).
    fresh_state: bool = False
    admission: AdmissionConfig = AdmissionConfig()
    limits: CommandLimits = CommandLimits()
    source: str = "<defaults>"


_TOP_KEYS = {"fleet", "tlog", "origin", "link", "zenoh", "mavlink_out", "radio", "registry", "planner", "mission",
             "states_out", "state_db", "signing_key", "signing_key_dir", "geofence", "fresh_state", "admission",
             "limits"}
_TABLE_KEYS = {
    "origin": {"lat_deg", "lon_deg", "alt_m"},
    "link": {"url", "kind", "network", "accept_unsigned"},
    "zenoh": {"enabled", "mode", "listen", "connect", "users_file", "operators", "user", "password_file",
              "gcs_users"},
    "mavlink_out": {"url"},
    "radio": {"baud", "rate_hz", "cycle_s", "uplink_reserve"},
    "registry": {"lost_after_s"},
    "planner": {"spacing_m", "window_points"},
    "mission": {"vessel", "sysid", "file", "offset_m", "start"},
    "admission": {"roster", "retention_s", "max_lead_s"},
    "limits": {"max_path_m", "max_points"},
}


def _known(table: dict, name: str, where: str) -> None:
    """Refuse a key the table does not have, naming the file, the table and the key."""
    unknown = sorted(set(table) - _TABLE_KEYS[name])
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {unknown} (known: {sorted(_TABLE_KEYS[name])})")


def _get(table: dict, key: str, kinds: type | tuple[type, ...], where: str, default: Any = None,
         check=None, allowed: str = "") -> Any:
    if key not in table:
        return default
    value = table[key]
    if isinstance(value, bool) and bool not in (kinds if isinstance(kinds, tuple) else (kinds,)):
        raise ConfigError(f"{where}.{key} = {value!r}: expected {allowed or kinds}")
    if not isinstance(value, kinds):
        raise ConfigError(f"{where}.{key} = {value!r}: expected {allowed or getattr(kinds, '__name__', kinds)}")
    if check is not None and not check(value):
        raise ConfigError(f"{where}.{key} = {value!r}: expected {allowed}")
    return value


def load_config(path: str | Path) -> GcsConfig:
    """Read a ``gcs.toml``; raises :class:`ConfigError` naming the file, line or key."""
    p = Path(path)
    try:
        doc = tomllib.loads(p.read_text())
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read: {exc.strerror or exc}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: {exc}") from exc
    return config_from_dict(doc, str(p), base=p.parent)


def config_from_dict(doc: dict, source: str = "<dict>", base: Path | None = None) -> GcsConfig:
    w = source
    unknown = set(doc) - _TOP_KEYS
    if unknown:
        raise ConfigError(f"{w}: unknown key(s) {sorted(unknown)} (known: {sorted(_TOP_KEYS)})")
    pos = lambda v: v > 0  # noqa: E731
    kw: dict[str, Any] = {"source": source}
    kw["fleet"] = _get(doc, "fleet", str, w, "default", lambda s: s and "/" not in s and "*" not in s,
                       "a name without '/' or '*'")
    if "tlog" in doc:
        kw["tlog"] = str(_resolve(base, _get(doc, "tlog", str, w)))
    if "states_out" in doc:
        kw["states_out"] = str(_resolve(base, _get(doc, "states_out", str, w)))
    if "state_db" in doc:
        kw["state_db"] = str(_resolve(base, _get(doc, "state_db", str, w)))
    if "signing_key" in doc:
        path = _resolve(base, _get(doc, "signing_key", str, w))
        if not path.exists():
            raise ConfigError(f"{w}: signing_key = {doc['signing_key']!r}: no such file ({path})")
        kw["signing_key"] = str(path)
    if "signing_key_dir" in doc:
        path = _resolve(base, _get(doc, "signing_key_dir", str, w))
        if not path.is_dir():
            raise ConfigError(f"{w}: signing_key_dir = {doc['signing_key_dir']!r}: not a directory ({path})")
        kw["signing_key_dir"] = str(path)
    if "geofence" in doc:
        path = _resolve(base, _get(doc, "geofence", str, w))
        if not path.exists():
            raise ConfigError(f"{w}: geofence = {doc['geofence']!r}: no such file ({path})")
        kw["geofence"] = str(path)
    if "fresh_state" in doc:
        kw["fresh_state"] = _get(doc, "fresh_state", bool, w, False)
    if "admission" in doc:
        a = _get(doc, "admission", dict, w, allowed="a table")
        aw = f"{w}: admission"
        _known(a, "admission", aw)
        roster = _get(a, "roster", list, aw, [])
        try:
            ids = tuple(check_vessel(v) for v in roster)
        except VesselIdError as exc:
            raise ConfigError(f"{aw}.roster = {roster!r}: expected vessel ids ({exc})") from None
        kw["admission"] = AdmissionConfig(
            ids, float(_get(a, "retention_s", (int, float), aw, 600.0, pos, "a positive number of seconds")),
            float(_get(a, "max_lead_s", (int, float), aw, 10.0, lambda v: 0 <= v <= 3600, "0 to 3600 s")))
    if "limits" in doc:
        lim = _get(doc, "limits", dict, w, allowed="a table")
        lw_ = f"{w}: limits"
        _known(lim, "limits", lw_)
        kw["limits"] = CommandLimits(
            float(_get(lim, "max_path_m", (int, float), lw_, 50_000.0, lambda v: 0 < v <= 1e6, "0 to 1e6 m")),
            _get(lim, "max_points", int, lw_, 50_000, lambda v: 1 <= v <= 1_000_000, "1 to 1 000 000"))
    if "origin" in doc:
        o = _get(doc, "origin", dict, w, allowed="a table")
        ow = f"{w}: origin"
        _known(o, "origin", ow)
        lat = _get(o, "lat_deg", (int, float), ow, None, lambda v: -90 <= v <= 90, "latitude in [-90, 90]")
        lon = _get(o, "lon_deg", (int, float), ow, None, lambda v: -180 <= v <= 180, "longitude in [-180, 180]")
        if lat is None or lon is None:
            raise ConfigError(f"{ow}: needs lat_deg and lon_deg")
        kw["origin"] = GeoOrigin(float(lat), float(lon), float(_get(o, "alt_m", (int, float), ow, 0.0)))
    if "link" in doc:
        links = _get(doc, "link", list, w, allowed="an array of [[link]] tables")
        out = []
        for i, item in enumerate(links):
            lw = f"{w}: link[{i}]"
            if not isinstance(item, dict) or "url" not in item:
                raise ConfigError(f"{lw}: needs url = \"udpin:HOST:PORT\" (or udpout:, serial:)")
            _known(item, "link", lw)
            url = _get(item, "url", str, lw)
            try:
                parse_url(url)
            except LinkUrlError as exc:
                raise ConfigError(f"{lw}.url: {exc}") from exc
            kind = _get(item, "kind", str, lw, "oceano", lambda k: k in ("oceano", "standard"), "oceano or standard")
            network = _get(item, "network", int, lw, 0, lambda v: 0 <= v <= MAX_NETWORK, f"0 to {MAX_NETWORK}")
            out.append(LinkConfig(url, kind, network, _get(item, "accept_unsigned", bool, lw, False)))
        if not out:
            raise ConfigError(f"{w}: link: at least one link is needed")
        kw["links"] = tuple(out)
    if "zenoh" in doc:
        z = _get(doc, "zenoh", dict, w, allowed="a table")
        zw = f"{w}: zenoh"
        _known(z, "zenoh", zw)
        kw["zenoh"] = ZenohConfig(
            enabled=_get(z, "enabled", bool, zw, True),
            mode=_get(z, "mode", str, zw, "router", lambda m: m in ("router", "peer", "client"),
                      "router, peer or client"),
            listen=tuple(_get(z, "listen", list, zw, ["tcp/127.0.0.1:7447"])),
            connect=tuple(_get(z, "connect", list, zw, [])),
            users_file=str(_resolve(base, _get(z, "users_file", str, zw))) if "users_file" in z else None,
            operators=tuple(_get(z, "operators", list, zw, ["operator"])),
            user=_get(z, "user", str, zw, None),
            password_file=str(_resolve(base, _get(z, "password_file", str, zw))) if "password_file" in z else None,
            gcs_users=tuple(_get(z, "gcs_users", list, zw, ["oceano-gcs"])),
        )
    if "mavlink_out" in doc:
        m = _get(doc, "mavlink_out", dict, w, allowed="a table with url")
        _known(m, "mavlink_out", f"{w}: mavlink_out")
        url = _get(m, "url", str, f"{w}: mavlink_out")
        try:
            parse_url(url)
        except LinkUrlError as exc:
            raise ConfigError(f"{w}: mavlink_out.url: {exc}") from exc
        kw["mavlink_out"] = url
    if "radio" in doc:
        r = _get(doc, "radio", dict, w, allowed="a table")
        rw = f"{w}: radio"
        _known(r, "radio", rw)
        kw["baud"] = _get(r, "baud", int, rw, 9600, pos, "a positive integer")
        kw["rate_hz"] = float(_get(r, "rate_hz", (int, float), rw, 5.0, pos, "a positive number"))
        kw["cycle_s"] = float(_get(r, "cycle_s", (int, float), rw, 1.0, pos, "a positive number"))
        kw["uplink_reserve"] = float(_get(r, "uplink_reserve", (int, float), rw, 0.15, lambda v: 0 <= v < 1,
                                          "a fraction in [0, 1)"))
    if "registry" in doc:
        r = _get(doc, "registry", dict, w, allowed="a table")
        _known(r, "registry", f"{w}: registry")
        kw["lost_after_s"] = float(_get(r, "lost_after_s", (int, float), f"{w}: registry", 3.0, pos,
                                        "a positive number of seconds"))
    if "planner" in doc:
        r = _get(doc, "planner", dict, w, allowed="a table")
        pw = f"{w}: planner"
        _known(r, "planner", pw)
        kw["spacing_m"] = float(_get(r, "spacing_m", (int, float), pw, 2.0, pos, "a positive distance"))
        kw["window_points"] = _get(r, "window_points", int, pw, 20, lambda v: 1 <= v <= 40, "1 to 40")
    if "mission" in doc:
        items = _get(doc, "mission", list, w, allowed="an array of [[mission]] tables")
        out_m = []
        for i, item in enumerate(items):
            mw = f"{w}: mission[{i}]"
            if not isinstance(item, dict):
                raise ConfigError(f"{mw}: expected a table")
            _known(item, "mission", mw)
            sysid = _get(item, "sysid", int, mw, None, lambda v: 1 <= v <= 254, "a system id in [1, 254]")
            vid = _get(item, "vessel", int, mw, sysid)
            try:
                vid = None if vid is None else check_vessel(vid)
            except VesselIdError as exc:
                raise ConfigError(f"{mw}.vessel: {exc}") from None
            file = _get(item, "file", str, mw)
            if vid is None or file is None:
                raise ConfigError(f"{mw}: needs vessel (or sysid) and file")
            path = _resolve(base, file)
            if not path.exists():
                raise ConfigError(f"{mw}.file = {file!r}: no such file ({path})")
            off = _get(item, "offset_m", list, mw, [0.0, 0.0], lambda v: len(v) == 2, "[east_m, north_m]")
            out_m.append(MissionConfig(vid, str(path), (float(off[0]), float(off[1])),
                                       _get(item, "start", bool, mw, True)))
        kw["missions"] = tuple(out_m)
    return GcsConfig(**kw)


def _resolve(base: Path | None, value: str) -> Path:
    p = Path(value)
    return p if p.is_absolute() or base is None else base / p


__all__ = ["AdmissionConfig", "CommandLimits", "ConfigError", "GcsConfig", "LinkConfig", "MissionConfig", "ZenohConfig", "config_from_dict",
           "load_config"]
