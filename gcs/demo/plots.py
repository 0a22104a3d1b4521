"""The demo's plots: tracks against the planned paths, and position error over time.

:func:`plot_demo` draws them from the output folder of :func:`gcs.demo.run_demo` with
matplotlib's Agg backend (no display needed) and returns the files it wrote; the two plots are
:func:`plot_tracks` and :func:`plot_errors`, each from plain arrays (what the tests feed them).
A boat dropped on purpose (the survey demo's, the summary's ``survey_drop``) is drawn up to its
drop and marked there; a boat without data gets no panel, and the figure says which were left
out. Where a boat's samples went missing is a thin light strip at the foot of its panel, in the
legend, so that it does not hide the error curves.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .analysis import (
    expected_interval_s,
    load_path_history,
    load_run,
    lost_spans,
    position_error_m,
    within_truth,
)

if TYPE_CHECKING:
    from .config import DemoConfig


def plot_demo(cfg: DemoConfig, summary: dict) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")

    states, truth, gnss = load_run(cfg)
    drop = summary.get("survey_drop") or None
    drops = {int(drop["sysid"]): float(drop["t_s"])} if drop else {}
    files = [cfg.out / "tracks.png", cfg.out / "estimation_error.png"]
    plot_tracks(
        files[0],
        cfg.sysids,
        load_path_history(cfg.out / "states.jsonl"),
        states,
        truth,
        drops,
        title=f"Limfjord demo: tracks of {len(cfg.sysids)} boat"
        + "s" * (len(cfg.sysids) != 1)
        + ", local ENU frame",
    )
    plot_errors(
        files[1],
        cfg.sysids,
        states,
        truth,
        gnss,
        {s: expected_interval_s(cfg, s) for s in cfg.sysids},
        drops,
        title=f"Position error with {cfg.loss:.0%} packet loss (paper §5.5)",
    )
    return files


def plot_tracks(
    file: Path,
    sysids: list[int],
    paths: dict[int, dict[int, dict[str, np.ndarray]]],
    states: dict[int, dict[str, np.ndarray]],
    truth: dict[int, dict[str, np.ndarray]],
    drops: dict[int, float],
    title: str = "",
):
    """``tracks.png``: every planned path (grey dashes), each boat's true track (line) and fused
    estimate (hollow markers), local ENU (m); a boat of ``drops`` (system id → simulated s) up to
    its drop, with a cross there. Returns the figure's axes' legend texts (for the tests)."""
    import matplotlib.pyplot as plt

    xs: list[np.ndarray] = []
    ys: list[np.ndarray] = []
    fig, ax = plt.subplots(figsize=(9, 5), layout="constrained")
    for i, sysid in enumerate(sysids):
        colour = f"C{i % 10}"
        until = drops.get(sysid, np.inf)
        for path in paths.get(sysid, {}).values():  # every plan, under everything
            ax.plot(
                path["x_m"],
                path["y_m"],
                "--",
                color="0.45",
                lw=1.0,
                zorder=1,
                label="planned path" if not xs else None,
            )
            xs.append(path["x_m"])
            ys.append(path["y_m"])
        dropped = f", dropped at t={until:.0f} s" if sysid in drops else ""
        if sysid in states:  # estimate: small hollow markers, thinned so the truth shows through
            st = states[sysid]
            on = np.asarray(st["t_s"]) <= until
            x, y = np.asarray(st["x_m"])[on], np.asarray(st["y_m"])[on]
            step = max(1, len(x) // 120)
            ax.plot(
                x[::step],
                y[::step],
                "o",
                ms=3.5,
                mfc="none",
                mew=0.6,
                color=colour,
                alpha=0.8,
                zorder=2,
                label=f"boat {sysid}: fused estimate (markers)",
            )
            xs.append(x)
            ys.append(y)
        if sysid in truth and len(truth[sysid]["t_s"]):  # truth: a solid line on top
            tr = truth[sysid]
            on = np.asarray(tr["t_s"]) <= until
            x, y = np.asarray(tr["x_m"])[on], np.asarray(tr["y_m"])[on]
            ax.plot(
                x, y, "-", color=colour, lw=1.6, zorder=3, label=f"boat {sysid}: true track (line)"
            )
            xs.append(x)
            ys.append(y)
            if sysid in drops and len(x):
                ax.plot(
                    x[-1:],
                    y[-1:],
                    "X",
                    ms=9,
                    color=colour,
                    mec="k",
                    zorder=4,
                    label=f"boat {sysid}{dropped} (on purpose)",
                )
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
    ax.set_title(title)
    legend = ax.legend(fontsize=7, loc="best", framealpha=0.9)
    fig.savefig(file, dpi=100)
    plt.close(fig)
    return [t.get_text() for t in legend.get_texts()]


def plot_errors(
    file: Path,
    sysids: list[int],
    states: dict[int, dict[str, np.ndarray]],
    truth: dict[int, dict[str, np.ndarray]],
    gnss: dict[int, dict[str, np.ndarray]],
    intervals_s: dict[int, float | None],
    drops: dict[int, float],
    title: str = "",
) -> dict[int, list[str]]:
    """``estimation_error.png``: a panel per boat with data (fused and raw GNSS error against
    the truth, the fused 1σ, where samples went missing); a dropped boat's up to its drop. The
    boats without data get no panel and the figure names them. Returns each panel's legend
    texts by system id (for the tests)."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    shown = [s for s in sysids if s in states and s in truth and len(truth[s]["t_s"])]
    left_out = [s for s in sysids if s not in shown]
    n = max(1, len(shown))
    fig, axes = plt.subplots(
        n, 1, figsize=(9, 2.6 * n), squeeze=False, sharex=True, layout="constrained"
    )
    legends: dict[int, list[str]] = {}
    for ax, sysid in zip(axes[:, 0], shown):
        tr = truth[sysid]
        s = within_truth(states[sysid], tr)
        g = gnss.get(sysid)
        if g is not None and len(g["t_s"]):
            g = within_truth(g, tr)
            ax.plot(g["t_s"], position_error_m(g, tr), lw=0.5, color="0.7", label="raw GNSS")
        ax.plot(s["t_s"], position_error_m(s, tr), lw=0.9, label="fused (GCS)")
        ax.plot(s["t_s"], s["sigma_pos_m"], "--", lw=0.8, label="fused 1-sigma")
        spans = lost_spans(s["t_s"], intervals_s.get(sysid))
        for start, end in spans:  # a thin strip at the foot: where, not how much
            ax.axvspan(start, end, ymin=0.0, ymax=0.05, color="#d62728", alpha=0.45, lw=0)
        handles, labels = ax.get_legend_handles_labels()
        if spans:
            handles.append(Patch(color="#d62728", alpha=0.45, lw=0))
            labels.append(f"samples missing ({len(spans)} gaps)")
        if sysid in drops:
            handles.append(ax.axvline(drops[sysid], color="k", lw=0.9, ls=":"))
            labels.append(f"dropped on purpose at t={drops[sysid]:.0f} s")
        ax.set_ylabel(f"boat {sysid} |e| (m)")
        ax.set_ylim(bottom=0.0)
        legend = ax.legend(handles, labels, fontsize=7, loc="upper right", framealpha=0.9)
        legends[sysid] = [t.get_text() for t in legend.get_texts()]
    axes[-1, 0].set_xlabel(
        "boat time (s); red strip: samples missing (gaps over 1.5x the boat's own expected "
        "interval)"
    )
    note = (
        f"; no data for boat{'s' if len(left_out) > 1 else ''} "
        f"{', '.join(str(s) for s in left_out)}: no panel"
        if left_out
        else ""
    )
    fig.suptitle(title + note)
    fig.savefig(file, dpi=120)
    plt.close(fig)
    return legends
