"""``oceano gcs``: the ground control service on the mothership."""

from __future__ import annotations

import argparse
import logging

COMMAND = "gcs"
HELP = "run the GCS: fuse the fleet's telemetry, uplink sub-waypoints, publish on Zenoh"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from gcs.link.urls import FORM_HELP

    parser.add_argument(
        "--config",
        metavar="FILE",
        help="gcs.toml; flags override it. A documented example, every key with its default and "
        "what it is for: oceano gcs --print-config > gcs.toml",
    )
    parser.add_argument(
        "--print-config",
        action="store_true",
        help="write the configuration --config and the flags give (without them: the defaults) "
        "as TOML on stdout, and exit",
    )
    parser.add_argument(
        "--link",
        action="append",
        metavar="URL",
        help=f"MAVLink endpoint: {FORM_HELP}; repeatable. "
        "URL?network=N puts its boats on network N: vessel id N*1000 + system id",
    )
    parser.add_argument(
        "--standard-link",
        action="append",
        metavar="URL",
        help="a link of stock MAVLink boats, driven through MAVSDK (e.g. udpin:0.0.0.0:14560); "
        "added to the others, repeatable",
    )
    parser.add_argument("--fleet", help="fleet name (Zenoh key prefix oceano/<fleet>)")
    parser.add_argument(
        "--name",
        metavar="NAME",
        help="this GCS's name on the Zenoh mesh (oceano/<fleet>/gcs/<NAME>; default "
        "gcs-<host>-<pid>): it claims the networks of its links, and a network another GCS owns "
        "is refused",
    )
    parser.add_argument(
        "--standby-for",
        metavar="NAME",
        help="stand by for GCS NAME: listen on the links only, follow its missions, and take its "
        "networks over (transmitting) when its liveliness token goes",
    )
    parser.add_argument(
        "--zenoh-listen",
        action="append",
        metavar="ENDPOINT",
        help="embedded router endpoint (default tcp/127.0.0.1:7447)",
    )
    parser.add_argument(
        "--zenoh-connect",
        action="append",
        metavar="ENDPOINT",
        help="join an existing Zenoh router mesh instead of being the router",
    )
    parser.add_argument("--no-zenoh", action="store_true", help="no Zenoh at all")
    parser.add_argument(
        "--cfg",
        action="append",
        default=[],
        metavar="KEY:VALUE",
        help="Zenoh configuration override (json5 value), repeatable",
    )
    parser.add_argument(
        "--mavlink-out",
        action="append",
        metavar="URL",
        help="MAVLink out for QGC/MAVProxy, e.g. udpout:127.0.0.1:14551; repeatable (one endpoint "
        "each, replacing the config's [[mavlink_out]]); URL?network=N serves network N's vessels",
    )
    parser.add_argument(
        "--mavlink-out-key",
        metavar="FILE",
        help="the operators' own signing key for MAVLink out (never the fleet key or a boat's): "
        "clients must sign with it; required when the GCS has --signing-key(-dir)",
    )
    parser.add_argument("--tlog", metavar="FILE", help="write every received frame here")
    parser.add_argument(
        "--states-out", metavar="FILE", help="append every published state as a JSON line"
    )
    parser.add_argument(
        "--signing-key",
        metavar="FILE",
        help="sign every uplink frame with this MAVLink 2 key (oceano keys create FILE)",
    )
    parser.add_argument(
        "--signing-key-dir",
        metavar="DIR",
        help="per-boat keys DIR/<vessel id>.key (the boats' layout): each boat's telemetry is "
        "verified with, and its uplink signed with, its own key",
    )
    parser.add_argument(
        "--accept-unsigned",
        action="store_true",
        help="with a key: still take unsigned telemetry on every --link (stock boats without "
        "signing); per link: URL?accept_unsigned=1",
    )
    parser.add_argument(
        "--geofence",
        metavar="FILE",
        help="GeoJSON water polygon: operators' paths that leave it are refused",
    )
    parser.add_argument(
        "--roster",
        metavar="IDS",
        help="the fleet's vessel ids, comma separated (e.g. 1,2,3,1001): only they get a slot",
    )
    parser.add_argument(
        "--zenoh-users",
        metavar="FILE",
        help="user:password lines: every Zenoh session must log in; consoles read, only "
        "operators command",
    )
    parser.add_argument(
        "--zenoh-user",
        metavar="NAME",
        help="this GCS's own Zenoh account, to log in to a secured mesh (--zenoh-connect)",
    )
    parser.add_argument(
        "--zenoh-password-file", metavar="FILE", help="the password of --zenoh-user"
    )
    parser.add_argument(
        "--zenoh-operator",
        action="append",
        metavar="NAME",
        help="an account of --zenoh-users that may send commands (default: operator)",
    )
    parser.add_argument(
        "--zenoh-tls-ca",
        metavar="PEM",
        help="the CA of the bus's certificates (for tls/ endpoints: --zenoh-listen tls/HOST:PORT)",
    )
    parser.add_argument(
        "--zenoh-tls-cert", metavar="PEM", help="this GCS's TLS certificate, signed by the CA"
    )
    parser.add_argument(
        "--zenoh-tls-key", metavar="PEM", help="the private key of --zenoh-tls-cert (mode 0600)"
    )
    parser.add_argument(
        "--zenoh-mtls",
        action="store_true",
        help="mutual TLS: refuse a session without a certificate of --zenoh-tls-ca",
    )
    parser.add_argument(
        "--state-db",
        metavar="FILE",
        help="SQLite file of missions and uplink progress: a restart resumes from it",
    )
    parser.add_argument(
        "--fresh-state",
        action="store_true",
        help="with --state-db: start empty when the file is empty or not an oceano state DB "
        "(otherwise that is an error)",
    )
    parser.add_argument(
        "--mission",
        action="append",
        default=[],
        metavar="VESSEL:FILE",
        help="assign a mission file to a vessel (its id: the system id on network 0) when it "
        "appears, and start it",
    )
    parser.add_argument(
        "--lost-after", type=float, metavar="S", help="declare a silent vessel lost after S s"
    )
    parser.add_argument(
        "--radio-profile",
        choices=("transparent", "sik", "sik-multipoint", "xbee"),
        help="the radio under the links ([radio] profile): transparent and xbee run our own "
        "TDMA; on sik (one boat per radio pair) and sik-multipoint the radio's own TDM is the "
        "channel ([radio] air_rate_kbps, ecc, duty_cycle_pct, node_count)",
    )
    parser.add_argument(
        "--duration", type=float, metavar="S", help="stop after S seconds (wall clock)"
    )
    parser.add_argument(
        "--time-scale",
        type=float,
        default=1.0,
        metavar="X",
        help="run the GCS clock X times faster than the wall clock (for simulators run with "
        "--speed X; timeouts, cycles and the lost-vessel silence are in scaled seconds)",
    )
    parser.add_argument("--summary-out", metavar="FILE", help="write a JSON summary at exit")
    talk = parser.add_mutually_exclusive_group()
    talk.add_argument(
        "-v",
        "--verbose",
        action="store_true",
        help="also the service's detail (links, plans, uplinks)",
    )
    talk.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        help="only errors: no startup line, vessel news or fleet summary",
    )


def build_config(args: argparse.Namespace, absolute: bool = False):
    """The configuration: the flags as an overlay on the ``--config`` document, validated once by
    :func:`gcs.config.config_from_dict`; an error a flag's value causes names the flag.
    ``absolute``: every path in it absolute (the file's and the flags'), so that the tree written
    to a file anywhere (``--print-config``) names the same files."""
    from pathlib import Path

    from gcs.config import ConfigError, config_from_dict, read_toml

    doc = read_toml(args.config) if args.config else {}
    source = str(Path(args.config)) if args.config else "<defaults>"
    base = Path(args.config).parent if args.config else None
    if absolute:
        base = Path.cwd() if base is None else base.resolve()
    doc, flags = overlay(args, doc, absolute=base is not None)
    try:
        return config_from_dict(doc, source, base=base)
    except ConfigError as exc:
        flag = next((f for key, f in flags.items() if _under(exc.path, key)), None)
        if flag is None:
            raise
        text = str(exc)
        raise ConfigError(f"{flag}: {text.removeprefix(source + ': ')}", exc.path) from None


def _under(path: str | None, key: str) -> bool:
    """Whether the key path ``path`` (``link[0].url``) is ``key`` or inside it."""
    return path is not None and (path == key or path.startswith((key + ".", key + "[")))


def overlay(
    args: argparse.Namespace, doc: dict, absolute: bool = False
) -> tuple[dict, dict[str, str]]:
    """``doc`` with the flags on top, in the file's own shape, and which key each flag set (``{key
    path: flag}``, to name the flag in an error). Paths a flag gives are the working directory's:
    ``absolute`` makes them so, when the file's own are read from its folder."""
    import os
    from pathlib import Path

    from msgspec import to_builtins

    from gcs.config import ConfigError, GcsConfig, LinkConfig

    doc, flags = dict(doc), {}

    def put(key: str, value, flag: str, table: str | None = None) -> None:
        if table is None:
            doc[key] = value
        else:
            doc[table] = {
                **(doc.get(table) if isinstance(doc.get(table), dict) else {}),
                key: value,
            }
        flags[key if table is None else f"{table}.{key}"] = flag

    def path(value: str) -> str:
        return os.path.abspath(value) if absolute else value

    def links(flag: str, texts: list[str], kind: str) -> list[dict]:
        try:
            return [to_builtins(LinkConfig.from_arg(t, kind)) for t in texts]
        except ConfigError as exc:
            raise ConfigError(f"{flag}: {exc}") from None

    if args.link:
        doc["link"] = links("--link", args.link, "oceano")
        flags.update({f"link[{i}]": "--link" for i in range(len(args.link))})
    if args.standard_link:
        have = doc.get("link", to_builtins(GcsConfig().links))
        have = list(have) if isinstance(have, list) else [have]
        doc["link"] = have + links("--standard-link", args.standard_link, "standard")
        flags.update({f"link[{i}]": "--standard-link" for i in range(len(have), len(doc["link"]))})
    if args.accept_unsigned:
        have = doc.get("link", to_builtins(GcsConfig().links))
        doc["link"] = [
            {**lc, "accept_unsigned": True} if isinstance(lc, dict) else lc
            for lc in (have if isinstance(have, list) else [have])
        ]
    for flag, key, value in (
        ("--fleet", "fleet", args.fleet),
        ("--states-out", "states_out", args.states_out),
        ("--state-db", "state_db", args.state_db),
        ("--geofence", "geofence", args.geofence),
        ("--signing-key", "signing_key", args.signing_key),
        ("--signing-key-dir", "signing_key_dir", args.signing_key_dir),
    ):
        if value:
            put(key, value if key == "fleet" else path(value), flag)
    if args.fresh_state:
        put("fresh_state", True, "--fresh-state")
    if args.name:
        put("name", args.name, "--name", "mesh")
    if args.standby_for:
        put("standby_for", args.standby_for, "--standby-for", "mesh")
    _zenoh(args, put, path)
    if args.roster:
        try:
            put(
                "roster",
                [int(t) for t in args.roster.split(",") if t.strip()],
                "--roster",
                "admission",
            )
        except ValueError as exc:
            raise ConfigError(
                f"--roster {args.roster!r}: expected vessel ids like 1,2,1001 ({exc})"
            ) from None
    if args.mavlink_out:
        put("mavlink_out", list(_mavlink_outs(args.mavlink_out)), "--mavlink-out")
        flags.update({f"mavlink_out[{i}]": "--mavlink-out" for i in range(len(args.mavlink_out))})
    if args.tlog:  # the path from the flag, the rotation of the file's [tlog]
        tlog = doc.get("tlog")
        put(
            "tlog",
            {**tlog, "path": path(args.tlog)} if isinstance(tlog, dict) else path(args.tlog),
            "--tlog",
        )
    if args.mavlink_out_key:
        outs = doc.get("mavlink_out")
        outs = (
            []
            if outs is None
            else [
                {"url": o} if isinstance(o, str) else o
                for o in (outs if isinstance(outs, list) else [outs])
            ]
        )
        if not outs:
            raise ConfigError(
                "--mavlink-out-key: no MAVLink out to sign (--mavlink-out URL or [mavlink_out] url)"
            )
        doc["mavlink_out"] = [
            o
            if not isinstance(o, dict) or o.get("signing_key")
            else {**o, "signing_key": path(args.mavlink_out_key)}
            for o in outs
        ]
        flags.update(
            {f"mavlink_out[{i}].signing_key": "--mavlink-out-key" for i in range(len(outs))}
        )
    if args.lost_after is not None:
        put("lost_after_s", args.lost_after, "--lost-after", "registry")
    if args.radio_profile is not None:
        put("profile", args.radio_profile, "--radio-profile", "radio")
    missions = doc.get("mission", [])
    missions = list(missions) if isinstance(missions, list) else [missions]
    for spec in args.mission:
        vid, sep, file = spec.partition(":")
        if not sep or not vid.isdigit():
            raise ConfigError(
                f"--mission {spec!r}: expected VESSEL:FILE (a file, or a bundled mission)"
            )
        flags[f"mission[{len(missions)}]"] = f"--mission {spec!r}"
        # a file here is the working directory's; any other name may be a bundled mission
        missions.append({"vessel": int(vid), "file": path(file) if Path(file).exists() else file})
    if args.mission:
        doc["mission"] = missions
    return doc, flags


def _zenoh(args: argparse.Namespace, put, path) -> None:
    """The ``--zenoh-*`` flags (and ``--no-zenoh``, ``--cfg``) onto ``[zenoh]``."""
    z = "zenoh"
    if args.no_zenoh:
        put("enabled", False, "--no-zenoh", z)
    if args.zenoh_listen:
        put("listen", list(args.zenoh_listen), "--zenoh-listen", z)
    if args.zenoh_connect:  # joining a mesh: listen only where asked to
        put("mode", "peer", "--zenoh-connect", z)
        put("connect", list(args.zenoh_connect), "--zenoh-connect", z)
        put("listen", list(args.zenoh_listen or ()), "--zenoh-listen", z)
    if args.cfg:
        put("overrides", list(args.cfg), "--cfg", z)
    if args.zenoh_users:
        put("users_file", path(args.zenoh_users), "--zenoh-users", z)
    if args.zenoh_operator:
        put("operators", list(args.zenoh_operator), "--zenoh-operator", z)
    if args.zenoh_user:
        put("user", args.zenoh_user, "--zenoh-user", z)
        put(
            "password_file",
            args.zenoh_password_file and path(args.zenoh_password_file),
            "--zenoh-password-file",
            z,
        )
    for flag, key in (
        ("zenoh_tls_ca", "ca"),
        ("zenoh_tls_cert", "cert"),
        ("zenoh_tls_key", "key"),
        ("zenoh_mtls", "mtls"),
    ):
        if value := getattr(args, flag):
            put(key, value if key == "mtls" else path(value), "--" + flag.replace("_", "-"), z)


def _mavlink_outs(texts: list[str]) -> list[dict]:
    """``--mavlink-out URL[?network=N]``, each an endpoint (the query as ``--link`` writes it)."""
    from gcs.config import ConfigError, LinkConfig

    outs = []
    for text in texts:
        try:
            lc = LinkConfig.from_arg(text)
        except ConfigError as exc:
            raise ConfigError(f"--mavlink-out: {exc}") from None
        if lc.accept_unsigned:
            raise ConfigError(
                f"--mavlink-out {text!r}: accept_unsigned is a link's; an endpoint takes ?network=N"
            )
        outs.append({"url": lc.url, "network": lc.network})
    return outs


def _mesh(cfg, bus):
    """This GCS's role on the mesh (its name, its networks, whom it stands by for); None without
    Zenoh."""
    if bus is None:
        return None
    from gcs.mesh import MeshRole, MeshShell, default_name

    role = MeshRole(
        cfg.mesh.name or default_name(),
        frozenset(lc.network for lc in cfg.links),
        standby_for=cfg.mesh.standby_for,
    )
    return MeshShell(bus, role)


class _Words(logging.Formatter):
    """``HH:MM:SS text`` for what a person is told; the level and the logger's name for the rest."""

    def __init__(self, events: str) -> None:
        super().__init__("%(asctime)s %(levelname)s %(name)s: %(message)s", "%H:%M:%S")
        self._events = events
        self._plain = logging.Formatter("%(asctime)s %(message)s", "%H:%M:%S")

    def format(self, record: logging.LogRecord) -> str:
        return self._plain.format(record) if record.name == self._events else super().format(record)


def setup_logging(verbose: bool = False, quiet: bool = False) -> None:
    """stderr: the service's news at INFO (see :data:`gcs.service.words`), everything else
    from WARNING; ``verbose`` shows all of INFO, ``quiet`` only errors."""
    from gcs.service.shell import words

    handler = logging.StreamHandler()
    handler.setFormatter(_Words(words.name))
    logging.basicConfig(
        level=logging.ERROR if quiet else logging.INFO if verbose else logging.WARNING,
        handlers=[handler],
        force=True,
    )
    words.setLevel(logging.ERROR if quiet else logging.INFO)


def run(args: argparse.Namespace) -> int:
    import asyncio
    import sys

    from gcs.errors import GcsError

    if args.print_config:
        return print_config(args)
    setup_logging(verbose=args.verbose, quiet=args.quiet)
    try:
        cfg = build_config(args)
    except GcsError as exc:
        print(f"oceano gcs: {exc}", file=sys.stderr)
        return 2
    if not args.time_scale > 0:
        print(f"oceano gcs: --time-scale {args.time_scale}: must be positive", file=sys.stderr)
        return 2
    try:
        return asyncio.run(_main(cfg, args.duration, args.summary_out, args.time_scale))
    except GcsError as exc:
        print(f"oceano gcs: {in_use(exc, cfg, args) or exc}", file=sys.stderr)
        return 2


def print_config(args: argparse.Namespace) -> int:
    """``--print-config``: the configuration the flags and ``--config`` give (the defaults without
    either) as a ``gcs.toml`` on stdout, each table under its own documentation; nothing runs."""
    import sys

    from gcs.cli._toml import config_toml
    from gcs.errors import GcsError

    try:
        cfg = build_config(args, absolute=True)
    except GcsError as exc:
        print(f"oceano gcs: {exc}", file=sys.stderr)
        return 2
    sys.stdout.write(config_toml(cfg))
    return 0


def in_use(exc: BaseException, cfg, args: argparse.Namespace) -> str | None:
    """A port this GCS would listen on that another process holds, in words that name the flag
    that moves it (``--zenoh-listen``, ``--link``, ``--mavlink-out``); None for any other
    error."""
    import errno
    import re

    from gcs.errors import BusOpenError, TransportError

    if isinstance(exc, BusOpenError):
        found = re.search(r"bound to (\S+?): \[.*(Address already in use|os error 98)", str(exc))
        if found is None:
            return None
        where = found.group(1)
        whence = (
            "--zenoh-listen"
            if args.zenoh_listen
            else f"[zenoh] listen of {args.config}"
            if args.config
            else "the default --zenoh-listen"
        )
        return (
            f"{whence} {where}: the port is in use (another oceano gcs, or a zenohd?); "
            f"move it with --zenoh-listen {where.rpartition(':')[0]}:PORT, or run --no-zenoh"
        )
    cause = exc.__cause__
    if not isinstance(exc, TransportError) or getattr(cause, "errno", None) != errno.EADDRINUSE:
        return None
    url = str(exc).partition(": ")[0]
    flag, kind = "--link", "link"
    if any(o.url == url for o in cfg.mavlink_outs):
        flag, kind = "--mavlink-out", "mavlink_out"
    given = args.link if flag == "--link" else args.mavlink_out
    whence = flag if given else f"[[{kind}]] url of {args.config}" if args.config else flag
    return (
        f"{whence} {url}: port {url.rpartition(':')[2]} is in use (another oceano gcs, or another "
        f"program, holds it); give {flag} another port"
    )


async def _main(
    cfg, duration: float | None, summary_out: str | None, time_scale: float = 1.0
) -> int:
    import asyncio
    import contextlib
    import json
    import signal
    import sys
    import time

    from gcs.cli._stop import StopReason, stop_words
    from gcs.errors import GcsError
    from gcs.service.shell import GcsService, words

    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    reason = StopReason()
    reason.install(loop, stop.set, duration)
    bus_cm = contextlib.nullcontext(None)
    if cfg.zenoh.enabled:
        from gcs.bus import BusConfig, FleetBus, read_credentials

        z = cfg.zenoh
        try:
            credentials = read_credentials(z.user, z.password_file) if z.user else None
            bus_cm = FleetBus(
                BusConfig(
                    fleet=cfg.fleet,
                    mode=z.mode,
                    listen=z.listen,
                    users_file=z.users_file,
                    operators=z.operators,
                    connect=z.connect,
                    overrides=z.overrides,
                    credentials=credentials,
                    gcs_users=z.gcs_users,
                    tls_ca=z.ca,
                    tls_cert=z.cert,
                    tls_key=z.key,
                    tls_mtls=z.mtls,
                    logins_per_s=z.logins_per_s,
                    login_burst=z.login_burst,
                    login_exempt=z.login_exempt,
                )
            )
        except GcsError as exc:
            print(f"oceano gcs: {exc}", file=sys.stderr)
            return 2
    t0 = time.monotonic()
    with bus_cm as bus:  # a GcsError (a port in use, a file) goes to run(), which words it
        service = GcsService(
            cfg,
            bus=bus,
            clock=lambda: t0 + (time.monotonic() - t0) * time_scale,
            time_scale=time_scale,
            mesh=_mesh(cfg, bus),
        )
        if (
            cfg.signing_key or cfg.signing_key_dir
        ):  # SIGHUP: read the key files again (oceano keys rotate)
            with contextlib.suppress(NotImplementedError, AttributeError):
                loop.add_signal_handler(signal.SIGHUP, _reload_keys, service, cfg)
        await service.run(stop)
    if summary_out:
        with open(summary_out, "w") as f:
            json.dump(service.summary(), f, indent=2, default=str)
    tlog = cfg.tlog_config
    files = [summary_out, cfg.states_out, cfg.state_db]
    if tlog is not None:  # rotated: its index names the files
        rotated = tlog.rotate_mb or tlog.rotate_s
        files.insert(1, f"{tlog.path}.index" if rotated else tlog.path)
    words.info("GCS %s", stop_words(reason.why, files, f"{time.monotonic() - t0:.0f} s"))
    return 0


def _reload_keys(service, cfg) -> None:
    """SIGHUP: the key files again, into the running core; a file that cannot be used changes
    nothing."""
    from gcs.errors import GcsError
    from gcs.keyfiles import reload_keys

    log = logging.getLogger("oceano.gcs")
    try:
        log.warning(reload_keys(service.core, cfg.signing_key, cfg.signing_key_dir))
    except GcsError as exc:
        log.error("signing keys not reloaded: %s", exc)
