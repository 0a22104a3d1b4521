"""Operator commands: the verbs, their arguments, and validation before anything changes.

An operator's request is a JSON object ``{"verb": ..., ...}`` that reached the GCS over the bus.
Everything in it is input: :func:`validate` checks it against :data:`VERBS` (names, types,
ranges, sizes) and returns the arguments as plain Python values, or raises
:class:`CommandError` naming the verb, the field, the value and what is allowed. Only then does
the core act, so a refused command changes nothing. ``oceano command --help`` prints the table
(:func:`describe_verbs`).

Ranges are what the wire can carry and what is sane for a boat: a rate the link plan can encode
(``OCEANO_LINK_PLAN``: 0.01 Hz steps, at most 255 samples a batch), positions the dialect can
code (±20 971 m from the origin, 1 cm), a bounded number of waypoints. The limits of a whole
path (length, sub-waypoints) depend on the configuration and are checked by the core.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..errors import CommandError
from ..vessel_id import MAX_NETWORK, STRIDE, VesselIdError
from ..vessel_id import check as check_vessel

#: Positions an operator may name (m from the origin, each axis): inside the dialect's
#: ±20 971.51 m with room for the turns a planner adds around a waypoint.
MAX_OFFSET_M = 20_000.0
MAX_WAYPOINTS = 2_000
MAX_TEXT = 4_096
MIN_RATE_HZ, MAX_RATE_HZ = 0.1, 50.0
MIN_CYCLE_S, MAX_CYCLE_S = 0.1, 10.0
MAX_SURVEY_VESSELS = 64
SURVEY_ACTIONS = ("start", "status", "reallocate", "stop", "infill", "grid")


@dataclass(frozen=True)
class Arg:
    """One argument of a verb: its name, kind (``vessel``, ``number``, ``bool``, ``text``,
    ``point``, ``points``), whether it is required, its range and what it means."""

    name: str
    kind: str
    help: str
    required: bool = False
    lo: float = -math.inf
    hi: float = math.inf

    def allowed(self) -> str:
        if self.kind == "vessel":
            return f"a vessel id (network * {STRIDE} + system id 1..254, network 0..{MAX_NETWORK})"
        if self.kind == "number":
            return f"a number in [{self.lo:g}, {self.hi:g}]"
        if self.kind == "bool":
            return "true or false"
        if self.kind == "text":
            return f"a string of at most {MAX_TEXT} characters"
        if self.kind == "point":
            return f"[x_m, y_m], each in [{-MAX_OFFSET_M:g}, {MAX_OFFSET_M:g}] m"
        if self.kind == "vessels":
            return f"[id, ...]: 1 to {MAX_SURVEY_VESSELS} distinct vessel ids"
        if self.kind == "choice":
            return f"one of {', '.join(SURVEY_ACTIONS)}"
        return (
            f"[[x_m, y_m], ...]: 1 to {MAX_WAYPOINTS} points, "
            f"each in [{-MAX_OFFSET_M:g}, {MAX_OFFSET_M:g}] m"
        )


@dataclass(frozen=True)
class Verb:
    name: str
    help: str
    args: tuple[Arg, ...] = ()
    #: Extra check of the arguments as a whole (raises CommandError).
    check: Callable[[dict[str, Any]], None] | None = None


def _vessel(
    help_: str = "the vessel (its id; `sysid` is accepted for network 0)", required: bool = True
) -> Arg:
    return Arg("vessel", "vessel", help_, required=required)


def _one_target(args: dict[str, Any]) -> None:
    if "mission" in args and "waypoints" in args:
        raise CommandError("assign: give 'mission' or 'waypoints', not both", "assign", "mission")
    if "mission" not in args and "waypoints" not in args:
        raise CommandError(
            "assign: needs 'mission' (a mission file or a bundled mission's name) or 'waypoints' "
            "([[x_m, y_m], ...] in the fleet's local ENU frame)",
            "assign",
            "waypoints",
        )


#: The modes an operator may ask for by name (ArduPilot Rover's, :class:`dialect.modes.RoverMode`).
OPERATOR_MODES = ("HOLD", "AUTO", "GUIDED", "RTL")


def _known_mode(args: dict[str, Any]) -> None:
    if args["mode"] not in OPERATOR_MODES:
        raise CommandError(
            f"mode: mode={_short(args['mode'])}: expected one of {', '.join(OPERATOR_MODES)}",
            "mode",
            "mode",
        )


def _batch_fits(args: dict[str, Any]) -> None:
    rate, cycle = args.get("rate_hz"), args.get("cycle_s")
    if rate is not None and cycle is not None and round(rate * cycle) > 255:
        raise CommandError(
            f"set_rates: rate_hz={rate:g} x cycle_s={cycle:g} = {rate * cycle:g} samples a batch; "
            "a batch holds at most 255",
            "set_rates",
            "rate_hz",
        )


def _survey_args(args: dict[str, Any]) -> None:
    action = args.get("action", "start")
    if action == "start" and ("area" not in args or "vessels" not in args):
        raise CommandError(
            "survey: start needs 'area' and 'vessels'",
            "survey",
            "area" if "area" not in args else "vessels",
        )
    if "id" in args and (len(args["id"]) > 64 or any(c in args["id"] for c in "/*$?#")):
        raise CommandError(
            f"survey: id={_short(args['id'])}: 1..64 characters, none of '/*$?#'", "survey", "id"
        )


VERBS: dict[str, Verb] = {
    v.name: v
    for v in (
        Verb(
            "status",
            "the fleet: vessels, link plans, counters (one vessel with `vessel`)",
            (_vessel("only this vessel", required=False),),
        ),
        Verb(
            "assign",
            "plan a path for a vessel and start uplinking it",
            (
                _vessel(),
                Arg(
                    "mission",
                    "text",
                    "a mission file (TOML or GeoJSON) in the GCS's [paths] missions folders, "
                    "or a bundled mission (limfjord)",
                ),
                Arg("waypoints", "points", "waypoints in the fleet's local ENU frame (m)"),
                Arg("offset_m", "point", "shift of a mission file's waypoints (m, east and north)"),
                Arg("closed", "bool", "return to the first waypoint"),
                Arg(
                    "speed_mps",
                    "number",
                    "cruise speed of the waypoints' path, within the vessel's limits "
                    "(m/s; default the limit)",
                    lo=0.01,
                    hi=100.0,
                ),
                Arg("start", "bool", "arm and switch to AUTO once the path is planned"),
            ),
            _one_target,
        ),
        Verb("start", "arm and switch to AUTO", (_vessel(),)),
        Verb("hold", "switch to HOLD (keep station)", (_vessel(),)),
        Verb("resume", "switch back to AUTO", (_vessel(),)),
        Verb(
            "arm",
            "arm or disarm",
            (_vessel(), Arg("armed", "bool", "true: arm, false: disarm", required=True)),
        ),
        Verb(
            "mode",
            "switch to a Rover mode by name",
            (_vessel(), Arg("mode", "text", "HOLD, AUTO, GUIDED or RTL", required=True)),
            _known_mode,
        ),
        Verb(
            "goto",
            "plan a path from where the vessel is to a point and sail it (AUTO)",
            (
                _vessel(),
                Arg("point", "point", "the goal in the fleet's local ENU frame (m)", required=True),
            ),
        ),
        Verb(
            "survey",
            "a fleet survey: start it on vessels, its status, reallocate its lines, stop it",
            (
                Arg("action", "choice", "what to do (default start)"),
                Arg("id", "text", "the survey's name (default 'survey')"),
                Arg(
                    "area",
                    "text",
                    "an area file (GeoJSON) in the GCS's [paths] missions folders, or a bundled "
                    "area (limfjord)",
                ),
                Arg(
                    "vessels",
                    "vessels",
                    "the vessels that sail it (start; reallocate: default the survey's)",
                ),
                Arg("swath_m", "number", "sensor swath width (m)", lo=0.5, hi=2_000.0),
                Arg(
                    "order",
                    "text",
                    "the IHO S-44 order its grid is judged against: exclusive, special, 1a, 1b "
                    "or 2 (start; default the GCS's, 1a)",
                ),
                Arg(
                    "depth_m",
                    "number",
                    "constant depth: the swath is 2 depth tan(angle/2) (m)",
                    lo=0.1,
                    hi=11_000.0,
                ),
                Arg(
                    "swath_angle_deg",
                    "number",
                    "multibeam swath angle with depth_m (degrees)",
                    lo=1.0,
                    hi=179.0,
                ),
                Arg("overlap", "number", "swath overlap fraction", lo=0.0, hi=0.9),
                Arg(
                    "line_heading_deg",
                    "number",
                    "line direction, degrees clockwise from north",
                    lo=-360.0,
                    hi=360.0,
                ),
                Arg(
                    "lines",
                    "text",
                    "run-lines to import (GeoJSON with line_id, or CSV) in the GCS's [paths] "
                    "missions folders",
                ),
            ),
            _survey_args,
        ),
        Verb(
            "set_rates",
            "telemetry rate and cycle of every network's link plan (fleet-wide: no vessel)",
            (
                Arg(
                    "rate_hz",
                    "number",
                    "samples per second per vessel",
                    lo=MIN_RATE_HZ,
                    hi=MAX_RATE_HZ,
                ),
                Arg("cycle_s", "number", "time-division cycle (s)", lo=MIN_CYCLE_S, hi=MAX_CYCLE_S),
            ),
            _batch_fits,
        ),
    )
}


def _number(verb: str, arg: Arg, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise CommandError(
            f"{verb}: {arg.name}={value!r}: expected {arg.allowed()}", verb, arg.name
        )
    x = float(value)
    if not (math.isfinite(x) and arg.lo <= x <= arg.hi):
        raise CommandError(
            f"{verb}: {arg.name}={value!r}: expected {arg.allowed()}", verb, arg.name
        )
    return x


def _point(verb: str, arg: Arg, value: Any, where: str = "") -> tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise CommandError(
            f"{verb}: {arg.name}{where}={_short(value)}: expected {arg.allowed()}", verb, arg.name
        )
    out = []
    for c in value:
        if (
            isinstance(c, bool)
            or not isinstance(c, (int, float))
            or not math.isfinite(c)
            or abs(c) > MAX_OFFSET_M
        ):
            raise CommandError(
                f"{verb}: {arg.name}{where}={_short(value)}: expected {arg.allowed()}",
                verb,
                arg.name,
            )
        out.append(float(c))
    return out[0], out[1]


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _convert(verb: str, arg: Arg, value: Any) -> Any:
    if arg.kind == "vessel":
        try:
            return check_vessel(value)
        except VesselIdError:
            raise CommandError(
                f"{verb}: vessel={_short(value)}: expected {arg.allowed()}", verb, "vessel"
            ) from None
    if arg.kind == "number":
        return _number(verb, arg, value)
    if arg.kind == "bool":
        if not isinstance(value, bool):
            raise CommandError(
                f"{verb}: {arg.name}={_short(value)}: expected {arg.allowed()}", verb, arg.name
            )
        return value
    if arg.kind == "text":
        if not isinstance(value, str) or not value or len(value) > MAX_TEXT or "\0" in value:
            raise CommandError(
                f"{verb}: {arg.name}={_short(value)}: expected {arg.allowed()}", verb, arg.name
            )
        return value
    if arg.kind == "point":
        return _point(verb, arg, value)
    if arg.kind == "choice":
        if value not in SURVEY_ACTIONS:
            raise CommandError(
                f"{verb}: {arg.name}={_short(value)}: expected {arg.allowed()}", verb, arg.name
            )
        return value
    if arg.kind == "vessels":
        if not isinstance(value, (list, tuple)) or not 1 <= len(value) <= MAX_SURVEY_VESSELS:
            raise CommandError(
                f"{verb}: {arg.name}={_short(value)}: expected {arg.allowed()}", verb, arg.name
            )
        try:
            ids = [check_vessel(v) for v in value]
        except VesselIdError:
            raise CommandError(
                f"{verb}: {arg.name}={_short(value)}: expected {arg.allowed()}", verb, arg.name
            ) from None
        if len(set(ids)) != len(ids):
            raise CommandError(
                f"{verb}: {arg.name}={_short(value)}: expected {arg.allowed()}", verb, arg.name
            )
        return ids
    if not isinstance(value, (list, tuple)) or not 1 <= len(value) <= MAX_WAYPOINTS:
        n = len(value) if isinstance(value, (list, tuple)) else type(value).__name__
        raise CommandError(
            f"{verb}: {arg.name}: {n} given: expected {arg.allowed()}", verb, arg.name
        )
    return [_point(verb, arg, p, f"[{i}]") for i, p in enumerate(value)]


def validate(request: Any) -> tuple[Verb, dict[str, Any]]:
    """The verb of ``request`` and its checked arguments; raises :class:`CommandError`.

    ``sysid`` is taken as ``vessel`` (a system id on network 0 is its vessel id). Unknown fields
    are refused rather than ignored, so a misspelt argument never silently does something else.
    """
    if not isinstance(request, dict):
        raise CommandError(f"a command is a JSON object, got {type(request).__name__}", None, None)
    name = request.get("verb")
    verb = VERBS.get(name) if isinstance(name, str) else None
    if verb is None:
        raise CommandError(f"unknown verb {_short(name)} (verbs: {', '.join(VERBS)})", None, "verb")
    fields = {k: v for k, v in request.items() if k != "verb"}
    if "sysid" in fields:
        if "vessel" in fields:
            raise CommandError(
                f"{verb.name}: give 'vessel' or 'sysid', not both", verb.name, "sysid"
            )
        fields["vessel"] = fields.pop("sysid")
    known = {a.name: a for a in verb.args}
    unknown = sorted(str(k) for k in fields if k not in known)
    if unknown:
        allowed = ", ".join(known) or "none"
        raise CommandError(
            f"{verb.name}: unknown argument(s) {_short(unknown)} (arguments: {allowed})",
            verb.name,
            unknown[0],
        )
    args = {}
    for a in verb.args:
        if a.name in fields:
            args[a.name] = _convert(verb.name, a, fields[a.name])
        elif a.required:
            raise CommandError(f"{verb.name}: needs {a.name}: {a.allowed()}", verb.name, a.name)
    if verb.check is not None:
        verb.check(args)
    return verb, args


def describe_verbs() -> str:
    """The verbs and their arguments, as ``oceano command --help`` prints them."""
    lines = []
    for v in VERBS.values():
        lines.append(f"  {v.name:<10} {v.help}")
        for a in v.args:
            req = " (required)" if a.required else ""
            lines.append(f"      {a.name}{req}: {a.help}; {a.allowed()}")
    return "\n".join(lines)


__all__ = [
    "MAX_OFFSET_M",
    "MAX_WAYPOINTS",
    "OPERATOR_MODES",
    "VERBS",
    "Arg",
    "CommandError",
    "Verb",
    "describe_verbs",
    "validate",
]
