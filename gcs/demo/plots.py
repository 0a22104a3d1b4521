"""The demo's plots: tracks against the planned paths, and position error over time.

:func:`plot_demo` draws them from the output folder of :func:`gcs.demo.run_demo` with
matplotlib's Agg backend (no display needed) and returns the files it wrote.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .analysis import load_paths, load_run, position_error_m

if TYPE_CHECKING:
    from .config import DemoConfig


def plot_demo(cfg: DemoConfig, summary: dict) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    states, truth, gnss = load_run(cfg)
    files = []
    fig, ax = plt.subplots(figsize=(8, 7))
    paths = load_paths(cfg.out / "states.jsonl")
    for i, sysid in enumerate(cfg.sysids):
        if sysid in paths:
            ax.plot(paths[sysid]["x_m"], paths[sysid]["y_m"], "k--", lw=0.8, label="planned path" if i == 0 else None)
        if sysid in truth:
            ax.plot(truth[sysid]["x_m"], truth[sysid]["y_m"], lw=1.2, label=f"boat {sysid} truth")
        if sysid in states:
            ax.plot(states[sysid]["x_m"], states[sysid]["y_m"], ".", ms=1.5, label=f"boat {sysid} fused")
    ax.set_aspect("equal")
    ax.set_xlabel("east x (m)")
    ax.set_ylabel("north y (m)")
    ax.set_title("Limfjord demo: tracks (local ENU)")
    ax.legend(fontsize=7)
    files.append(cfg.out / "tracks.png")
    fig.savefig(files[-1], dpi=120)
    plt.close(fig)

    n = len(cfg.sysids)
    fig, axes = plt.subplots(n, 1, figsize=(9, 2.6 * n), squeeze=False, sharex=True)
    for i, sysid in enumerate(cfg.sysids):
        ax = axes[i, 0]
        if sysid not in states or sysid not in truth:
            continue
        s, tr = states[sysid], truth[sysid]
        g = gnss.get(sysid)
        if g is not None and len(g["t_s"]):
            ax.plot(g["t_s"], position_error_m(g, tr), lw=0.5, color="0.7", label="raw GNSS")
        ax.plot(s["t_s"], position_error_m(s, tr), lw=0.9, label="fused (GCS)")
        ax.plot(s["t_s"], s["sigma_pos_m"], "--", lw=0.8, label="fused 1-sigma")
        gaps = np.flatnonzero(np.diff(s["t_s"]) > 0.3)
        for g in gaps:
            ax.axvspan(s["t_s"][g], s["t_s"][g + 1], color="red", alpha=0.15, lw=0)
        ax.set_ylabel(f"boat {sysid} |e| (m)")
        ax.legend(fontsize=7, loc="upper right")
    axes[-1, 0].set_xlabel("boat time (s); red: samples lost on the link")
    fig.suptitle(f"Position error with {cfg.loss:.0%} packet loss (paper §5.5)")
    files.append(cfg.out / "estimation_error.png")
    fig.savefig(files[-1], dpi=120)
    plt.close(fig)
    return files
