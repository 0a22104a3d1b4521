"""``oceano console``: watch a fleet over Zenoh, as a live table or as JSON lines.

The console opens a zenoh session in client mode towards the GCS (or any router of the
mesh), subscribes to ``oceano/<fleet>/vessel/**`` and to the vessels' liveliness tokens
(with history, so it learns tokens that already exist), then asks the GCS's queryables for
the latest state, path and link of every vessel, so a console started late shows the whole
fleet at once; it asks again whenever a GCS's queryables (re)appear. The table is redrawn about once
a second until Ctrl-C, SIGTERM or ``--duration``, and the console says which on stderr
(``oceano console: stopped by SIGTERM after 40 s``). ``--once`` prints the table after the initial
query and exits. ``--json`` prints one compact JSON object per received payload instead, flushed
line by line::

    {"key": "oceano/default/vessel/2/state", "via": "sub", "payload": {...}, "recv_wall_s": ...}

``via`` is ``get`` (initial or re-query reply), ``sub`` (a put) or ``liveliness`` (one
line per presence change, with ``alive`` instead of ``payload``). If the router goes away the client
keeps retrying; when it is back, the console re-queries, so paths put while it was away are not
missed. While the fleet has no vessel (after the initial query with ``--once``, else after
``--wait`` seconds and again every ``--wait``), the console sweeps the liveliness tokens of every
fleet and says which fleets are on the bus:
``no vessel of fleet 'default'; fleets on the bus: limfjord (3 vessels)`` (under the table; on
stderr with ``--json``). Zenoh's own logs stay off unless ``--zenoh-log LEVEL`` is given (they go to
stdout, RUST_LOG wins).
"""

from __future__ import annotations

import argparse

from gcs.cli._zenoh_client import add_client_arguments, client_config

COMMAND = "console"
HELP = "watch a fleet's vessels live over Zenoh (table, --once, or --json lines)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_client_arguments(parser)
    parser.add_argument(
        "--once", action="store_true", help="print the table after the initial query and exit"
    )
    parser.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object per received payload instead of the table",
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="stop after S seconds (default: until Ctrl-C)",
    )
    parser.add_argument(
        "--wait",
        type=float,
        default=5.0,
        metavar="S",
        help="how long to wait for the router at start and for the initial "
        "query's replies (default 5)",
    )
    parser.add_argument(
        "--refresh", type=float, default=1.0, metavar="S", help="table redraw period (default 1)"
    )
    parser.add_argument(
        "--stale-after",
        type=float,
        default=5.0,
        metavar="S",
        help="mark a vessel stale when not heard from for S seconds (default 5)",
    )
    parser.add_argument(
        "--zenoh-log",
        default=None,
        metavar="LEVEL",
        help="enable zenoh's logs at LEVEL (error, warn, info, debug)",
    )


def run(args: argparse.Namespace) -> int:
    import signal
    import sys
    import threading
    import time

    import zenoh

    from gcs.bus import BusError, zenoh_reason
    from gcs.cli._stop import StopReason, stop_words

    if args.zenoh_log:
        zenoh.init_log_from_env_or(args.zenoh_log)
    try:
        config = client_config(args, connect_timeout_s=max(0.0, args.wait))
        conf = config.to_zenoh()
    except BusError as exc:
        print(f"oceano console: {exc}", file=sys.stderr)
        return 2

    reason = StopReason()

    def on_stop(signum, frame):
        reason.signal(signum)
        raise KeyboardInterrupt

    in_main = threading.current_thread() is threading.main_thread()
    stops = (signal.SIGINT, signal.SIGTERM)
    previous = {sig: signal.signal(sig, on_stop) for sig in stops} if in_main else {}
    start = time.monotonic()
    try:
        try:
            session = zenoh.open(conf)
        except Exception as exc:
            print(
                f"oceano console: cannot connect to {list(config.connect)}: {zenoh_reason(exc)}",
                file=sys.stderr,
            )
            return 2
        with session:
            _Console(args, session, config.fleet, reason).run()
    except KeyboardInterrupt:
        pass  # before the session was open: nothing to show
    except BrokenPipeError:
        # The reader (e.g. `| head`) went away: stop quietly, as Unix tools do.
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if not args.once or reason.why:  # --once is one look, said by its table
        after = f"{time.monotonic() - start:.0f} s"
        print(f"oceano console: {stop_words(reason.why, (), after)}", file=sys.stderr, flush=True)
    return 0


class _Console:
    """The loop of one console: events from the watch into the feed, lines out, the table
    redrawn."""

    def __init__(self, args: argparse.Namespace, session, fleet: str, reason) -> None:
        from gcs.bus import FleetWatch
        from gcs.operator.console import FleetView

        self.args, self.reason = args, reason
        self.view = FleetView(fleet, stale_after_s=args.stale_after)
        self.watch = FleetWatch(session, fleet, timeout_s=max(0.1, args.wait))
        self.feed = None  # a ConsoleFeed, once the watch has started

    def run(self) -> None:
        try:
            self._loop()
        except KeyboardInterrupt:
            pass
        if not self.args.json:
            self.draw(final=True)

    def _loop(self) -> None:
        import time

        from gcs.operator.console import ConsoleFeed

        args, view, watch = self.args, self.view, self.watch
        self.feed = ConsoleFeed(view, args.json, watch.start().matching)
        start = time.monotonic()
        deadline = None if args.duration is None else start + args.duration
        next_draw = start + args.refresh
        sweep_every = max(args.wait, 0.5)
        next_sweep = None if args.once else start + sweep_every
        while True:
            now = time.monotonic()
            if deadline is not None and now >= deadline:
                self.reason.duration(args.duration)
                break
            if args.once and watch.idle:
                if view.vessels or view.other_fleets is not None:
                    break
                self.sweep()  # the fleet is empty: say which fleets there are
            if next_sweep is not None and now >= next_sweep:
                if not view.vessels and not self.feed.sweeping:
                    self.sweep()
                next_sweep = now + sweep_every
            wake = [
                t for t in (deadline, None if args.json else next_draw, next_sweep) if t is not None
            ]
            event = watch.next_event(max(0.0, min(wake) - now) if wake else 0.5)
            while event is not None:
                self.handle(event)
                event = watch.next_event(None)
            if not args.json and not args.once and time.monotonic() >= next_draw:
                self.draw(final=False)
                next_draw += args.refresh * max(
                    1, int((time.monotonic() - next_draw) / args.refresh) + 1
                )

    def sweep(self) -> None:
        self.feed.sweep_started()
        self.watch.sweep_fleets()

    def handle(self, event) -> None:
        import sys
        import time

        reaction = self.feed.handle(event, time.time())
        for line in reaction.lines:
            sys.stdout.write(line + "\n")
            sys.stdout.flush()
        for note in reaction.notes:
            print(note, file=sys.stderr, flush=True)
        if reaction.ask:
            self.watch.ask(reaction.ask)

    def draw(self, final: bool) -> None:
        import sys
        import time

        table = self.view.render(time.time())
        if sys.stdout.isatty() and not final:
            sys.stdout.write("\x1b[H\x1b[2J" + table + "\n")
        else:
            sys.stdout.write(table + "\n\n")
        sys.stdout.flush()
