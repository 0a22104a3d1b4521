"""The paper's turn model, kept for comparison: a cubic Hermite fit through the key points.

The paper samples each turn from a Hermite polynomial fitted to its key points (A, C, E or
A, B, C, D, E). Here the fit is a piecewise cubic Hermite curve parameterised by the exact
arc length of the key points, matching their positions and unit tangents. It reproduces the
key points exactly but not the curve between them: its curvature jumps at the key points
(it is only G1) and its positions deviate from the clothoids by the amount recorded in
``TurnRecord.hermite_deviation_m``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from planner.pieces import PathPieces, TurnRecord


def apply_hermite(
    s_m: np.ndarray,
    x_m: np.ndarray,
    y_m: np.ndarray,
    heading_rad: np.ndarray,
    curvature_1pm: np.ndarray,
    turns: list[TurnRecord],
    pieces: PathPieces,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[TurnRecord]]:
    """Replace the exact samples inside each turn by the Hermite fit.

    Parameters
    ----------
    s_m, x_m, y_m, heading_rad, curvature_1pm : ndarray, shape (M,)
        Exact samples (``heading_rad`` unwrapped).
    turns : list of TurnRecord
    pieces : PathPieces
        The exact curve (for the tangents at the key points).

    Returns
    -------
    x_m, y_m, heading_rad, curvature_1pm : ndarray, shape (M,)
        Copies with the turn samples replaced.
    turns : list of TurnRecord
        With ``hermite_deviation_m`` set.
    """
    x, y, th, kap = x_m.copy(), y_m.copy(), heading_rad.copy(), curvature_1pm.copy()
    out: list[TurnRecord] = []
    for turn in turns:
        if turn.kind == "none":
            out.append(turn)
            continue
        names = sorted(turn.key_s_m, key=lambda nm: turn.key_s_m[nm])
        knots = np.array([turn.key_s_m[nm] for nm in names])
        pts = np.array([turn.key_points[nm] for nm in names])
        _, _, heads, _ = pieces.evaluate(knots)
        tang = np.column_stack([np.cos(heads), np.sin(heads)])
        spline = CubicHermiteSpline(knots, pts, tang, axis=0)
        m = (s_m >= knots[0]) & (s_m <= knots[-1])
        if not m.any():
            out.append(replace(turn, hermite_deviation_m=0.0))
            continue
        sm = s_m[m]
        p = spline(sm)
        d1 = spline(sm, 1)
        d2 = spline(sm, 2)
        dev = float(np.max(np.hypot(p[:, 0] - x[m], p[:, 1] - y[m])))
        speed = np.hypot(d1[:, 0], d1[:, 1])
        x[m], y[m] = p[:, 0], p[:, 1]
        raw = np.arctan2(d1[:, 1], d1[:, 0])
        th[m] = th[m] + np.angle(np.exp(1j * (raw - th[m])))
        kap[m] = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / speed**3
        out.append(replace(turn, hermite_deviation_m=dev))
    return x, y, th, kap, out
