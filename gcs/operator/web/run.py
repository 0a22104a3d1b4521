"""Run the web console: the server, and either a live Zenoh fleet or a replay, until stopped.

:func:`serve` is what ``oceano web`` calls: it builds the feed, the server and its source on one
asyncio loop, prints the address with the login token (``ready``), and runs until ``stop`` is set
(Ctrl-C, SIGTERM).
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote

from gcs.bus import BusConfig

from .basemap import BaseMap
from .chart import Chart
from .feed import WebFeed
from .guard import Door, browser_host
from .server import WebServer


@dataclass(frozen=True)
class WebOptions:
    """What one web console serves, and where."""

    fleet: str = "default"
    host: str = "127.0.0.1"
    port: int = 8080
    bus: BusConfig | None = None  # live: the Zenoh client configuration
    replay: Path | None = None  # replay: a states.jsonl file, or a .tlog
    replay_speed: float = 1.0
    replay_loop: bool = False
    basemap: BaseMap | None = None
    chart: Chart | None = None  # --chart: raster tiles under the map (placed by basemap's origin)
    max_rate_hz: float = 20.0
    stale_after_s: float = 5.0
    query_timeout_s: float = 5.0  # the late-joiner queries' wait for replies
    command_timeout_s: float = 5.0
    token: str | None = None  # the login token (None: a random one, printed in the URL)
    accounts: dict[str, tuple[str, str]] | None = None  # --accounts: {user: (role, password)}
    allow_hosts: tuple[
        str, ...
    ] = ()  # --allow-host NAME[:PORT]: Host names besides the listen address
    anonymous_read: bool = False  # browsers without a login may watch (never command)


async def serve(opts: WebOptions, ready: Callable[[str], None], stop: asyncio.Event) -> dict:
    """Serve until ``stop`` is set; ``ready(url)`` once listening (the URL carries the login token).
    Returns the server's stats."""
    from .bridge import ZenohFleet
    from .replay import play, read_states, read_tlog_states

    loop = asyncio.get_running_loop()
    feed = WebFeed(
        opts.fleet,
        fence=opts.basemap.fence if opts.basemap else None,
        stale_after_s=opts.stale_after_s,
    )
    fleet = None
    tasks = []
    door = Door(frozenset(), opts.token, opts.accounts, opts.anonymous_read)
    common = {
        "basemap": opts.basemap,
        "max_rate_hz": opts.max_rate_hz,
        "door": door,
        "allow_hosts": opts.allow_hosts,
        "chart": opts.chart,
    }
    if opts.replay is not None:
        reader = read_tlog_states if opts.replay.suffix == ".tlog" else read_states
        records = reader(opts.replay, opts.fleet)
        server = WebServer(feed, None, mode="replay", **common)
    else:
        server = WebServer(feed, None, mode="live", **common)
        fleet = ZenohFleet(
            opts.bus,
            feed,
            server,
            loop,
            query_timeout_s=opts.query_timeout_s,
            command_timeout_s=opts.command_timeout_s,
        )
        server.commander = fleet.command
    try:
        if fleet is not None:
            await loop.run_in_executor(None, fleet.open)
        host, port = await server.start(opts.host, opts.port)
        if opts.replay is not None:
            tasks.append(
                asyncio.ensure_future(
                    play(records, opts.replay_speed, feed, server.publish, opts.replay_loop)
                )
            )
        ready(f"http://{browser_host(host, port)}/?token={quote(door.token, safe='')}")
        await stop.wait()
    finally:
        for task in tasks:
            task.cancel()
        await server.stop()
        if fleet is not None:
            await loop.run_in_executor(None, fleet.close)
    return server.stats()
