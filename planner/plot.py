"""Plot a planned path like the paper's Figs. 2-3 and §5.3: map, one turn in detail, profiles.

Uses matplotlib's Agg backend (files only, no display). The map shows the geofence (water),
the legs through the waypoints, the sampled path and every turn's key points; the detail
panel labels the key points of the sharpest turn; the bottom panel shows curvature and
speed reference against arc length.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from planner.path import PlannedPath

#: What the letter of a turn's key point (``A5`` .. ``E5``: letter, waypoint index) marks.
_KEY_POINT_MEANING = {
    "A": "clothoid entry (straight ends)",
    "B": "arc entry (clothoid ends)",
    "C": "arc middle",
    "D": "arc exit (clothoid starts)",
    "E": "clothoid exit (straight starts)",
}


def _first(geofence: Any) -> Any:
    """The first polygon of a (multi)polygon: the one whose edge gets the legend's label."""
    return next(iter(getattr(geofence, "geoms", [geofence])))


def plot_path(path: PlannedPath, file: str | Path, geofence: Any = None, title: str = "") -> None:
    """Render ``path`` (and optional local-frame shapely ``geofence``) to an image file."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    fig = plt.figure(figsize=(12, 8), layout="constrained")
    grid = fig.add_gridspec(2, 2, height_ratios=[2.2, 1], width_ratios=[1.6, 1])
    ax_map = fig.add_subplot(grid[0, 0])
    ax_turn = fig.add_subplot(grid[0, 1])
    ax_prof = fig.add_subplot(grid[1, :])
    wp = path.waypoints_xy_m
    legs = np.vstack([wp, wp[:1]]) if path.closed else wp
    turns = [t for t in path.turns if t.key_points]
    for ax in (ax_map, ax_turn):
        if geofence is not None:
            for g in getattr(geofence, "geoms", [geofence]):
                xs, ys = g.exterior.xy
                ax.fill(
                    xs,
                    ys,
                    color="#e3f0fa",
                    zorder=0,
                    label="water (geofence)" if ax is ax_map else None,
                )
                for hole in g.interiors:
                    hx, hy = hole.xy
                    ax.fill(hx, hy, color="white", zorder=0)
                for k, ring in enumerate([g.exterior, *g.interiors]):  # the edge the path keeps off
                    ax.plot(
                        *ring.xy,
                        color="#5a3d1e",
                        lw=1.3,
                        zorder=1,
                        label="geofence edge"
                        if ax is ax_map and k == 0 and g is _first(geofence)
                        else None,
                    )
        ax.plot(legs[:, 0], legs[:, 1], "--", color="0.5", lw=0.8, label="legs")
        ax.plot(wp[:, 0], wp[:, 1], "ks", ms=4, label="waypoints")
        ax.plot(path.x_m, path.y_m, "-", color="C0", lw=1.4, label="planned path")
        for t in turns:
            xy = np.array(list(t.key_points.values()))
            ax.plot(
                xy[:, 0], xy[:, 1], "o", color="C3" if t.speed_lowered else "C1", ms=3.5, label=None
            )
        ax.set_aspect("equal")
        ax.set_xlabel("x east (m)")
        ax.set_ylabel("y north (m)")
    if turns:
        ax_map.plot([], [], "o", color="C1", ms=3.5, label="turn key points A-E (see detail)")
    if any(t.speed_lowered for t in turns):
        ax_map.plot([], [], "o", color="C3", ms=3.5, label="key points (lowered speed)")
    # Tight to the path: the geofence is context, not the subject; but its nearest edge is in
    # view (when no farther than the path's extent), so the margin the path keeps shows.
    extent = max(np.ptp(path.x_m), np.ptp(path.y_m), 10.0)
    pad = 0.06 * extent
    if geofence is not None:
        import shapely

        gap = float(
            shapely.LineString(np.column_stack([path.x_m, path.y_m])).distance(geofence.boundary)
        )
        pad = min(max(pad, gap + pad), extent)
    ax_map.set_xlim(path.x_m.min() - pad, path.x_m.max() + pad)
    ax_map.set_ylim(path.y_m.min() - pad, path.y_m.max() + pad)
    ax_map.legend(loc="best", fontsize=8, framealpha=0.9)
    ax_map.set_title(title or f"planned path, {path.length_m:.0f} m, {len(path)} sub-waypoints")
    if turns:
        t = max(turns, key=lambda t: abs(t.deflection_rad))
        xy = np.array(list(t.key_points.values()))
        for name, (x, y) in t.key_points.items():
            ax_turn.annotate(name, (x, y), textcoords="offset points", xytext=(4, 4), fontsize=9)
        corner = wp[t.waypoint_index]
        allxy = np.vstack([xy, corner])
        half = 0.6 * max(np.ptp(allxy[:, 0]), np.ptp(allxy[:, 1]), 5.0)
        cx, cy = 0.5 * (allxy.min(axis=0) + allxy.max(axis=0))
        ax_turn.set_xlim(cx - half, cx + half)
        ax_turn.set_ylim(cy - half, cy + half)
        ax_map.add_patch(
            Rectangle(
                (cx - half, cy - half), 2 * half, 2 * half, fill=False, ec="C3", lw=1.0, zorder=5
            )
        )
        ax_map.annotate(
            "detail →",
            (cx + half, cy + half),
            color="C3",
            fontsize=8,
            textcoords="offset points",
            xytext=(2, 2),
        )
        ax_turn.set_title(
            f"detail (red box): turn at waypoint {t.waypoint_index}, "
            f"{np.degrees(t.deflection_rad):.0f}°, {t.kind}",
            fontsize=10,
        )
        key = "\n".join(
            f"{name} = {_KEY_POINT_MEANING.get(name[:1], name)}" for name in t.key_points
        )
        ax_turn.text(
            0.02,
            0.98,
            "key points:\n" + key,
            transform=ax_turn.transAxes,
            fontsize=8,
            va="top",
            ha="left",
            bbox={"boxstyle": "round", "fc": "white", "ec": "0.7", "alpha": 0.9},
        )
    ax_prof.plot(path.s_m, path.curvature_1pm, color="C0", label="curvature (1/m)")
    ax_prof.axhline(path.limits.kappa_max_1pm(), color="C0", ls=":", lw=0.8)
    ax_prof.axhline(
        -path.limits.kappa_max_1pm(), color="C0", ls=":", lw=0.8, label="±κ_max at cruise"
    )
    ax_prof.set_xlabel("arc length s (m)")
    ax_prof.set_ylabel("curvature (1/m)")
    ax_speed = ax_prof.twinx()
    ax_speed.plot(path.s_m, path.speed_mps, color="C2", label="speed reference (m/s)")
    ax_speed.set_ylabel("speed (m/s)")
    ax_speed.set_ylim(0, 1.15 * path.limits.speed_mps)
    lines = ax_prof.get_legend_handles_labels()
    lines2 = ax_speed.get_legend_handles_labels()
    ax_prof.legend(lines[0] + lines2[0], lines[1] + lines2[1], loc="lower right", fontsize=8)
    fig.savefig(file, dpi=90)
    plt.close(fig)
