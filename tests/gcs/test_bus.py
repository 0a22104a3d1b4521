"""FleetBus against real zenoh sessions on 127.0.0.1 (free ports, no multicast scouting).

Instead of sleeping until zenoh has propagated a declaration, the tests use a barrier:
a client that declared a subscriber then runs a query through the router; zenoh handles a
transport's messages in order, so once the reply is back the router knows the subscriber.
"""

from __future__ import annotations

import asyncio
import json
import math
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np
import pytest
import zenoh

from gcs.bus import (
    MAX_COMMAND_BYTES,
    MAX_COMMAND_DEPTH,
    BusClosedError,
    BusConfig,
    BusConfigError,
    BusError,
    BusKeyError,
    BusOpenError,
    BusPayloadError,
    CommandPayloadError,
    CommandTimeout,
    FleetBus,
    asyncio_handler,
    check_endpoint,
    encode_payload,
    json_depth,
    parse_cfg_override,
    parse_vessel_key,
    send_command,
    vessel_key,
    zenoh_reason,
)
from gcs.errors import GcsError
from gcs.schemas import SCHEMAS
from tests.procs import free_tcp_port

WAIT_S = 10.0  # upper bound for anything that should take milliseconds


def free_endpoint() -> str:
    """A TCP endpoint on a port of :func:`tests.procs.free_tcp_port` (nobody else draws it)."""
    return f"tcp/127.0.0.1:{free_tcp_port()}"


class Collector:
    """Thread-safe list of what zenoh callbacks deliver, with waiting on a predicate."""

    def __init__(self) -> None:
        self.items: list = []
        self._cond = threading.Condition()

    def __call__(self, item) -> None:
        with self._cond:
            self.items.append(item)
            self._cond.notify_all()

    def wait(self, predicate: Callable[[list], bool], timeout_s: float = WAIT_S) -> bool:
        with self._cond:
            return self._cond.wait_for(lambda: predicate(self.items), timeout_s)

    def __len__(self) -> int:
        with self._cond:
            return len(self.items)


@contextmanager
def client(endpoint: str) -> Iterator[zenoh.Session]:
    session = zenoh.open(BusConfig.client((endpoint,)).to_zenoh())
    try:
        yield session
    finally:
        session.close()


def barrier(session: zenoh.Session, fleet: str) -> None:
    """Round trip through the router: every earlier declaration of ``session`` is known."""
    list(session.get(f"oceano/{fleet}/vessel/*/link", timeout=WAIT_S))


def decoded(sample: zenoh.Sample) -> dict:
    return json.loads(sample.payload.to_bytes())


# ------------------------------------------------------------------ pure parts


def test_config_layers_file_then_fields_then_overrides(tmp_path):
    path = tmp_path / "zenoh.json5"
    path.write_text('{ mode: "peer", transport: { unicast: { max_links: 3 } } }')
    cfg = BusConfig(
        mode="router",
        listen=("tcp/127.0.0.1:1",),
        config_file=str(path),
        overrides=("transport/unicast/lowlatency:true", ("queries_default_timeout", "1234")),
    )
    conf = cfg.to_zenoh()
    assert json.loads(conf.get_json("mode")) == "router"  # field over file
    assert json.loads(conf.get_json("transport/unicast/max_links")) == 3  # file kept
    assert json.loads(conf.get_json("transport/unicast/lowlatency")) is True  # override
    assert json.loads(conf.get_json("queries_default_timeout")) == 1234
    assert json.loads(conf.get_json("listen/endpoints")) == ["tcp/127.0.0.1:1"]


def test_config_multicast_scouting_off_by_default_and_configurable():
    assert json.loads(BusConfig().to_zenoh().get_json("scouting/multicast/enabled")) is False
    on = BusConfig(multicast_scouting=True).to_zenoh()
    assert json.loads(on.get_json("scouting/multicast/enabled")) is True
    forced = BusConfig(overrides=("scouting/multicast/enabled:true",)).to_zenoh()
    assert json.loads(forced.get_json("scouting/multicast/enabled")) is True


def test_client_config_retries_and_does_not_listen():
    conf = BusConfig.client(
        ("tcp/127.0.0.1:9",), connect_timeout_s=2.5, reconnect_period_s=(0.1, 1.0)
    ).to_zenoh()
    assert json.loads(conf.get_json("mode")) == "client"
    assert json.loads(conf.get_json("connect/timeout_ms")) == 2500
    assert json.loads(conf.get_json("connect/retry"))["period_max_ms"] == 1000
    forever = BusConfig.client(("tcp/127.0.0.1:9",), connect_timeout_s=math.inf).to_zenoh()
    assert json.loads(forever.get_json("connect/timeout_ms")) == -1


@pytest.mark.parametrize(
    "kwargs",
    [
        {"fleet": "a/b"},
        {"fleet": ""},
        {"fleet": "f*"},
        {"mode": "server"},
        {"listen": "tcp/127.0.0.1:7447"},
        {"mode": "client", "connect": ()},
        {"connect_timeout_s": -1.0},
        {"reconnect_period_s": (2.0, 1.0)},
        {"overrides": ("no-colon",)},
    ],
)
def test_config_rejects_bad_fields(kwargs):
    with pytest.raises(BusConfigError) as info:
        BusConfig(**kwargs)
    assert isinstance(info.value, ValueError) and isinstance(info.value, GcsError)


@pytest.mark.parametrize(
    "endpoint, why",
    [
        ("127.0.0.1:7447", "no protocol"),
        ("tcp/127.0.0.1", "no port"),
        ("tcp/:7447", "no host"),
        ("tcp/127.0.0.1:70000", "not 0..65535"),
        ("tpc/127.0.0.1:7447", "unknown protocol 'tpc'"),
        ("tcp/::1:7447", "brackets"),
    ],
)
def test_bad_endpoints_are_refused_up_front_in_one_line(endpoint, why):
    with pytest.raises(BusConfigError) as info:
        BusConfig.client((endpoint,))
    message = str(info.value)
    assert message.startswith(f"connect {endpoint!r}: ") and why in message
    assert message.endswith("a Zenoh endpoint is PROTOCOL/HOST:PORT, e.g. tcp/127.0.0.1:7447")
    assert "\n" not in message
    with pytest.raises(BusConfigError, match=r"^listen "):
        BusConfig(listen=(endpoint,))


@pytest.mark.parametrize(
    "endpoint",
    [
        "tcp/127.0.0.1:7447",
        "tcp/[::1]:0",
        "udp/localhost:7447?iface=lo#rx=1",
        "unixsock-stream//tmp/z.sock",
    ],
)
def test_good_endpoints_pass(endpoint):
    assert check_endpoint(endpoint) == endpoint


def test_zenoh_errors_lose_their_rust_paths():
    with pytest.raises(zenoh.ZError) as info:
        zenoh.Config().insert_json5("mode", "peer")  # not JSON5: a bare word
    assert ".rs:" in str(info.value)  # what zenoh says: a Rust source location
    assert zenoh_reason(info.value) == "expected array, boolean, null, number, object, or string"
    with pytest.raises(BusConfigError) as bad:
        BusConfig(overrides=(("mode", "peer"),)).to_zenoh()
    assert ".rs" not in str(bad.value) and "Json5Err" not in str(bad.value)
    assert "\n" not in str(bad.value)


def test_busy_endpoint_open_error_is_one_line_without_rust_paths(bus, endpoint):
    with pytest.raises(BusOpenError) as info:
        FleetBus(BusConfig(fleet="test", listen=(endpoint,))).open()
    message = str(info.value)
    assert "Address already in use" in message
    assert ".rs:" not in message and "\n" not in message


def test_config_bad_override_key_names_it():
    with pytest.raises(BusConfigError, match="no_such/key"):
        BusConfig(overrides=(("no_such/key", "1"),)).to_zenoh()


def test_parse_cfg_override_splits_at_first_colon():
    assert parse_cfg_override('connect/endpoints:["tcp/1.2.3.4:7447"]') == (
        "connect/endpoints",
        '["tcp/1.2.3.4:7447"]',
    )


def test_keys_round_trip_and_reject_bad_sysids():
    key = vessel_key("fleet1", 7, "state")
    assert key == "oceano/fleet1/vessel/7/state"
    assert parse_vessel_key(key) == ("fleet1", 7, "state")
    assert parse_vessel_key("oceano/fleet1/vessel/x/state") is None
    assert parse_vessel_key("oceano/fleet1/command") is None
    for bad in (0, 256, True, 1.0, "3"):
        with pytest.raises(BusKeyError):
            vessel_key("f", bad, "state")
    with pytest.raises(BusKeyError):
        vessel_key("f", 1, "speed")


def test_encode_adds_schema_once_and_is_compact():
    data, replaced = encode_payload("state", {"x_m": 1.5, "v": np.float32(2.5), "a": np.arange(2)})
    assert data == b'{"schema":"oceano.state/1","x_m":1.5,"v":2.5,"a":[0,1]}'
    assert replaced is False
    kept, _ = encode_payload("path", {"schema": "oceano.path/2", "points": []})
    assert json.loads(kept)["schema"] == "oceano.path/2"


def test_encode_replaces_non_finite_numbers_by_null():
    data, replaced = encode_payload("link", {"loss": float("nan"), "p": [1.0, float("inf")]})
    assert replaced is True
    assert json.loads(data) == {"schema": "oceano.link/1", "loss": None, "p": [1.0, None]}


@pytest.mark.parametrize(
    "payload",
    [
        {"schema": "oceano.path/1"},  # a path schema on a state key
        {"obj": object()},
        [1, 2],
    ],
)
def test_encode_rejects_what_is_not_a_state_object(payload):
    with pytest.raises(BusPayloadError):
        encode_payload("state", payload)


# ------------------------------------------------------------------ lifecycle


def test_put_before_open_and_after_close_raises_and_close_is_idempotent(endpoint):
    bus = FleetBus(BusConfig(fleet="test", listen=(endpoint,)))
    with pytest.raises(BusClosedError, match="not open"):
        bus.put_state(1, {})
    with pytest.raises(RuntimeError), bus:
        bus.put_state(1, {"x_m": 1.0})
        assert bus.is_open
        raise RuntimeError("leave the with block by an exception")
    assert not bus.is_open
    with pytest.raises(BusClosedError, match="closed"):
        bus.put_state(1, {})
    bus.close()
    with pytest.raises(BusClosedError):
        bus.open()


def test_second_router_on_a_busy_endpoint_fails_with_bus_open_error(bus, endpoint):
    with pytest.raises(BusOpenError, match=endpoint.split("/")[1]) as info:
        FleetBus(BusConfig(fleet="test", listen=(endpoint,))).open()
    assert isinstance(info.value, ConnectionError)


def test_endpoint_is_free_again_after_close(endpoint):
    for _ in range(2):
        with FleetBus(BusConfig(fleet="test", listen=(endpoint,))) as b:
            b.put_state(1, {})
            assert b.stats().puts_state == 1


# ------------------------------------------------------------------ fan-out


def test_three_subscribers_each_receive_every_state_put(bus, endpoint):
    n_vessels, rounds = 5, 40
    with client(endpoint) as c1, client(endpoint) as c2, client(endpoint) as c3:
        collectors = []
        for session in (c1, c2, c3):
            col = Collector()
            session.declare_subscriber("oceano/test/vessel/*/state", col)
            barrier(session, "test")
            collectors.append(col)
        for n in range(rounds):
            for sysid in range(1, n_vessels + 1):
                bus.put_state(sysid, {"sysid": sysid, "n": n})
        total = n_vessels * rounds
        for col in collectors:
            assert col.wait(lambda items: len(items) >= total), len(col)
            payloads = [decoded(s) for s in col.items]
            assert len(payloads) == total
            assert {p["schema"] for p in payloads} == {SCHEMAS["state"]}
            for sysid in range(1, n_vessels + 1):
                ns = [p["n"] for p in payloads if p["sysid"] == sysid]
                assert ns == list(range(rounds))  # per key, in order, none lost
            assert {s.encoding for s in col.items} == {zenoh.Encoding.APPLICATION_JSON}
    assert bus.stats().puts_state == total


def test_late_joiner_query_returns_latest_of_every_vessel_at_once(bus, endpoint):
    for n in range(3):
        for sysid in (1, 2, 5, 9):
            bus.put_state(sysid, {"sysid": sysid, "n": n})
    bus.put(2, "path", {"points": [[0, 0], [10, 0]], "active_index": 1})
    bus.put(9, "link", {"loss": 0.25})
    with client(endpoint) as late:
        states = [r.ok for r in late.get("oceano/test/vessel/*/state", timeout=WAIT_S)]
        paths = [r.ok for r in late.get("oceano/test/vessel/*/path", timeout=WAIT_S)]
        links = [r.ok for r in late.get("oceano/test/vessel/*/link", timeout=WAIT_S)]
        one = [r.ok for r in late.get("oceano/test/vessel/5/state", timeout=WAIT_S)]
    assert sorted(str(s.key_expr) for s in states) == [
        f"oceano/test/vessel/{i}/state" for i in (1, 2, 5, 9)
    ]
    for sample in states:
        payload = decoded(sample)
        assert payload["schema"] == "oceano.state/1"
        assert payload["n"] == 2
        assert str(sample.key_expr) == f"oceano/test/vessel/{payload['sysid']}/state"
        assert sample.timestamp is not None
    assert [decoded(p) for p in paths] == [
        {"schema": "oceano.path/1", "points": [[0, 0], [10, 0]], "active_index": 1}
    ]
    assert [decoded(p)["loss"] for p in links] == [0.25]
    assert [decoded(s)["sysid"] for s in one] == [5]
    stats = bus.stats()
    assert stats.queries_answered == 4 and stats.replies_sent == 4 + 1 + 1 + 1


def test_unchanged_path_is_not_put_again(bus, endpoint):
    path = {"points": [[0, 0], [5, 5]]}
    with client(endpoint) as c:
        col = Collector()
        c.declare_subscriber("oceano/test/vessel/*/path", col)
        barrier(c, "test")
        assert bus.put(3, "path", path) is True
        assert bus.put(3, "path", dict(path)) is False
        assert bus.put(3, "path", {"points": [[0, 0], [6, 6]]}) is True
        assert col.wait(lambda items: len(items) >= 2)
    assert [decoded(s)["points"][1] for s in col.items] == [[5, 5], [6, 6]]
    assert bus.stats().path_unchanged == 1 and bus.stats().puts_path == 2


def test_a_publisher_prepared_ahead_carries_the_first_put(bus, endpoint):
    with pytest.raises(BusKeyError):
        bus.prepare(3, "nonsense")
    bus.prepare(3, "link")
    bus.prepare(3, "link")  # idempotent
    with client(endpoint) as c:
        col = Collector()
        c.declare_subscriber("oceano/test/vessel/*/link", col)
        barrier(c, "test")
        assert bus.put(3, "link", {"n": 1}) is True
        assert col.wait(lambda items: len(items) >= 1)
    assert decoded(col.items[0])["n"] == 1 and bus.stats().puts_link == 1
    assert bus.stats().publishers == 1  # one key, declared once


# ------------------------------------------------------------------ liveliness


def test_liveliness_token_appears_and_disappears(bus, endpoint):
    bus.declare_alive(4)  # exists before the console subscribes: learnt from history
    with client(endpoint) as c:
        col = Collector()
        c.liveliness().declare_subscriber("oceano/test/vessel/*/alive", col, history=True)
        assert col.wait(lambda items: len(items) >= 1)
        bus.declare_alive(6)
        bus.declare_alive(6)  # idempotent: no second token
        assert col.wait(lambda items: len(items) >= 2)
        bus.undeclare_alive(4)
        assert col.wait(lambda items: len(items) >= 3)
        assert bus.alive() == (6,)
        events = [(str(s.key_expr), s.kind) for s in col.items]
    assert events == [
        ("oceano/test/vessel/4/alive", zenoh.SampleKind.PUT),
        ("oceano/test/vessel/6/alive", zenoh.SampleKind.PUT),
        ("oceano/test/vessel/4/alive", zenoh.SampleKind.DELETE),
    ]
    assert bus.stats().alive_tokens == 1


def test_closing_the_bus_withdraws_its_tokens(endpoint):
    with client_after_router(endpoint) as (b, c):
        col = Collector()
        b.declare_alive(1)
        c.liveliness().declare_subscriber("oceano/test/vessel/*/alive", col, history=True)
        assert col.wait(lambda items: len(items) >= 1)
        b.close()
        assert col.wait(lambda items: len(items) >= 2)
        assert col.items[-1].kind == zenoh.SampleKind.DELETE


@contextmanager
def client_after_router(endpoint: str):
    b = FleetBus(BusConfig(fleet="test", listen=(endpoint,))).open()
    try:
        with client(endpoint) as c:
            yield b, c
    finally:
        b.close()


# ------------------------------------------------------------------ commands


def _handler(payload: dict) -> dict:
    if payload["verb"] == "boom":
        raise ValueError(f"sysid={payload.get('sysid')}: cannot boom")
    if payload["verb"] == "bad_result":
        return {"not_json": object()}
    return {"did": payload["verb"], "sysid": payload.get("sysid")}


def test_commands_reply_results_and_errors_and_keep_serving(bus, endpoint):
    bus.serve_commands(_handler)
    cfg = BusConfig.client((endpoint,), fleet="test")
    with FleetBus(cfg) as console:
        assert send_command(console, None, {"verb": "hold", "sysid": 2}, WAIT_S) == {
            "ok": True,
            "result": {"did": "hold", "sysid": 2},
        }
        assert send_command(console, None, {"verb": "boom", "sysid": 3}, WAIT_S) == {
            "ok": False,
            "error": {"type": "ValueError", "message": "sysid=3: cannot boom"},
        }
        bad = send_command(console, None, {"verb": "bad_result"}, WAIT_S)
        assert bad["ok"] is False and bad["error"]["type"] == "BusPayloadError"
        raw = [
            json.loads(r.ok.payload.to_bytes())
            for r in console.session.get(
                "oceano/test/command", payload=b"{not json", timeout=WAIT_S
            )
        ]
        assert raw[0]["ok"] is False and raw[0]["error"]["type"] == "CommandPayloadError"
        assert "JSON" in raw[0]["error"]["message"]
        no_verb = [
            json.loads(r.ok.payload.to_bytes())
            for r in console.session.get(
                "oceano/test/command", payload=b'{"sysid": 1}', timeout=WAIT_S
            )
        ]
        assert no_verb[0]["error"]["type"] == "CommandPayloadError"
        by_key = [
            (str(r.ok.key_expr), json.loads(r.ok.payload.to_bytes()))
            for r in console.session.get("oceano/test/command/status", timeout=WAIT_S)
        ]
        assert by_key == [
            ("oceano/test/command/status", {"ok": True, "result": {"did": "status", "sysid": None}})
        ]
        # A sweep of the whole key space is not a command: no reply from the command side.
        sweep = list(console.session.get("oceano/test/**", timeout=WAIT_S))
        assert [r.ok for r in sweep if r.ok is not None and "command" in str(r.ok.key_expr)] == []
        # Still serving after all of the above.
        assert send_command(cfg, None, {"verb": "resume"}, WAIT_S)["ok"] is True
    stats = bus.stats()
    assert (stats.commands_handled, stats.commands_failed) == (3, 4)


def test_json_depth_counts_nesting_outside_strings():
    assert json_depth(b"7") == 0
    assert json_depth(b'{"verb": "hold", "args": [1, [2, {"a": 3}]]}') == 4
    assert json_depth(b'{"verb": "[[[{{{", "q": "\\"[["}') == 1  # brackets in strings
    assert json_depth(b"[" * 100_000) == 100_000
    assert json_depth(b'"' + b"[" * 50) == 0  # an unterminated string runs to the end


def test_oversized_and_too_deep_commands_are_refused_unparsed(bus, endpoint):
    bus.serve_commands(_handler)
    deep_ok = (
        b'{"verb": "hold", "a": '
        + b"[" * (MAX_COMMAND_DEPTH - 1)
        + b"]" * (MAX_COMMAND_DEPTH - 1)
        + b"}"
    )
    too_deep = (
        b'{"verb": "hold", "a": ' + b"[" * MAX_COMMAND_DEPTH + b"]" * MAX_COMMAND_DEPTH + b"}"
    )
    cases = [
        (
            b'{"verb": "hold", "pad": "' + b"x" * (20 * 1024 * 1024) + b'"}',
            f"bound of {MAX_COMMAND_BYTES} bytes",
        ),
        (b"[" * 100_000 + b"]" * 100_000, f"bound of {MAX_COMMAND_BYTES} bytes"),
        (b"[" * 60_000, f"nests 60000 levels deep: over the bound of {MAX_COMMAND_DEPTH} levels"),
        (too_deep, f"nests {MAX_COMMAND_DEPTH + 1} levels deep"),
    ]
    with client(endpoint) as c:
        for payload, said in cases:
            replies = [
                json.loads(r.ok.payload.to_bytes())
                for r in c.get("oceano/test/command", payload=payload, timeout=WAIT_S)
                if r.ok is not None
            ]
            assert len(replies) == 1 and replies[0]["ok"] is False
            assert replies[0]["error"]["type"] == "CommandRefused", replies[0]
            assert said in replies[0]["error"]["message"]
        at_bound = [
            json.loads(r.ok.payload.to_bytes())
            for r in c.get("oceano/test/command", payload=deep_ok, timeout=WAIT_S)
        ]
        assert at_bound == [{"ok": True, "result": {"did": "hold", "sysid": None}}]
        assert send_command(c, "test", {"verb": "resume"}, WAIT_S)["ok"] is True
    stats = bus.stats()
    assert (stats.commands_refused, stats.commands_failed, stats.commands_handled) == (4, 4, 2)
    assert stats.query_errors == 0


def test_send_command_raises_typed_timeout_without_a_server(bus, endpoint):
    with pytest.raises(CommandTimeout, match="no reply") as info:
        send_command(bus, None, {"verb": "hold"}, 0.5)
    assert isinstance(info.value, TimeoutError) and isinstance(info.value, BusError)
    with pytest.raises(CommandPayloadError):
        send_command(bus, None, {"sysid": 1}, 0.5)


def test_send_command_unreachable_router_raises_bus_open_error():
    cfg = BusConfig.client((free_endpoint(),), connect_timeout_s=0.2)
    with pytest.raises(BusOpenError):
        send_command(cfg, None, {"verb": "hold"}, 1.0)


def test_serving_commands_twice_is_an_error(bus):
    bus.serve_commands(_handler)
    with pytest.raises(BusError, match="already"):
        bus.serve_commands(_handler)


def test_asyncio_handler_runs_on_the_loop_and_times_out(bus, endpoint):
    loop = asyncio.new_event_loop()
    thread = threading.Thread(target=loop.run_forever, daemon=True)
    thread.start()
    seen_threads: list = []

    async def handle(payload: dict) -> dict:
        seen_threads.append(threading.current_thread())
        if payload["verb"] == "slow":
            await asyncio.Event().wait()  # never set: only the timeout ends it
        return {"verb": payload["verb"]}

    try:
        bus.serve_commands(asyncio_handler(loop, handle, timeout_s=0.3))
        assert send_command(bus, None, {"verb": "fast"}, WAIT_S) == {
            "ok": True,
            "result": {"verb": "fast"},
        }
        slow = send_command(bus, None, {"verb": "slow"}, WAIT_S)
        assert slow["ok"] is False and slow["error"]["type"] == "CommandTimeout"
        assert seen_threads == [thread, thread]
    finally:
        loop.call_soon_threadsafe(loop.stop)
        thread.join(WAIT_S)
        loop.close()


# ------------------------------------------------------------------ a stuck console


def test_stuck_subscriber_does_not_block_puts_and_the_bus_keeps_serving(endpoint):
    release = threading.Event()
    entered = threading.Event()

    def stuck(sample: zenoh.Sample) -> None:
        entered.set()
        release.wait(WAIT_S * 6)

    # Were the publishers blocking, zenoh would stall a put for this long (1 h) before
    # giving up on the stuck console, so the put loop below could not finish.
    never = ("transport/link/tx/queue/congestion_control/block/wait_before_close", "3600000000")
    config = BusConfig(fleet="test", listen=(endpoint,), overrides=(never,))
    n_puts = 20_000
    payload = {"sysid": 1, "pad": "x" * 400}
    with FleetBus(config) as bus, client(endpoint) as slow:
        try:
            slow.declare_subscriber("oceano/test/vessel/**", stuck)
            barrier(slow, "test")
            with client(endpoint) as good:
                col = Collector()
                good.declare_subscriber("oceano/test/vessel/*/state", col)
                barrier(good, "test")

                def put_all() -> None:
                    for n in range(n_puts):
                        bus.put_state(1, {**payload, "n": n})

                worker = threading.Thread(target=put_all, daemon=True)
                worker.start()
                worker.join(WAIT_S)
                assert not worker.is_alive(), "puts are blocked by the stuck subscriber"
                assert entered.is_set() and not release.is_set()
                assert bus.stats().puts_state == n_puts
                # The stuck console still holds its first sample, yet the bus answers
                # queries and a healthy console keeps receiving.
                latest = [
                    decoded(r.ok) for r in good.get("oceano/test/vessel/*/state", timeout=WAIT_S)
                ]
                assert [p["n"] for p in latest] == [n_puts - 1]
                deadline = time.monotonic() + WAIT_S
                n = n_puts
                while not col.wait(
                    lambda items: bool(items) and decoded(items[-1])["n"] >= n_puts, 0.05
                ):
                    bus.put_state(1, {**payload, "n": n})
                    n += 1
                    assert time.monotonic() < deadline
        finally:
            release.set()  # before closing: zenoh's close waits for running callbacks
