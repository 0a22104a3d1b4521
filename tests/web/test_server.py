"""The web server over real sockets on loopback (aiohttp client): snapshot, input bounds, command
replies.

The GCS side is a plain coroutine here (these tests are about what the server accepts and
answers); tests/web/test_browser.py runs the same server against a real GCS and Zenoh ACL. The
clients log in with the server's token (``Authorization: Bearer``); tests/web/test_door.py is
about who may come in.
"""

from __future__ import annotations

import asyncio
import json

import aiohttp
import pytest

from gcs.bus.client import Received
from gcs.operator.web.feed import WebFeed
from gcs.operator.web.guard import Door
from gcs.operator.web.server import MAX_IN_FLIGHT, WebServer

TOKEN = "t" * 32
AUTH = {"Authorization": f"Bearer {TOKEN}"}


def _state(vid: int, t: float) -> Received:
    data = json.dumps(
        {"schema": "oceano.state/1", "vessel": vid, "t_s": t, "x_m": t, "y_m": 0.0}
    ).encode()
    return Received("sub", f"oceano/f/vessel/{vid}/state", data, int(t * 1e9))


async def _serve(commander):
    feed = WebFeed("f")
    server = WebServer(feed, commander, max_rate_hz=50.0, door=Door(frozenset(), TOKEN))
    host, port = await server.start("127.0.0.1", 0)
    return feed, server, f"http://{host}:{port}"


async def _until(ws, pred, limit: int = 50) -> dict:
    for _ in range(limit):
        for msg in json.loads((await ws.receive(timeout=10)).data):
            if pred(msg):
                return msg
    raise AssertionError("no such message")


def test_a_browser_gets_hello_and_snapshot_then_updates() -> None:
    async def main() -> None:
        feed, server, url = await _serve(None)
        server.publish(feed.handle(_state(1, 1.0), 0.0)[0])
        async with (
            aiohttp.ClientSession() as http,
            http.ws_connect(url + "/ws", headers=AUTH) as ws,
        ):
            first = json.loads((await ws.receive(timeout=10)).data)
            assert [m["t"] for m in first] == ["hello", "access", "owners", "track", "state"]
            assert first[0]["fleet"] == "f" and first[0]["verbs"] == []
            server.publish(feed.handle(_state(1, 2.0), 0.0)[0])
            msg = await _until(ws, lambda m: m["t"] == "state")
            assert msg["d"]["t_s"] == 2.0
            page = await (await http.get(url + "/", headers=AUTH)).text()
            assert "<svg" in page and "/static/app.js" in page
            assert (await http.get(url + "/static/../server.py")).status == 404
        await server.stop()

    asyncio.run(main())


def test_a_socket_from_another_origin_is_refused() -> None:
    async def main() -> None:
        _, server, url = await _serve(None)
        async with aiohttp.ClientSession() as http:
            with pytest.raises(aiohttp.WSServerHandshakeError) as info:
                await http.ws_connect(
                    url + "/ws", headers={**AUTH, "Origin": "http://evil.example"}
                )
            assert info.value.status == 403
        assert server.stats()["refused_origin"] == 1
        await server.stop()

    asyncio.run(main())


def test_commands_are_passed_on_and_answered_and_bad_input_is_refused_and_counted() -> None:
    sent: list[dict] = []
    release = asyncio.Event()

    async def commander(payload: dict) -> dict:
        sent.append(payload)
        if payload["verb"] == "start":
            await release.wait()
        if payload["verb"] == "resume":
            return {"ok": False, "error": {"type": "CommandError", "message": "resume: not held"}}
        return {"ok": True, "result": {"mode": "HOLD"}}

    async def main() -> None:
        _, server, url = await _serve(commander)
        async with (
            aiohttp.ClientSession() as http,
            http.ws_connect(url + "/ws", headers=AUTH) as ws,
        ):
            await ws.receive(timeout=10)
            await ws.send_str(
                json.dumps({"t": "command", "id": 1, "verb": "hold", "vessel": 2, "extra": "x"})
            )
            reply = await _until(ws, lambda m: m["t"] == "reply")
            assert reply["id"] == 1 and reply["envelope"]["ok"] is True
            assert sent == [{"verb": "hold", "vessel": 2}]  # unknown fields are not passed on
            await ws.send_str(json.dumps({"t": "command", "id": 2, "verb": "resume", "vessel": 2}))
            alert = await _until(ws, lambda m: m["t"] == "alert")
            assert "command resume to vessel 2 refused: CommandError" in alert["text"]
            await ws.send_str(json.dumps({"t": "command", "id": 3, "verb": "set_rates"}))
            refused = await _until(ws, lambda m: m["t"] == "reply" and m["id"] == 3)
            assert refused["envelope"]["error"]["type"] == "WebInputRefused"
            for n in range(MAX_IN_FLIGHT + 1):
                await ws.send_str(
                    json.dumps({"t": "command", "id": 10 + n, "verb": "start", "vessel": 1})
                )
            busy = await _until(ws, lambda m: m["t"] == "reply" and m["id"] == 10 + MAX_IN_FLIGHT)
            assert "still unanswered" in busy["envelope"]["error"]["message"]
            release.set()
            await ws.send_str("not json")
            await ws.send_str(json.dumps({"t": "command", "id": True, "verb": "hold"}))
            await ws.send_bytes(b"\x00")
            # Input is read in order: once the last command is answered, the frames before it were
            # read.
            await ws.send_str(json.dumps({"t": "command", "id": 99, "verb": "hold", "vessel": 1}))
            await _until(ws, lambda m: m["t"] == "reply" and m["id"] == 99)
        stats = server.stats()
        assert stats["refused_verb"] == 1 and stats["refused_in_flight"] == 1
        assert (
            stats["refused_not_json"] == 1
            and stats["refused_bad_id"] == 1
            and stats["refused_binary"] == 1
        )
        assert stats["commands"] == 3 + MAX_IN_FLIGHT and stats["commands_failed"] == 1
        await server.stop()

    asyncio.run(main())


def test_a_browser_past_the_bound_is_refused_and_counted(monkeypatch) -> None:
    import gcs.operator.web.server as server_module

    monkeypatch.setattr(server_module, "MAX_CLIENTS", 1)

    async def main() -> None:
        _, server, url = await _serve(None)
        async with (
            aiohttp.ClientSession() as http,
            http.ws_connect(url + "/ws", headers=AUTH) as ws,
        ):
            await ws.receive(timeout=10)
            with pytest.raises(aiohttp.WSServerHandshakeError) as info:
                await http.ws_connect(url + "/ws", headers=AUTH)
            assert info.value.status == 503
        assert server.stats()["refused_clients"] == 1
        await server.stop()

    asyncio.run(main())


def test_a_commander_that_fails_still_answers_the_browser() -> None:
    async def commander(payload: dict) -> dict:
        raise RuntimeError("the executor is gone")

    async def main() -> None:
        _, server, url = await _serve(commander)
        async with (
            aiohttp.ClientSession() as http,
            http.ws_connect(url + "/ws", headers=AUTH) as ws,
        ):
            await ws.receive(timeout=10)
            await ws.send_str(json.dumps({"t": "command", "id": 7, "verb": "status"}))
            reply = await _until(ws, lambda m: m["t"] == "reply")
            assert reply["envelope"] == {
                "ok": False,
                "error": {"type": "RuntimeError", "message": "the executor is gone"},
            }
        assert server.stats()["command_error:RuntimeError"] == 1
        await server.stop()

    asyncio.run(main())
