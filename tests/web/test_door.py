"""Who may open the web console (issue 32's attacks), over real sockets on loopback with aiohttp
clients.

A page that rebinds its name to this machine, a local process with no login, a frame of another
site, a full house of anonymous sockets and a password guesser: each is refused and counted, and a
logged-in operator still gets in and commands. The policy's pure rules
(:mod:`gcs.operator.web.guard`) are checked without a socket at the end.
"""

from __future__ import annotations

import asyncio
import json
import os

import aiohttp
import pytest
from yarl import URL

from gcs.operator.web import server as server_module
from gcs.operator.web.feed import WebFeed
from gcs.operator.web.guard import (
    FREE_FAILURES,
    Door,
    WebAccessFileError,
    allowed_hosts,
    read_accounts,
    read_token_file,
    write_token_file,
)
from gcs.operator.web.server import WebServer

TOKEN = "k" * 40
AUTH = {"Authorization": f"Bearer {TOKEN}"}


class Clock:
    """The door's clock, moved by the test (s)."""

    def __init__(self) -> None:
        self.now_s = 1000.0

    def __call__(self) -> float:
        return self.now_s


class Commander:
    """The GCS side: records what reaches it."""

    def __init__(self) -> None:
        self.sent: list[dict] = []

    async def __call__(self, payload: dict) -> dict:
        self.sent.append(payload)
        return {"ok": True, "result": {}}


async def _serve(commander=None, **door):
    server = WebServer(
        WebFeed("f"), commander, max_rate_hz=50.0, door=Door(frozenset(), TOKEN, **door)
    )
    host, port = await server.start("127.0.0.1", 0)
    return server, f"http://{host}:{port}", port


async def _hello(ws) -> dict:
    return json.loads((await ws.receive(timeout=10)).data)[0]


async def _reply(ws, cid: int) -> dict:
    for _ in range(50):
        msg = await ws.receive(timeout=10)
        assert msg.type == aiohttp.WSMsgType.TEXT, msg
        for m in json.loads(msg.data):
            if m["t"] == "reply" and m["id"] == cid:
                return m
    raise AssertionError(f"no reply {cid}")


def _jar() -> aiohttp.CookieJar:
    return aiohttp.CookieJar(
        unsafe=True
    )  # the cookies of an IP address's server, as a browser keeps them


def test_a_page_that_rebinds_its_name_to_this_server_is_refused_on_every_route() -> None:
    commander = Commander()

    async def main() -> None:
        server, url, port = await _serve(commander)
        rebound = {
            "Host": f"rebind.attacker.example:{port}",
            "Origin": f"http://rebind.attacker.example:{port}",
        }
        async with aiohttp.ClientSession() as http:
            # Even with the token (which the attacker's page does not have): the name is not this
            # server's.
            for headers in (rebound, {**rebound, **AUTH}):
                with pytest.raises(aiohttp.WSServerHandshakeError) as info:
                    async with http.ws_connect(url + "/ws", headers=headers) as ws:
                        await ws.send_str(
                            json.dumps({"t": "command", "id": 1, "verb": "hold", "vessel": 2})
                        )
                assert info.value.status == 421
            for path in ("/", "/static/app.js", "/stats", f"/?token={TOKEN}"):
                assert (await http.get(url + path, headers={"Host": rebound["Host"]})).status == 421
            # A page of another origin on this server's own name is refused too.
            with pytest.raises(aiohttp.WSServerHandshakeError) as info:
                await http.ws_connect(
                    url + "/ws", headers={**AUTH, "Origin": "http://rebind.attacker.example"}
                )
            assert info.value.status == 403
        assert commander.sent == []
        stats = server.stats()
        assert (
            stats["refused_host"] == 6
            and stats["refused_origin"] == 1
            and stats.get("connections", 0) == 0
        )
        await server.stop()

    asyncio.run(main())


def test_without_a_login_there_is_no_socket_and_no_stats_only_the_login_form() -> None:
    commander = Commander()

    async def main() -> None:
        server, url, _ = await _serve(commander)
        async with aiohttp.ClientSession() as http:
            with pytest.raises(
                aiohttp.WSServerHandshakeError
            ) as info:  # a local process: no Origin, no login
                await http.ws_connect(url + "/ws")
            assert info.value.status == 401
            assert (await http.get(url + "/stats")).status == 401
            page = await http.get(url + "/")
            text = await page.text()
            assert page.status == 200 and '<form id="login"' in text and "app.js" not in text
            with pytest.raises(
                aiohttp.WSServerHandshakeError
            ) as info:  # a wrong token is no login either
                await http.ws_connect(url + "/ws", headers={"Authorization": "Bearer " + "x" * 40})
            assert info.value.status == 401
        stats = server.stats()
        assert stats["refused_no_login"] == 2 and stats["login_failed"] == 1
        assert stats.get("connections", 0) == 0 and commander.sent == []
        await server.stop()

    asyncio.run(main())


def test_every_response_forbids_frames_sniffing_referrers_and_caching() -> None:
    async def main() -> None:
        server, url, port = await _serve()
        async with aiohttp.ClientSession() as http:
            responses = [
                await http.get(url + "/"),
                await http.get(url + "/", headers=AUTH),
                await http.get(url + "/static/app.js"),
                await http.get(url + "/stats", headers=AUTH),
                await http.get(url + "/stats"),
                await http.get(url + "/", headers={"Host": "evil.example"}),
            ]
            assert [r.status for r in responses] == [200, 200, 200, 200, 401, 421]
            for r in responses:
                csp = r.headers["Content-Security-Policy"]
                assert "frame-ancestors 'none'" in csp and "default-src 'self'" in csp, csp
                assert "'unsafe-inline'" not in csp
                assert r.headers["X-Frame-Options"] == "DENY"
                assert r.headers["X-Content-Type-Options"] == "nosniff"
                assert r.headers["Referrer-Policy"] == "same-origin"
                assert r.headers["Cache-Control"] == "no-store"
            assert (
                f"connect-src 'self' ws://127.0.0.1:{port} wss://127.0.0.1:{port};"
                in responses[1].headers["Content-Security-Policy"]
            )
        await server.stop()

    asyncio.run(main())


def test_the_token_url_sets_a_strict_session_cookie_and_the_cookie_commands() -> None:
    commander = Commander()

    async def main() -> None:
        server, url, port = await _serve(commander)
        async with aiohttp.ClientSession(cookie_jar=_jar()) as http:
            r = await http.get(url + f"/?token={TOKEN}", allow_redirects=False)
            assert (
                r.status == 303 and r.headers["Location"] == "/"
            )  # the token leaves the address bar
            cookie = r.headers["Set-Cookie"]
            assert cookie.startswith(f"oceano_session_{port}=") and TOKEN not in cookie
            assert "HttpOnly" in cookie and "SameSite=Strict" in cookie
            assert "/static/app.js" in await (await http.get(url + "/")).text()
            assert (await http.get(url + "/stats")).status == 200
            async with http.ws_connect(url + "/ws", headers={"Origin": url}) as ws:
                hello = await _hello(ws)
                assert (
                    hello["role"] == "operator"
                    and hello["user"] == "token"
                    and "hold" in hello["verbs"]
                )
                await ws.send_str(
                    json.dumps({"t": "command", "id": 1, "verb": "hold", "vessel": 2})
                )
                assert (await _reply(ws, 1))["envelope"]["ok"] is True
            # Logging out ends the session: the same cookie opens nothing any more.
            sid = http.cookie_jar.filter_cookies(URL(url))[f"oceano_session_{port}"].value
            assert (
                await http.post(url + "/logout", headers={"Origin": url}, allow_redirects=False)
            ).status == 303
        async with aiohttp.ClientSession(cookies={f"oceano_session_{port}": sid}) as http:
            assert (await http.get(url + "/stats")).status == 401
        assert commander.sent == [{"verb": "hold", "vessel": 2}]
        await server.stop()

    asyncio.run(main())


def test_accounts_log_in_by_form_from_this_page_only_and_a_reader_cannot_command() -> None:
    commander = Commander()
    accounts = {"ann": ("operator", "ann-pw-1"), "rob": ("reader", "rob-pw-2")}

    async def main() -> None:
        server, url, _ = await _serve(commander, accounts=accounts)
        form = {"user": "rob", "password": "rob-pw-2"}
        async with aiohttp.ClientSession(cookie_jar=_jar()) as http:
            # A form posted by another site (or by no browser) logs nobody in.
            assert (await http.post(url + "/login", data=form, allow_redirects=False)).status == 403
            assert (
                await http.post(
                    url + "/login",
                    data=form,
                    headers={"Origin": "http://evil.example"},
                    allow_redirects=False,
                )
            ).status == 403
            bad = await http.post(
                url + "/login", data={"user": "rob", "password": "nope"}, headers={"Origin": url}
            )
            assert (
                bad.status == 401 and "Wrong token, or wrong user or password." in await bad.text()
            )
            ok = await http.post(
                url + "/login", data=form, headers={"Origin": url}, allow_redirects=False
            )
            assert ok.status == 303
            async with http.ws_connect(url + "/ws") as ws:
                hello = await _hello(ws)
                assert hello["role"] == "reader" and hello["user"] == "rob" and hello["verbs"] == []
                await ws.send_str(
                    json.dumps({"t": "command", "id": 5, "verb": "hold", "vessel": 1})
                )
                refused = await _reply(ws, 5)
                assert "may watch, not command" in refused["envelope"]["error"]["message"]
        async with aiohttp.ClientSession(cookie_jar=_jar()) as http:
            await http.post(
                url + "/login",
                data={"user": "ann", "password": "ann-pw-1"},
                headers={"Origin": url},
            )
            async with http.ws_connect(url + "/ws") as ws:
                assert (await _hello(ws))["verbs"] == list(server_module.WEB_VERBS)
        stats = server.stats()
        assert (
            stats["refused_csrf"] == 1
            and stats["refused_origin"] == 1
            and stats["refused_read_only"] == 1
        )
        assert stats["logins"] == 2 and stats["login_failed"] == 1 and commander.sent == []
        await server.stop()

    asyncio.run(main())


def test_an_ended_login_commands_no_more_and_a_logout_closes_its_sockets() -> None:
    clock = Clock()
    commander = Commander()

    async def main() -> None:
        server, url, _ = await _serve(commander, clock=clock, session_ttl_s=60.0)
        async with (
            aiohttp.ClientSession(cookie_jar=_jar()) as a,
            aiohttp.ClientSession(cookie_jar=_jar()) as b,
        ):
            await a.get(url + f"/?token={TOKEN}")
            async with a.ws_connect(url + "/ws") as ws_a:
                await _hello(ws_a)
                clock.now_s += 30.0
                await b.get(url + f"/?token={TOKEN}")
                async with b.ws_connect(url + "/ws") as ws_b:
                    await _hello(ws_b)
                    clock.now_s += 31.0  # a's login is 61 s old: past its 60 s; b's is 31 s
                    await ws_a.send_str(
                        json.dumps({"t": "command", "id": 1, "verb": "hold", "vessel": 1})
                    )
                    assert (
                        "login has ended" in (await _reply(ws_a, 1))["envelope"]["error"]["message"]
                    )
                    assert (await ws_a.receive(timeout=10)).type in (
                        aiohttp.WSMsgType.CLOSE,
                        aiohttp.WSMsgType.CLOSED,
                    )
                    await ws_b.send_str(
                        json.dumps({"t": "command", "id": 2, "verb": "hold", "vessel": 2})
                    )
                    assert (await _reply(ws_b, 2))["envelope"]["ok"] is True
                    assert (
                        await b.post(
                            url + "/logout", headers={"Origin": url}, allow_redirects=False
                        )
                    ).status == 303
                    assert (await ws_b.receive(timeout=10)).type in (
                        aiohttp.WSMsgType.CLOSE,
                        aiohttp.WSMsgType.CLOSED,
                    )
        stats = server.stats()
        assert stats["refused_login_ended"] == 1 and stats["closed_logged_out"] == 1
        assert commander.sent == [{"verb": "hold", "vessel": 2}]
        await server.stop()

    asyncio.run(main())


def test_a_token_guesser_is_slowed_per_address_and_counted() -> None:
    clock = Clock()

    async def main() -> None:
        server, url, _ = await _serve(Commander(), clock=clock)
        async with aiohttp.ClientSession() as http:
            codes = [
                (await http.get(url + f"/?token=guess{n:035d}", allow_redirects=False)).status
                for n in range(FREE_FAILURES + 3)
            ]
            assert codes == [401] * FREE_FAILURES + [429] * 3
            # While it waits, even the right token is not looked at.
            locked = await http.get(url + f"/?token={TOKEN}", allow_redirects=False)
            assert locked.status == 429 and int(locked.headers["Retry-After"]) >= 1
            # Another address is not held up by this one's guesses.
            other = aiohttp.TCPConnector(local_addr=("127.0.0.2", 0))
            async with aiohttp.ClientSession(connector=other) as http2:
                assert (
                    await http2.get(url + f"/?token={TOKEN}", allow_redirects=False)
                ).status == 303
            clock.now_s += 1.0  # the first wait is 1 s; then the right token gets in
            assert (await http.get(url + f"/?token={TOKEN}", allow_redirects=False)).status == 303
        stats = server.stats()
        assert (
            stats["login_failed"] == FREE_FAILURES
            and stats["refused_throttled"] == 4
            and stats["logins"] == 2
        )
        await server.stop()

    asyncio.run(main())


def test_a_full_house_of_anonymous_sockets_never_refuses_a_logged_in_operator(monkeypatch) -> None:
    monkeypatch.setattr(server_module, "MAX_CLIENTS", 4)
    monkeypatch.setattr(server_module, "MAX_ANONYMOUS", 4)
    monkeypatch.setattr(server_module, "MAX_ANONYMOUS_PER_ADDRESS", 8)
    commander = Commander()

    async def main() -> None:
        server, url, _ = await _serve(commander, anonymous_read=True)
        async with aiohttp.ClientSession() as http:
            idle = [await http.ws_connect(url + "/ws") for _ in range(4)]
            for ws in idle:
                hello = await _hello(ws)
                assert hello["role"] == "reader" and hello["verbs"] == [] and hello["user"] is None
            with pytest.raises(aiohttp.WSServerHandshakeError) as info:
                await http.ws_connect(url + "/ws")
            assert info.value.status == 503
            async with http.ws_connect(url + "/ws", headers=AUTH) as ws:
                assert (await _hello(ws))["role"] == "operator"
                await ws.send_str(
                    json.dumps({"t": "command", "id": 1, "verb": "hold", "vessel": 2})
                )
                assert (await _reply(ws, 1))["envelope"]["ok"] is True
                # The oldest anonymous socket made the room; the others are still open.
                assert (await idle[0].receive(timeout=10)).type in (
                    aiohttp.WSMsgType.CLOSE,
                    aiohttp.WSMsgType.CLOSED,
                )
                assert server.stats()["clients"] == 4
            for ws in idle:
                await ws.close()
        stats = server.stats()
        assert stats["refused_clients"] == 1 and stats["evicted_anonymous"] == 1
        assert commander.sent == [{"verb": "hold", "vessel": 2}]
        await server.stop()

    asyncio.run(main())


def test_anonymous_sockets_are_capped_per_address_and_one_login_per_session(monkeypatch) -> None:
    monkeypatch.setattr(server_module, "MAX_ANONYMOUS_PER_ADDRESS", 2)
    monkeypatch.setattr(server_module, "MAX_PER_SESSION", 2)

    async def main() -> None:
        server, url, _ = await _serve(Commander(), anonymous_read=True)
        async with aiohttp.ClientSession() as http:
            open_ = [await http.ws_connect(url + "/ws") for _ in range(2)]
            with pytest.raises(aiohttp.WSServerHandshakeError) as info:
                await http.ws_connect(url + "/ws")
            assert info.value.status == 429
            async with (
                aiohttp.ClientSession(
                    connector=aiohttp.TCPConnector(local_addr=("127.0.0.2", 0))
                ) as http2,
                http2.ws_connect(url + "/ws") as ws,
            ):
                assert (await _hello(ws))["role"] == "reader"
            open_ += [await http.ws_connect(url + "/ws", headers=AUTH) for _ in range(2)]
            with pytest.raises(aiohttp.WSServerHandshakeError) as info:
                await http.ws_connect(url + "/ws", headers=AUTH)
            assert info.value.status == 429
            for ws in open_:
                await ws.close()
        stats = server.stats()
        assert stats["refused_address"] == 1 and stats["refused_session"] == 1
        await server.stop()

    asyncio.run(main())


def test_a_socket_that_answers_no_ping_is_closed_and_counted(monkeypatch) -> None:
    monkeypatch.setattr(server_module, "HEARTBEAT_S", 0.2)

    async def main() -> None:
        server, url, _ = await _serve()
        async with (
            aiohttp.ClientSession() as http,
            http.ws_connect(url + "/ws", headers=AUTH, autoping=False) as ws,
        ):
            kinds = []
            while not kinds or kinds[-1] not in (aiohttp.WSMsgType.CLOSE, aiohttp.WSMsgType.CLOSED):
                kinds.append((await ws.receive(timeout=10)).type)  # the pings go unanswered
            assert aiohttp.WSMsgType.PING in kinds
        assert server.stats()["closed_no_pong"] == 1
        await server.stop()

    asyncio.run(main())


# ---------------------------------------------------------------------- the pure rules
def test_the_allowed_hosts_are_the_listen_address_its_loopback_names_and_the_given_ones() -> None:
    door = Door(allowed_hosts("127.0.0.1", 8080, ["console.example", "boat.lan:443"]))
    for host in (
        "127.0.0.1:8080",
        "localhost:8080",
        "LOCALHOST:8080",
        "[::1]:8080",
        "console.example:8080",
        "boat.lan:443",
    ):
        assert door.host_ok(host), host
    for host in (
        "127.0.0.1:8081",
        "rebind.attacker.example:8080",
        "127.0.0.1",
        "boat.lan:8080",
        "",
        "user@127.0.0.1:8080",
        "127.0.0.1:8080/x",
        "127.0.0.1:99999",
        None,
    ):
        assert not door.host_ok(host), host
    assert door.origin_ok("http://localhost:8080") and door.origin_ok("https://boat.lan")
    for origin in (
        "null",
        "http://localhost:8081",
        "file://",
        "ws://localhost:8080",
        "http://evil.example:8080",
        "http://localhost:8080/page",
    ):
        assert not door.origin_ok(origin), origin
    assert allowed_hosts("10.0.0.5", 80, []) == frozenset({("10.0.0.5", 80)})
    with pytest.raises(ValueError, match="--allow-host 'a:b'"):
        allowed_hosts("127.0.0.1", 80, ["a:b"])


def test_sessions_expire_and_are_bounded() -> None:
    clock = Clock()
    door = Door(frozenset(), TOKEN, session_ttl_s=60.0, clock=clock)
    sid = door.open_session(door.login("a", token=TOKEN))
    assert door.session(sid).user == "token"
    clock.now_s += 60.0
    assert door.session(sid) is None and door.session("x" * 65) is None
    from gcs.operator.web import guard

    ann = door.open_session(guard.Session("ann", True, clock.now_s + 60.0))
    sids = [
        door.open_session(door.login("a", token=TOKEN))
        for _ in range(guard.MAX_SESSIONS_PER_USER + 1)
    ]
    # One user's flood of logins ends its own oldest session, not another user's.
    assert (
        door.session(sids[0]) is None
        and door.session(sids[1]) is not None
        and door.session(ann).user == "ann"
    )
    users = [
        door.open_session(guard.Session(f"u{n}", False, clock.now_s + 60.0))
        for n in range(guard.MAX_SESSIONS)
    ]
    assert (
        door.session(ann) is None and door.session(users[0]) is not None
    )  # and all of them are bounded


def test_secret_files_readable_by_others_are_refused(tmp_path) -> None:
    token = write_token_file(tmp_path / "web.token")
    assert os.stat(tmp_path / "web.token").st_mode & 0o777 == 0o600
    assert read_token_file(tmp_path / "web.token") == token and len(token) >= 40
    (tmp_path / "open.token").write_text(token)
    os.chmod(tmp_path / "open.token", 0o644)
    with pytest.raises(WebAccessFileError, match="mode 0644 lets others read it"):
        read_token_file(tmp_path / "open.token")
    accounts = tmp_path / "accounts"
    accounts.write_text("# browsers\nann:pw:with:colons\nrob:reader:rpw\nops:operator:reader:x\n")
    os.chmod(accounts, 0o600)
    assert read_accounts(accounts) == {
        "ann": ("operator", "pw:with:colons"),
        "rob": ("reader", "rpw"),
        "ops": ("operator", "reader:x"),
    }
    accounts.write_text("ann\n")
    with pytest.raises(WebAccessFileError, match="line 1: expected user:password"):
        read_accounts(accounts)
    os.chmod(accounts, 0o640)
    with pytest.raises(WebAccessFileError, match="mode 0640"):
        read_accounts(accounts)
    with pytest.raises(WebAccessFileError, match="'none': No such file"):
        read_token_file(tmp_path / "none")
