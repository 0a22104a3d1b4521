"""The demo's plots: tracks against the planned paths, and position error over time.

:func:`plot_demo` draws them from the output folder of :func:`gcs.demo.run_demo` with
matplotlib's Agg backend (no display needed) and returns the files it wrote.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .analysis import expected_interval_s, load_path_history, load_run, lost_spans, position_error_m

if TYPE_CHECKING:
    from .config import DemoConfig


def plot_demo(cfg: DemoConfig, summary: dict) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    states, truth, gnss = load_run(cfg)
    files = []
    paths = load_path_history(cfg.out / "states.jsonl")
    xs, ys = [], []
    fig, ax = plt.subplots(figsize=(9, 5), layout="constrained")
    for i, sysid in enumerate(cfg.sysids):
        colour = f"C{i % 10}"
        for k, path in enumerate(
            paths.get(sysid, {}).values()
        ):  # every plan, under everything: grey, dashed
            ax.plot(
                path["x_m"],
                path["y_m"],
                "--",
                color="0.45",
                lw=1.0,
                zorder=1,
                label="planned path" if i == 0 and k == 0 else None,
            )
            xs.append(path["x_m"]), ys.append(path["y_m"])
        if sysid in states:  # estimate: small hollow markers, thinned so the truth shows through
            st = states[sysid]
            step = max(1, len(st["x_m"]) // 120)
            ax.plot(
                st["x_m"][::step],
                st["y_m"][::step],
                "o",
                ms=3.5,
                mfc="none",
                mew=0.6,
                color=colour,
                alpha=0.8,
                zorder=2,
                label=f"boat {sysid}: fused estimate (markers)",
            )
            xs.append(st["x_m"]), ys.append(st["y_m"])
        if sysid in truth:  # truth: a solid line on top
            ax.plot(
                truth[sysid]["x_m"],
                truth[sysid]["y_m"],
                "-",
                color=colour,
                lw=1.6,
                zorder=3,
                label=f"boat {sysid}: true track (line)",
            )
            xs.append(truth[sysid]["x_m"]), ys.append(truth[sysid]["y_m"])
    if xs:  # tight to the data: the plan and the tracks, not the whole geofence
        x, y = np.concatenate(xs), np.concatenate(ys)
        pad = 0.05 * max(np.ptp(x), np.ptp(y), 20.0)
        ax.set_xlim(x.min() - pad, x.max() + pad)
        ax.set_ylim(y.min() - pad, y.max() + pad)
        # The figure's shape follows the data's, so equal axes leave no empty bands.
        ratio = (np.ptp(y) + 2 * pad) / (np.ptp(x) + 2 * pad)
        fig.set_size_inches(9, float(np.clip(9 * ratio + 1.0, 3.5, 9)))
    ax.set_aspect("equal", adjustable="box")
    ax.grid(True, lw=0.3, color="0.85")
    ax.set_xlabel("east x (m)")
    ax.set_ylabel("north y (m)")
    ax.set_title(f"Limfjord demo: tracks of {len(cfg.sysids)} boats, local ENU frame")
    ax.legend(fontsize=7, loc="best", framealpha=0.9)
    files.append(cfg.out / "tracks.png")
    fig.savefig(files[-1], dpi=100)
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
        for start, end in lost_spans(s["t_s"], expected_interval_s(cfg, sysid)):
            ax.axvspan(start, end, color="red", alpha=0.15, lw=0)
        ax.set_ylabel(f"boat {sysid} |e| (m)")
        ax.legend(fontsize=7, loc="upper right")
    axes[-1, 0].set_xlabel(
        "boat time (s); red: samples missing (gaps over 1.5x the boat's own expected interval)"
    )
    fig.suptitle(f"Position error with {cfg.loss:.0%} packet loss (paper §5.5)")
    files.append(cfg.out / "estimation_error.png")
    fig.savefig(files[-1], dpi=120)
    plt.close(fig)
    return files
