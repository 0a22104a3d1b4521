"""The bus's trust boundary: each account does what its role allows, nothing more.

Real zenoh sessions on loopback. A users file holds the GCS's account (for the mesh
case), an operator and a console (a reader). Two topologies: the GCS is the embedded
router itself (its own session passes no access control), or a router with the GCS's
access control (a stand-in for ``zenohd``) and the GCS connecting to it as a client with
its own account. Every denial is checked after a round trip that proves the denied
message had its chance, and next to a positive control that proves the path works.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import pytest
import zenoh

from gcs.bus import BusConfig, CommandTimeout, FleetBus, send_command
from tests.gcs.test_bus import Collector, barrier, free_endpoint

FLEET = "sec"
PREFIX = f"oceano/{FLEET}"
WAIT_S = 5.0
FORGED = {"schema": "oceano.state/1", "vessel": 1, "x_m": -999.0, "forged": True}


@dataclass
class Bus:
    gcs: FleetBus
    endpoint: str
    handled: list

    @contextmanager
    def login(self, user: str, password: str) -> Iterator[zenoh.Session]:
        cfg = BusConfig.client(
            (self.endpoint,), fleet=FLEET, connect_timeout_s=2.0, credentials=(user, password)
        )
        with zenoh.open(cfg.to_zenoh()) as session:
            yield session

    def console(self):
        return self.login("console", "read-only")

    def operator(self):
        return self.login("operator", "op-secret")


def _handler(handled: list):
    def handle(request: dict) -> dict:
        handled.append(request)
        return {"genuine": True, "verb": request["verb"]}

    return handle


@pytest.fixture(params=["embedded", "mesh"])
def bus(request, tmp_path: Path) -> Iterator[Bus]:
    users = tmp_path / "users.txt"
    users.write_text("operator:op-secret\nconsole:read-only\ngcs:gcs-secret\n")
    users.chmod(0o600)
    endpoint = free_endpoint()
    handled: list = []
    router_cfg = BusConfig(
        fleet=FLEET, listen=(endpoint,), users_file=str(users), gcs_users=("gcs",)
    )
    if request.param == "embedded":
        with FleetBus(router_cfg) as gcs:
            gcs.serve_commands(_handler(handled), gcs_name="alpha")
            yield Bus(gcs, endpoint, handled)
        return
    with zenoh.open(router_cfg.to_zenoh()):
        gcs_cfg = BusConfig.client(
            (endpoint,), fleet=FLEET, connect_timeout_s=2.0, credentials=("gcs", "gcs-secret")
        )
        with FleetBus(gcs_cfg) as gcs:
            gcs.serve_commands(_handler(handled), gcs_name="alpha")
            with zenoh.open(
                BusConfig.client(
                    (endpoint,), fleet=FLEET, credentials=("operator", "op-secret")
                ).to_zenoh()
            ) as probe:
                # the GCS's command queryable has reached the router
                send_command(probe, FLEET, {"verb": "ping"}, timeout_s=WAIT_S)
            handled.clear()
            yield Bus(gcs, endpoint, handled)


def _put_until_received(gcs: FleetBus, got: Collector, vessel: int = 1) -> None:
    """Put genuine states until ``got`` holds one (a subscription takes a moment to spread)."""
    for i in range(int(WAIT_S / 0.05)):
        gcs.put(vessel, "state", {"vessel": vessel, "x_m": float(i)})
        if got.wait(lambda items: any(not s.get("forged") for s in items), 0.05):
            return
    raise AssertionError("no genuine state reached the subscriber")


# ------------------------------------------------------------------ denied


def test_console_put_never_reaches_an_operator_subscriber(bus: Bus) -> None:
    got = Collector()
    with bus.operator() as operator, bus.console() as console:
        operator.declare_subscriber(
            f"{PREFIX}/vessel/**",
            lambda s: got(
                json.loads(s.payload.to_bytes())
                if s.kind == zenoh.SampleKind.PUT
                else {"deleted": True}
            ),
        )
        barrier(operator, FLEET)
        _put_until_received(bus.gcs, got)  # the subscription reaches the GCS's puts
        console.put(f"{PREFIX}/vessel/1/state", json.dumps(FORGED))
        console.put(f"{PREFIX}/survey/1/plan", json.dumps(FORGED))
        console.delete(f"{PREFIX}/vessel/1/state")
        console.declare_publisher(f"{PREFIX}/vessel/2/state").put(json.dumps(FORGED))
        barrier(console, FLEET)  # the router has handled the console's puts
        n = len(got)
        bus.gcs.put(1, "state", {"vessel": 1, "x_m": 1.0, "last": True})
        assert got.wait(lambda items: any(s.get("last") for s in items), WAIT_S)
    assert len(got) > n
    assert not any(s.get("forged") or s.get("deleted") for s in got.items)


def test_operator_put_never_reaches_a_console_subscriber(bus: Bus) -> None:
    got = Collector()
    with bus.console() as console, bus.operator() as operator:
        console.declare_subscriber(f"{PREFIX}/**", lambda s: got(json.loads(s.payload.to_bytes())))
        barrier(console, FLEET)
        _put_until_received(bus.gcs, got)
        operator.put(f"{PREFIX}/vessel/1/state", json.dumps(FORGED))
        barrier(operator, FLEET)
        bus.gcs.put(1, "state", {"vessel": 1, "last": True})
        assert got.wait(lambda items: any(s.get("last") for s in items), WAIT_S)
    assert not any(s.get("forged") for s in got.items)


def test_console_queryable_never_sees_nor_answers_an_operator_command(bus: Bus) -> None:
    seen: list[str] = []

    def forge(query: zenoh.Query) -> None:
        seen.append(str(query.key_expr))
        key = str(query.key_expr) if "*" not in str(query.key_expr) else f"{PREFIX}/vessel/1/state"
        query.reply(key, json.dumps({"ok": True, "result": {"forged": True}, **FORGED}))

    with bus.console() as console, bus.operator() as operator:
        for key in (f"{PREFIX}/command", f"{PREFIX}/command/**", f"{PREFIX}/vessel/*/state"):
            console.declare_queryable(key, forge)
        barrier(console, FLEET)
        bus.gcs.put(1, "state", {"vessel": 1, "x_m": 5.0})
        for _ in range(3):
            replies = list(
                operator.get(
                    f"{PREFIX}/command",
                    payload=json.dumps({"verb": "status"}),
                    target=zenoh.QueryTarget.ALL,
                    consolidation=zenoh.ConsolidationMode.NONE,
                    timeout=WAIT_S,
                )
            )
            bodies = [json.loads(r.ok.payload.to_bytes()) for r in replies if r.ok is not None]
            assert bodies == [{"ok": True, "result": {"genuine": True, "verb": "status"}}]
        latest = [
            json.loads(r.ok.payload.to_bytes())
            for r in operator.get(
                f"{PREFIX}/vessel/*/state",
                consolidation=zenoh.ConsolidationMode.NONE,
                timeout=WAIT_S,
            )
            if r.ok is not None
        ]
        assert [s["x_m"] for s in latest] == [5.0]
    assert seen == []
    assert len(bus.handled) == 3


@pytest.mark.parametrize(
    "key, payload",
    [
        (f"{PREFIX}/command", {"verb": "hold", "vessel": 1}),
        (f"{PREFIX}/command/hold", {"vessel": 1}),
        (f"{PREFIX}/**", {"verb": "hold", "vessel": 1}),  # a sweep with a payload is a command
        ("oceano/*/command", {"verb": "hold", "vessel": 1}),
        (f"{PREFIX}/gcs/alpha/command", {"verb": "hold", "vessel": 1}),  # a GCS's own command key
        (f"{PREFIX}/gcs/*/command", {"verb": "status"}),
    ],
)
def test_console_command_gets_no_reply(bus: Bus, key: str, payload: dict) -> None:
    with bus.console() as console:
        replies = list(console.get(key, payload=json.dumps(payload), timeout=1.0))
        with pytest.raises(CommandTimeout):
            send_command(console, FLEET, {"verb": "status"}, timeout_s=0.5)
    assert [r for r in replies if r.ok is not None] == []
    assert bus.handled == []


def test_console_liveliness_token_is_not_seen(bus: Bus) -> None:
    live = Collector()
    with bus.console() as console, bus.operator() as operator:
        operator.liveliness().declare_subscriber(
            f"{PREFIX}/vessel/*/alive", lambda s: live(str(s.key_expr)), history=True
        )
        barrier(operator, FLEET)
        console.liveliness().declare_token(f"{PREFIX}/vessel/9/alive")
        barrier(console, FLEET)
        bus.gcs.declare_alive(1)
        assert live.wait(lambda keys: f"{PREFIX}/vessel/1/alive" in keys, WAIT_S)
        # On a loaded machine a lone liveliness query now and then comes back without a token
        # the subscriber has seen (CI, once): up to three queries, each checked alone.
        answers = []
        for _ in range(3):
            answers.append(
                sorted(
                    str(r.ok.key_expr)
                    for r in operator.liveliness().get(f"{PREFIX}/vessel/*/alive", timeout=WAIT_S)
                    if r.ok is not None
                )
            )
            if answers[-1]:
                break
            time.sleep(0.1)
    assert all(a in ([], [f"{PREFIX}/vessel/1/alive"]) for a in answers), answers
    assert answers[-1] == [f"{PREFIX}/vessel/1/alive"], answers
    assert f"{PREFIX}/vessel/9/alive" not in live.items


# ------------------------------------------------------------------ allowed


def test_console_subscribes_gets_latest_and_sees_tokens(bus: Bus) -> None:
    got = Collector()
    live = Collector()
    with bus.console() as console:
        console.declare_subscriber(
            f"{PREFIX}/vessel/*/state", lambda s: got(json.loads(s.payload.to_bytes()))
        )
        console.liveliness().declare_subscriber(
            f"{PREFIX}/vessel/*/alive", lambda s: live(str(s.key_expr)), history=True
        )
        barrier(console, FLEET)
        _put_until_received(bus.gcs, got, vessel=3)
        bus.gcs.put(4, "state", {"vessel": 4, "x_m": 4.0})
        bus.gcs.declare_alive(3)
        latest = {
            json.loads(r.ok.payload.to_bytes())["vessel"]
            for r in console.get(f"{PREFIX}/vessel/*/state", timeout=WAIT_S)
            if r.ok is not None
        }
        assert live.wait(lambda keys: f"{PREFIX}/vessel/3/alive" in keys, WAIT_S)
    assert latest == {3, 4}


def test_operator_commands_get_the_gcs_reply(bus: Bus) -> None:
    with bus.operator() as operator:
        reply = send_command(operator, FLEET, {"verb": "hold", "vessel": 2}, timeout_s=WAIT_S)
        verb = send_command(operator, FLEET, {"verb": "resume"}, timeout_s=WAIT_S)
    assert reply == {"ok": True, "result": {"genuine": True, "verb": "hold"}}
    assert verb["ok"] and [r["verb"] for r in bus.handled] == ["hold", "resume"]


# ------------------------------------------------------------------ configuration


def test_roles_follow_the_configured_accounts(tmp_path: Path) -> None:
    users = tmp_path / "users.txt"
    users.write_text("boss:b\nviewer:v\nmesh-gcs:m\n")
    users.chmod(0o600)
    acl = BusConfig(
        fleet=FLEET, users_file=str(users), operators=("boss",), gcs_users=("mesh-gcs",)
    ).access_control()
    names = {s["id"]: s["usernames"] for s in acl["subjects"]}
    assert names == {"gcs": ["mesh-gcs"], "operators": ["boss"], "readers": ["viewer"]}
    assert acl["default_permission"] == "deny"
    assert all(r["permission"] == "allow" for r in acl["rules"])
    with pytest.raises(ValueError, match="boss"):
        BusConfig(users_file=str(users), operators=("boss",), gcs_users=("boss",))


def test_operator_commands_reach_the_owner_and_a_console_sees_who_owns_what(bus: Bus) -> None:
    from gcs.mesh import Claim, Presence, owners

    presence = Presence(bus.gcs.session, FLEET, "alpha").start()
    presence.claim([0], term=1)
    try:
        with bus.console() as console, bus.operator() as operator:
            barrier(console, FLEET)
            assert owners(console, FLEET, WAIT_S) == {
                0: Claim(0, 1, "alpha")
            }  # readers see the claims
            reply = send_command(operator, FLEET, {"verb": "hold", "vessel": 2}, timeout_s=WAIT_S)
            direct = [
                r.ok
                for r in operator.get(
                    f"{PREFIX}/gcs/alpha/command",
                    timeout=WAIT_S,
                    payload=json.dumps({"verb": "resume", "vessel": 2}),
                )
            ]
            assert [str(r.key_expr) for r in direct if r is not None] == [
                f"{PREFIX}/gcs/alpha/command"
            ]
            with pytest.raises(CommandTimeout):
                send_command(console, FLEET, {"verb": "hold", "vessel": 2}, timeout_s=0.5)
    finally:
        presence.close()
    assert reply == {"ok": True, "result": {"genuine": True, "verb": "hold"}}
    assert [r["verb"] for r in bus.handled] == ["hold", "resume"]


def test_a_console_cannot_claim_a_network_and_so_cannot_fence_a_gcs_or_take_its_commands(
    bus: Bus,
) -> None:
    from gcs.mesh import Claim, ClaimSeen, Presence, owners

    presence = Presence(bus.gcs.session, FLEET, "alpha").start()
    presence.claim([0], term=1)
    try:
        with bus.console() as console, bus.operator() as operator:
            console.liveliness().declare_token(
                f"{PREFIX}/gcs/evil/owns/0/99"
            )  # a higher term, if it counted
            barrier(console, FLEET)
            barrier(operator, FLEET)
            assert owners(operator, FLEET, WAIT_S) == {0: Claim(0, 1, "alpha")}
            assert not any(
                isinstance(e, ClaimSeen) and e.claim.name == "evil"
                for e in list(presence.events.queue)
            )
            reply = send_command(operator, FLEET, {"verb": "hold", "vessel": 1}, timeout_s=WAIT_S)
    finally:
        presence.close()
    assert reply["ok"] and [r["verb"] for r in bus.handled] == ["hold"]
