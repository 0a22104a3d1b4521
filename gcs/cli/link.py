"""``oceano link``: relay UDP between boats and GCS as a 9.6 kbps half-duplex radio would.

Frames occupy one shared channel for ``bytes · 10 / baud`` seconds; overlapping frames from
different stations collide and are lost (default), or with ``--csma`` wait for a free
channel. Random and bursty (Gilbert–Elliott) loss, bit errors and latency are optional; a
seed makes the random part reproducible. ``--speed X`` emulates the airtime X times faster (the
baud times X, the latency over X) for boats and a GCS that run X times faster than the wall
clock. Statistics are printed at exit (in simulated seconds), and written as JSON with
``--stats-json``.
"""

from __future__ import annotations

import argparse

COMMAND = "link"
HELP = "relay MAVLink UDP between boats and GCS through an emulated 9.6 kbps half-duplex radio"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--boats-side",
        required=True,
        metavar="URL",
        help="endpoint the boats talk to, e.g. udpin:0.0.0.0:14560",
    )
    parser.add_argument(
        "--gcs-side",
        required=True,
        metavar="URL",
        help="endpoint of the GCS, e.g. udpout:127.0.0.1:14550",
    )
    parser.add_argument("--baud", type=float, default=9600.0, help="radio baud rate (default 9600)")
    parser.add_argument(
        "--speed",
        type=float,
        default=1.0,
        metavar="X",
        help="emulate the radio's airtime and latency X times faster, to match "
        "`oceano sim --speed X` and `oceano gcs --time-scale X` (default 1); "
        "the statistics stay in simulated seconds",
    )
    parser.add_argument(
        "--loss",
        type=float,
        default=0.0,
        metavar="P",
        help="independent frame-loss probability (default 0)",
    )
    parser.add_argument(
        "--burst",
        default=None,
        metavar="PGB,PBG[,LOSS_BAD[,LOSS_GOOD]]",
        help="Gilbert-Elliott burst loss: per-frame good->bad and bad->good "
        "probabilities, loss in the bad (default 1) and good (default 0) state",
    )
    parser.add_argument(
        "--ber", type=float, default=0.0, metavar="X", help="bit error rate (default 0)"
    )
    parser.add_argument(
        "--latency",
        type=float,
        default=0.0,
        metavar="S",
        help="delay after the last byte (s, default 0)",
    )
    parser.add_argument(
        "--csma",
        action="store_true",
        help="listen before talk: queue until the channel is free instead of colliding",
    )
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="stop after S seconds (default: run until interrupted)",
    )
    parser.add_argument(
        "--stats-json", default=None, metavar="FILE", help="write statistics as JSON"
    )


def _burst(text: str | None):
    from simulator.radio import GilbertElliott

    if text is None:
        return None
    parts = [float(v) for v in text.split(",")]
    if not 2 <= len(parts) <= 4:
        raise ValueError(f"--burst {text!r}: need 2 to 4 comma-separated numbers")
    names = ("p_good_to_bad", "p_bad_to_good", "loss_bad", "loss_good")
    return GilbertElliott(**dict(zip(names, parts)))


def run(args: argparse.Namespace) -> int:
    import asyncio
    import json
    import math
    import signal
    import sys
    import time

    from gcs.sitl.relay import serve
    from simulator.errors import SimulatorError
    from simulator.radio import RadioParams
    from simulator.radio_relay import stats_report

    try:
        if not (args.speed > 0 and math.isfinite(args.speed)):
            raise ValueError(f"--speed {args.speed!r}: must be a finite number > 0")
        params = RadioParams(
            baud=args.baud * args.speed,
            loss_p=args.loss,
            burst=_burst(args.burst),
            ber=args.ber,
            latency_s=args.latency / args.speed,
            csma=args.csma,
        )
    except (SimulatorError, ValueError) as exc:
        print(f"oceano link: {exc}", file=sys.stderr)
        return 2

    async def main() -> tuple:
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                loop.add_signal_handler(sig, stop.set)
            except (NotImplementedError, RuntimeError):
                pass
        if args.duration is not None:
            loop.call_later(args.duration, stop.set)

        def ready(addrs):
            print(
                f"oceano link: boats side {addrs['boats'][0]}:{addrs['boats'][1]}, "
                f"gcs side {addrs['gcs'][0]}:{addrs['gcs'][1]}, {params.bytes_per_s:.0f} bytes/s, "
                f"{'csma' if params.csma else 'collide'}",
                file=sys.stderr,
                flush=True,
            )

        t0 = time.monotonic()
        core = await serve(
            args.boats_side, args.gcs_side, params, seed=args.seed, stop=stop, on_ready=ready
        )
        return core, time.monotonic() - t0

    try:
        core, elapsed = asyncio.run(main())
    except SimulatorError as exc:
        print(f"oceano link: {exc}", file=sys.stderr)
        return 1
    report = stats_report(core, elapsed, args.speed)
    text = json.dumps(report, indent=2)
    if args.stats_json:
        with open(args.stats_json, "w", encoding="utf-8") as fh:
            fh.write(text + "\n")
    print(text)
    return 0
