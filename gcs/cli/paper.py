"""``oceano paper FIGURE``: reproduce the paper's figures from simulated runs.

Figures live in a registry (:data:`FIGURES`, name → (help, add_arguments, run)), so more
can be added next to ``fig4``. ``fig4`` is the paper's Fig. 4: absolute position error
over time of the masked Kalman filter for three cases — all packets; 5 % of packets lost
and fed to the filter as zeros (no mask); 5 % lost and masked — plus the RMSE of each.
The run is the SITL boat (simulator/) sailing the Limfjord demo mission with its own 5 Hz
sensors; the truth is its physics state. As in the paper, the filter has no innovation gate here
(with the default gate the zeros would be rejected).
"""

from __future__ import annotations

import argparse
import json
import math
import sys

COMMAND = "paper"
HELP = "Reproduce the paper's figures from simulated runs (e.g. fig4)."

_CASES = ("all_packets", "lost_as_zeros", "lost_masked")


def _trajectory(duration_s: float, seed: int):
    """The SITL boat sailing the Limfjord demo mission: its true track and its sensor readings.

    Returns ``t_s (K,)``, ``truth (K, 2)`` (local ENU m) and ``z (K, 8)`` in the estimator's
    order ``[x, vx, ax_body, y, vy, ay_body, heading, yaw_rate]``, from the boat's own 5 Hz
    sensors (GNSS, IMU, compass, gyro, with their noise). Readings a sensor did not deliver are
    NaN; the figure's cases only differ in which frames the link lost.
    """
    import numpy as np

    from planner import bundled_mission_path, load_mission
    from simulator.fleet import SimFleet

    mission = load_mission(bundled_mission_path())
    sim = SimFleet(1, mission.origin, mission=mission, seed=seed)
    order = [0, 2, 4, 1, 3, 5, 6, 7]  # dialect order -> estimator order
    ts, truth, z = [], [], []
    while sim.fleet.t_s < duration_s:
        x_true = sim.fleet.x[0, :2].copy()
        t = sim.fleet.t_s
        readings = sim.fleet.step()
        r = readings.values[0][order]
        ts.append(t)
        truth.append(x_true)
        z.append(r)
    return np.array(ts), np.array(truth), np.array(z)


def fig4_data(duration_s: float = 300.0, seed: int = 0, loss: float = 0.05, model: str = "paper"):
    """Errors of the three Fig. 4 cases.

    Returns
    -------
    t_s : ndarray, (K,)
    errors_m : dict of str to ndarray (K,)
        Absolute position error per case.
    rmse_m : dict of str to float
        RMSE of the absolute position error after a 5 s start-up.
    """
    import numpy as np

    from estimator import EstimatorConfig, Measurement, ModelConfig, VesselFilter

    t, truth, z = _trajectory(duration_s, seed)
    lost = np.random.default_rng(seed + 1).random(t.size) < loss
    lost[0] = False
    cfg = EstimatorConfig(model=ModelConfig(kind=model), gate_probability=None)
    ones = np.ones(8, dtype=bool)
    errors = {}
    for case in _CASES:
        filt = VesselFilter(cfg)
        err = np.empty(t.size)
        for k in range(t.size):
            valid = np.isfinite(z[k])  # a sensor without a reading is masked in every case
            if case == "all_packets" or not lost[k]:
                m = Measurement(t[k], np.where(valid, z[k], 0.0), valid)
            elif case == "lost_as_zeros":
                m = Measurement(t[k], np.zeros(8), ones)
            else:
                m = Measurement.lost_frame(t[k])
            filt.step(m)
            err[k] = math.hypot(filt.x[0] - truth[k, 0], filt.x[3] - truth[k, 1])
        errors[case] = err
    keep = t >= 5.0
    rmse = {c: float(np.sqrt(np.mean(e[keep] ** 2))) for c, e in errors.items()}
    return t, errors, rmse


def _fig4_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", metavar="FILE.png", help="write the figure to this PNG file")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--duration", type=float, default=300.0, help="simulated seconds (default 300)")
    p.add_argument(
        "--loss", type=float, default=0.05, help="fraction of packets lost (default 0.05)"
    )
    p.add_argument(
        "--model",
        choices=("paper", "drag"),
        default="paper",
        help="process model: the paper's eq. (13)-(14) (default) or the drag model",
    )


def _fig4_run(args: argparse.Namespace) -> int:
    if not 0.0 <= args.loss < 1.0 or not args.duration >= 10.0:
        print(
            f"oceano paper fig4: --loss={args.loss} must be in [0, 1) and "
            f"--duration={args.duration} >= 10",
            file=sys.stderr,
        )
        return 2
    t, errors, rmse = fig4_data(args.duration, args.seed, args.loss, args.model)
    if args.out:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(8, 4))
        labels = {
            "all_packets": "all packets",
            "lost_as_zeros": f"{args.loss:.0%} lost, fed as zeros",
            "lost_masked": f"{args.loss:.0%} lost, masked gain",
        }
        for case in _CASES:
            ax.plot(t, errors[case], lw=0.8, label=f"{labels[case]} (RMSE {rmse[case]:.2f} m)")
        ax.set_yscale("log")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("absolute position error (m)")
        ax.set_title(f"Fig. 4 reproduced ({args.model} model, seed {args.seed})")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(args.out, dpi=120)
        plt.close(fig)
    if args.json:
        print(
            json.dumps(
                {
                    "figure": "fig4",
                    "model": args.model,
                    "seed": args.seed,
                    "loss": args.loss,
                    "duration_s": args.duration,
                    "rmse_m": rmse,
                    "out": args.out,
                }
            )
        )
    else:
        for case in _CASES:
            print(f"{case:15s} rmse_m={rmse[case]:.4f}")
    if args.out:
        # With --json stdout stays one JSON object (which names the file too).
        print(f"wrote {args.out}", file=sys.stderr if args.json else sys.stdout)
    return 0


#: Figure registry: name → (one-line help, add_arguments, run).
FIGURES = {
    "fig4": (
        "Fig. 4: position error with all packets, 5 % lost as zeros, 5 % lost masked",
        _fig4_arguments,
        _fig4_run,
    ),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="figure", metavar="FIGURE")
    sub.required = True
    for name, (help_, add, run_) in FIGURES.items():
        # argparse %-formats help strings (for %(default)s), so a literal "5 %" must be doubled.
        p = sub.add_parser(name, help=help_.replace("%", "%%"), description=help_)
        add(p)
        p.set_defaults(_figure_run=run_)


def run(args: argparse.Namespace) -> int:
    return int(args._figure_run(args))
