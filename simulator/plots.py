"""Plots of a simulated run: the track against the path, speed and heading tracking.

These are the figures of the paper's §5.2 (control verification) drawn from the simulator's
own log. Matplotlib is used through its object API with the Agg canvas, so plotting never
touches global pyplot state or needs a display.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from dialect.units import compass_deg


def _get(obj: Any, name: str) -> np.ndarray:
    value = obj[name] if isinstance(obj, dict) else getattr(obj, name)
    return np.asarray(value, dtype=float)


def plot_tracking(log: Any, path: Any, out_dir: str | Path) -> list[Path]:
    """Draw ``track.png``, ``speed.png`` and ``heading.png`` into ``out_dir``.

    Parameters
    ----------
    log : BoatLog or mapping
        Needs ``t_s``, ``x_m``, ``y_m``, ``speed_mps``, ``heading_rad``,
        ``speed_ref_mps``, ``heading_ref_rad`` (arrays of equal length), e.g.
        :meth:`simulator.boat.TruthLog.boat`.
    path : ReferencePath or mapping
        Needs ``x_m``, ``y_m`` (the planned sub-waypoints).
    out_dir : path
        Created if missing.

    Returns
    -------
    list of Path
        The files written.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t = _get(log, "t_s")
    files = []

    fig = Figure(figsize=(7, 7))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.plot(_get(path, "x_m"), _get(path, "y_m"), ".", ms=2, color="0.6", label="sub-waypoints")
    ax.plot(_get(log, "x_m"), _get(log, "y_m"), "-", lw=1.2, color="C0", label="true track")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, lw=0.3)
    ax.legend(loc="best")
    ax.set_title("Track against the planned path")
    files.append(out / "track.png")
    fig.savefig(files[-1], dpi=120, bbox_inches="tight")

    fig = Figure(figsize=(9, 3.5))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.plot(t, _get(log, "speed_ref_mps"), "--", color="C1", label="reference")
    ax.plot(t, _get(log, "speed_mps"), "-", color="C0", lw=1, label="true surge speed")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("speed (m/s)")
    ax.grid(True, lw=0.3)
    ax.legend(loc="best")
    ax.set_title("Speed tracking")
    files.append(out / "speed.png")
    fig.savefig(files[-1], dpi=120, bbox_inches="tight")

    fig = Figure(figsize=(9, 3.5))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    # Shown as a compass heading (0 = north, clockwise), as on the console; the log holds ENU
    # yaw. Unwrap both the same way, then break the line where it wraps past 0°/360°.
    ref = np.unwrap(_get(log, "heading_ref_rad"))
    true = _get(log, "heading_rad")
    true = ref + np.angle(np.exp(1j * (true - ref)))

    def compass(yaw: np.ndarray) -> np.ndarray:
        deg = compass_deg(yaw)
        deg[1:][np.abs(np.diff(deg)) > 180.0] = np.nan
        return deg

    ax.plot(t, compass(ref), "--", color="C1", label="reference")
    ax.plot(t, compass(true), "-", color="C0", lw=1, label="true heading")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("hdg (compass)° (0 = north, clockwise)")
    ax.set_ylim(0, 360)
    ax.grid(True, lw=0.3)
    ax.legend(loc="best")
    ax.set_title("Heading tracking")
    files.append(out / "heading.png")
    fig.savefig(files[-1], dpi=120, bbox_inches="tight")
    return files
