"""A ping's swath seen whole: its fliers, each sounding's depth as its neighbours give it, and the
across-track slope between them (pure numpy, for :class:`simulator.vehicle.soundings.OnboardGrid`).

*Fliers across the swath.* A sounding is rejected if it lies farther than
``max(k·σᵢ, floor_m + floor_frac·m)`` from the median ``m`` of its ping's five nearest beams: a
linear trend, a slope, passes; a spike does not; a flier that would land in a cell of its own at
the swath's edge is caught here, before any cell sees it.

*Where a sounding sits, for the fit.* A sounding's range noise moves it along its beam: deeper
and farther out together (by ``cot θ``: 0.58 m of depth per metre at 60°). A plane fitted to
such points takes that for a slope, and on a cell grazed by the outer beams extrapolates it to
the centre (0.5 m errors against a 0.03 m σ). So the gridder places each sounding by the depth
its ping's neighbouring beams give there (the median of two beams either side, a line through
the next two at the swath's ends), which holds no noise of its own; the depth stays its own.

*Across-track slopes.* Each sounding also brings its ping's local slope ``g = Δz/Δacross``
between the beams either side (the end beam and its neighbour at a swath's end), with its
weight ``1/σ_g²``, ``σ_g² = 2(σ₋² + σ₊²)/Δacross²``: neighbouring slopes share a sounding, so
each counts half and a cell is not told the slope twice.
"""

from __future__ import annotations

import numpy as np

#: The despike's window: a sounding against the median of this many neighbouring beams.
DESPIKE_BEAMS = 5


def despike(
    t: np.ndarray,
    beam: np.ndarray,
    z: np.ndarray,
    across: np.ndarray,
    sig: np.ndarray,
    ok: np.ndarray,
    reject_k: float,
    floor_m: float,
    floor_frac: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Swath despike, each sounding's depth as its ping's neighbouring beams see it, and the
    across-track slope there.

    ``t`` (ms), ``beam``, ``z`` (depth, m), ``across`` (m, + starboard), ``sig`` (1σ, m) and ``ok``
    (finite) per sounding, in any order; the flier tolerance is ``max(reject_k·σ, floor_m +
    floor_frac·median)``. Returns ``(spike, dz, g, v, du)``: which soundings lie farther than that
    from the median of their ping's five nearest beams; ``z_nb − z`` where ``z_nb`` is the depth the
    neighbours give (the median of the two beams either side; at the swath's ends the line through
    the next two), 0 where there is none; the slope ``g = Δz/Δacross`` between the beams either side
    (m/m, + deeper to starboard; at the swath's ends the end beam and the next), its weight ``v =
    1/σ_g²`` (0 next to a spike) and where it applies, ``du`` m across from the sounding.
    """
    n_all = z.size
    spike = np.zeros(n_all, dtype=bool)
    dz = np.zeros(n_all)
    g = np.zeros(n_all)
    v = np.zeros(n_all)
    du = np.zeros(n_all)
    no_slope = np.ones(n_all, dtype=bool)
    idx = np.flatnonzero(ok)
    idx = idx[np.lexsort((beam[idx], t[idx]))]
    bounds = np.flatnonzero(np.diff(t[idx])) + 1
    w = DESPIKE_BEAMS
    for group in np.split(idx, bounds):
        n = group.size
        if n < w:
            continue
        zg = z[group]
        windows = np.lib.stride_tricks.sliding_window_view(zg, w)
        start = np.clip(np.arange(n) - w // 2, 0, n - w)
        med = np.median(windows, axis=1)[start]
        tol = np.maximum(reject_k * sig[group], floor_m + floor_frac * med)
        bad = np.abs(zg - med) > tol
        spike[group] = bad
        nb = np.full(n, np.nan)
        others = np.concatenate([windows[:, :2], windows[:, 3:]], axis=1)  # centre left out
        nb[2 : n - 2] = np.median(others, axis=1)
        nb[0], nb[1] = 2.0 * zg[1] - zg[2], 0.5 * (zg[0] + zg[2])
        nb[-1], nb[-2] = 2.0 * zg[-2] - zg[-3], 0.5 * (zg[-1] + zg[-3])
        near_bad = bad | np.convolve(bad, np.ones(5), mode="same").astype(bool)
        dz[group] = np.where(near_bad | ~np.isfinite(nb), 0.0, nb - zg)
        no_slope[group] = near_bad
    # The slope between the beams either side (in the sorted order: the same ping's); at a
    # swath's end, between the end beam and the next, half a beam spacing inboard (``du``).
    # Neighbouring slopes share a sounding, so each counts half (the factor 2 in σ_g²): the
    # cell is not told the slope twice.
    if idx.size >= 3:
        zs, ts, us, ss = z[idx], t[idx], across[idx], sig[idx]
        same_prev = np.zeros(idx.size, dtype=bool)
        same_prev[1:] = ts[1:] == ts[:-1]
        same_next = np.zeros(idx.size, dtype=bool)
        same_next[:-1] = same_prev[1:]
        lo = np.arange(idx.size) - same_prev  # the beam before, or the sounding itself
        hi = np.arange(idx.size) + same_next
        da = us[hi] - us[lo]
        good = ~no_slope[idx] & (same_prev | same_next) & (da != 0)
        da = np.where(good, da, 1.0)
        g[idx] = np.where(good, (zs[hi] - zs[lo]) / da, 0.0)
        v[idx] = np.where(good, da * da / (2.0 * (ss[hi] ** 2 + ss[lo] ** 2)), 0.0)
        du[idx] = np.where(good, 0.5 * (us[hi] + us[lo]) - us, 0.0)
    return spike, dz, g, v, du


__all__ = ["DESPIKE_BEAMS", "despike"]
