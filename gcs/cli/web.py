"""``oceano web``: the fleet on a map in any number of browsers, from one Zenoh client session.

The server connects to the GCS's router (or any router of the mesh) like ``oceano console``,
as the account ``--user`` (a reader's account shows the command buttons disabled; an operator's
may hold, resume, start and assign routes, and Zenoh's access control decides), and serves the
page and a WebSocket per browser on ``--listen`` (default ``127.0.0.1:8080``: this machine only).
A browser logs in first: with the random token in the URL printed at start (or the one in
``--token-file``), or an account of ``--accounts``; requests naming another host than the listen
address and ``--allow-host`` are refused (DNS rebinding). ``--mission`` draws the mission's
water polygon (land filled around it, islands as land), geofence and waypoints under the vessels (a
file, or a bundled mission's name). ``--chart FILE`` draws an operator's own chart under all of it:
raster tiles (PNG, JPEG, WebP) of an MBTiles or PMTiles file, served by this server at
``/chart/{z}/{x}/{y}`` and placed in the mission's local frame (so ``--chart`` needs ``--mission``);
nothing is fetched from a network.
``--replay states.jsonl`` plays a GCS's recorded states instead, at ``--replay-speed`` (a
``.tlog``: the states the fusion makes from it again).
"""

from __future__ import annotations

import argparse

from gcs.cli._zenoh_client import add_client_arguments, client_config

COMMAND = "web"
HELP = "serve a live map console of a fleet to browsers (WebSocket; offline, no CDN)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_client_arguments(parser)
    parser.add_argument(
        "--listen",
        default="127.0.0.1:8080",
        metavar="HOST:PORT",
        help="where browsers connect (default 127.0.0.1:8080; port 0: a free one)",
    )
    parser.add_argument(
        "--mission",
        default=None,
        metavar="FILE",
        help="mission file (TOML/GeoJSON) or bundled name (limfjord) for the base map",
    )
    parser.add_argument(
        "--chart",
        default=None,
        metavar="FILE",
        help="an MBTiles or PMTiles file of raster tiles (PNG/JPEG/WebP) drawn under the map, "
        "offline (needs --mission: its origin places the tiles)",
    )
    parser.add_argument(
        "--replay",
        default=None,
        metavar="FILE",
        help="play a GCS's recorded states.jsonl (or its .tlog, fused again) instead of connecting",
    )
    parser.add_argument(
        "--replay-speed",
        type=float,
        default=1.0,
        metavar="X",
        help="replay X times faster than recorded (default 1)",
    )
    parser.add_argument(
        "--replay-loop", action="store_true", help="start the replay again at its end"
    )
    parser.add_argument(
        "--max-rate",
        type=float,
        default=20.0,
        metavar="HZ",
        help=(
            "most updates a second to one browser; between them the latest value wins (default 20)"
        ),
    )
    parser.add_argument(
        "--wait",
        type=float,
        default=5.0,
        metavar="S",
        help="how long to wait for the router at start and for query replies (default 5)",
    )
    parser.add_argument(
        "--command-timeout",
        type=float,
        default=5.0,
        metavar="S",
        help="how long a command waits for the GCS's reply (default 5)",
    )
    parser.add_argument(
        "--allow-host",
        action="append",
        default=[],
        metavar="NAME[:PORT]",
        help="a name browsers may use for this server besides the --listen address "
        "(repeatable; no port: the listen port)",
    )
    parser.add_argument(
        "--token-file",
        default=None,
        metavar="FILE",
        help="the login token (mode 0600; default: a random one, printed in the URL)",
    )
    parser.add_argument(
        "--accounts",
        default=None,
        metavar="FILE",
        help="browser logins, user:password (operator) or user:reader:password lines (mode 0600)",
    )
    parser.add_argument(
        "--anonymous-read",
        action="store_true",
        help="browsers without a login may watch the fleet (never command)",
    )


def _listen(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ValueError(f"--listen {text!r}: expected HOST:PORT, e.g. 127.0.0.1:8080")
    return host.strip("[]"), int(port)


def _listen_error(exc: OSError, listen: str) -> str | None:
    """The line for a listen address the system refuses (in use, not this machine's, privileged),
    naming ``--listen``; None for any other error."""
    import errno

    why = {
        errno.EADDRINUSE: "the address is in use (another oceano web, or another server, there)",
        errno.EADDRNOTAVAIL: "the address is not one of this machine's",
        errno.EACCES: "a port below 1024 needs privileges",
    }.get(exc.errno or 0)
    if why is None:
        return None
    return f"--listen {listen}: {why}; choose another --listen HOST:PORT (port 0: a free one)"


def run(args: argparse.Namespace) -> int:
    import asyncio
    import sys
    import time
    from pathlib import Path

    from gcs.bus import BusError
    from gcs.cli._stop import StopReason, stop_words
    from gcs.errors import GcsError
    from gcs.operator.web.guard import allowed_hosts, read_accounts, read_token_file
    from gcs.operator.web.run import WebOptions, serve

    try:
        host, port = _listen(args.listen)
        if not args.max_rate > 0 or not args.replay_speed > 0 or not args.command_timeout > 0:
            raise ValueError("--max-rate, --replay-speed and --command-timeout must be > 0")
        basemap = None
        if args.mission:
            from gcs.operator.web.basemap import load_basemap

            basemap = load_basemap(args.mission)
        if args.chart and basemap is None:
            raise ValueError(
                f"--chart {args.chart}: needs --mission, whose origin places the chart's tiles on "
                "the map (the frame the GCS's positions are in)"
            )
        bus = None if args.replay else client_config(args, connect_timeout_s=max(0.0, args.wait))
        allowed_hosts(host, port, args.allow_host)  # a bad name is refused before anything opens
        token = read_token_file(Path(args.token_file)) if args.token_file else None
        accounts = read_accounts(Path(args.accounts)) if args.accounts else None
    except (ValueError, BusError, GcsError) as exc:
        print(f"oceano web: {exc}", file=sys.stderr)
        return 2
    chart = None
    if args.chart:
        from gcs.operator.web.chart import ChartFileError, open_chart

        try:
            chart = open_chart(args.chart)
        except ChartFileError as exc:
            print(f"oceano web: --chart {args.chart}: {exc}", file=sys.stderr)
            return 2
    if host not in ("127.0.0.1", "::1", "localhost"):
        print(
            f"oceano web: listening on {host}: logins and the token cross the network in plain "
            "HTTP; put TLS in front (browsers must name an --allow-host)",
            file=sys.stderr,
        )
    opts = WebOptions(
        fleet=args.fleet,
        host=host,
        port=port,
        bus=bus,
        replay=Path(args.replay) if args.replay else None,
        replay_speed=args.replay_speed,
        replay_loop=args.replay_loop,
        basemap=basemap,
        chart=chart,
        max_rate_hz=args.max_rate,
        query_timeout_s=max(0.1, args.wait),
        command_timeout_s=args.command_timeout,
        token=token,
        accounts=accounts,
        allow_hosts=tuple(args.allow_host),
        anonymous_read=args.anonymous_read,
    )

    reason = StopReason()

    async def main() -> dict:
        stop = asyncio.Event()
        reason.install(asyncio.get_running_loop(), stop.set)
        return await serve(
            opts, lambda url: print(f"oceano web: fleet {args.fleet!r} at {url}", flush=True), stop
        )

    start = time.monotonic()
    try:
        stats = asyncio.run(main())
    except (BusError, GcsError, OSError) as exc:
        listen = (
            _listen_error(exc, args.listen)  # the socket's own error, not one of ours
            if isinstance(exc, OSError) and not isinstance(exc, GcsError)
            else None
        )
        print(f"oceano web: {listen or exc}", file=sys.stderr)
        return 1
    finally:
        if chart is not None:
            chart.close()
    after = f"{time.monotonic() - start:.0f} s"
    said = stop_words(reason.why, (), after)  # it writes no file: the line names none
    print(
        f"oceano web: {said}; {stats.get('connections', 0)} browser connection(s), "
        f"{stats.get('frames', 0)} frames sent",
        file=sys.stderr,
        flush=True,
    )
    return 0
