"""The core's own operator verbs: what each does to a :class:`~gcs.core.core.GcsCore`.

:meth:`GcsCore.command <gcs.core.core.GcsCore.command>` validates a request against the verb
table (:mod:`gcs.core.commands`) and then calls the handler named here after the verb, as
``handler(core, args, now_s)``; a shell may serve a verb of its own instead (``core.verb_handlers``,
e.g. the fleet survey). Each handler plans what it changes before it changes anything, so a
refused command leaves the configuration, the plans and the missions as they were. Each returns
the reply (a plain dict) and the actions to carry out.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import Any, Protocol

import numpy as np

import dialect as mav
from dialect.errors import DialectError
from dialect.modes import RoverMode, mode_name
from planner import VehicleLimits

from ..errors import CommandError
from .linkplan import ChannelPlan, LinkPlanError
from .model import Action, CoreConfig, Drive, Vessel
from .replan import Replanner


class VerbsCore(Protocol):
    """What the verbs use of a :class:`gcs.core.core.GcsCore` (not imported: the core imports
    this module)."""

    config: CoreConfig
    vessels: dict[int, Vessel]
    replanner: Replanner

    @property
    def plans(self) -> Mapping[int, ChannelPlan]: ...

    def status(self, now_s: float, vid: int | None = None) -> dict[str, Any]: ...

    def vessel(self, vid: object) -> Vessel: ...

    def assign_mission_file(
        self, vid: int, mission_path: str, offset_m: tuple[float, float] = (0.0, 0.0)
    ) -> list[Action]: ...

    def assign_path(
        self,
        vid: int,
        waypoints_xy_m: np.ndarray,
        *,
        closed: bool = False,
        limits: VehicleLimits | None = None,
    ) -> list[Action]: ...

    def start(self, vid: int) -> list[Action]: ...

    def set_mode(self, vid: int, mode: int) -> list[Action]: ...


#: A :class:`gcs.core.core.GcsCore`, as the verbs see it.
GcsCore = VerbsCore

MODE_AUTO, MODE_HOLD = int(RoverMode.AUTO), int(RoverMode.HOLD)
Handler = Callable[[GcsCore, dict[str, Any], float], tuple[dict[str, Any], list[Action]]]


def status(
    core: GcsCore, args: dict[str, Any], now_s: float
) -> tuple[dict[str, Any], list[Action]]:
    return core.status(now_s, args.get("vessel")), []


def assign(
    core: GcsCore, args: dict[str, Any], now_s: float
) -> tuple[dict[str, Any], list[Action]]:
    vid = args["vessel"]
    if "mission" in args:
        actions = core.assign_mission_file(vid, args["mission"], args.get("offset_m", (0.0, 0.0)))
    else:
        actions = core.assign_path(
            vid,
            np.asarray(args["waypoints"], dtype=float),
            closed=args.get("closed", False),
            limits=_cruise(core, args),
        )
    if args.get("start"):
        actions = list(actions) + core.start(vid)
    v = core.vessels[vid]
    assert v.path is not None  # the path just assigned
    return {
        "vessel": vid,
        "sysid": v.sysid,
        "path_id": v.path.path_id,
        "points": v.path.total,
    }, actions


def _cruise(core: GcsCore, args: dict[str, Any]) -> VehicleLimits | None:
    """The vessel limits with ``speed_mps`` as the cruise speed (None: the configured ones), if
    within them."""
    if "speed_mps" not in args:
        return None
    lim, speed = core.config.limits, args["speed_mps"]
    if not lim.min_speed_mps <= speed <= lim.speed_mps:
        raise CommandError(
            f"assign: speed_mps={speed:g}: expected {lim.min_speed_mps:g}..{lim.speed_mps:g} "
            "(the vessel's limits)",
            "assign",
            "speed_mps",
        )
    return replace(lim, speed_mps=float(speed))


def start(core: GcsCore, args: dict[str, Any], now_s: float) -> tuple[dict[str, Any], list[Action]]:
    vid = args["vessel"]
    actions = core.start(vid)
    return {
        "vessel": vid,
        "sysid": core.vessels[vid].sysid,
        "queued": ["arm", "mode AUTO"],
    }, actions


def hold(
    core: GcsCore, args: dict[str, Any], now_s: float, mode: int = MODE_HOLD
) -> tuple[dict[str, Any], list[Action]]:
    vid = args["vessel"]
    actions = core.set_mode(vid, mode)
    return {
        "vessel": vid,
        "sysid": core.vessels[vid].sysid,
        "queued": [f"mode {mode_name(mode)}"],
    }, actions


def resume(
    core: GcsCore, args: dict[str, Any], now_s: float
) -> tuple[dict[str, Any], list[Action]]:
    return hold(core, args, now_s, MODE_AUTO)


def arm(core: GcsCore, args: dict[str, Any], now_s: float) -> tuple[dict[str, Any], list[Action]]:
    vid, armed = args["vessel"], args["armed"]
    v = core.vessel(vid)
    if not v.oceano:
        return {"vessel": vid, "queued": ["arm" if armed else "disarm"]}, [
            Drive(vid, "arm" if armed else "disarm")
        ]
    assert v.commands is not None
    v.commands.submit(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1 if armed else 0)
    return {"vessel": vid, "sysid": v.sysid, "queued": ["arm" if armed else "disarm"]}, []


def mode(core: GcsCore, args: dict[str, Any], now_s: float) -> tuple[dict[str, Any], list[Action]]:
    return hold(core, args, now_s, int(RoverMode[args["mode"]]))


def goto(core: GcsCore, args: dict[str, Any], now_s: float) -> tuple[dict[str, Any], list[Action]]:
    vid = args["vessel"]
    actions = core.assign_path(vid, np.asarray([args["point"]], dtype=float)) + core.set_mode(
        vid, MODE_AUTO
    )
    v = core.vessels[vid]
    assert v.path is not None  # the path just assigned
    return {
        "vessel": vid,
        "sysid": v.sysid,
        "path_id": v.path.path_id,
        "points": v.path.total,
    }, actions


def set_rates(
    core: GcsCore, args: dict[str, Any], now_s: float
) -> tuple[dict[str, Any], list[Action]]:
    rate = args.get("rate_hz", core.config.rate_hz)
    cycle = args.get("cycle_s", core.config.cycle_s)
    if round(rate * cycle) > 255:
        raise CommandError(
            f"set_rates: rate_hz={rate:g} x cycle_s={cycle:g} = {rate * cycle:g} samples a batch; "
            "a batch holds at most 255",
            "set_rates",
            "rate_hz",
        )
    before = core.config
    core.config = replace(before, rate_hz=float(rate), cycle_s=float(cycle))
    try:
        plans = _trial_plans(core, now_s)
    except CommandError:
        core.config = before  # a refused command changes nothing
        raise
    actions: list[Action] = []
    for network in plans:
        actions += core.replanner.replan(now_s, network)
    plan = core.plans.get(0) or next(iter(core.plans.values()), None)
    return {
        "rate_hz": plan.rate_hz if plan else rate,
        "cycle_s": plan.cycle_s if plan else cycle,
        "plan_id": plan.plan_id if plan else None,
        "plan_ids": {str(n): p.plan_id for n, p in sorted(core.plans.items())},
    }, actions


def _trial_plans(core: GcsCore, now_s: float) -> list[int]:
    """The networks a new rate would replan; raises CommandError when one of them cannot be
    planned, or its link plan could not be sent (the wire's ranges)."""
    networks = sorted({0} | set(core.plans) | set(core.replanner.traffic(now_s)))
    for network in networks:
        try:
            plan = core.replanner.plan_for(
                core.replanner.traffic(now_s, network).get(network, []), network, plan_id=1
            )
            for slot in plan.slots:
                plan.message_for(slot.sysid).to_mavlink()
        except (LinkPlanError, DialectError) as exc:
            where = f" on network {network}" if network else ""
            raise CommandError(
                f"set_rates: rate_hz={core.config.rate_hz:g}, cycle_s={core.config.cycle_s:g}"
                f"{where}: {exc}",
                "set_rates",
                "rate_hz",
            ) from None
    return networks


#: verb name -> handler; the verb table itself (arguments, ranges) is
#: :data:`gcs.core.commands.VERBS`.
HANDLERS: dict[str, Handler] = {
    "status": status,
    "assign": assign,
    "start": start,
    "hold": hold,
    "resume": resume,
    "arm": arm,
    "mode": mode,
    "goto": goto,
    "set_rates": set_rates,
}
