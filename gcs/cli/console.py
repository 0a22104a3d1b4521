"""``oceano console``: watch a fleet over Zenoh, as a live table or as JSON lines.

The console opens a zenoh session in client mode towards the GCS (or any router of the
mesh), subscribes to ``oceano/<fleet>/vessel/**`` and to the vessels' liveliness tokens
(with history, so it learns tokens that already exist), then asks the GCS's queryables for
the latest state, path and link of every vessel, so a console started late shows the whole
fleet at once; it asks again whenever a GCS's queryables (re)appear. The table is redrawn about once a second until Ctrl-C or ``--duration``.
``--once`` prints the table after the initial query and exits. ``--json`` prints one
compact JSON object per received payload instead, flushed line by line::

    {"key": "oceano/default/vessel/2/state", "via": "sub", "payload": {...}, "recv_wall_s": ...}

``via`` is ``get`` (initial or re-query reply), ``sub`` (a put) or ``liveliness`` (one
line per presence change, with ``alive`` instead of ``payload``). If the router goes away the client keeps retrying; when it
is back, the console re-queries, so paths put while it was away are not missed. While the
fleet has no vessel (after the initial query with ``--once``, else after ``--wait`` seconds
and again every ``--wait``), the console sweeps the liveliness tokens of every fleet and says
which fleets are on the bus: ``no vessel of fleet 'default'; fleets on the bus: limfjord (3
vessels)`` (under the table; on stderr with ``--json``). Zenoh's own
logs stay off unless ``--zenoh-log LEVEL`` is given (they go to stdout, RUST_LOG wins).
"""

from __future__ import annotations

import argparse

COMMAND = "console"
HELP = "watch a fleet's vessels live over Zenoh (table, --once, or --json lines)"

from gcs.cli._zenoh_client import add_client_arguments, client_config


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_client_arguments(parser)
    parser.add_argument("--once", action="store_true",
                        help="print the table after the initial query and exit")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object per received payload instead of the table")
    parser.add_argument("--duration", type=float, default=None, metavar="S",
                        help="stop after S seconds (default: until Ctrl-C)")
    parser.add_argument("--wait", type=float, default=5.0, metavar="S",
                        help="how long to wait for the router at start and for the initial "
                             "query's replies (default 5)")
    parser.add_argument("--refresh", type=float, default=1.0, metavar="S",
                        help="table redraw period (default 1)")
    parser.add_argument("--stale-after", type=float, default=5.0, metavar="S",
                        help="mark a vessel stale when not heard from for S seconds (default 5)")
    parser.add_argument("--zenoh-log", default=None, metavar="LEVEL",
                        help="enable zenoh's logs at LEVEL (error, warn, info, debug)")


def run(args: argparse.Namespace) -> int:
    import json
    import queue
    import signal
    import sys
    import threading
    import time

    import zenoh

    from gcs.bus import ALIVE, KEY_ROOT, KINDS, BusError, fleet_prefix, zenoh_reason
    from gcs.console import FleetView

    if args.zenoh_log:
        zenoh.init_log_from_env_or(args.zenoh_log)
    try:
        config = client_config(args, connect_timeout_s=max(0.0, args.wait))
        conf = config.to_zenoh()
    except BusError as exc:
        print(f"oceano console: {exc}", file=sys.stderr)
        return 2
    prefix = fleet_prefix(config.fleet)
    view = FleetView(config.fleet, stale_after_s=args.stale_after)
    events: queue.Queue = queue.Queue()
    pending = {"n": 0}
    pending_lock = threading.Lock()

    def drain(replies, what: str) -> None:
        # A callback's drop may run before its last replies do, so the replies are read
        # from zenoh's channel here, in order, and the end of the query comes after them.
        for reply in replies:
            events.put((what, reply))
        if what == "alive":
            events.put(("synced", None))
        elif what == "fleet":
            events.put(("fleets", None))
        with pending_lock:
            pending["n"] -= 1
        events.put(("done", None))

    def start_drain(replies, what: str) -> None:
        threading.Thread(target=drain, args=(replies, what), daemon=True).start()

    queriers: dict[str, zenoh.Querier] = {}
    matching: dict[str, bool] = {}

    def ask(kinds) -> None:
        kinds = list(kinds)
        with pending_lock:
            pending["n"] += len(kinds)
        for kind in kinds:
            start_drain(queriers[kind].get(), "get")

    def ask_presence(session: zenoh.Session) -> None:
        with pending_lock:
            pending["n"] += 1
        start_drain(session.liveliness().get(f"{prefix}/vessel/*/alive",
                                             timeout=max(0.1, args.wait)), "alive")

    fleet_keys: list[str] = []
    sweep = {"running": False, "shown": None}

    def ask_fleets(session: zenoh.Session) -> None:
        # Which fleets are on the bus: the tokens of every fleet (no payloads to carry).
        sweep["running"] = True
        with pending_lock:
            pending["n"] += 1
        start_drain(session.liveliness().get(f"{KEY_ROOT}/*/vessel/*/{ALIVE}",
                                             timeout=max(0.1, args.wait)), "fleet")

    def emit(record: dict) -> None:
        sys.stdout.write(json.dumps(record, separators=(",", ":")) + "\n")
        sys.stdout.flush()

    def on_sample(via: str, sample: zenoh.Sample, now_s: float) -> None:
        key = str(sample.key_expr)
        if sample.kind != zenoh.SampleKind.PUT:
            return
        try:
            payload = json.loads(sample.payload.to_bytes())
        except ValueError:
            view.ignored["bad_json"] += 1
            if args.json:
                emit({"key": key, "via": via, "payload": None, "error": "bad_json",
                      "recv_wall_s": now_s})
            return
        ts = sample.timestamp
        stamp = ts.get_time_as_ntp64().as_nanos() if ts is not None else None
        view.apply(key, payload, now_s, stamp)
        if args.json:
            emit({"key": key, "via": via, "payload": payload, "recv_wall_s": now_s})

    def on_alive(key: str, alive: bool, now_s: float) -> None:
        if view.liveliness(key, alive) and args.json:
            emit({"key": key, "via": "liveliness", "alive": alive, "recv_wall_s": now_s})

    def handle(item: tuple) -> None:
        what, obj = item
        now_s = time.time()
        if what == "sub":
            on_sample("sub", obj, now_s)
        elif what == "get" and obj.ok is not None:
            on_sample("get", obj.ok, now_s)
        elif what == "live":
            on_alive(str(obj.key_expr), obj.kind == zenoh.SampleKind.PUT, now_s)
        elif what == "alive" and obj.ok is not None:
            on_alive(str(obj.ok.key_expr), True, now_s)
        elif what == "synced":
            view.presence_synced()
        elif what == "fleet" and obj.ok is not None:
            fleet_keys.append(str(obj.ok.key_expr))
        elif what == "fleets":
            hint = view.saw_fleets(fleet_keys)
            fleet_keys.clear()
            sweep["running"] = False
            if args.json and hint is not None and hint != sweep["shown"]:
                print(f"oceano console: {hint}", file=sys.stderr, flush=True)
            sweep["shown"] = hint
        elif what == "matching":
            kind, now_matching = obj
            if now_matching and not matching[kind]:
                # A GCS's queryable (re)appeared: the router came back, or a GCS joined
                # after us. Ask again, so what it put while we were apart is not missed.
                print(f"oceano console: {kind} source appeared; querying it",
                      file=sys.stderr, flush=True)
                ask([kind])
            elif not now_matching and matching[kind]:
                print(f"oceano console: {kind} source gone; waiting for it",
                      file=sys.stderr, flush=True)
            matching[kind] = now_matching

    def draw(final: bool) -> None:
        table = view.render(time.time())
        if sys.stdout.isatty() and not final:
            sys.stdout.write("\x1b[H\x1b[2J" + table + "\n")
        else:
            sys.stdout.write(table + "\n\n")
        sys.stdout.flush()

    def on_term(signum, frame):  # noqa: ARG001
        raise KeyboardInterrupt

    in_main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, on_term) if in_main else None
    try:
        try:
            session = zenoh.open(conf)
        except Exception as exc:
            print(f"oceano console: cannot connect to {list(config.connect)}: {zenoh_reason(exc)}",
                  file=sys.stderr)
            return 2
        with session:
            session.declare_subscriber(f"{prefix}/vessel/**", lambda s: events.put(("sub", s)))
            session.liveliness().declare_subscriber(
                f"{prefix}/vessel/*/alive", lambda s: events.put(("live", s)), history=True)
            # Queriers, not session.get: their matching listeners say when a GCS's
            # queryables become reachable, which (unlike the transport opening) is when a
            # query can be answered after a reconnection.
            for kind in KINDS:
                querier = session.declare_querier(
                    f"{prefix}/vessel/*/{kind}", target=zenoh.QueryTarget.ALL,
                    consolidation=zenoh.ConsolidationMode.NONE, timeout=max(0.1, args.wait))
                queriers[kind] = querier
                matching[kind] = querier.matching_status
                querier.declare_matching_listener(
                    lambda st, kind=kind: events.put(("matching", (kind, st.matching))))
            ask(KINDS)
            ask_presence(session)
            start = time.monotonic()
            deadline = None if args.duration is None else start + args.duration
            next_draw = start + args.refresh
            sweep_every = max(args.wait, 0.5)
            next_sweep = None if args.once else start + sweep_every
            while True:
                now = time.monotonic()
                if deadline is not None and now >= deadline:
                    break
                if args.once and pending["n"] <= 0 and events.empty():
                    if view.vessels or view.other_fleets is not None:
                        break
                    ask_fleets(session)  # the fleet is empty: say which fleets there are
                if next_sweep is not None and now >= next_sweep:
                    if not view.vessels and not sweep["running"]:
                        ask_fleets(session)
                    next_sweep = now + sweep_every
                wake = [t for t in (deadline, None if args.json else next_draw, next_sweep)
                        if t is not None]
                timeout = max(0.0, min(wake) - now) if wake else 0.5
                try:
                    handle(events.get(timeout=timeout))
                    while True:
                        handle(events.get_nowait())
                except queue.Empty:
                    pass
                if not args.json and not args.once and time.monotonic() >= next_draw:
                    draw(final=False)
                    next_draw += args.refresh * max(
                        1, int((time.monotonic() - next_draw) / args.refresh) + 1)
            if not args.json:
                draw(final=True)
    except KeyboardInterrupt:
        if not args.json:
            draw(final=True)
    except BrokenPipeError:
        # The reader (e.g. `| head`) went away: stop quietly, as Unix tools do.
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    finally:
        if in_main:
            signal.signal(signal.SIGTERM, previous)
    return 0
