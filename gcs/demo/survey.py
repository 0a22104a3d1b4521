"""``oceano demo --survey``: the bundled Limfjord survey area, shared by the demo's boats, one
dropped.

The GCS gets a ``[survey]`` table (the bundled ``limfjord`` area, every demo boat) and a state DB
instead of missions. Its lines are spaced for the boats' sonar over the prior chart, as a
hydrographer plans them (:func:`planning_swath_m`): the swath a 120° multibeam covers over the
:data:`PLANNING_DEPTH_QUANTILE` shallow quantile of the seabed's depth over the area (the seabed
file is the chart the operator has), less the transducer's draft, with :data:`OVERLAP` of it shared
by neighbouring lines, the margin for the boats' cross-track error; the shallower rest (a shoal)
leaves holidays that the desk infills. The last boat runs in a process of its own (``sim_drop``),
stopped once the survey is :data:`DROP_AT` covered: the GCS sees it lost and gives its lines to the
others. The survey's progress is read from the GCS's state DB (its survey record, what a restarted
GCS would resume from); the run ends when the survey is settled
(:attr:`gcs.survey.book.SurveyBook.settled`): complete (every line done, or the holidays below the
stated bound, ``1 - target_coverage`` of the surveyable cells), or nothing a boat can reach left
to sail, and the end says which (:meth:`~gcs.survey.book.SurveyBook.completion`). The dropped boat
is said to be dropped on purpose, with the time and its progress then (:attr:`SurveyWatch.drop`,
the summary's ``survey_drop``), and the progress shown is each boat's over its work, which a new
route does not reset. At the end
:func:`write_report` writes the coverage map (``survey.png``) and the figures (``survey.json``) of
the final record.
"""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

from .config import DemoConfig

SURVEY_ID = "demo"
#: The dropped boat's process is stopped once this fraction of the area is covered.
DROP_AT = 0.5
#: How long a boat is lost before its lines move, simulated s: the demo's boats share one loaded
#: machine with everything else, and short silences are not drop-outs.
REALLOCATE_AFTER_S = 120.0
#: Lines are planned for the swath over this quantile of the area's depth (m): 5 % of the area is
#: shallower (a shoal's flanks), and gets infill; planning for the shoal's top would double the
#: lines everywhere else.
PLANNING_DEPTH_QUANTILE = 0.05
#: Neighbouring swaths share this fraction: (swath - spacing) / 2 ≈ 2.4 m a side at 7 m, about
#: twice the boats' cross-track RMS on a line.
OVERLAP = 0.2
#: The survey's routes are sent as sub-waypoints this far apart (the GCS's ``[planner]
#: spacing_m``; 2 m for the missions): a survey route is long straight lines, and over the demo's
#: 9600 baud radio its uplink (5 B a point) is what the boats wait for; at 5 m a turn of 8 m
#: radius is flown within 0.4 m of its arc, and the lines are straight.
PATH_SPACING_M = 5.0
#: Without sonars (``DemoConfig.sonar`` False) the survey is judged by the tracks: lines for a
#: constant 40 m swath, a lost boat's lines moved after 30 s.
TRACK_SWATH_M, TRACK_OVERLAP, TRACK_REALLOCATE_AFTER_S = 40.0, 0.1, 30.0
#: The planning grid's step over the area, m (the live grid's cell).
PLANNING_STEP_M = 5.0


def planning_swath_m(cfg: DemoConfig) -> tuple[float, float]:
    """The survey's swath (m) and the planning depth (m) it is computed for: the boats' multibeam
    (:class:`simulator.sonar.SonarSpec`'s swath angle and draft) over the seabed's
    :data:`PLANNING_DEPTH_QUANTILE` depth over the survey area."""
    import numpy as np
    import shapely

    from gcs.core import CoreConfig
    from planner.survey_area import swath_from_depth_m
    from planner.survey_io import load_area
    from simulator.sonar import SonarSpec

    from .bathymetry import seabed_of

    origin = CoreConfig().origin  # the demo's GCS config keeps the core's origin
    area = load_area(cfg.area, origin).area
    x0, y0, x1, y1 = area.bounds
    gx, gy = np.meshgrid(
        np.arange(x0, x1, PLANNING_STEP_M) + 0.5 * PLANNING_STEP_M,
        np.arange(y0, y1, PLANNING_STEP_M) + 0.5 * PLANNING_STEP_M,
    )
    inside = shapely.contains_xy(area, gx, gy)
    depth = seabed_of(cfg, origin).depth_m(gx[inside], gy[inside])
    depth = depth[np.isfinite(depth)]
    spec = SonarSpec()
    plan_depth = float(np.quantile(depth, PLANNING_DEPTH_QUANTILE))
    return swath_from_depth_m(max(plan_depth - spec.draft_m, 0.5), spec.swath_rad), plan_depth


def gcs_config_lines(cfg: DemoConfig) -> tuple[list[str], list[str]]:
    """The GCS config's survey part: its top-level keys (a state DB) and its ``[survey]`` table."""
    vessels = ", ".join(str(v) for v in range(1, cfg.boats + 1))
    if not cfg.sonar:  # the tracks with a constant swath judge it (no depth slot: gcs.demo.run)
        swath_m, overlap, wait = TRACK_SWATH_M, TRACK_OVERLAP, TRACK_REALLOCATE_AFTER_S
    else:
        swath_m, overlap, wait = planning_swath_m(cfg)[0], OVERLAP, REALLOCATE_AFTER_S
    return (
        ['state_db = "gcs.db"'],
        [
            "[survey]",
            f"area = {json.dumps(str(cfg.area))}",
            f"vessels = [{vessels}]",
            f'id = "{SURVEY_ID}"',
            f"swath_m = {swath_m:.2f}",
            f"overlap = {overlap}",
            'policy = "auto"',
            f"reallocate_after_s = {wait}",
            "",
        ],
    )


def read_book(out: Path):
    """The survey as the GCS last stored it (None before the first record)."""
    from gcs.errors import SurveyError
    from gcs.survey import from_record

    db = out / "gcs.db"
    if not db.exists():
        return None
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=1.0)
        try:
            row = con.execute("SELECT doc FROM survey WHERE id = ?", (SURVEY_ID,)).fetchone()
        finally:
            con.close()
        return None if row is None else from_record(json.loads(row[0]))
    except (sqlite3.Error, ValueError, SurveyError):
        return None  # the GCS is writing it, or has not made the table yet: next time


class SurveyWatch:
    """Reads the survey's record now and then; drops the last boat at :data:`DROP_AT` coverage.

    Keeps what the end of the run tells of it: each boat's progress over its work
    (:meth:`gcs.survey.book.SurveyBook.progress`; the dropped boat's as it was when dropped), and
    :attr:`drop` (the dropped boat, the simulated s and the progress at its drop, whether its lines
    went to the others since).
    """

    def __init__(self, cfg: DemoConfig, procs, log) -> None:
        self.cfg, self.procs, self.log = cfg, procs, log
        self.dropped = False
        self.coverage = 0.0
        self.complete = False
        #: Complete, or nothing a boat can reach left to sail (SurveyBook.settled): the run ends.
        self.settled = False
        self.completion = ""
        self.progress: dict[int, float] = {}
        self.drop: dict | None = None

    def poll(self, sim_t_s: float = 0.0) -> bool:
        """Whether the survey is settled (complete, or nothing left a boat can reach), at the
        boats' time ``sim_t_s`` (simulated s)."""
        book = read_book(self.cfg.out)
        if book is None:
            return False
        self.coverage, self.complete, self.settled = book.coverage(), book.complete, book.settled
        self.completion = book.completion()
        gone = self.cfg.boats
        for v in range(1, self.cfg.boats + 1):
            p = book.progress(v)
            if p is not None and not (self.dropped and v == gone):
                self.progress[v] = p
        if self.drop is not None and not self.drop["reallocated"]:
            self.drop["reallocated"] = gone not in book.boats
        if not self.dropped and self.coverage >= DROP_AT:
            self.dropped = True
            self.drop = {
                "sysid": gone,
                "t_s": round(sim_t_s, 1),
                "progress": self.progress.get(gone),
                "coverage": round(self.coverage, 4),
                "reallocated": False,
            }
            self.log(f"survey {100 * self.coverage:.0f} % covered: dropping boat {gone} on purpose")
            self.procs.stop("sim_drop")
        return self.settled


def write_report(cfg: DemoConfig, log) -> dict | None:
    """``survey.png`` and ``survey.json`` of the final record in ``cfg.out``; the figures, or
    None."""
    from gcs.survey.report import plot_report, report_figures

    book = read_book(cfg.out)
    if book is None:
        log("survey: no record in the state DB")
        return None
    fig = report_figures(book)
    (cfg.out / "survey.json").write_text(json.dumps(fig, indent=1))
    try:
        plot_report(book, str(cfg.out / "survey.png"))
    except Exception as exc:  # a plot is a convenience
        log(f"survey plot failed: {exc}")
    from .bathymetry import write_bathymetry

    try:
        fig["bathymetry"] = write_bathymetry(cfg, book, log)
    except Exception as exc:  # the coverage report stands without the chart
        log(f"bathymetry: not written: {exc}")
    c = fig["counts"]
    log(
        f"survey: {fig['coverage_pct']:.2f} % covered, {c['done']} of {len(book.lines)} lines "
        f"done, {fig['holidays']} holidays, {fig['reallocations']} allocations; report "
        f"{cfg.out / 'survey.png'}"
    )
    return fig


__all__ = [
    "DROP_AT",
    "OVERLAP",
    "PATH_SPACING_M",
    "PLANNING_DEPTH_QUANTILE",
    "SURVEY_ID",
    "SurveyWatch",
    "gcs_config_lines",
    "planning_swath_m",
    "read_book",
    "write_report",
]
