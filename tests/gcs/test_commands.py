"""Operator commands are validated before ok, and a refused one changes nothing (sans-IO core)."""

from __future__ import annotations

import json
import math
import random

import pytest

from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder
from gcs.core import CoreConfig, GcsCore
from gcs.core.commands import VERBS, CommandError, describe_verbs


def _core(*sysids: int) -> GcsCore:
    core = GcsCore(CoreConfig())
    for sysid in sysids or (1,):
        enc = Encoder(sysid, 1)
        for b in dm.split_batches(realistic_samples(5), 5):
            core.receive("l", ("h", sysid), enc.encode(b), 0.0)
    core.tick(0.0)
    return core


def _refused(core: GcsCore, request: dict, field: str | None = None) -> CommandError:
    with pytest.raises(CommandError) as info:
        core.command(request, 1.0)
    if field is not None:
        assert info.value.field == field, info.value
    assert info.value.verb in (request.get("verb") if request.get("verb") in VERBS else None, None)
    return info.value


@pytest.mark.parametrize(
    "rate,cycle",
    [
        (0.001, 1.0),
        (1e9, 1.0),
        (0.0, 1.0),
        (math.inf, 1.0),
        (5.0, 1e-6),
        (50.0, 10.0),
        ("5", 1.0),
        (True, 1.0),
    ],
)
def test_set_rates_out_of_range_is_refused_and_changes_nothing(rate, cycle) -> None:
    core = _core()
    before, plan = core.config, core.plan
    err = _refused(core, {"verb": "set_rates", "rate_hz": rate, "cycle_s": cycle})
    assert "set_rates" in str(err) and (
        "[" in str(err) or "255" in str(err)
    )  # names the allowed range
    assert core.config == before and core.plan is plan
    for t in (1.0, 2.0, 3.0):
        core.tick(t)  # the killer of before: a plan the wire cannot carry never reaches tick
    assert core.stats["command_errors"] == 1


def test_set_rates_that_fits_replans_every_network() -> None:
    core = _core(1, 2)
    result, _ = core.command({"verb": "set_rates", "rate_hz": 2.0, "cycle_s": 2.0}, 1.0)
    assert result["rate_hz"] == 2.0 and core.plan.cycle_s == 2.0 and core.config.rate_hz == 2.0


@pytest.mark.parametrize(
    "waypoints,why",
    [
        ([[0, 0], [3e7, 0]], "[-20000, 20000] m"),
        ([[0, 0], [20_000, 0], [-20_000, 0], [20_000, 0]], "km"),
        ([[0, 0], [float("nan"), 0]], "waypoints"),
        ([[0, 0, 0]], "waypoints"),
        ([], "waypoints"),
        ([[0, 0]] * 5000, "points"),
    ],
)
def test_assign_outside_what_the_wire_and_the_limits_allow_is_refused_before_planning(
    waypoints, why
) -> None:
    core = _core()
    err = _refused(core, {"verb": "assign", "vessel": 1, "waypoints": waypoints}, "waypoints")
    assert why in str(err)
    assert core.vessels[1].path is None and core.stats["command_errors"] == 1


def test_assign_limits_come_from_the_configuration() -> None:
    core = GcsCore(CoreConfig(max_path_m=500.0))
    core.receive("l", "b", Encoder(1, 1).encode(dm.split_batches(realistic_samples(5), 5)[0]), 0.0)
    x0, y0 = float(core.vessels[1].fused.x_m), float(core.vessels[1].fused.y_m)
    err = _refused(
        core,
        {
            "verb": "assign",
            "vessel": 1,
            "waypoints": [[x0, y0], [x0 + 400, y0], [x0 + 400, y0 + 400]],
        },
    )
    assert "max_path_m" in str(err)
    core.command({"verb": "assign", "vessel": 1, "waypoints": [[x0, y0], [x0 + 200, y0]]}, 1.0)


def test_assign_outside_the_geofence_is_refused() -> None:
    from shapely.geometry import box

    core = GcsCore(CoreConfig(geofence=box(-2000, -2000, 2000, 2000)))
    core.receive("l", "b", Encoder(1, 1).encode(dm.split_batches(realistic_samples(5), 5)[0]), 0.0)
    x0, y0 = float(core.vessels[1].fused.x_m), float(core.vessels[1].fused.y_m)
    err = _refused(core, {"verb": "assign", "vessel": 1, "waypoints": [[x0, y0], [x0 + 5000, y0]]})
    assert "fence" in str(err).lower() or "water" in str(err).lower()
    core.command({"verb": "assign", "vessel": 1, "waypoints": [[x0, y0], [x0 + 100, y0]]}, 1.0)


def test_a_bundled_mission_name_is_assigned_as_its_file_is(tmp_path) -> None:
    """Issue 28: ``assign mission=limfjord`` read a file called ``limfjord``; ``plan limfjord``
    works."""
    from planner import bundled_mission_path

    core = _core()
    by_file = core.command(
        {"verb": "assign", "vessel": 1, "mission": str(bundled_mission_path())}, 1.0
    )[0]
    by_name = core.command({"verb": "assign", "vessel": 1, "mission": "limfjord"}, 1.0)[0]
    assert by_name["points"] == by_file["points"] > 100
    from planner.files import FileAccess

    core.files = FileAccess((str(tmp_path),))  # an operator's reader: bundled names still work
    assert (
        core.command({"verb": "assign", "vessel": 1, "mission": "limfjord"}, 1.0)[0]["points"]
        == by_file["points"]
    )
    err = _refused(
        core,
        {"verb": "assign", "vessel": 1, "mission": str(bundled_mission_path().parent.parent)},
        "mission",
    )
    assert type(
        err
    ).__name__ == "OperatorFileError" and "not a file in the allowed mission folders" in str(err)


def test_vessel_is_honoured_by_status_and_refused_by_set_rates() -> None:
    core = _core(1, 2)
    result, _ = core.command({"verb": "status", "vessel": 2}, 1.0)
    assert [v["vessel"] for v in result["vessels"]] == [2]
    _refused(core, {"verb": "set_rates", "vessel": 1, "rate_hz": 2.0}, "vessel")
    _refused(core, {"verb": "status", "vessel": 9})  # not known
    _refused(core, {"verb": "hold", "vesel": 1}, "vesel")  # a typo is not silently ignored
    _refused(core, {"verb": "hold", "vessel": 1, "sysid": 1}, "sysid")


def test_help_lists_every_verb_and_argument() -> None:
    text = describe_verbs()
    for verb in VERBS.values():
        assert verb.name in text
        for a in verb.args:
            assert a.name in text


def _fuzz_value(rng: random.Random, depth: int = 0):
    pick = rng.randrange(12)
    if pick == 0:
        return rng.choice([0, 1, -1, 255, 1001, 99999999, 2**63, -(2**63)])
    if pick == 1:
        return rng.choice(
            [0.0, -0.0, 1e308, -1e308, float("nan"), float("inf"), 5e-324, 0.001, 3e7]
        )
    if pick == 2:
        return rng.choice(["", "x" * 5000, "1", "\0", "../../etc/passwd", "/dev/zero", "status"])
    if pick == 3:
        return rng.choice([True, False, None])
    if pick in (4, 5) and depth < 4:
        return [_fuzz_value(rng, depth + 1) for _ in range(rng.randrange(4))]
    if pick == 6 and depth < 4:
        return {rng.choice(["x", "vessel", "verb"]): _fuzz_value(rng, depth + 1)}
    if pick == 7:
        return [
            [rng.uniform(-3e4, 3e4), rng.uniform(-3e4, 3e4)] for _ in range(rng.randrange(1, 6))
        ]
    if pick == 8:
        return [rng.uniform(-3e4, 3e4), rng.uniform(-3e4, 3e4)]
    return rng.choice([1, 2, 3, 1.5, "1", [1], {"a": 1}])


def _fuzz_request(rng: random.Random) -> object:
    """A request from the verb grammar, with each field's value, name or presence mutated."""
    if rng.random() < 0.05:
        return _fuzz_value(rng)
    verb = rng.choice([*VERBS.values(), None])
    req: dict = {"verb": verb.name if verb else _fuzz_value(rng)}
    names = [a.name for a in verb.args] if verb else ["vessel"]
    for name in names + ["sysid", "bogus"]:
        if rng.random() < 0.5:
            req[name] = _fuzz_value(rng)
    if verb and "vessel" in names and rng.random() < 0.7:
        req["vessel"] = rng.choice([1, 2, 3])
    return req


def test_ten_thousand_fuzzed_commands_give_only_typed_errors_and_the_core_goes_on() -> None:
    core = _core(1, 2)
    rng = random.Random(13)
    ok = refused = 0
    for k in range(10_000):
        req = _fuzz_request(rng)
        if isinstance(req, dict):
            req = json.loads(json.dumps(req))  # what survives the bus's JSON
        try:
            result, _ = core.command(req, 1.0 + k * 1e-3)
            json.dumps(result)  # every answer is JSON for the bus
            ok += 1
        except CommandError:
            refused += 1
        if k % 500 == 0:
            core.tick(1.0 + k * 1e-3)
    assert ok + refused == 10_000 and refused > 5_000 and ok > 100
    assert core.stats["command_errors"] == refused
    for t in range(20, 40):
        core.tick(float(t))  # nothing it accepted left anything the wire cannot carry
