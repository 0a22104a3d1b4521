"""``oceano plan``: plan a mission into evenly spaced sub-waypoints and write/plot them.

MISSION is a TOML or GeoJSON mission file (format: :mod:`planner.mission`) or the name of a
bundled mission (``limfjord``, the demo on Limfjorden at Aalborg). Flags override the
file's limits, spacing and geofence. Prints a summary and any planner notes; exit status 1
with the planner's message on an infeasible plan or a bad file.
"""

from __future__ import annotations

import argparse
import sys

COMMAND = "plan"
HELP = "plan a mission: Euler-spiral turns, evenly spaced sub-waypoints (CSV/GeoJSON/PNG)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "mission",
        metavar="MISSION",
        help="mission file (.toml, .geojson) or bundled mission name (limfjord)",
    )
    parser.add_argument("--speed", type=float, metavar="MPS", help="cruise speed, m/s")
    parser.add_argument(
        "--lateral-accel",
        type=float,
        metavar="MPS2",
        help="lateral acceleration limit a_max, m/s^2",
    )
    parser.add_argument(
        "--yaw-accel",
        type=float,
        metavar="RADPS2",
        help="yaw acceleration limit alpha_max, rad/s^2",
    )
    parser.add_argument(
        "--spacing", type=float, metavar="M", help="sub-waypoint spacing along the path, m"
    )
    parser.add_argument(
        "--geofence", metavar="FILE", help="GeoJSON water polygon (replaces the mission's)"
    )
    parser.add_argument(
        "--out", metavar="FILE", help="write sub-waypoints to FILE.csv or FILE.geojson"
    )
    parser.add_argument("--plot", metavar="FILE", help="plot to FILE.png")
    parser.add_argument(
        "--turn-model",
        choices=("exact", "hermite"),
        default="exact",
        help="exact clothoids (default) or the paper's Hermite fit, for comparison",
    )


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace
    from pathlib import Path

    from planner.errors import PlannerError
    from planner.mission import load_mission, plan_mission, resolve_mission

    try:
        source = resolve_mission(args.mission)
        mission = load_mission(source)
        changes = {
            k: v
            for k, v in (
                ("speed_mps", args.speed),
                ("lateral_accel_mps2", args.lateral_accel),
                ("yaw_accel_radps2", args.yaw_accel),
            )
            if v is not None
        }
        if "speed_mps" in changes and changes["speed_mps"] < mission.limits.min_speed_mps:
            changes["min_speed_mps"] = changes["speed_mps"]
        if changes:
            mission = replace(mission, limits=mission.limits.replace(**changes))
        if args.spacing is not None:
            mission = replace(mission, spacing_m=args.spacing)
        if args.geofence is not None:
            from planner.geofence import load_geofence

            mission = replace(
                mission,
                geofence=load_geofence(args.geofence, mission.origin),
                geofence_source=args.geofence,
            )
        out_kind = None
        if args.out is not None:
            out_kind = Path(args.out).suffix.lower()
            if out_kind not in (".csv", ".geojson", ".json"):
                print(
                    f"oceano plan: error: --out {args.out!r} must end in .csv or .geojson",
                    file=sys.stderr,
                )
                return 2
        path = plan_mission(mission, turn_model=args.turn_model)
        if args.out is not None:
            from planner.export import write_csv, write_geojson

            (write_csv if out_kind == ".csv" else write_geojson)(path, args.out)
        if args.plot is not None:
            from planner.plot import plot_path

            plot_path(path, args.plot, mission.geofence, title=mission.name or "")
    except PlannerError as exc:
        print(f"oceano plan: error: {exc}", file=sys.stderr)
        return 1
    lim = path.limits
    n_turns = sum(1 for t in path.turns if t.kind != "none")
    print(
        f"{mission.name or Path(str(source)).name}: {len(mission.waypoints_xy_m)} waypoints, "
        f"{n_turns} turns, {path.length_m:.1f} m, {len(path)} sub-waypoints every "
        f"{path.spacing_m:g} m, "
        f"about {path.length_m / lim.speed_mps / 60:.1f} min at {lim.speed_mps:g} m/s"
    )
    print(
        f"limits: kappa_max {lim.kappa_max_1pm():.4f} 1/m (R_min {1 / lim.kappa_max_1pm():.1f} m), "
        f"sigma {lim.sharpness_1pm2():.4f} 1/m^2, "
        f"threshold angle {lim.threshold_angle_rad():.4f} rad"
    )
    for t in path.turns:
        if t.hermite_deviation_m is not None:
            print(
                f"turn at waypoint {t.waypoint_index}: Hermite fit deviates "
                f"{t.hermite_deviation_m:.4f} m"
            )
    for note in path.notes:
        print(f"note: {note}")
    if args.out:
        print(f"wrote {args.out}")
    if args.plot:
        print(f"wrote {args.plot}")
    return 0
