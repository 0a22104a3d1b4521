"""``oceano command``: send one operator command to the GCS over Zenoh and print the reply.

The command is a JSON object ``{"verb": VERB, "vessel": N, KEY: VALUE...}`` sent as a query to
the GCS that owns the vessel (with several GCS processes on the mesh; :func:`gcs.bus.send_command`),
to every GCS for a fleet-wide verb (``status`` then lists every vessel once, with its GCS); the
GCS answers ``{"ok": true, "result": {...}}`` or ``{"ok": false, "error": {"type": ...,
"message": ...}}``. It is printed for a person (``status``
as a table of vessels, plans and the non-zero counters; every other verb as one line, an error
reply on stderr), or with ``--json`` as the reply's one JSON line, for scripts.
``--arg KEY=VALUE`` values are read as JSON when they parse (``speed_mps=1.5``,
``points=[[0,0],[10,5]]``, ``force=true``) and as strings otherwise. Exit status: 0 on an
ok reply, 1 on an error reply, 2 on a timeout or when the GCS cannot be reached.

The router is waited for ``--connect-timeout`` seconds (2 by default: a router on this machine or
the ship's network answers in milliseconds), not the reply's ``--timeout``, so a command with no
GCS running says so at once; the words name the wait and the flags that change it. When no GCS
answers for ``--fleet``, the fleets that are on the bus (their GCS and vessel liveliness tokens, as
``oceano console`` sweeps them) are named with the flag that picks one:
``no GCS answers for fleet 'oceano'; fleets on the bus: demo (try --fleet demo)``.
"""

from __future__ import annotations

import argparse

from gcs.cli._zenoh_client import add_client_arguments, client_config

COMMAND = "command"
CONNECT_TIMEOUT_S = 2.0  # s: the router's wait (a local or LAN router answers in ms)
SWEEP_S = 1.0  # s: the liveliness query of every fleet after a fleet did not answer
HELP = "send an operator command (hold, resume, ...) to the GCS over Zenoh and print the reply"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from gcs.core.commands import VERBS, describe_verbs

    # The verbs and their arguments come from the table the GCS validates against.
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = (
        "verbs (fields go as --vessel N or --arg KEY=VALUE):\n"
        + describe_verbs().replace("%", "%%")
    )
    parser.add_argument(
        "verb", choices=list(VERBS), metavar="VERB", help=f"one of: {', '.join(VERBS)}"
    )
    parser.add_argument(
        "--vessel",
        type=int,
        default=None,
        help="target vessel id (network * 1000 + system id: the system id on network 0)",
    )
    parser.add_argument(
        "--sysid", type=int, default=None, help="target vessel by system id on network 0"
    )
    parser.add_argument(
        "--arg",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="extra command field; VALUE is JSON if it parses, else a string (repeatable)",
    )
    add_client_arguments(parser)
    parser.add_argument(
        "--timeout",
        type=float,
        default=5.0,
        metavar="S",
        help="seconds to wait for the reply (default 5)",
    )
    parser.add_argument(
        "--connect-timeout",
        type=float,
        default=CONNECT_TIMEOUT_S,
        metavar="S",
        help=f"seconds to wait for the router of --connect (default {CONNECT_TIMEOUT_S:g})",
    )
    parser.add_argument(
        "--json", action="store_true", help="print the reply as one JSON line (for scripts)"
    )


def parse_args_kv(items: list[str]) -> dict:
    """``["a=1", "b=x"]`` → ``{"a": 1, "b": "x"}`` (JSON values where they parse)."""
    import json

    out: dict = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--arg {item!r}: expected KEY=VALUE")
        try:
            out[key] = json.loads(value)
        except ValueError:
            out[key] = value
    return out


def run(args: argparse.Namespace) -> int:
    import json
    import sys

    from gcs.bus import BusError, BusOpenError, CommandTimeout, FleetBus, send_command

    try:
        payload = {"verb": args.verb, **parse_args_kv(args.arg)}
        if args.sysid is not None:
            payload["sysid"] = args.sysid
        if args.vessel is not None:
            payload["vessel"] = args.vessel
        if not args.connect_timeout >= 0:
            raise ValueError(f"--connect-timeout {args.connect_timeout!r}: must be >= 0")
        config = client_config(args, connect_timeout_s=args.connect_timeout)
        with FleetBus(config) as bus:
            try:
                reply = send_command(bus, None, payload, args.timeout)
            except CommandTimeout as exc:
                raise CommandTimeout(unanswered(bus.session, config, exc)) from None
    except BusOpenError as exc:
        print(f"oceano command: {unreachable(config, args, exc)}", file=sys.stderr)
        return 2
    except (BusError, ValueError) as exc:  # timeout, bad --arg or --cfg
        print(f"oceano command: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(reply, separators=(",", ":")), flush=True)
    elif reply.get("ok"):
        print(describe_result(args.verb, reply.get("result")), flush=True)
    else:
        print(f"oceano command: {describe_error(args.verb, reply.get('error'))}", file=sys.stderr)
    return 0 if reply.get("ok") else 1


def unreachable(config, args: argparse.Namespace, exc: Exception) -> str:
    """No session: where it looked, how long it waited, and the flags that change either."""
    where = ", ".join(config.connect)
    text = str(exc)
    if "Unable to connect" not in text:
        return text  # a TLS file, a config: the bus's own words name it
    login = f", or it refused the login of --user {args.user}" if args.user else ""
    tls = (
        "; is --tls-ca the CA that signed its certificate?"
        if any(c.startswith("tls/") for c in config.connect)
        else ""
    )
    said = text[text.index("Unable to connect") :].split(" (is a GCS")[0]
    return (
        f"no GCS or zenoh router answers at {where} within {config.connect_timeout_s:g} s "
        f"(--connect-timeout){login}: is oceano gcs running? --connect names where it listens"
        f"{tls} (zenoh: {said})"
    )


def unanswered(session, config, exc: Exception) -> str:
    """Why a command had no reply: the fleet has no GCS on this bus (then the fleets that are
    there, and the flag to pick one), or its GCS did not answer in time (``exc``'s words)."""
    fleets = fleets_on_bus(session, SWEEP_S)
    if config.fleet in fleets:
        return str(exc)
    where = ", ".join(config.connect)
    if not fleets:
        return (
            f"no GCS answers for fleet {config.fleet!r}, and no GCS or vessel of any fleet is on "
            f"the bus at {where} (a router without a GCS? a GCS on another --connect?)"
        )
    return (
        f"no GCS answers for fleet {config.fleet!r}; fleets on the bus: "
        f"{', '.join(describe_fleets(fleets))} (try --fleet {next(iter(fleets))})"
    )


def fleets_on_bus(session, timeout_s: float) -> dict[str, tuple[int, int]]:
    """``{fleet: (GCS processes, vessels)}`` of the liveliness tokens on the bus now, by name."""
    from gcs.bus.keys import EVERY_FLEET_ALIVE, KEY_ROOT

    seen: dict[str, tuple[set, set]] = {}
    live = session.liveliness()
    for pattern, part in ((f"{KEY_ROOT}/*/gcs/*/alive", 0), (EVERY_FLEET_ALIVE, 1)):
        for reply in live.get(pattern, timeout=timeout_s):
            if reply.ok is None:
                continue
            chunks = str(reply.ok.key_expr).split("/")
            if len(chunks) == 5:  # oceano/<fleet>/{gcs,vessel}/<name or id>/alive
                seen.setdefault(chunks[1], (set(), set()))[part].add(chunks[3])
    return {f: (len(g), len(v)) for f, (g, v) in sorted(seen.items())}


def describe_fleets(fleets: dict[str, tuple[int, int]]) -> list[str]:
    """``demo (1 GCS, 3 vessels)`` for each fleet of :func:`fleets_on_bus`."""
    return [
        f"{name} ({plural(g, 'GCS', 'GCS')}, {plural(v, 'vessel')})"
        for name, (g, v) in fleets.items()
    ]


def plural(n: int, one: str, many: str | None = None) -> str:
    """``1 boat``, ``3 boats``: a count and its noun, agreed."""
    return f"{n} {one if n == 1 else many or one + 's'}"


# ------------------------------------------------------------------ for a person
def describe_error(verb: str, error: object) -> str:
    """``hold refused (CommandError): vessel 9 is not known (known: [1, 2])``."""
    if not isinstance(error, dict):
        return f"{verb} failed: {error!r}"
    return f"{verb} refused ({error.get('type', 'error')}): {error.get('message', '')}"


def describe_result(verb: str, result: object) -> str:
    """An ok reply's result for a person: the status table, or one line for the other verbs."""
    if not isinstance(result, dict):
        return f"{verb}: ok" + (f" ({result!r})" if result is not None else "")
    if verb == "status" and isinstance(result.get("vessels"), list):
        return status_table(result)
    who = f"vessel {result['vessel']}" if "vessel" in result else verb
    if "queued" in result and isinstance(result["queued"], list):
        return f"{who}: {verb} queued for the uplink ({', '.join(map(str, result['queued']))})"
    if verb == "assign" and "path_id" in result:
        return (
            f"{who}: path {result['path_id']} assigned, {result.get('points')} sub-waypoints, "
            "uplink started"
        )
    if verb == "set_rates" and "rate_hz" in result:
        plans = result.get("plan_ids") or {}
        where = (
            ", ".join(f"network {n}: plan {p}" for n, p in plans.items())
            or "no vessels planned yet"
        )
        return (
            f"link plans now {result['rate_hz']:g} Hz, cycle {result.get('cycle_s', 0):g} s "
            f"({where})"
        )
    fields = ", ".join(f"{k} {_short(v)}" for k, v in result.items() if k != "verb")
    return f"{who}: ok" + (f" ({fields})" if fields else "")


def _short(value: object) -> str:
    text = value if isinstance(value, str) else repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


_LISTED_APART = ("faults", "tlog", "store", "commands", "command_errors")
_COLUMNS = ("vessel", "kind", "mode", "armed", "lost", "samples", "last seen", "mission")


def status_table(status: dict) -> str:
    """The ``status`` reply as a person reads it: one row per vessel, one line per network plan,
    then the counters that are not zero, the refusals and the faults."""
    owned = (
        len({v.get("gcs") for v in status["vessels"]} - {None}) > 1
    )  # several GCS on the mesh: say whose
    columns = _COLUMNS + (("gcs",) if owned else ())
    rows = [columns] + [
        _vessel_row(v) + ((str(v.get("gcs") or "-"),) if owned else ()) for v in status["vessels"]
    ]
    if len(rows) == 1:
        lines = ["no vessels heard yet"]
    else:
        widths = [max(len(r[i]) for r in rows) for i in range(len(columns))]
        lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]
    lines.append("")
    plans = status.get("plans") or {}
    for network, p in plans.items():
        n = p["vessels"]
        lines.append(
            f"network {network}: plan {p['plan_id']}, {n} vessel{'' if n == 1 else 's'}, "
            f"{p['rate_hz']:g} Hz, cycle {p['cycle_s']:g} s, {p['utilisation']:.0%} of the channel"
        )
    if not plans:
        lines.append("no link plan yet")
    meshes = status.get("gcs") or (
        {"": {"mesh": status["mesh"]}} if isinstance(status.get("mesh"), dict) else {}
    )
    for part in meshes.values():
        m = part.get("mesh") if isinstance(part, dict) else None
        if isinstance(m, dict):
            nets = ", ".join(map(str, m.get("networks") or [])) or "none"
            whose = f" for {m['standby_for']}" if m.get("standby_for") else ""
            lines.append(
                f"gcs {m.get('name')}: {m.get('role')}{whose}, network {nets}, term {m.get('term')}"
            )
    service = status.get("service") or {}
    # the service's own tables below; its command counts are the core's again
    own = {k: v for k, v in service.items() if k not in _LISTED_APART}
    counters = _nonzero({"": status.get("stats") or {}, **own})
    lines.append("counters: " + (", ".join(counters) or "all zero"))
    refused = _nonzero(status.get("refused") or {})
    lines.append("refused: " + (", ".join(refused) or "none"))
    faults = _nonzero(service.get("faults") or {})
    lines.append("faults: " + (", ".join(faults) or "none"))
    for name in ("tlog", "store"):
        if isinstance(service.get(name), dict):
            lines.append(f"{name}: " + (", ".join(_nonzero(service[name])) or "all zero"))
    return "\n".join(lines)


def _vessel_row(v: dict) -> tuple[str, ...]:
    seen = v.get("last_seen_s")
    path = v.get("path")
    if not isinstance(path, dict):
        mission = "-"
    elif path.get("finished"):
        mission = f"path {path['path_id']}: finished ({path['total']} points)"
    else:
        mission = f"path {path['path_id']}: point {path['current_index'] + 1}/{path['total']}"
    return (
        str(v.get("vessel")),
        str(v.get("kind") or "-"),
        str(v.get("mode") or "-"),
        "yes" if v.get("armed") else "no",
        "LOST" if v.get("lost") else "no",
        str(v.get("samples", "")),
        "never" if seen is None else f"{seen:.1f} s ago",
        mission,
    )


def _nonzero(counters: dict, prefix: str = "") -> list[str]:
    """``name value`` of every non-zero number in ``counters``, nested tables as ``table.name``."""
    out = []
    for key, value in counters.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out += _nonzero(value, f"{name}." if name else "")
        elif isinstance(value, (int, float)) and not isinstance(value, bool) and value:
            out.append(f"{name} {value:g}" if isinstance(value, float) else f"{name} {value}")
    return out
