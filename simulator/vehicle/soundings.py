"""What a boat does with its soundings: logs every one, grids them on board, reports closed cells.

A multibeam pings hundreds of soundings a second, far past a 9.6 kbps radio, so the boat does
what survey vessels do: it **logs every sounding at full rate** (:class:`SoundingLog`, merged
into the final chart after recovery), **grids them on board** into the survey's lattice
(:class:`OnboardGrid`, :func:`dialect.soundings.cell_of`) and sends each cell's summary once the
boat has left it (:class:`DepthReporter` → :class:`dialect.soundings.DepthReport`). Sans-IO: the
log writes to a binary file object its owner opened; nothing here opens a file but the reader.

A sounding's place is where the **boat believes** it is: its own navigation position and heading
(local ENU, ENU yaw) with the beam's slant range and across-track angle (:func:`georeference`):
``across = r·sin θ``, east ``x + across·sin ψ``, north ``y − across·cos ψ`` (starboard of
heading ψ), depth ``r·cos θ + draft`` (m, positive down). The GCS's merge after recovery takes
the same records and puts its fused track in place of the boat's pose.

The log (:mod:`simulator.vehicle.soundlog`: its format, writer and reader) is re-exported here.

On-board gridding
-----------------
Per open cell the grid keeps the weighted sums of a local quadratic fit (weights ``w = 1/σ²``
from the sounder's noise model, coordinates about the cell's centre, depths about a reference)
and of the across-track slopes its pings measured there (below), the accepted hits, their min
and max, and per error common to a ping's beams the double sum that states its share of the
cell's σ (below). These are additions: a ping updates all its cells at once.

*Fliers.* First across the swath (:func:`simulator.vehicle.swath.despike`: against the median of the
ping's five nearest beams, ``max(k·σᵢ, floor_m + floor_frac·m)``). Then in the cell: its first
``seed_hits`` soundings are held back; their median ``m`` and MAD-scaled spread ``s = 1.4826·MAD``
seed the cell, and a sounding is accepted if ``|z − m| ≤ max(k·max(s, σᵢ), floor_m + floor_frac·m)``
(``k`` = 3, floor 0.1 m + 3 % of depth). After the seed, each new sounding is tested the same way
against the cell's running weighted mean and spread (which carries the cell's real slope). Gross
errors of 20 % of depth and more fail the floor. A sounding is placed, for the fit, by the depth its
ping's neighbouring beams give there (:mod:`simulator.vehicle.swath`: its range noise would move it
along its beam and fake a slope); its depth stays its own.


*Closing.* A cell closes when no sounding has touched it for ``idle_s`` (the boat has passed:
at 2 m/s it is 4 m on), or has been open ``max_open_s`` (a boat holding station still reports),
or when the cap ``max_open_cells`` forces out the least recently touched one.

*The summary.* The depth at the cell's centre from a weighted least-squares quadratic ``z = a + gₓx
+ g_y y + kₓx² + k_y y²``: ``depth_m = a``. A plane gives a cell's mean depth, which on a curved
bottom differs from its centre's by ``∇²d·c²/24`` (0.03 m on the Limfjord channel's walls at 5 m
cells, 10 σ of a well-covered plane fit); the curvatures take that out. Priors hold what the
soundings cannot see (below). *Across-track slopes*: a cell the swath's edge grazes holds one or two
beams' lines of soundings, which say nothing of the slope across them, and a prior held at 0
extrapolates a 0.27 m/m wall 2.5 m to the centre wrong by 0.7 m. So each sounding also brings its
ping's local slope ``g`` between the beams either side (:mod:`simulator.vehicle.swath`), as an
observation of the fit's slope along the starboard direction at where it was measured (rows ``[0,
sₑ, sₙ, 2x·sₑ, 2y·sₙ]``), weight ``1/σ_g²``.


*Priors: along track learnt from the boat's own cells, across track fixed.* A cell the swath
grazes at a line's end holds soundings along one edge only; its centre is extrapolated 2.5 m
along track by the slope the prior allows (and 6.25 m² by the curvature): a fixed prior wide
enough for any water states σ ≈ 0.26 m there against errors of 0.03 m. Along track the prior
is therefore learnt (empirical Bayes) from the boat's **well-covered** cells (the data hold
their slopes and curvatures to half the floor, 1σ), once ``prior_min_cells`` have closed: the
RMS of their along-track slopes (m/m) and the running **maximum** of their along-track
curvatures (1/m: heavy-tailed, nil on the flats and 0.016 /m on a wall's shoulder, where an RMS
of 0.005 would be 3× too tight). A cell's along-track axis is the minor axis of its soundings'
``Σw·s sᵀ`` (``s`` starboard). *Across track* the prior stays at the caps ``slope_prior``
(0.2 m/m) and ``curvature_prior`` (0.02 /m): the pings' own slopes see the slope there, and what
they miss (the outermost beam grazing a wall, no beam pair in the cell) is the heavy tail, a
0.29 m/m wall among 0.05 m/m flats, that a learnt RMS would state 0.55 m off at σ 0.14 m (and
0.2, not 0.1: 0.1 shrinks those walls toward the flat). Learnt values are clipped to ``[cap/10,
cap]``; the per-ENU-axis curvature's variance weighs the along- and across-track ones by the
axis's components squared. On ``tests/simulator/test_honest_sigma.py``'s runs: along-track slopes
0.04 m/m RMS, curvatures to 0.014 /m; line ends' σ 0.26 → 0.12–0.2 m; the live grid's RMS
error/σ 0.74 → 0.91 (7 lines), 0.83 → 0.87 (12); the boat's grazed cells' error/σ 1.58 → 0.95.

*Its σ* is the fit's and the ping's: ``σ² = [N⁻¹]₀₀ · max(1, χ²/(n − 5)) + Σ_e σ_e² [N⁻¹ M_e
N⁻¹]₀₀``. The first term is the sounder's own noise, independent per beam and ping (scaled up
where the residuals exceed it). The second is what no number of soundings averages away: the
errors common to a ping's beams (heave, roll, sound speed: :meth:`SonarSpec.ping_factors`,
:meth:`SonarSpec.ping_sigmas`, each a Gauss–Markov process of correlation time ``τ_e``) and the
boat's own horizontal error times the fitted slope (``horizontal_sigma_m``, ``τ`` =
``horizontal_tau_s``: S-44's THU seen as depth). The fit is linear, so a ping's error ``e_p``
moves the normal equations' right side by ``C_p·e_p`` (``C_p`` the ping's ``Σ w f X`` over its
soundings in the cell, ``f`` the error's factor); with ``M_e = Σ_p Σ_q exp(−|t_p − t_q|/τ_e)
C_p C_qᵀ``, summed as the pings come, the depth's variance is ``σ_e²[N⁻¹ M_e N⁻¹]₀₀``: the
*effective number of independent pings* in the cell, not of soundings. On the stock sounder
over 10 m a well-covered cell is about 0.025 m (3 cm of heave seen for the 2.5 s a boat at
2 m/s takes over a 5 m cell), where the sounder alone would say 1–2 mm.

Bounded memory: the open cells' arrays are preallocated (``max_open_cells``), the reporter's
queue is capped (``max_pending``), the log's buffer is one chunk.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable

import numpy as np

from dialect.soundings import (
    CELL_INDEX_MAX,
    DEFAULT_CELL_M,
    CellSummary,
    DepthReport,
    combine_summaries,
)
from simulator.errors import SimulatorParameterError
from simulator.sonar import SonarSpec

from .soundlog import (
    MAGIC,
    SOUNDING_DTYPE,
    VERSION,
    SoundingLog,
    georeference,
    ping_records,
    read_sounding_log,
)
from .swath import despike

SigmaModel = Callable[[np.ndarray, np.ndarray], np.ndarray]


# --- on-board gridding -------------------------------------------------------------------------

# Columns of the per-cell sums (x, y about the cell centre; z about the cell's reference): for
# the soundings (weight w = 1/σ², basis b = [1, x, y, x², y²]) the distinct entries of Σw·bbᵀ,
# Σw·dz·b and Σw·dz²; for the across-track slope pseudo-observations g (weight v = 1/σ_g², rows
# h = [sₑ, sₙ, 2x·sₑ, 2y·sₙ] on β's slopes and curvatures, (sₑ, sₙ) starboard) the distinct
# entries of Σv·hhᵀ and Σv·g·h; and Σw·[sₑ², sₑsₙ, sₙ²] (the cell's across-track axis, for the
# prior). Each sum is a product of two of a sounding's features
# ``F = [1, x, y, x², y², dz, h₁, h₂, h₃, h₄, g, f_roll, f_sound]`` and its w or v.
_SW, _SZ, _SZZ, _VH, _VG, _ST, _COLS = 0, 15, 20, 21, 31, 35, 38
_UPPER5 = [(i, j) for i in range(5) for j in range(i, 5)]
_UPPER4 = [(i, j) for i in range(4) for j in range(i, 4)]
_PAIRS = (
    [(i, j, 0) for i, j in _UPPER5]
    + [(5, j, 0) for j in range(5)]
    + [(5, 5, 0)]
    + [(6 + i, 6 + j, 1) for i, j in _UPPER4]
    + [(10, 6 + j, 1) for j in range(4)]
    + [(6, 6, 0), (6, 7, 0), (7, 7, 0)]
    # then each ping's response to its common errors (see _ping_update): the roll's and the
    # sound speed's factors on the soundings, and the slopes (roll tilts them); not kept
    + [(11, j, 0) for j in range(5)]
    + [(12, j, 0) for j in range(5)]
    + [(0, 6 + j, 1) for j in range(4)]
)
_PI, _PJ, _PK = (np.array(c) for c in zip(*_PAIRS))
# The full normal matrices from their distinct entries.
_A_IDX = np.array([[_UPPER5.index((min(i, j), max(i, j))) for j in range(5)] for i in range(5)])
_P_IDX = _VH + np.array(
    [[_UPPER4.index((min(i, j), max(i, j))) for j in range(4)] for i in range(4)]
)
#: The errors common to a ping's beams, as the gridder tracks them: heave, roll, sound speed
#: (:meth:`SonarSpec.ping_sigmas`) and the boat's horizontal position error.
_HEAVE, _ROLL, _SOUND, _HORIZ = range(4)
# Their responses C (4 × 5) in a (cell, ping)'s sums: Σw·b (the first row of Σw·bbᵀ) for heave
# and the horizontal error, Σw·f_roll·b (plus Σv·h on the slopes), Σw·f_sound·b.
_C_IDX = np.concatenate([np.arange(5), _COLS + np.arange(10), np.arange(5)])
# Per-sounding inputs held in a cell's seed: z, x, y, σ, t, roll and sound-speed factors, sₑ, sₙ,
# the across-track slope g, its weight v and where across it applies (du).
_IN = 12


class OnboardGrid:
    """The boat's running grid of its soundings on the survey lattice (see the module docstring).

    Parameters
    ----------
    cell_m : float
        The lattice's cell size (m), from the survey plan.
    sigma_model : callable
        ``σ_m = sigma_model(depth_m, angle_rad)``: a sounding's own 1σ depth noise (the sounder's
        spec, e.g. :meth:`SonarSpec.sigma_m`); ``spec``'s when not given.
    spec : SonarSpec, optional
        The sounder, for the errors common to a ping's beams (:meth:`SonarSpec.ping_factors`,
        :meth:`SonarSpec.ping_sigmas`); the stock :class:`SonarSpec` when not given.
    idle_s, max_open_s : float
        Close a cell untouched this long / open this long (s).
    max_open_cells : int
        Cap on open cells; beyond it the least recently touched is closed early.
    seed_hits : int
        Soundings held back to seed a cell's flier test.
    reject_k, floor_m, floor_frac : float
        The flier test: reject beyond ``max(k·max(spread, σᵢ), floor_m + floor_frac·depth)``.
    slope_prior : float
        1σ of the fit's slopes before the soundings (m/m): across track, and the cap of the
        learnt along-track prior (the prior itself until it is learnt, or without
        ``empirical_prior``).
    curvature_prior : float
        1σ of the fit's curvatures ``kₓ``, ``k_y`` (``z = a + gₓx + g_y y + kₓx² + k_y y²``,
        ``kₓ = ½ ∂²d/∂x²``) before the soundings (1/m), as ``slope_prior`` is.
    empirical_prior : bool
        Learn the along-track slope and curvature prior from the well-covered cells (module
        docstring); across track the caps.
    prior_min_cells : int
        The well-covered cells the learnt prior needs before it is used.
    horizontal_sigma_m, horizontal_tau_s : float
        The boat's own 1σ horizontal position error (m) and its correlation time (s): a slope
        turns it into depth error. The owner may update :attr:`horizontal_sigma_m` as its
        navigation filter's σ changes; a cell uses the value when it closes.
    """

    def __init__(
        self,
        cell_m: float = DEFAULT_CELL_M,
        sigma_model: SigmaModel | None = None,
        *,
        spec: SonarSpec | None = None,
        idle_s: float = 2.0,
        max_open_s: float = 30.0,
        max_open_cells: int = 1024,
        seed_hits: int = 6,
        reject_k: float = 3.0,
        floor_m: float = 0.1,
        floor_frac: float = 0.03,
        slope_prior: float = 0.2,
        curvature_prior: float = 0.02,
        empirical_prior: bool = True,
        prior_min_cells: int = 10,
        horizontal_sigma_m: float = 0.0,
        horizontal_tau_s: float = 5.0,
    ) -> None:
        if not cell_m > 0:
            raise SimulatorParameterError(f"cell_m = {cell_m!r}: must be > 0")
        if not (idle_s > 0 and max_open_s >= idle_s):
            raise SimulatorParameterError(
                f"idle_s = {idle_s!r}, max_open_s = {max_open_s!r}: need 0 < idle_s <= max_open_s"
            )
        if max_open_cells < 16:
            raise SimulatorParameterError(f"max_open_cells = {max_open_cells!r}: must be >= 16")
        if seed_hits < 1:
            raise SimulatorParameterError(f"seed_hits = {seed_hits!r}: must be >= 1")
        if not slope_prior > 0:
            raise SimulatorParameterError(f"slope_prior = {slope_prior!r}: must be > 0")
        if not curvature_prior > 0:
            raise SimulatorParameterError(f"curvature_prior = {curvature_prior!r}: must be > 0")
        if prior_min_cells < 1:
            raise SimulatorParameterError(f"prior_min_cells = {prior_min_cells!r}: must be >= 1")
        if not (horizontal_sigma_m >= 0 and horizontal_tau_s > 0):
            raise SimulatorParameterError(
                f"horizontal_sigma_m = {horizontal_sigma_m!r}, horizontal_tau_s = "
                f"{horizontal_tau_s!r}: need σ >= 0 and τ > 0"
            )
        self.cell_m = float(cell_m)
        self.spec = SonarSpec() if spec is None else spec
        self.sigma_model: SigmaModel = self.spec.sigma_m if sigma_model is None else sigma_model
        self.horizontal_sigma_m = float(horizontal_sigma_m)
        self.horizontal_tau_s = float(horizontal_tau_s)
        sig, tau = self.spec.ping_sigmas()
        self._ping_sig = sig
        self._tau = np.append(tau, self.horizontal_tau_s)
        self.idle_ms = int(round(idle_s * 1000))
        self.max_open_ms = int(round(max_open_s * 1000))
        self.reject_k = reject_k
        self.floor_m = floor_m
        self.floor_frac = floor_frac
        self._flier_test = (reject_k, floor_m, floor_frac)
        # The prior's bounds (1σ: slopes m/m, curvatures 1/m) and its learnt second moments.
        self._prior_cap = np.array([slope_prior, curvature_prior])
        self._prior_floor = 0.1 * self._prior_cap
        self.empirical_prior = bool(empirical_prior)
        self.prior_min_cells = int(prior_min_cells)
        self._prior_n = 0  # well-covered cells seen
        self._prior_gg = 0.0  # their Σ (along-track slope)², (m/m)²
        self._prior_kmax = 0.0  # their max |along-track curvature|, 1/m
        c = max_open_cells
        self._slot_of: dict[tuple[int, int], int] = {}
        self._free = list(range(c - 1, -1, -1))
        self._ij = np.zeros((c, 2), dtype=np.int64)
        self._active = np.zeros(c, dtype=bool)
        self._settled = np.zeros(c, dtype=bool)
        self._zref = np.zeros(c)
        self._acc = np.zeros((c, _COLS))
        self._n = np.zeros(c, dtype=np.int64)
        # Per common error: Σ_p Σ_q ρ^|t_p − t_q| C_p C_qᵀ and its running Σ_q ρ^(t − t_q) C_q,
        # C_p being ping p's response in the normal equations (see _common_var).
        self._pm = np.zeros((c, 4, 5, 5))
        self._pd = np.zeros((c, 4, 5))
        self._ping_ms = np.zeros(c, dtype=np.int64)  # the cell's last ping
        self._zmin = np.full(c, np.inf)
        self._zmax = np.full(c, -np.inf)
        self._first_ms = np.zeros(c, dtype=np.int64)
        self._last_ms = np.zeros(c, dtype=np.int64)
        self._seed = np.zeros((c, seed_hits, _IN))
        self._seed_n = np.zeros(c, dtype=np.int64)
        self._forced: list[CellSummary] = []
        self.nadir_m = math.nan
        self.nadir_t_ms: int | None = None
        self.soundings = 0  # taken in
        self.accepted = 0
        self.rejected = 0
        self.off_lattice = 0
        self.closed = 0
        self.forced = 0

    @property
    def open_cells(self) -> int:
        """How many cells are open."""
        return len(self._slot_of)

    # -- intake ----------------------------------------------------------------------------------

    def add(self, records: np.ndarray) -> None:
        """Take soundings (:data:`SOUNDING_DTYPE` records, the boat's own pose in them)."""
        if records.size == 0:
            return
        rng_m = records["range_m"].astype(float)
        ang = records["angle_rad"].astype(float)
        heading = records["heading_rad"].astype(float)
        x, y, _ = georeference(rng_m, ang, records["x_m"], records["y_m"], heading)
        z = records["depth_m"].astype(float)
        t = records["t_ms"].astype(np.int64)
        ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(z)
        self.soundings += int(ok.sum())
        sig = np.asarray(self.sigma_model(z, ang), dtype=float)
        spike, dz, g, v, du = despike(
            t, records["beam"], z, rng_m * np.sin(ang), sig, ok, *self._flier_test
        )
        self.rejected += int(spike.sum())
        # Place each sounding by its neighbours' depth: its own noise would move it along its beam.
        shift = dz * np.tan(ang)
        se, sn = np.sin(heading), -np.cos(heading)  # starboard, ENU
        x = x + shift * se
        y = y + shift * sn
        self._update_nadir(t[ok], z[ok], ang[ok])
        c = self.cell_m
        ci = np.floor(x / c)
        cj = np.floor(y / c)
        on = ok & (np.abs(ci) <= CELL_INDEX_MAX) & (np.abs(cj) <= CELL_INDEX_MAX)
        self.off_lattice += int((ok & ~on).sum())
        on &= ~spike
        if not on.any():
            return
        ci, cj = ci[on].astype(np.int64), cj[on].astype(np.int64)
        factors = self.spec.ping_factors(z[on], ang[on])
        rows = np.column_stack(
            [z[on], x[on] - (ci + 0.5) * c, y[on] - (cj + 0.5) * c, sig[on], t[on],
             factors[:, 1], factors[:, 2], se[on], sn[on], g[on], v[on], du[on]]
        )  # fmt: skip
        t = t[on]
        key = (ci + 65_536) * 262_144 + (cj + 65_536)
        _, first, inv = np.unique(key, return_index=True, return_inverse=True)
        slots = np.array(
            [self._slot(int(ci[k]), int(cj[k]), int(t[k])) for k in first], dtype=np.int64
        )
        slot = slots[inv]
        np.maximum.at(self._last_ms, slot, t)
        settled = self._settled[slot]
        take_s: list[np.ndarray] = []
        take_r: list[np.ndarray] = []
        if settled.any():
            s = slot[settled]
            r = rows[settled]
            mean, spread = self._mean_spread(s)
            tol = np.maximum(
                self.reject_k * np.maximum(spread, r[:, 3]), self.floor_m + self.floor_frac * mean
            )
            keep = np.abs(r[:, 0] - mean) <= tol
            self.rejected += int((~keep).sum())
            take_s.append(s[keep])
            take_r.append(r[keep])
        if not settled.all():
            for s in np.unique(slot[~settled]):
                kept = self._seed_more(int(s), rows[slot == s])
                if kept is not None:
                    take_s.append(np.full(len(kept), s))
                    take_r.append(kept)
        if take_s:  # one intake for the whole call
            self._accumulate(np.concatenate(take_s), np.concatenate(take_r))

    def _update_nadir(self, t: np.ndarray, z: np.ndarray, ang: np.ndarray) -> None:
        if t.size == 0:
            return
        latest = t == t.max()
        k = int(np.argmin(np.where(latest, np.abs(ang), np.inf)))
        if self.nadir_t_ms is None or int(t[k]) >= self.nadir_t_ms:
            self.nadir_m = float(z[k])
            self.nadir_t_ms = int(t[k])

    def _slot(self, i: int, j: int, t_ms: int) -> int:
        s = self._slot_of.get((i, j))
        if s is not None:
            return s
        if not self._free:
            active = np.flatnonzero(self._active)
            oldest = int(active[np.argmin(self._last_ms[active])])
            self._forced.extend(self._close(np.array([oldest])))
            self.forced += 1
        s = self._free.pop()
        self._slot_of[(i, j)] = s
        self._ij[s] = (i, j)
        self._active[s] = True
        self._settled[s] = False
        self._acc[s] = 0.0
        self._n[s] = 0
        self._pm[s] = 0.0
        self._pd[s] = 0.0
        self._ping_ms[s] = t_ms
        self._zmin[s] = np.inf
        self._zmax[s] = -np.inf
        self._first_ms[s] = t_ms
        self._last_ms[s] = t_ms
        self._seed_n[s] = 0
        return s

    def _mean_spread(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        acc = self._acc[s]
        mz = acc[:, _SZ] / acc[:, _SW]
        var = acc[:, _SZZ] / acc[:, _SW] - mz * mz
        return self._zref[s] + mz, np.sqrt(np.maximum(var, 0.0))

    def _accumulate(self, s: np.ndarray, rows: np.ndarray) -> None:
        """Add accepted soundings ``rows`` (the ``_IN`` inputs) to the sums of slots ``s``."""
        if s.size == 0:
            return
        # Sorted by (cell, ping), and summed per (cell, ping) (a ping touches a dozen cells).
        order = np.lexsort((rows[:, 4], s))
        so, r = s[order], rows[order]
        z, dx, dy, sig, to = r[:, 0], r[:, 1], r[:, 2], r[:, 3], r[:, 4]
        fr, fc, se, sn, g, v, du = (r[:, k] for k in range(5, 12))
        n = s.size
        new = np.empty(n, dtype=bool)
        new[0] = True
        new[1:] = (so[1:] != so[:-1]) | (to[1:] != to[:-1])
        starts = np.flatnonzero(new)
        F = np.empty((n, 13))
        F[:, 0] = 1.0
        F[:, 1], F[:, 2], F[:, 3], F[:, 4] = dx, dy, dx * dx, dy * dy
        F[:, 5] = z - self._zref[so]
        F[:, 6], F[:, 7] = se, sn
        F[:, 8], F[:, 9] = 2.0 * (dx + du * se) * se, 2.0 * (dy + du * sn) * sn
        F[:, 10], F[:, 11], F[:, 12] = g, fr, fc
        wv = np.empty((n, 2))
        wv[:, 0] = 1.0 / (sig * sig)
        wv[:, 1] = v
        sums = np.add.reduceat(F[:, _PI] * F[:, _PJ] * wv[:, _PK], starts, axis=0)
        gs, gt = so[starts], to[starts]
        np.add.at(self._acc, gs, sums[:, :_COLS])
        np.add.at(self._n, gs, np.diff(np.append(starts, n)))
        if gt[0] == gt.min() == gt.max():  # one ping (the usual call)
            self._ping_update(gs, int(gt[0]), sums)
        else:
            for tp in np.unique(gt):  # a ping or two: in time order
                mine = gt == tp
                self._ping_update(gs[mine], int(tp), sums[mine])
        np.minimum.at(self._zmin, so, z)
        np.maximum.at(self._zmax, so, z)
        self.accepted += n

    def _ping_update(self, cells: np.ndarray, t_ms: int, r: np.ndarray) -> None:
        """Fold one ping's sums ``r`` over its soundings in ``cells`` into the cells' AR(1)
        double sums (see :meth:`_common_var`): ``M += (C + D)(C + D)ᵀ − DDᵀ``, ``D ← D + C``
        with ``D`` the running sum decayed to this ping."""
        C = r[:, _C_IDX]  # (cells, 20): heave, roll, sound speed, horizontal
        C[:, 6:10] += r[:, _COLS + 10 : _COLS + 14]  # roll tilts the slopes too
        C = C.reshape(cells.size, 4, 5)
        dt_s = np.maximum(t_ms - self._ping_ms[cells], 0) / 1000.0
        D = self._pd[cells] * np.exp(-dt_s[:, None, None] / self._tau[None, :, None])
        E = D + C
        self._pm[cells] += E[..., :, None] * E[..., None, :] - D[..., :, None] * D[..., None, :]
        self._pd[cells] = E
        self._ping_ms[cells] = t_ms

    def _seed_more(self, s: int, new: np.ndarray) -> np.ndarray | None:
        """Hold ``new`` rows in cell ``s``'s seed; once it is full, settle the cell and return
        the rows it accepted (for the caller to accumulate)."""
        held = self._seed_n[s]
        cap = self._seed.shape[1]
        if held + len(new) < cap:
            self._seed[s, held : held + len(new)] = new
            self._seed_n[s] = held + len(new)
            return None
        return self._settle(s, np.concatenate([self._seed[s, :held], new]))

    def _settle(self, s: int, rows: np.ndarray) -> np.ndarray:
        """Seed cell ``s`` from ``rows`` (the ``_IN`` inputs): the median test; the rows kept."""
        z = rows[:, 0]
        med = float(np.median(z))
        spread = 1.4826 * float(np.median(np.abs(z - med)))
        tol = np.maximum(
            self.reject_k * np.maximum(spread, rows[:, 3]), self.floor_m + self.floor_frac * med
        )
        keep = np.abs(z - med) <= tol
        self.rejected += int((~keep).sum())
        self._zref[s] = med
        self._settled[s] = True
        self._seed_n[s] = 0
        return rows[keep]

    # -- closing ---------------------------------------------------------------------------------

    def poll(self, t_ms: int) -> list[CellSummary]:
        """The cells closed by time ``t_ms`` (the boat's boot clock), oldest first."""
        active = self._active
        due = active & (
            (t_ms - self._last_ms >= self.idle_ms) | (t_ms - self._first_ms >= self.max_open_ms)
        )
        out, self._forced = self._forced, []
        if due.any():
            s = np.flatnonzero(due)
            out.extend(self._close(s[np.lexsort((s, self._last_ms[s]))]))
        return out

    def flush(self) -> list[CellSummary]:
        """Close every open cell (the survey's end); oldest first."""
        out, self._forced = self._forced, []
        s = np.flatnonzero(self._active)
        if s.size:
            out.extend(self._close(s[np.lexsort((s, self._last_ms[s]))]))
        return out

    def _close(self, slots: np.ndarray) -> list[CellSummary]:
        for s in slots:
            if not self._settled[s] and self._seed_n[s] > 0:
                kept = self._settle(int(s), self._seed[s, : self._seed_n[s]].copy())
                self._accumulate(np.full(len(kept), s), kept)
        n = self._n[slots]
        summaries: list[CellSummary] = []
        has = n > 0
        if has.any():
            ss = slots[has]
            depth, sigma = self._fit(ss)
            for k, s in enumerate(ss):
                i, j = (int(v) for v in self._ij[s])
                summaries.append(
                    CellSummary(
                        i=i,
                        j=j,
                        depth_m=float(depth[k]),
                        sigma_m=float(sigma[k]),
                        hits=int(self._n[s]),
                        min_m=float(self._zmin[s]),
                        max_m=float(self._zmax[s]),
                    )
                )
        for s in slots:
            i, j = (int(v) for v in self._ij[s])
            del self._slot_of[(i, j)]
            self._active[s] = False
            self._free.append(int(s))
        self.closed += len(summaries)
        return summaries

    def _fit(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Fit at the cell centres of slots ``s``: depth (m) and its 1σ (m)."""
        a = self._acc[s]
        A = a[:, _A_IDX]  # the soundings' normal equations, (m, 5, 5)
        bz = a[:, _SZ : _SZ + 5]
        N = A.copy()
        N[:, 1:, 1:] += a[:, _P_IDX]  # the across-track slopes
        along = self._along_track(a)
        N += self._prior_information(along)
        b = bz.copy()
        b[:, 1:] += a[:, _VG : _VG + 4]
        cov = np.linalg.inv(N)
        beta = np.einsum("kij,kj->ki", cov, b)
        # χ² of the soundings about the fit: Σw(z − Xβ)² = Σwz² − 2βᵀb_z + βᵀAβ.
        chi2 = a[:, _SZZ] - 2.0 * np.einsum("ki,ki->k", beta, bz)
        chi2 += np.einsum("ki,kij,kj->k", beta, A, beta)
        n = self._n[s]
        scale = np.where(n > 5, np.maximum(1.0, chi2 / np.maximum(n - 5, 1)), 1.0)
        var = np.maximum(cov[:, 0, 0], 0.0) * scale + np.maximum(self._common_var(s, cov, beta), 0)
        self._learn_prior(beta, cov, along)
        # (both ≥ 0 but for rounding on an ill-conditioned cell; 1 µm at least: σ is never 0)
        return self._zref[s] + beta[:, 0], np.sqrt(np.maximum(var, 1e-12))

    @staticmethod
    def _along_track(acc: np.ndarray) -> np.ndarray:
        """Each cell's along-track unit vector (local ENU, (m, 2)): the minor axis of Σw·s sᵀ."""
        txx, txy, tyy = acc[:, _ST], acc[:, _ST + 1], acc[:, _ST + 2]
        theta = 0.5 * np.arctan2(2.0 * txy, txx - tyy)  # the starboard (major) axis
        return np.column_stack([-np.sin(theta), np.cos(theta)])

    def learnt_prior(self) -> tuple[float, float] | None:
        """The learnt along-track prior: slope 1σ (m/m) and curvature bound (1/m), clipped to
        ``[floor, cap]``; None while it is not learnt (fewer than ``prior_min_cells``)."""
        if not self.empirical_prior or self._prior_n < self.prior_min_cells:
            return None
        cap, floor = self._prior_cap, self._prior_floor
        g = math.sqrt(self._prior_gg / self._prior_n)
        return (min(max(g, floor[0]), cap[0]), min(max(self._prior_kmax, floor[1]), cap[1]))

    def _prior_information(self, along: np.ndarray) -> np.ndarray:
        """The fits' prior information on ``[a, gₓ, g_y, kₓ, k_y]`` ((m, 5, 5); slopes (m/m)⁻²,
        curvatures m²): along track the learnt prior, across track the caps (module docstring)."""
        cap = self._prior_cap
        learnt = self.learnt_prior()
        g_al, k_al = cap if learnt is None else learnt
        u = np.column_stack([along[:, 1], -along[:, 0]])  # starboard
        P = np.zeros((len(along), 5, 5))
        P[:, 1:3, 1:3] = along[:, :, None] * along[:, None, :] / g_al**2
        P[:, 1:3, 1:3] += u[:, :, None] * u[:, None, :] / cap[0] ** 2
        k_var = along**2 * k_al**2 + u**2 * cap[1] ** 2
        P[:, [3, 4], [3, 4]] = 1.0 / k_var
        return P

    def _learn_prior(self, beta: np.ndarray, cov: np.ndarray, along: np.ndarray) -> None:
        """Fold the along-track slopes and curvatures of the well-covered cells among ``beta``
        into the learnt prior's running sum of squares and maximum."""
        if not self.empirical_prior:
            return
        sd = np.sqrt(np.maximum(cov[:, [1, 2, 3, 4], [1, 2, 3, 4]], 0.0))
        well = np.all(sd <= np.repeat(0.5 * self._prior_floor, 2), axis=1)
        if well.any():
            b, al = beta[well], along[well]
            g = np.einsum("ki,ki->k", b[:, 1:3], al)
            k = np.einsum("ki,ki->k", b[:, 3:5], al**2)
            self._prior_n += int(well.sum())
            self._prior_gg += float(g @ g)
            self._prior_kmax = max(self._prior_kmax, float(np.abs(k).max()))

    def _common_var(self, s: np.ndarray, cov: np.ndarray, beta: np.ndarray) -> np.ndarray:
        """The variance (m²) the errors common to a ping's beams leave in the cells' depths.

        The fit is linear: ``β = N⁻¹ b``, and an error ``e_p`` of ping ``p`` that moves each of
        its soundings by ``f·e_p`` (and, for roll, its slopes by ``e_p``) moves ``b`` by
        ``C_p e_p`` with ``C_p = Σ_{k∈p} w_k f_k X_k (+ Σ v_k h_k)``. For an AR(1) error in time
        (1σ ``σ_e``, correlation time ``τ``) the depth's variance is
        ``σ_e² · [N⁻¹ M N⁻¹]₀₀`` with ``M = Σ_p Σ_q exp(−|t_p − t_q|/τ) C_p C_qᵀ``, summed as the
        pings come (:meth:`_ping_update`). The boat's horizontal error moves a sounding's depth
        by the slope times it: its ``f`` is the fitted slope's norm, taken out of the sum.
        """
        c0 = cov[:, 0, :]  # row 0 of N⁻¹
        quad = np.einsum("ki,kcij,kj->kc", c0, self._pm[s], c0)  # (cells, 4)
        sig2 = np.append(self._ping_sig, self.horizontal_sigma_m) ** 2
        sig2 = np.broadcast_to(sig2, quad.shape).copy()
        sig2[:, _HORIZ] *= beta[:, 1] ** 2 + beta[:, 2] ** 2
        return np.sum(sig2 * quad, axis=1)


# --- reports -----------------------------------------------------------------------------------


class DepthReporter:
    """Closed cells waiting for the radio, taken a frame at a time as :class:`DepthReport`.

    A frame's ``time_boot_ms`` is when its last cell was closed (the time :meth:`push` was given),
    or the time asked for when it carries none (a nadir-only frame). The queue holds at most
    ``max_pending`` cells; beyond that the oldest go (:attr:`dropped`): the log keeps them all.
    """

    def __init__(self, cell_m: float = DEFAULT_CELL_M, max_pending: int = 4096) -> None:
        if max_pending < 1:
            raise SimulatorParameterError(f"max_pending = {max_pending!r}: must be >= 1")
        self.cell_m = float(cell_m)
        self._queue: deque[tuple[int, CellSummary]] = deque()
        self.max_pending = max_pending
        self.dropped = 0

    @property
    def pending(self) -> int:
        """Cells waiting."""
        return len(self._queue)

    def push(self, t_ms: int, cells: list[CellSummary]) -> None:
        """Queue cells closed at ``t_ms`` (the boat's boot clock)."""
        for cell in cells:
            self._queue.append((int(t_ms), cell))
        over = len(self._queue) - self.max_pending
        for _ in range(max(over, 0)):
            self._queue.popleft()
        self.dropped += max(over, 0)

    def take_report(
        self, t_ms: int, max_cells: int, nadir_m: float = math.nan, nadir_t_ms: int | None = None
    ) -> DepthReport:
        """The next frame: up to ``max_cells`` cells, oldest first, and the latest nadir depth.

        ``nadir_age_ms`` is ``time_boot_ms − nadir_t_ms``, at least 0 (a nadir newer than the
        frame's last cell is reported as fresh), and 0 with a NaN depth when there is none.
        """
        take = [self._queue.popleft() for _ in range(min(max(max_cells, 0), len(self._queue)))]
        time_ms = take[-1][0] if take else int(t_ms)
        if nadir_t_ms is None or not math.isfinite(nadir_m):
            nadir, age = math.nan, 0
        else:
            nadir, age = float(nadir_m), max(0, time_ms - int(nadir_t_ms))
        return DepthReport(
            time_boot_ms=time_ms,
            cell_m=self.cell_m,
            nadir_m=nadir,
            nadir_age_ms=age,
            cells=tuple(c for _, c in take),
        )


__all__ = [
    "MAGIC",
    "SOUNDING_DTYPE",
    "VERSION",
    "DepthReporter",
    "OnboardGrid",
    "SigmaModel",
    "SoundingLog",
    "combine_summaries",
    "georeference",
    "ping_records",
    "read_sounding_log",
]
