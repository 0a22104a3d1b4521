"""``oceano survey``: plan a fleet survey of an area and write each boat's share.

AREA is a GeoJSON area file (format: :mod:`planner.survey_io`) or a bundled area's name
(``limfjord``). Lines are ``--swath`` wide less ``--overlap``, in the minimum-width direction
unless ``--line-heading`` is given, or imported with ``--lines FILE`` (GeoJSON with ``line_id``
or CSV ``line_id,start_lat,start_lon,end_lat,end_lon``). They go to ``--boats N`` boats (vessel
ids 1..N) or the ``--vessels`` listed, waiting on the water just outside the area, balanced by
the time to finish; ``--start LAT,LON[;LAT,LON...]`` says where the boats are (one position a
boat), else they wait on the water around the area or, when the area is the water itself, on
the first line of their share (:func:`planner.survey_alloc.water_starts`).
Prints per-boat length and time and the makespan (and the equal split's);
``--out DIR`` writes ``boat_<id>.geojson`` per boat and ``lines.csv``; ``--plot`` a PNG.
Exit status 1 with the planner's message on a bad file or an infeasible plan (a
:class:`planner.errors.SurveyRouteError` names the place, the reason and, for a start off the
water, ``--start``).

``--merge BOAT_LOG... --tlog FILE.tlog --out DIR`` (after recovery; :mod:`gcs.survey.merge`): the
final grid from the boats' sounding logs, each sounding re-georeferenced with the GCS's fused
track from its tlog, smoothed forward and backward, gridded by the boats' own gridder and merged
by the live grid's code; writes ``DIR/bathymetry.tif``, ``DIR/bathymetry.nc`` (the live grid's
formats) and ``DIR/merge.json``. ``--db STATE_DB`` checks the logs' origin against the GCS's and
takes the survey's area, S-44 order and cell size from its survey record (``--survey ID`` when it
holds several); without it the grid covers the cells' bounding box. ``--order`` sets the S-44
order (default the survey's, else 1a); ``--live FILE.tif`` reports where the final grid disagrees
with a live grid; ``--cell`` sets the lattice's cell size; ``--config`` is the run's gcs.toml (as
for ``oceano replay``). Exit status 1 naming the file on a bad log, tlog, state DB or grid.
"""

from __future__ import annotations

import argparse
import math
import sys

COMMAND = "survey"
HELP = "plan a fleet survey: lines over an area, shared by N boats by time to finish"


def _vessels(text: str) -> list[int]:
    try:
        ids = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--vessels {text!r}: expected ids like 1,2,3") from None
    if not ids or len(set(ids)) != len(ids) or any(not 1 <= i <= 254_254 for i in ids):
        raise argparse.ArgumentTypeError(
            f"--vessels {text!r}: expected distinct vessel ids like 1,2,3"
        )
    return ids


def _starts(text: str) -> list[tuple[float, float]]:
    """``LAT,LON[;LAT,LON...]`` (degrees) as (lat, lon) pairs."""
    out = []
    for part in (p for p in text.split(";") if p.strip()):
        try:
            lat, lon = (float(x) for x in part.split(","))
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"--start {text!r}: expected LAT,LON[;LAT,LON...] in degrees, got {part!r}"
            ) from None
        if not (math.isfinite(lat) and math.isfinite(lon) and abs(lat) <= 90 and abs(lon) <= 180):
            raise argparse.ArgumentTypeError(
                f"--start {part!r}: latitude or longitude out of range"
            )
        out.append((lat, lon))
    if not out:
        raise argparse.ArgumentTypeError(f"--start {text!r}: expected LAT,LON[;LAT,LON...]")
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "area", metavar="AREA", nargs="?", help="GeoJSON area file or bundled area name (limfjord)"
    )
    parser.add_argument(
        "--report",
        metavar="STATE_DB",
        help="instead of planning: the report of the surveys in a GCS state DB (--plot: the map)",
    )
    parser.add_argument(
        "--grid",
        metavar="DIR",
        help="with --report: each survey's live bathymetry as DIR/bathymetry_live[_ID].tif and "
        ".nc (GeoTIFF, netCDF CF-1.8) and a chart PNG",
    )
    who = parser.add_mutually_exclusive_group()
    who.add_argument(
        "--boats",
        type=int,
        default=None,
        metavar="N",
        help="number of boats (vessel ids 1..N; default 2)",
    )
    who.add_argument("--vessels", type=_vessels, metavar="IDS", help="vessel ids, comma-separated")
    parser.add_argument(
        "--start",
        type=_starts,
        metavar="LAT,LON[;LAT,LON...]",
        help="where the boats are, one position a boat in degrees (default: spread on the water "
        "around the area, or when the area is the water itself, on the first line of each "
        "boat's share; planner.survey_alloc.water_starts)",
    )
    parser.add_argument(
        "--swath", type=float, default=40.0, metavar="M", help="sensor swath width, m (default 40)"
    )
    parser.add_argument(
        "--depth",
        type=float,
        metavar="M",
        help="constant depth, m: the swath is 2 depth tan(angle/2) (with --swath-angle)",
    )
    parser.add_argument(
        "--swath-angle",
        type=float,
        default=120.0,
        metavar="DEG",
        help="multibeam swath angle with --depth, degrees (default 120)",
    )
    parser.add_argument(
        "--overlap",
        type=float,
        default=0.1,
        metavar="F",
        help="swath overlap fraction (default 0.1)",
    )
    parser.add_argument(
        "--line-heading",
        type=float,
        metavar="DEG",
        help="line direction, degrees clockwise from north (default: the narrowest way across)",
    )
    parser.add_argument(
        "--lines", metavar="FILE", help="import run-lines (GeoJSON with line_id, or CSV)"
    )
    parser.add_argument(
        "--geofence", metavar="FILE", help="GeoJSON water polygon the boats must stay in"
    )
    parser.add_argument(
        "--out",
        metavar="DIR",
        help="write boat_<id>.geojson per boat and lines.csv here (with --merge: bathymetry.tif, "
        "bathymetry.nc and merge.json)",
    )
    merge = parser.add_argument_group("after recovery (--merge)")
    merge.add_argument(
        "--merge",
        nargs="+",
        metavar="BOAT_LOG",
        help="instead of planning: the final grid from these sounding logs, re-georeferenced "
        "with the smoothed fused track of --tlog (needs --out)",
    )
    merge.add_argument(
        "--tlog", metavar="FILE", help="the GCS's tlog (or a rotated log's index, base or folder)"
    )
    merge.add_argument(
        "--db",
        metavar="STATE_DB",
        help="the GCS's state DB: its origin; the survey's area, order, cell size (optional)",
    )
    merge.add_argument(
        "--survey", metavar="ID", help="the survey of --db to grid over (when it holds several)"
    )
    merge.add_argument(
        "--order",
        choices=("exclusive", "special", "1a", "1b", "2"),
        help="S-44 order the final grid is judged to (default: the survey's, else 1a)",
    )
    merge.add_argument(
        "--live", metavar="FILE.tif", help="a live grid GeoTIFF to compare the final grid with"
    )
    merge.add_argument(
        "--cell",
        type=float,
        default=None,
        metavar="M",
        help="cell size of the final grid, m (default: the survey grid's, else 5)",
    )
    merge.add_argument("--config", metavar="GCS_TOML", help="the run's gcs.toml (for the replay)")
    parser.add_argument(
        "--plot", metavar="FILE.png", help="plot the area, lines, swaths and routes"
    )


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from dialect.units import compass_deg, enu_from_compass_deg
    from planner.errors import PlannerError
    from planner.geodesy import to_local
    from planner.geofence import load_geofence
    from planner.survey_alloc import Boat, allocate, water_starts
    from planner.survey_area import plan_lines, swath_from_depth_m
    from planner.survey_io import import_run_lines, load_area, write_plan

    if args.report:
        return _report(args)
    if args.merge:
        return _merge(args)
    if not args.area:
        print("oceano survey: give AREA (or --report STATE_DB)", file=sys.stderr)
        return 2
    if args.start and args.boats is None and not args.vessels:
        args.boats = len(args.start)
    ids = args.vessels or list(range(1, (args.boats or 2) + 1))
    if args.start and len(args.start) != len(ids):
        print(
            f"oceano survey: --start gives {len(args.start)} positions for {len(ids)} boats: "
            "give one a boat",
            file=sys.stderr,
        )
        return 2
    if args.boats is not None and not 1 <= args.boats <= 64:
        print(f"oceano survey: --boats {args.boats}: expected 1..64", file=sys.stderr)
        return 2
    try:
        area = load_area(args.area)
        water = area.water if args.geofence is None else load_geofence(args.geofence, area.origin)
        swath = (
            args.swath
            if args.depth is None
            else swath_from_depth_m(args.depth, math.radians(args.swath_angle))
        )
        if args.lines:
            lines = import_run_lines(args.lines, area.origin, swath, args.overlap)
        else:
            heading = None if args.line_heading is None else enu_from_compass_deg(args.line_heading)
            lines = plan_lines(area.area, swath, args.overlap, heading_rad=heading, water=water)
        if args.start:
            lat, lon = zip(*args.start)
            x, y = to_local(np.array(lat), np.array(lon), area.origin)
            starts = [(float(a), float(b)) for a, b in zip(x, y)]
        else:
            starts = water_starts(area.area, water, lines, len(ids))
        plan = allocate(lines, [Boat(v, xy) for v, xy in zip(ids, starts)], water)
    except (PlannerError, OSError) as exc:
        print(f"oceano survey: {exc}", file=sys.stderr)
        return 1
    print(
        f"{area.name or area.source}: {len(lines)} lines, swath {swath:.1f} m, spacing "
        f"{lines.spacing_m:.1f} m, heading {compass_deg(lines.heading_rad) % 180:.1f}° from north"
    )
    for b in plan.boats:
        print(
            f"  boat {b.vessel}: {len(b.visits)} lines, {b.length_m / 1000:.2f} km, "
            f"{b.duration_s / 60:.1f} min"
        )
    print(
        f"makespan {plan.makespan_s / 60:.1f} min ({plan.method}); equal split "
        f"{plan.equal_split_s / 60:.1f} min; lower bound {plan.lower_bound_s / 60:.1f} min"
    )
    if args.out:
        files = write_plan(plan, area.origin, args.out)
        print(f"wrote {len(files)} files to {args.out}")
    if args.plot:
        _plot(area, water, plan, args.plot)
        print(f"plot: {args.plot}")
    return 0


def _merge(args: argparse.Namespace) -> int:
    from pathlib import Path

    from dialect.soundings import DEFAULT_CELL_M
    from gcs.config import ConfigError, load_config
    from gcs.errors import StoreError, SurveyError
    from gcs.survey.merge import DEFAULT_ORDER, MergeError, merge

    if not args.tlog or not args.out:
        print(
            "oceano survey --merge: give --tlog FILE (the fused track; the state DB keeps no "
            "track) and --out DIR",
            file=sys.stderr,
        )
        return 2
    if args.survey and not args.db:
        print("oceano survey --merge: --survey ID needs --db STATE_DB", file=sys.stderr)
        return 2
    try:
        config = None
        if args.config:
            from gcs.service.shell import core_config

            config = core_config(load_config(args.config))
        origin: tuple[float, float] | None = None
        surveys: list[str] = []
        book = None
        if args.db:
            origin, docs = _db_facts(args.db)
            surveys = sorted(docs)
            book = _survey_of(args.db, docs, args.survey)
        cell = args.cell or (book.grid.cell_m if book is not None and book.grid else DEFAULT_CELL_M)
        fig = merge(
            args.merge,
            args.tlog,
            args.out,
            config=config,
            cell_m=cell,
            live=args.live,
            gcs_origin=origin,
            surveys=surveys,
            area=book.area if book is not None else None,
            order=args.order or (book.order if book is not None else DEFAULT_ORDER),
        )
    except (MergeError, StoreError, SurveyError, ConfigError) as exc:
        print(f"oceano survey: {exc}", file=sys.stderr)
        return 1
    g = fig["grid"]
    print(
        f"final grid: {g['cells']} cells of {fig['cell_m']:g} m from {g['soundings']} soundings "
        f"over {'survey ' + book.survey_id if book is not None else g['area']}, depth "
        f"{g['depth_m']['min']:.2f}–{g['depth_m']['max']:.2f} m, least depth "
        f"{g['least_depth_m']} m, u95 rms {g['u95_m']['rms']} m; {g['compliant']} cells "
        f"({100 * g['compliant_share']:.1f} % of the area's) S-44 {g['order']} compliant, "
        f"{g['flagged']['flier']} flagged fliers, {g['flagged']['inconsistent']} inconsistent"
    )
    for log in fig["logs"]:
        print(
            f"  {Path(log['file']).name}: vessel {log['sysid']}, {log['placed']} of "
            f"{log['soundings']} soundings placed, {log['gridded']} gridded, "
            f"{log['rejected_fliers']} rejected as fliers, {log['cells']} cells; moved "
            f"{log['shift_m']['mean']} m on average (p95 {log['shift_m']['p95']} m), "
            f"horizontal 1σ {log['horizontal_sigma_m']['mean']} m"
        )
    if "live" in fig:
        lv = fig["live"]
        print(
            f"  against the live grid {lv['file']}: {lv['cells_compared']} cells, rms "
            f"{lv['rms_m']} m, {lv['beyond_2x_u95']} beyond 2× their combined u95"
        )
    print(f"wrote {g['file']}, {g['netcdf']} and {Path(args.out) / 'merge.json'}")
    return 0


def _db_facts(path: str) -> tuple[tuple[float, float] | None, dict[str, dict]]:
    """The GCS's origin (from its networks' records) and its survey records, from a state DB."""
    from pathlib import Path

    from gcs.errors import StoreError
    from gcs.records.store import Store

    if not Path(path).is_file():
        raise StoreError(f"{path}: no such state DB")
    store = Store(path)
    try:
        origins = {c.origin for c in store.channels() if c.origin is not None}
        surveys = store.surveys()
    finally:
        store.close()
    if len(origins) > 1:
        raise StoreError(f"{path}: the networks hold different origins {sorted(origins)}")
    return (origins.pop() if origins else None), surveys


def _survey_of(path: str, docs: dict[str, dict], wanted: str | None):
    """The survey the final grid covers: ``wanted``, or the state DB's only one (None: none and
    none asked for); :class:`SurveyError` naming the DB when it is ambiguous or missing."""
    from gcs.errors import SurveyError
    from gcs.survey import from_record

    if wanted is None and len(docs) > 1:
        raise SurveyError(f"{path}: surveys {sorted(docs)}: name the one to grid with --survey")
    if wanted is not None and wanted not in docs:
        raise SurveyError(f"{path}: no survey {wanted!r} (surveys: {sorted(docs) or 'none'})")
    if not docs:
        return None
    return from_record(docs[wanted if wanted is not None else next(iter(docs))])


def _report(args: argparse.Namespace) -> int:
    import json

    from gcs.errors import StoreError, SurveyError
    from gcs.records.store import Store
    from gcs.survey import from_record
    from gcs.survey.report import plot_report, report_figures

    try:
        store = Store(args.report)
        docs = store.surveys()
        origins = [c.origin for c in store.channels() if c.origin is not None]
        store.close()
        books = [from_record(doc) for doc in docs.values()]
    except (StoreError, SurveyError) as exc:
        print(f"oceano survey: {exc}", file=sys.stderr)
        return 1
    if not books:
        print(f"oceano survey: {args.report}: no survey")
        return 1
    for book in books:
        fig = report_figures(book)
        c = fig["counts"]
        print(
            f"survey {book.survey_id}: {fig['coverage_pct']:.2f} % covered, lines {c['done']} "
            f"done, {c['running']} running, {c['partial']} partial, {c['pending']} pending; "
            f"{fig['holidays']} holidays ({fig['holiday_m2']:.0f} m²); "
            f"{fig['reallocations']} allocations"
        )
        for vid, b in fig["boats"].items():
            print(
                f"  boat {vid}: {b['track_m'] / 1000:.2f} km of track, lines "
                f"{', '.join(b['lines']) or '-'}"
            )
        for lid, ln in fig["lines"].items():
            xt = ln["cross_track"]
            print(
                f"  line {lid}: {ln['state']}, {ln['covered_pct']:.1f} %"
                + (
                    f", cross-track mean {xt['mean_m']:+.2f} m rms {xt['rms_m']:.2f} m max "
                    f"{xt['max_m']:.2f} m"
                    if xt.get("n")
                    else ""
                )
            )
        if args.out:
            from pathlib import Path

            Path(args.out).mkdir(parents=True, exist_ok=True)
            (Path(args.out) / f"survey_{book.survey_id}.json").write_text(json.dumps(fig, indent=1))
        if args.plot:
            name = (
                args.plot
                if len(books) == 1
                else args.plot.replace(".png", f"_{book.survey_id}.png")
            )
            plot_report(book, name)
            print(f"plot: {name}")
        if args.grid:
            _grid_files(book, args.grid, origins, "" if len(books) == 1 else f"_{book.survey_id}")
    return 0


def _grid_files(book, folder: str, origins: list, suffix: str) -> None:
    """The survey's live grid (its record's) as chart files in ``folder``."""
    from pathlib import Path

    from gcs.survey.exports import write_geotiff, write_netcdf, write_report_png
    from planner import GeoOrigin, bundled_mission_path, load_mission

    grid = book.grid
    if grid is None or grid.with_data == 0:
        print(f"  survey {book.survey_id}: no soundings, no chart")
        return
    origin = (
        GeoOrigin(origins[0][0], origins[0][1], 0.0)
        if origins
        else load_mission(bundled_mission_path()).origin
    )
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    wrote = [
        write_geotiff(grid, origin, out / f"bathymetry_live{suffix}.tif"),
        write_netcdf(grid, origin, out / f"bathymetry_live{suffix}.nc"),
        write_report_png(grid, out / f"bathymetry{suffix}.png", holidays=grid.holidays()),
    ]
    print(
        f"  bathymetry: {grid.with_data} cells with data, {100 * grid.compliant_share():.1f} % "
        f"S-44 {grid.order.name} compliant; wrote {', '.join(map(str, wrote))}"
    )


def _plot(area, water, plan, filename: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from planner.survey_cover import swath_footprint

    fig, ax = plt.subplots(figsize=(9, 6))
    for geom, style in (
        (water, {"fc": "#dcecf7", "ec": "#5a8bb0"}),
        (area.area, {"fc": "#fff6d5", "ec": "#b08a00"}),
    ):
        for poly in getattr(geom, "geoms", [geom]):
            ax.fill(*poly.exterior.xy, **style, lw=0.8)
            for hole in poly.interiors:
                ax.fill(*hole.xy, fc="white", ec=style["ec"], lw=0.8)
    colours = plt.cm.tab10.colors
    for k, b in enumerate(plan.boats):
        if b.path is None:
            continue
        c = colours[k % len(colours)]
        fp = swath_footprint(
            np.column_stack([b.path.x_m, b.path.y_m]), plan.lines.swath_m, b.path.curvature_1pm
        )
        for poly in getattr(fp, "geoms", [fp]):
            ax.fill(*poly.exterior.xy, fc=c, alpha=0.15, lw=0)
        ax.plot(
            b.path.x_m,
            b.path.y_m,
            color=c,
            lw=0.9,
            label=f"boat {b.vessel}: {b.duration_s / 60:.0f} min",
        )
    x0, y0, x1, y1 = area.area.buffer(80.0).bounds
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("east, m")
    ax.set_ylabel("north, m")
    ax.set_title(f"{len(plan.lines)} lines, makespan {plan.makespan_s / 60:.1f} min")
    ax.legend(loc="best", fontsize=8)
    fig.savefig(filename, dpi=120, bbox_inches="tight")
    plt.close(fig)
