"""Several GCS on one mesh, without sockets: the role machine, the merged status, a takeover on the
sim clock."""

from __future__ import annotations

import pytest

from gcs.bus.claims import Claim, merge_replies, winners
from gcs.core import CoreConfig, GcsCore, Publish
from gcs.errors import AdoptError, NotOwner
from gcs.mesh.adopt import adopt_path, take_over
from gcs.mesh.role import ClaimConflict, ClaimSeen, Fenced, GcsSeen, MeshRole, TookOver
from gcs.sitl.harness import Harness
from simulator.fleet import SimFleet
from simulator.radio import RadioChannel, RadioParams


def test_the_higher_term_then_the_smaller_name_owns_a_network():
    owners = winners(
        [Claim(0, 1, "alpha"), Claim(0, 2, "bravo"), Claim(1, 1, "delta"), Claim(1, 1, "charlie")]
    )
    assert owners == {0: Claim(0, 2, "bravo"), 1: Claim(1, 1, "charlie")}


def test_a_standby_takes_over_only_after_it_saw_its_primary_and_the_primary_went():
    role = MeshRole("bravo", frozenset({0, 1}), standby_for="alpha")
    assert role.fenced == {0, 1} and role.role == "standby"
    assert role.on_event(GcsSeen("alpha", False)) == []  # never seen: nothing to take over from
    role.on_event(ClaimSeen(Claim(0, 3, "alpha"), True))
    assert role.on_event(GcsSeen("alpha", True)) == []
    assert role.on_event(GcsSeen("other", False)) == []
    assert role.on_event(GcsSeen("alpha", False)) == [TookOver("alpha", 4, (0, 1))]
    assert role.fenced == set() and role.role == "primary" and role.stats["takeovers"] == 1


def test_a_primary_fences_a_network_a_newer_claim_took_and_counts_an_older_one():
    role = MeshRole("alpha", frozenset({0, 1}), term=2)
    role.claimed(0.0)
    older = Claim(1, 1, "zulu")
    assert role.on_event(ClaimSeen(older, True)) == [ClaimConflict(older)]
    newer = Claim(0, 3, "bravo")
    assert role.on_event(ClaimSeen(newer, True)) == [Fenced(newer)]
    assert role.fenced == {0} and role.role == "fenced"
    assert role.on_event(ClaimSeen(newer, False)) == []
    assert role.fenced == {0}  # it stays quiet until restarted: never transmits on its own again
    assert role.stats["claim_conflicts"] == 1 and role.stats["networks_fenced"] == 1
    assert not role.listening  # network 1 is still its own
    role.on_event(ClaimSeen(Claim(1, 3, "bravo"), True))
    assert role.listening and role.owner_of(1) == "bravo"


def test_of_two_claims_in_one_term_the_newer_yields_and_two_new_ones_both_do():
    old, new = MeshRole("zulu", frozenset({0})), MeshRole("alpha", frozenset({0}))
    old.claimed(0.0)
    new.claimed(100.0)
    # the newcomer's start-up check missed zulu: it yields, whatever the names; zulu keeps it
    assert new.on_event(ClaimSeen(Claim(0, 1, "zulu"), True), 100.5) == [
        Fenced(Claim(0, 1, "zulu"))
    ]
    assert old.on_event(ClaimSeen(Claim(0, 1, "alpha"), True), 100.5) == [
        ClaimConflict(Claim(0, 1, "alpha"))
    ]
    assert new.fenced == {0} and old.fenced == set()
    a, b = MeshRole("a", frozenset({0})), MeshRole("b", frozenset({0}))
    a.claimed(0.0)
    b.claimed(0.1)
    assert a.on_event(ClaimSeen(Claim(0, 1, "b"), True), 0.2) and b.on_event(
        ClaimSeen(Claim(0, 1, "a"), True), 0.2
    )
    assert a.fenced == b.fenced == {0}  # started at once: neither transmits


def test_a_command_for_a_vessel_another_gcs_owns_is_refused_naming_it():
    role = MeshRole("alpha", frozenset({0}))
    role.on_event(ClaimSeen(Claim(1, 1, "bravo"), True))
    role.check_command({"verb": "hold", "vessel": 2})
    role.check_command({"verb": "status"})
    role.check_command({"verb": "hold", "vessel": 2005})  # nobody owns network 2: the core decides
    with pytest.raises(NotOwner, match=r"vessel 1001 .*GCS 'bravo' owns it"):
        role.check_command({"verb": "hold", "vessel": 1001})
    standby = MeshRole("bravo", frozenset({0}), standby_for="alpha")
    with pytest.raises(NotOwner, match="standby"):
        standby.check_command({"verb": "hold", "sysid": 1})
    assert role.stats["commands_not_owned"] == 1 and standby.stats["commands_not_owned"] == 1


def test_merged_status_lists_each_vessel_once_from_its_owner():
    owned = {0: Claim(0, 1, "alpha"), 1: Claim(1, 1, "bravo")}
    replies = {
        "alpha": {
            "ok": True,
            "result": {
                "vessels": [{"vessel": 1, "network": 0, "mode": "AUTO"}],
                "plans": {"0": {"plan_id": 3}},
                "stats": {"frames": 10},
            },
        },
        "bravo": {
            "ok": True,
            "result": {
                "vessels": [
                    {"vessel": 1001, "network": 1},
                    {"vessel": 1, "network": 0, "mode": "stale"},
                ],
                "plans": {"1": {"plan_id": 1}, "0": {"plan_id": 1}},
                "stats": {"frames": 5},
            },
        },
        "charlie": {"ok": False, "error": {"type": "CommandTimeout", "message": "slow"}},
    }
    merged = merge_replies("status", replies, owned)
    r = merged["result"]
    assert merged["ok"] is True
    assert [(v["vessel"], v["gcs"], v.get("mode")) for v in r["vessels"]] == [
        (1, "alpha", "AUTO"),
        (1001, "bravo", None),
    ]
    assert r["plans"] == {"0": {"plan_id": 3}, "1": {"plan_id": 1}} and r["plan"] == {"plan_id": 3}
    assert r["stats"] == {"frames": 15} and sorted(r["gcs"]) == ["alpha", "bravo"]
    assert r["errors"] == {"charlie": {"type": "CommandTimeout", "message": "slow"}}
    other = merge_replies("set_rates", replies, owned)
    assert other["ok"] is False and sorted(other["result"]["by_gcs"]) == [
        "alpha",
        "bravo",
        "charlie",
    ]


def test_a_path_payload_that_is_not_a_path_is_refused():
    core = GcsCore()
    with pytest.raises(AdoptError):
        adopt_path(core, {"vessel": 1, "path_id": 0})
    with pytest.raises(AdoptError):
        adopt_path(
            core,
            {
                "vessel": 1,
                "path_id": 3,
                "x_m": [0, 1],
                "y_m": [0],
                "speed_mps": [1, 1],
                "spacing_m": 2,
            },
        )
    with pytest.raises(AdoptError):
        adopt_path(
            core,
            {
                "vessel": 1,
                "path_id": 3,
                "x_m": [0, float("nan")],
                "y_m": [0, 1],
                "speed_mps": [1, 1],
                "spacing_m": 2,
            },
        )


def test_the_standby_takes_the_uplink_over_on_the_sim_clock_without_resending_what_was_held():
    """Primary A drives two boats; B listens (fenced) and adopts A's paths; A falls silent for good;
    B takes over: the missions complete, B never sends below what the boats held, and the two
    GCS stations never overlap on the air."""
    primary, standby = GcsCore(CoreConfig()), GcsCore(CoreConfig())
    standby.transmitter.fenced = {0}
    sim = SimFleet(2, CoreConfig().origin, seed=3)
    radio = RadioChannel(RadioParams(), seed=3)
    h = Harness(primary, sim, radio, keep_states=False)
    h.add_gcs(standby)
    h.run(10.0)
    for sysid in (1, 2):
        _, actions = primary.command(
            {
                "verb": "assign",
                "vessel": sysid,
                "start": True,
                "waypoints": [[0.0, 0.0], [120.0, 0.0], [120.0, 50.0]],
            },
            h.t_s,
        )
        for a in actions:
            if isinstance(a, Publish) and a.what == "path":
                assert adopt_path(standby, a.payload)  # what the standby reads on the bus
                assert adopt_path(standby, a.payload) == []  # the same path again changes nothing
    h.run(40.0)
    assert h.others_uplink == [0] and standby.stats["cycles_fenced"] > 0  # it listened only
    held = {vid: standby.vessels[vid].path.held_end for vid in (1, 2)}
    assert held == {
        vid: primary.vessels[vid].path.held_end for vid in (1, 2)
    }  # from the boats' own reports
    assert all(0 < h_ < standby.vessels[vid].path.total for vid, h_ in held.items())
    h.gcs_muted = True  # the primary is gone
    took_over_at = h.t_s
    take_over(standby, h.t_s)
    standby.transmitter.fenced.clear()
    resumed_at = None
    while h.t_s < took_over_at + 200.0 and not all(
        v.path.finished for v in standby.vessels.values()
    ):
        h.run(0.1)
        plan = standby.channels[0].plan
        if resumed_at is None and all(
            standby.vessels[vid].plan_id_acked == plan.plan_id for vid in (1, 2)
        ):
            resumed_at = h.t_s  # every boat keeps to the standby's slots: windows may flow
    for vid in (1, 2):
        path = standby.vessels[vid].path
        assert path.finished, (vid, path.current_index, path.total)
        assert path.lowest_index_sent is None or path.lowest_index_sent >= held[vid]
        assert path.retries_total == 0 and path.failures == 0
    assert resumed_at is not None
    print(f"standby in control {resumed_at - took_over_at:.1f} simulated s after the takeover")
    assert resumed_at - took_over_at <= 3.0  # simulated seconds: 3 cycles
    assert (
        sum(v.path.windows_acked for v in standby.vessels.values()) > 0
    )  # and it did send the rest
    assert radio.stats.gcs_overlaps == 0


def test_the_mesh_table_and_its_flags(tmp_path):
    import argparse

    from gcs.cli.gcs import add_arguments, build_config
    from gcs.config import ConfigError

    toml = tmp_path / "gcs.toml"
    toml.write_text('[mesh]\nname = "mothership"\nstandby_for = "shore"\n')
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    cfg = build_config(parser.parse_args(["--config", str(toml)]))
    assert (cfg.mesh.name, cfg.mesh.standby_for) == ("mothership", "shore")
    cfg = build_config(
        parser.parse_args(["--config", str(toml), "--name", "boat-b", "--standby-for", "boat-a"])
    )
    assert (cfg.mesh.name, cfg.mesh.standby_for) == ("boat-b", "boat-a")
    with pytest.raises(ConfigError, match="cannot stand by for itself"):
        build_config(parser.parse_args(["--name", "x", "--standby-for", "x"]))
    toml.write_text('[mesh]\nnmae = "typo"\n')
    with pytest.raises(ConfigError, match="unknown key 'nmae'"):
        build_config(parser.parse_args(["--config", str(toml)]))
