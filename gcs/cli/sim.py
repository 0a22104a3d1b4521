"""``oceano sim``: a fleet of SITL boats speaking MAVLink to a ground station.

Each boat is a :class:`simulator.vehicle.VehicleCore` (HEARTBEAT as an ArduPilot Rover boat,
standard telemetry and mission protocol, the oceano dialect) on the simulator's physics,
paced to the wall clock by ``--speed``. ``--gcs udpout:HOST:PORT`` sends to a GCS that
listens (every boat from its own source port); ``--gcs udpin:HOST:PORT`` makes boat ``k``
listen on ``PORT + k``; ``--gcs serial:DEVICE:BAUD`` puts all boats on one serial port.
``--duration`` counts simulated seconds. Boats that share a ``--mission`` sail copies of it
``--lane-spacing`` apart (10 m: boat ``k`` moved ``10 k`` m to the left of the first leg, as the
GCS's ``offset_m`` moves a mission), not one path in a file. At exit ``--plot DIR`` draws each
boat's track, speed and heading into ``DIR/boat<sysid>/`` and ``--truth-out FILE`` writes each
boat's true track (``.npz``, or JSON lines for ``.jsonl``; see
:meth:`simulator.fleet.SimFleet.truth_arrays`). The run ends with a few lines per boat (mission
done, cross-track RMS from its path, frames) and the files it wrote, and one line on stderr of
why it stopped (Ctrl-C, SIGTERM, the end of ``--duration``) naming them again: ``oceano sim:
stopped by SIGTERM after 42 simulated s; wrote ...``; the counters as JSON go to
``--summary-out FILE``, or, with ``--json``, to stdout as its last line (for scripts).

All times are simulated seconds (the boat's 1 Hz heartbeat, sample rates, airtime at
``--baud``, the link plan's cycle and slot, ``--gcs-timeout``), which suits a GCS that runs
on the same scaled clock (``oceano gcs --time-scale X``). A stock ground station beats and
times out in wall seconds: at ``--speed X`` give it ``--gcs-timeout 5X``. The one exception
is the mission item re-request timeout, kept at 1.5 wall seconds for such clients.

Signing (MAVLink 2): ``--signing-key FILE`` (made with ``oceano keys create FILE``) makes every
boat accept only frames signed with that fleet key and with a fresh timestamp; unsigned,
wrongly signed and replayed frames are dropped and counted (``rejected_unsigned``,
``rejected_bad_signature``, ``rejected_replay`` in the exit summary). ``--signing-key-dir DIR``
gives boat ``N`` its own key from ``DIR/N.key``: with both given, the fleet key then verifies only
the GCS's broadcasts (beacon, join window) to that boat; a boat without a file there keeps the
fleet key. While a rotation lasts (``oceano keys rotate FILE`` left ``FILE.prev``) the previous
key verifies too; SIGHUP reads the files again (the new key signs at once; after ``oceano keys
retire FILE`` the old one is refused): send it to the GCS first, then to the boats.
``--sign-telemetry`` signs what the boats send too (the GCS accepts unsigned telemetry by default).
Without a key the boats accept everything, as stock clients (MAVSDK, QGC without signing) expect.
Timestamps are judged against the wall clock's UTC: ``--signing-max-lead S`` (default 10; ``none``:
no bound) refuses a signed frame dated more than S seconds ahead (``rejected_future``), and
``--signing-window S`` (default 10) is how old the first frame of a new stream (after a reboot, or
after the GCS-loss failsafe forgot a stream that led the clock, ``signing_unlocks``) may be. Both
are wall seconds, whatever ``--speed``: the GCS signs with the wall clock too.
"""

from __future__ import annotations

import argparse

COMMAND = "sim"
HELP = "run N simulated boats (SITL) that talk MAVLink to a ground station"
LANE_SPACING_M = 10.0  # m between the paths of boats sharing a --mission


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--boats", type=int, default=1, metavar="N", help="number of boats (default 1)"
    )
    parser.add_argument(
        "--gcs",
        required=True,
        metavar="URL",
        help="udpout:HOST:PORT (GCS listens), udpin:HOST:PORT (boats listen on PORT+k) "
        "or serial:DEVICE:BAUD",
    )
    parser.add_argument(
        "--speed",
        type=float,
        default=1.0,
        metavar="X",
        help="simulated seconds per wall second (default 1 = real time)",
    )
    parser.add_argument(
        "--link-stamps",
        action="store_true",
        help="stamp each datagram with the time the boat's slot meant it to leave, and time "
        "received ones by the relay's stamps (a UDP link to `oceano link --stamps`)",
    )
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="random seed (default 0)")
    parser.add_argument(
        "--mission",
        default=None,
        metavar="FILE",
        help="mission file (TOML/GeoJSON): the boats start it on their own, armed in AUTO, "
        "each on its own copy --lane-spacing apart",
    )
    parser.add_argument(
        "--lane-spacing",
        type=float,
        default=LANE_SPACING_M,
        metavar="M",
        help="with --mission: boat k sails the mission moved k*M m to the left of its first leg "
        f"(default {LANE_SPACING_M:g}; 0: every boat on the one path, 10 m behind each other)",
    )
    parser.add_argument(
        "--origin",
        default=None,
        metavar="LAT,LON",
        help="local-frame origin (default: the mission's, or the bundled Limfjord mission's)",
    )
    parser.add_argument(
        "--sysid-base",
        type=int,
        default=1,
        metavar="ID",
        help="system id of the first boat (default 1)",
    )
    parser.add_argument("--plot", default=None, metavar="DIR", help="draw tracking plots at exit")
    parser.add_argument(
        "--truth-out",
        default=None,
        metavar="FILE",
        help="write the true tracks at exit (.npz, or .jsonl for JSON lines)",
    )
    parser.add_argument(
        "--no-truth",
        action="store_true",
        help="keep no true track in memory (for 12 boats it grows ~1.5 kB a tick, ~0.6 GB a "
        "simulated day); not with --truth-out or --plot",
    )
    parser.add_argument(
        "--seabed",
        metavar="FILE",
        help="the sea floor under the boats, and an echosounder on each: a GeoTIFF (one band, "
        "depth m positive down, any CRS it states), netCDF-CF (depth or elevation) or XYZ CSV "
        "lon,lat,depth; 'limfjord' for the bundled synthetic Limfjord seabed (default: no sonar)",
    )
    parser.add_argument(
        "--sonar",
        choices=("multibeam", "single"),
        default="multibeam",
        help="with --seabed: a multibeam (64 beams over 120 degrees, 10 Hz) or a single-beam "
        "echosounder (default multibeam)",
    )
    parser.add_argument(
        "--sounding-logs",
        metavar="DIR",
        help="with --seabed: every sounding at full rate, one log per boat (DIR/boat_<sysid>.snd; "
        "format: simulator/vehicle/soundings.py), for oceano survey --merge",
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="stop after S simulated seconds (default: run until interrupted)",
    )
    parser.add_argument(
        "--standard-only",
        action="store_true",
        help="no oceano messages: a stock ArduPilot boat with typical stream rates",
    )
    parser.add_argument(
        "--gcs-timeout",
        type=float,
        default=5.0,
        metavar="S",
        help="GCS heartbeat failsafe timeout, simulated seconds (default 5)",
    )
    from dialect.units import BAUD

    parser.add_argument(
        "--baud",
        type=float,
        default=float(BAUD),
        help=f"radio baud rate for the boats' airtime pacing (default {BAUD})",
    )
    parser.add_argument(
        "--radio-heartbeat-s",
        type=float,
        default=None,
        metavar="S",
        help="under a link plan, a HEARTBEAT every S simulated s so that a SiK radio reports its "
        "buffer (default: every 5 s once the radio has reported; 0: never)",
    )
    parser.add_argument(
        "--signing-key",
        default=None,
        metavar="FILE",
        help="fleet MAVLink 2 signing key (oceano keys create): boats accept signed uplink only",
    )
    parser.add_argument(
        "--signing-key-dir",
        default=None,
        metavar="DIR",
        help="per-boat keys: boat N uses DIR/N.key (the fleet key, if given, then only for the "
        "GCS's beacon and join window)",
    )
    parser.add_argument(
        "--sign-telemetry",
        action="store_true",
        help="boats also sign their telemetry (needs a key)",
    )
    parser.add_argument(
        "--signing-max-lead",
        type=_lead_s,
        default=None,
        metavar="S",
        help="refuse signed frames dated more than S wall seconds ahead of the boat's clock "
        "(default 10; 'none': no bound)",
    )
    parser.add_argument(
        "--signing-window",
        type=float,
        default=None,
        metavar="S",
        help="a new signed stream may start at most S wall seconds in the past (default 10)",
    )
    parser.add_argument(
        "--summary-out",
        default=None,
        metavar="FILE",
        help="write the exit counters (per boat: frames, rejections, mission_complete) as JSON",
    )
    parser.add_argument(
        "--json",
        action="store_true",
        help="print the exit counters as one JSON line on stdout instead of the text summary",
    )


_NO_BOUND = "none"


def _lead_s(text: str) -> float | str:
    """``--signing-max-lead``: seconds, or ``none`` (kept as the marker, resolved in
    :func:`run`)."""
    if text.strip().lower() == _NO_BOUND:
        return _NO_BOUND
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: seconds, or 'none'") from None


def _signing_config(args: argparse.Namespace) -> dict:
    """The VehicleConfig fields the signing options set; unset options keep VehicleConfig's
    defaults."""
    fields = {}
    if args.signing_max_lead is not None:
        fields["signing_max_lead_s"] = (
            None if args.signing_max_lead == _NO_BOUND else args.signing_max_lead
        )
    if args.signing_window is not None:
        fields["signing_window_s"] = args.signing_window
    return fields


def _origin(text: str):
    from planner import GeoOrigin

    try:
        lat, lon = (float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(
            f"--origin {text!r}: expected LAT,LON in degrees, e.g. 57.0525,9.9270"
        ) from None
    return GeoOrigin(lat, lon)


def _keys(args: argparse.Namespace):
    """The fleet key and the per-boat keys the options name, each as ``(current, previous)`` with
    the previous key of a rotation not yet retired (``FILE.prev``) or None (raises ValueError
    subclasses)."""
    from pathlib import Path

    from dialect.signing import load_key_pair

    fleet = load_key_pair(args.signing_key) if args.signing_key else None
    boats: dict[int, tuple[bytes, bytes | None]] = {}
    if args.signing_key_dir:
        d = Path(args.signing_key_dir)
        if not d.is_dir():
            raise ValueError(f"--signing-key-dir {d}: not a directory")
        for k in range(args.boats):
            f = d / f"{args.sysid_base + k}.key"
            if f.exists():
                boats[args.sysid_base + k] = load_key_pair(f)
        if not boats and fleet is None:
            raise ValueError(
                f"--signing-key-dir {d}: no <sysid>.key file for boats "
                f"{args.sysid_base}..{args.sysid_base + args.boats - 1}"
            )
    if args.sign_telemetry and fleet is None and not boats:
        raise ValueError("--sign-telemetry: needs --signing-key or --signing-key-dir")
    return fleet, boats


def _rekey(sim, args: argparse.Namespace) -> str:
    """Read the key files again into every boat (start-up and SIGHUP): a boat's own key (else the
    fleet's) and its previous one verify and the current one signs; beside an own key the fleet
    key verifies only the broadcasts. Returns a line for stderr; raises ValueError subclasses."""
    fleet, boats = _keys(args)
    pair = lambda kp: [k for k in kp if k is not None] if kp else []  # noqa: E731
    for core in sim.cores:
        own = boats.get(core.sysid)
        keys, broadcast = (pair(own), pair(fleet)) if own else (pair(fleet), [])
        if keys and core.verifier is not None:
            core.rekey(keys, broadcast)
    overlap = sum(kp[1] is not None for kp in (fleet, *boats.values()) if kp)
    return (
        f"oceano sim: signing keys loaded: {len(boats)} boat key(s), {overlap} previous key(s) "
        "still verify"
    )


def run(args: argparse.Namespace) -> int:
    import asyncio
    import contextlib
    import json
    import signal
    import sys
    import time

    from gcs.cli._stop import StopReason, stop_words
    from gcs.errors import GcsError
    from gcs.sitl.vehicle_io import serve
    from planner import PlannerError, bundled_mission_path, load_mission
    from simulator.clock import PacedClock
    from simulator.errors import SimulatorError
    from simulator.fleet import SimFleet
    from simulator.guidance import GuidanceParams
    from simulator.vehicle import VehicleConfig

    try:
        mission = load_mission(args.mission) if args.mission else None
        if args.origin:
            origin = _origin(args.origin)
        else:
            origin = (mission or load_mission(bundled_mission_path())).origin
        if not args.speed > 0:
            raise ValueError(f"--speed {args.speed!r}: must be > 0")
        if args.link_stamps and args.gcs.startswith("serial"):
            raise ValueError("--link-stamps: a serial link carries a byte stream, no datagrams")
        if args.no_truth and (args.truth_out or args.plot):
            raise ValueError("--no-truth: the true tracks --truth-out and --plot need are not kept")
        gcs_timeout = args.gcs_timeout
        if not gcs_timeout > 0:
            raise ValueError(f"--gcs-timeout {args.gcs_timeout!r}: must be > 0")
        # Clients time out in wall seconds; the boat's mission re-requests are simulated
        # seconds, so they are stretched by the speed factor to stay at 1.5 wall seconds.
        fleet_pair, boat_pairs = _keys(args)
        fleet_key, boat_keys = (
            fleet_pair and fleet_pair[0],
            {s: kp[0] for s, kp in boat_pairs.items()},
        )
        config = VehicleConfig(
            baud=args.baud,
            standard_only=args.standard_only,
            mission_item_timeout_s=1.5 * max(1.0, args.speed),
            radio_heartbeat_s=args.radio_heartbeat_s,
            **_signing_config(args),
        )
        sonar = _sonar(args, origin)
        sim = SimFleet(
            args.boats,
            origin,
            mission=mission,
            sysid_base=args.sysid_base,
            seed=args.seed,
            config=config,
            guidance=GuidanceParams(gcs_timeout_s=gcs_timeout),
            datagram=not args.gcs.startswith("serial"),
            signing_key=fleet_key,
            boat_keys=boat_keys,
            sign_telemetry=args.sign_telemetry,
            signing_clock=time.time,
            log=not args.no_truth,
            lane_m=args.lane_spacing,
            **sonar,
        )
        if (
            fleet_key is not None or boat_keys
        ):  # the previous keys of a rotation under way verify too
            print(_rekey(sim, args), file=sys.stderr, flush=True)
    except (PlannerError, SimulatorError, ValueError, OSError) as exc:
        print(f"oceano sim: {exc}", file=sys.stderr)
        return 2

    reason = StopReason()
    t0_s = sim.t_s

    async def main() -> None:
        stop = asyncio.Event()
        # not the main thread, or no signals here: stop by --duration (simulated s, serve's)
        loop = asyncio.get_running_loop()
        reason.install(loop, stop.set)

        def reload() -> None:  # SIGHUP: the key files again (oceano keys rotate / retire)
            try:
                print(_rekey(sim, args), file=sys.stderr, flush=True)
            except (SimulatorError, ValueError) as exc:
                print(f"oceano sim: signing keys not reloaded: {exc}", file=sys.stderr, flush=True)

        if fleet_key is not None or boat_keys:
            with contextlib.suppress(NotImplementedError, RuntimeError, ValueError, AttributeError):
                loop.add_signal_handler(signal.SIGHUP, reload)

        def ready(links) -> None:
            for core, (url, addr) in zip(sim.cores, links):
                print(
                    f"oceano sim: boat {core.sysid} on {url} ({addr})", file=sys.stderr, flush=True
                )

        await serve(
            sim,
            args.gcs,
            PacedClock(args.speed, start_t_s=sim.t_s),
            stop,
            duration_s=args.duration,
            on_ready=ready,
            link_stamps=args.link_stamps,
        )

    try:
        asyncio.run(main())
    except (GcsError, SimulatorError, OSError) as exc:
        print(f"oceano sim: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        reason.signal(signal.SIGINT)
    if args.duration is not None and sim.t_s - t0_s >= args.duration - 1e-6:
        reason.duration(args.duration, "simulated s")
    wrote = []
    for sounder in sim.sounders:
        if sounder.log is not None:
            sounder.log.flush()
            sounder.log.file.close()
            wrote.append(sounder.log.file.name)
    if args.truth_out:
        wrote.append(sim.write_truth(args.truth_out))
    if args.plot:
        wrote += sim.plot(args.plot)
    summary = exit_summary(sim)
    if args.summary_out:
        from pathlib import Path

        Path(args.summary_out).write_text(json.dumps(summary, indent=2) + "\n")
        wrote.append(args.summary_out)
    if args.json:
        print(json.dumps(summary))
    else:
        print(describe(summary, sim))
        if wrote:  # the report's own list; stderr's stop line names them too
            print(f"wrote {', '.join(map(str, wrote))}")
    after = f"{sim.t_s - t0_s:.0f} simulated s"
    print(f"oceano sim: {stop_words(reason.why, wrote, after)}", file=sys.stderr, flush=True)
    return 0


def _sonar(args: argparse.Namespace, origin) -> dict:
    """SimFleet's seabed, sonar and sounding-log arguments from ``--seabed``, ``--sonar`` and
    ``--sounding-logs`` (empty without ``--seabed``); raises ValueError subclasses and OSError."""
    from pathlib import Path

    from simulator.seabed import limfjord_seabed, load_seabed
    from simulator.sonar import SonarSpec

    if not args.seabed:
        if args.sounding_logs:
            raise ValueError("--sounding-logs: needs --seabed (no sonar without a sea floor)")
        return {}
    seabed = (
        limfjord_seabed(origin) if args.seabed == "limfjord" else load_seabed(args.seabed, origin)
    )
    spec = SonarSpec() if args.sonar == "multibeam" else SonarSpec.single_beam()
    opener = None
    if args.sounding_logs:
        folder = Path(args.sounding_logs)
        folder.mkdir(parents=True, exist_ok=True)
        opener = lambda sysid: (folder / f"boat_{sysid}.snd").open("wb")  # noqa: E731
    return {"seabed": seabed, "sonar": spec, "sounding_log": opener}


def exit_summary(sim) -> dict:
    """The exit counters: the simulated time run and, per boat, its core's counters and whether
    its mission is done (:func:`simulator.fleet.mission_complete`, the GCS's test)."""
    from simulator.fleet import mission_complete

    return {
        "t_s": round(sim.t_s, 3),
        "boats": [
            {"sysid": c.sysid, **c.stats, "mission_complete": mission_complete(c)}
            # why it gave its slot up ("silence", "cycle", "released") and the beacons it heard
            | {"beacons": c.schedule.beacons, "plans_dropped": dict(c.schedule.plans_dropped)}
            | ({"sonar": sim.sounders[i].counts} if sim.sounders else {})
            for i, c in enumerate(sim.cores)
        ],
    }


def describe(summary: dict, sim) -> str:
    """The exit summary for a person: one line for the run, one per boat."""
    import numpy as np

    from simulator.paths import cross_track_error

    n = len(summary["boats"])
    lines = [f"oceano sim: {n} boat{'' if n == 1 else 's'}, {summary['t_s']:.0f} simulated s"]
    for i, (core, b) in enumerate(zip(sim.cores, summary["boats"])):
        ref, log = core.reference_xy, sim.fleet.log
        xte = ""
        if log is not None and len(ref) >= 2:
            tr = sim.truth(i)
            err = cross_track_error(tr.x_m, tr.y_m, ref[:, 0], ref[:, 1])
            if err.size:
                xte = f", cross-track RMS {float(np.sqrt(np.mean(err**2))):.2f} m"
        rejected = sum(v for k, v in b.items() if k.startswith("rejected_"))
        lines.append(
            f"  boat {b['sysid']}: mission {'done' if b['mission_complete'] else 'not done'}{xte}, "
            f"frames {b['frames_out']} out / {b['frames_in']} in"
            + (f", {rejected} refused" if rejected else "")
        )
    return "\n".join(lines)
