"""The survey report: a coverage map (area, swaths, holidays, tracks) and its figures.

:func:`report_figures` gives the numbers (coverage %, line states, per-boat track length and lines
held, per-line cross-track statistics, the infill given and what was given up); :func:`plot_report`
draws the map to a PNG. Both read a :class:`~gcs.survey.book.SurveyBook` (a running survey, or one
restored from a state DB by ``oceano survey --report DB``).
"""

from __future__ import annotations

import numpy as np

from .book import SurveyBook


def report_figures(book: SurveyBook) -> dict:
    """Coverage %, counts of line states, per boat (track m, lines held), per line (state, %,
    cross-track)."""
    boats = {}
    for vid, track in sorted(book.tracks.items()):
        t = np.asarray(track, float).reshape(-1, 2)
        boats[str(vid)] = {
            "track_m": round(
                float(np.hypot(*np.diff(t, axis=0).T).sum()) if len(t) > 1 else 0.0, 1
            ),
            "lines": sorted(lid for lid, ln in book.book.items() if ln.vessel == vid),
            "progress": book.progress(vid),  # 0..1 of its lines' metres (SurveyBook.progress)
        }
    lines = {
        lid: {
            "state": ln.state,
            "covered_pct": round(100 * ln.covered, 1),
            "vessel": ln.vessel,
            "cross_track": {k: round(v, 2) for k, v in ln.cross_track.items()},
        }
        for lid, ln in book.book.items()
    }
    return {
        "survey": book.survey_id,
        "coverage_pct": round(100 * book.coverage(), 2),
        "counts": book.counts(),
        "complete": book.complete,
        "completion": book.completion(),  # the same, in words, with the holidays and their bound
        "holiday_pct": round(100 * book.holiday_share, 3),
        "holiday_bound_pct": round(100 * book.holiday_bound, 3),
        "holidays": len(book.holidays()),
        "holiday_m2": round(sum(g.area for g in book.holidays()), 1),
        "reallocations": book.reallocations,
        "infill": {
            **book.infill_stats,
            "given": {lid: ln.vessel for lid, ln in book.infill.items()},
        },
        "bathymetry": _bathymetry(book),
        "boats": boats,
        "lines": lines,
    }


def _bathymetry(book: SurveyBook) -> dict | None:
    """The live grid's figures (None without soundings)."""
    g = book.grid
    if g is None:
        return None
    least = g.least_depth()
    rng = g.depth_range()
    lay = g.layers()
    surv = book.surveyable(lay)
    return {
        "order": g.order.name,
        "cells": g.area_cells,
        "with_data": g.with_data,
        "compliant": g.compliant,
        "compliant_pct": round(100 * g.compliant_share(), 2),
        # the cells a sounder on the sailable water reaches, and their compliant share
        "surveyable_cells": int(surv.sum()),
        "surveyable_compliant_pct": round(100 * book.surveyable_coverage(), 2),
        "unreachable_cells": int((lay.in_area & ~surv).sum()),
        "decides_coverage": book.by_data,
        "least_depth_m": None if least is None else round(least[0], 2),
        "least_depth_xy_m": None if least is None else [round(v, 1) for v in least[1]],
        "depth_range_m": None if rng is None else [round(rng[0], 2), round(rng[1], 2)],
        "holidays": len(g.holidays()),
        "stats": dict(g.stats),
    }


def plot_report(book: SurveyBook, filename: str) -> None:
    """The coverage map of ``book`` as a PNG: area, swath footprint, holidays (red), tracks,
    lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 6))

    def fill(geom, label=None, **style):
        for poly in getattr(geom, "geoms", [geom]):
            if poly.is_empty or not hasattr(poly, "exterior"):
                continue
            ax.fill(*poly.exterior.xy, label=label, **style)
            label = None  # one legend entry a layer
            for hole in poly.interiors:
                ax.fill(*hole.xy, fc="white", ec=style.get("ec", "none"), lw=0.6)

    fill(book.area, fc="#fff6d5", ec="#b08a00", lw=0.8, label="survey area")
    fill(
        book.footprint.intersection(book.area.buffer(book.lines.swath_m)),
        fc="#3a7dc9",
        alpha=0.25,
        lw=0,
        label="covered (swath footprint)",
    )
    for k, g in enumerate(book.holidays()):
        fill(g, fc="#d62728", alpha=0.8, lw=0, label=None if k else "holidays")
    for k, (a, b) in enumerate(book.lines.xy_m):
        label = None if k else "planned lines"
        ax.plot([a[0], b[0]], [a[1], b[1]], color="0.4", lw=0.5, ls=":", label=label)
    for k, ln in enumerate(book.infill.values()):
        (a, b) = ln.xy_m
        ax.plot([a[0], b[0]], [a[1], b[1]], color="#2ca02c", lw=1.2, label=None if k else "infill")
    colours = plt.cm.tab10.colors
    for k, (vid, track) in enumerate(sorted(book.tracks.items())):
        t = np.asarray(track, float).reshape(-1, 2)
        if len(t):
            ax.plot(t[:, 0], t[:, 1], color=colours[k % len(colours)], lw=0.9, label=f"boat {vid}")
    x0, y0, x1, y1 = book.area.buffer(60.0).bounds
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("east, m")
    ax.set_ylabel("north, m")
    c = book.counts()
    ax.set_title(
        f"survey {book.survey_id}: {100 * book.coverage():.1f} % covered, "
        f"{c['done']}/{len(book.lines)} lines done, {len(book.holidays())} holidays\n"
        f"{book.completion()}",
        fontsize=10,
    )
    ax.legend(loc="best", fontsize=8, framealpha=0.9)
    fig.savefig(filename, dpi=120, bbox_inches="tight")
    plt.close(fig)


__all__ = ["plot_report", "report_figures"]
