"""``oceano link``: relay between boats and GCS as a radio would (a 9.6 kbps half-duplex pipe by
default; a SiK or XBee radio with ``--radio``).

Each side is a UDP endpoint or a pty serial device (``serial-pty``: the GCS or the boats open the
``/dev/pts/N`` it prints with ``serial:/dev/pts/N:57600``, as a USB radio; ``serial-pty:PATH`` also
links it at ``PATH``); the device names are printed one a line (``gcs-side DEVICE``, ``boats-side
DEVICE``) on stdout, or as one JSON object with ``--json`` (with ``started_unix``, the UTC of link
time 0, and ``max_frame_bytes``, the radio's packet); SIGUSR1 unplugs every pty side linked at a
PATH and plugs a new one in there (a USB radio pulled out and put back). ``--radio`` picks the
radio (see :mod:`simulator.radio`): ``transparent`` (the default, the channel below), ``sik`` (a SiK
pair: ``--air-rate`` kbit/s apart from the serial baud, ``--ecc``, MAVLink framing, TDM,
``--duty-cycle``, ``--lbt-rssi``, its 1 850-byte buffer, RADIO_STATUS to each host after its
HEARTBEATs), ``sik-multipoint`` (RFD's, a master at the GCS handing out ``--nodes`` node ids and
slots) or ``xbee`` (an XBee 900HP: the GCS's side speaks API frames, ``--xbee-api 2`` escaped; the
GCS opens it as ``xbee:DEVICE:BAUD``).

Transparent: frames occupy one shared channel for ``bytes · 10 / baud`` seconds; overlapping
frames from different stations collide and are lost (default), or with ``--csma`` wait for a
free channel. Random and bursty (Gilbert–Elliott) loss, bit errors and latency are optional; a
seed makes the random part reproducible. ``--speed X`` emulates the airtime X times faster (the
baud times X, the latency over X) for boats and a GCS that run X times faster than the wall
clock. ``--outage START:DURATION[,...]`` drops everything on the air both ways in those windows of
link time (simulated seconds since the relay started): a boat's link that drops and returns.
``--stamps`` reads the stamps a sender may put in front of a datagram (``oceano sim
--link-stamps``: the time it meant to send, on CLOCK_MONOTONIC): such a burst goes on the air at
that time, believed up to ``--stamp-bound`` ms of wall time before its arrival, and every burst is
held as long so that a late one can still take its place (deliveries come that much later; to a
peer that stamps they are stamped with the time the radio delivered them); plain datagrams are
timed at arrival (a stock boat, a real GCS), and ``stamps`` in the statistics counts them.
Statistics are printed at exit (in simulated seconds; the outages as ``outages_s`` and the frames
they took as ``dropped_outage``), and written as JSON with ``--stats-json``.
"""

from __future__ import annotations

import argparse

COMMAND = "link"
HELP = (
    "relay MAVLink between boats and GCS (UDP or pty serial devices) through an emulated radio "
    "(a 9.6 kbps half-duplex pipe, SiK or XBee)"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--boats-side",
        required=True,
        metavar="URL",
        help="endpoint the boats talk to, e.g. udpin:0.0.0.0:14560, or serial-pty[:PATH] "
        "(a pty the boats open as serial:/dev/pts/N:BAUD)",
    )
    parser.add_argument(
        "--gcs-side",
        required=True,
        metavar="URL",
        help="endpoint of the GCS, e.g. udpout:127.0.0.1:14550, or serial-pty[:PATH] (SIGUSR1 "
        "unplugs a pty linked at PATH and plugs a new one in there)",
    )
    from simulator.radio import PROFILES

    parser.add_argument(
        "--radio",
        choices=PROFILES,
        default="transparent",
        help="the radio's behaviour (default transparent: the channel as it always was)",
    )
    parser.add_argument(
        "--json",
        action="store_true",
        help="print the sides' addresses as one JSON line on stdout once open",
    )
    sik = parser.add_argument_group("sik, sik-multipoint")
    sik.add_argument(
        "--air-rate",
        type=int,
        default=64,
        metavar="KBPS",
        help="air data rate, one of 2 4 8 16 19 24 32 48 64 96 128 192 250 (default 64)",
    )
    sik.add_argument(
        "--serial-baud", type=int, default=57600, help="serial speed (bit/s, default 57600)"
    )
    sik.add_argument("--ecc", action="store_true", help="Golay ECC: 118-byte packets")
    sik.add_argument(
        "--no-mavlink-framing",
        action="store_true",
        help="raw packets (no whole frames, no RADIO_STATUS)",
    )
    sik.add_argument(
        "--max-window", type=int, default=131, metavar="MS", help="MAX_WINDOW (default 131)"
    )
    sik.add_argument(
        "--duty-cycle", type=int, default=100, metavar="PCT", help="DUTY_CYCLE (default 100)"
    )
    sik.add_argument(
        "--lbt-rssi", type=int, default=0, help="listen-before-talk threshold (default 0: off)"
    )
    sik.add_argument(
        "--nodes",
        type=int,
        default=4,
        metavar="N",
        help="sik-multipoint: radios in the network, the master included (default 4)",
    )
    xb = parser.add_argument_group("xbee")
    xb.add_argument(
        "--xbee-rf-rate",
        type=float,
        default=10_000.0,
        metavar="BPS",
        help="RF data rate (default 10000, the 900HP's long range)",
    )
    xb.add_argument(
        "--xbee-api",
        type=int,
        choices=(1, 2),
        default=1,
        help="the GCS radio's API mode: 1, or 2 (escaped; the GCS then opens xbee2:DEV:BAUD)",
    )
    xb.add_argument(
        "--xbee-retries", type=int, default=10, metavar="N", help="MAC retries (default 10)"
    )
    from dialect.units import BAUD

    parser.add_argument(
        "--baud", type=float, default=float(BAUD), help=f"radio baud rate (default {BAUD})"
    )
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
    parser.add_argument(
        "--outage",
        type=_outages,
        default=(),
        metavar="START:DURATION[,...]",
        help="drop everything on the air both ways from START for DURATION (s of link time: "
        "simulated seconds since the relay started, as its statistics), one window or many, "
        "e.g. 40:8 or 30:5,90:10 (a boat behind an island, then back)",
    )
    parser.add_argument(
        "--stamps",
        action="store_true",
        help="time a stamped datagram (oceano sim --link-stamps) by its sender's stamp, not its "
        "arrival; plain datagrams as before",
    )
    parser.add_argument(
        "--stamp-bound",
        type=float,
        default=20.0,
        metavar="MS",
        help="with --stamps: how far before its arrival a stamp is believed, and how long every "
        "burst is held (ms of wall time, default 20)",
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


def _outages(text: str) -> tuple[tuple[float, float], ...]:
    """``START:DURATION[,...]`` (s) as ``((start_s, end_s), ...)``, in order, apart."""
    import itertools
    import math

    out: list[tuple[float, float]] = []
    for part in text.split(","):
        start_text, sep, dur_text = part.strip().partition(":")
        try:
            start, dur = float(start_text), float(dur_text)
        except ValueError:
            start = dur = math.nan
        if not sep or not (math.isfinite(start) and math.isfinite(dur) and start >= 0 < dur):
            raise argparse.ArgumentTypeError(
                f"--outage {part.strip()!r}: need START:DURATION, seconds, START >= 0, DURATION > 0"
            )
        out.append((start, start + dur))
    out.sort()
    for (_, end), (start, _) in itertools.pairwise(out):
        if start < end:
            raise argparse.ArgumentTypeError(f"--outage {text!r}: windows overlap")
    return tuple(out)


def _shown(addr) -> str:
    return addr if isinstance(addr, str) else f"{addr[0]}:{addr[1]}"


def run(args: argparse.Namespace) -> int:
    import asyncio
    import json
    import math
    import signal
    import sys
    import time

    from gcs.sitl.relay import serve
    from simulator.errors import SimulatorError
    from simulator.radio import RadioParams, make_radio
    from simulator.radio.profiles import max_frame_bytes
    from simulator.radio.sik import SikParams
    from simulator.radio.xbee import XBeeParams
    from simulator.radio_relay import stats_report

    try:
        if not (args.speed > 0 and math.isfinite(args.speed)):
            raise ValueError(f"--speed {args.speed!r}: must be a finite number > 0")
        if not (0 <= args.stamp_bound <= 1000):
            raise ValueError(f"--stamp-bound {args.stamp_bound!r}: need 0..1000 ms")
        params = RadioParams(
            baud=args.baud * args.speed,
            loss_p=args.loss,
            burst=_burst(args.burst),
            ber=args.ber,
            latency_s=args.latency / args.speed,
            csma=args.csma,
            # link time (simulated s) to the relay's clock (wall s since it started)
            outages=tuple((a / args.speed, b / args.speed) for a, b in args.outage),
        )
        sik = SikParams(
            air_rate_kbps=args.air_rate,
            serial_baud=args.serial_baud,
            ecc=args.ecc,
            mavlink_framing=not args.no_mavlink_framing,
            max_window_ms=args.max_window,
            lbt_rssi=args.lbt_rssi,
            duty_cycle_pct=args.duty_cycle,
            node_count=args.nodes,
            time_scale=args.speed,
        )
        xbee = XBeeParams(
            rf_rate_bps=args.xbee_rf_rate,
            escaped=args.xbee_api == 2,
            retries=args.xbee_retries,
            time_scale=args.speed,
        )
        radio = make_radio(args.radio, params, args.seed, sik=sik, xbee=xbee)
    except (SimulatorError, ValueError) as exc:
        print(f"oceano link: {exc}", file=sys.stderr)
        return 2

    from gcs.cli._stop import StopReason, stop_words

    reason = StopReason()

    async def main() -> tuple:
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        reason.install(loop, stop.set, args.duration)
        replug = asyncio.Event()
        try:
            loop.add_signal_handler(signal.SIGUSR1, replug.set)
        except (NotImplementedError, RuntimeError, AttributeError):
            pass

        def ready(addrs):
            shown = {side: _shown(a) for side, a in addrs.items()}
            for a, b in args.outage:
                print(
                    f"oceano link: outage from {a:g} s to {b:g} s of link time",
                    file=sys.stderr,
                    flush=True,
                )
            print(
                f"oceano link: boats side {shown['boats']}, gcs side {shown['gcs']}, "
                f"{radio.capacity_bytes_per_s:.0f} bytes/s, "
                + (
                    ("csma" if params.csma else "collide")
                    if args.radio == "transparent"
                    else args.radio
                ),
                file=sys.stderr,
                flush=True,
            )
            if args.json:  # started_unix: link time 0 (outages, statistics) as UTC
                doc = {f"{side}_side": a for side, a in shown.items()}
                doc |= {"radio": args.radio, "started_unix": started_unix}
                doc["max_frame_bytes"] = max_frame_bytes(args.radio, args.ecc)
                print(json.dumps(doc), flush=True)
            else:
                for side in ("gcs", "boats"):
                    if isinstance(addrs[side], str):
                        print(f"{side}-side {addrs[side]}", flush=True)

        t0 = time.monotonic()
        started_unix = time.time()  # the relay's clock starts now: link time 0
        core = await serve(
            args.boats_side,
            args.gcs_side,
            params,
            seed=args.seed,
            stop=stop,
            on_ready=ready,
            radio=radio,
            replug=replug,
            stamp_bound_s=args.stamp_bound / 1e3 if args.stamps else None,
        )
        return core, time.monotonic() - t0

    try:
        core, elapsed = asyncio.run(main())
    except SimulatorError as exc:
        print(f"oceano link: {exc}", file=sys.stderr)
        return 1
    report = stats_report(core, elapsed, args.speed)
    report["outages_s"] = [[a, b] for a, b in args.outage]  # link time; dropped_outage counts
    text = json.dumps(report, indent=2)
    if args.stats_json:
        with open(args.stats_json, "w", encoding="utf-8") as fh:
            fh.write(text + "\n")
    print(text)
    after = f"{elapsed:.0f} s ({elapsed * args.speed:.0f} s of link time)"
    print(
        f"oceano link: {stop_words(reason.why, [args.stats_json], after)}",
        file=sys.stderr,
        flush=True,
    )
    return 0
