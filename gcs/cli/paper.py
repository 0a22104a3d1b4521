"""``oceano paper FIGURE``: reproduce the paper's figures from simulated runs.

Figures live in a registry (:data:`FIGURES`, name → (help, add_arguments, run)), so more
can be added next to ``fig4``. ``fig4`` is the paper's Fig. 4: absolute position error
over time of the masked Kalman filter for three cases — all packets; 5 % of packets lost
and fed to the filter as zeros (no mask); 5 % lost and masked — plus the RMSE of each.
The trajectory comes from a small generator in this module (eq. 19 dynamics with the
project's sensor noise, 5 Hz with jittered timestamps); it will be replaced by the SITL
boat. As in the paper, the filter has no innovation gate here (with the default gate the
zeros would be rejected).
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
    """Eq. (19) boat under speed/heading control with a sawtooth heading reference."""
    import numpy as np

    k_v, k_w, alpha_max = 0.5, 1.0, 0.1
    sigma = np.array([0.5, 0.05, 0.05, 0.5, 0.05, 0.05, 0.02, 0.005])
    rng = np.random.default_rng(seed)
    ts, n_sub = 0.2, 8
    K = int(duration_s / ts)
    t = np.arange(1, K + 1) * ts + rng.uniform(-0.01, 0.01, K)
    s = np.array([0.0, 0.0, 2.0, 0.0, 0.0])  # x, y, v, θ, ω
    tc = 0.0
    truth = np.empty((K, 2))
    z = np.empty((K, 8))

    def control(s, tc):
        th_ref = math.radians(60.0) * (2.0 * ((tc / 60.0) % 1.0) - 1.0)
        e = math.atan2(math.sin(th_ref - s[3]), math.cos(th_ref - s[3]))
        vdot = min(0.3, max(-0.3, 2.0 - s[2]))
        wdot = min(alpha_max, max(-alpha_max, 0.04 * e - 0.4 * s[4]))
        # thrust u/m = vdot + k_v v and torque τ/I = wdot + k_w ω realise eq. (19)
        return vdot, wdot

    def f(s, vdot, wdot):
        return np.array([s[2] * math.cos(s[3]), s[2] * math.sin(s[3]), vdot, s[4], wdot])

    _ = (k_v, k_w)
    for k in range(K):
        h = (t[k] - tc) / n_sub
        for _i in range(n_sub):
            vdot, wdot = control(s, tc)
            k1 = f(s, vdot, wdot)
            k2 = f(s + 0.5 * h * k1, vdot, wdot)
            k3 = f(s + 0.5 * h * k2, vdot, wdot)
            k4 = f(s + h * k3, vdot, wdot)
            s = s + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            tc += h
        vdot, _w = control(s, tc)
        v, th, w = s[2], s[3], s[4]
        truth[k] = s[:2]
        z[k] = [s[0], v * math.cos(th), vdot, s[1], v * math.sin(th), v * w, th, w]
    z += rng.normal(size=z.shape) * sigma
    z[:, 6] = math.pi - np.remainder(math.pi - z[:, 6], 2 * math.pi)
    return t, truth, z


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
            if case == "all_packets" or not lost[k]:
                m = Measurement(t[k], z[k], ones)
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
    p.add_argument("--loss", type=float, default=0.05, help="fraction of packets lost (default 0.05)")
    p.add_argument("--model", choices=("paper", "drag"), default="paper",
                   help="process model: the paper's eq. (13)-(14) (default) or the drag model")


def _fig4_run(args: argparse.Namespace) -> int:
    if not 0.0 <= args.loss < 1.0 or not args.duration >= 10.0:
        print(f"oceano paper fig4: --loss={args.loss} must be in [0, 1) and "
              f"--duration={args.duration} >= 10", file=sys.stderr)
        return 2
    t, errors, rmse = fig4_data(args.duration, args.seed, args.loss, args.model)
    if args.out:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(8, 4))
        labels = {"all_packets": "all packets", "lost_as_zeros": f"{args.loss:.0%} lost, fed as zeros",
                  "lost_masked": f"{args.loss:.0%} lost, masked gain"}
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
        print(json.dumps({"figure": "fig4", "model": args.model, "seed": args.seed, "loss": args.loss,
                          "duration_s": args.duration, "rmse_m": rmse, "out": args.out}))
    else:
        for case in _CASES:
            print(f"{case:15s} rmse_m={rmse[case]:.4f}")
    return 0


#: Figure registry: name → (one-line help, add_arguments, run).
FIGURES = {
    "fig4": ("Fig. 4: position error with all packets, 5 % lost as zeros, 5 % lost masked",
             _fig4_arguments, _fig4_run),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="figure", metavar="FIGURE")
    sub.required = True
    for name, (help_, add, run_) in FIGURES.items():
        p = sub.add_parser(name, help=help_, description=help_)
        add(p)
        p.set_defaults(_figure_run=run_)


def run(args: argparse.Namespace) -> int:
    return int(args._figure_run(args))
