"""Positions another filter already estimated: a stock autopilot's report, with correlated error.

A stock boat does not send its GNSS fixes as samples: its GLOBAL_POSITION_INT is its
autopilot's own navigation estimate ``s = p + b``, whose error ``b`` is correlated over
seconds. Fused as white measurement noise, a run of such samples is taken for independent
evidence and the filter ends up overconfident (RMS |e| / RMS σ ≈ 1.1–1.4 on the stock boat).

Model (documented choice). ``b`` is a first-order Gauss–Markov process per ENU axis,
``ḃ = -b / τ + w``, stationary σ_b (:class:`AutopilotNoise`, tuned from a recorded run with
:func:`estimator.tuning.estimate_gauss_markov`). Augmenting the filter with ``b`` and
measuring ``z = p + b`` would be exact, but ``b`` is unobservable from what the GCS receives:
the only independent position, GPS_RAW_INT, comes at 0.5 Hz with σ 0.5 m, so over one
correlation time (≈ 8 s) it would pin ``b`` to ~0.25 m, three times worse than its prior
σ_b ≈ 0.08 m. With ``b`` unobservable, the augmented filter's position estimate is the
estimate of ``s`` and its position variance is ``var(ŝ) + σ_b²``. So the filter tracks ``s``
(the nine-state model, unchanged), fusing each report with only the part of ``b`` that is
new since the last one, the Gauss–Markov innovation ``σ_b² (1 - φ²)`` with
``φ = exp(-Δt / τ)`` (:meth:`AutopilotNoise.new_variance_m2`), and the published position
variance adds the autopilot's own ``σ_b²`` back (:meth:`AutopilotNoise.floor_variance_m2`).
Averaging many reports can then shrink the tracking part only, never the autopilot's error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from estimator.config import EstimatorConfig
from estimator.errors import EstimatorConfigError

#: Defaults tuned on 20 seeded 300 s runs of the simulated stock boat (seeds 100–119) with
#: ``benchmarks/stock_consistency.py --tune``: per-axis RMS of its GLOBAL_POSITION_INT error
#: and the median of the correlation times fitted to its autocorrelation.
DEFAULT_SIGMA_M = 0.078
DEFAULT_CORR_TIME_S = 8.5


@dataclass(frozen=True)
class AutopilotNoise:
    """The error of a stock autopilot's reported position, a first-order Gauss–Markov process.

    Attributes
    ----------
    sigma_m : float
        Stationary σ of the error per ENU axis, m.
    corr_time_s : float
        Correlation time τ, s.
    """

    sigma_m: float = DEFAULT_SIGMA_M
    corr_time_s: float = DEFAULT_CORR_TIME_S

    def __post_init__(self) -> None:
        for name in ("sigma_m", "corr_time_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise EstimatorConfigError(f"AutopilotNoise.{name}={v!r} must be finite and > 0")

    def new_variance_m2(self, interval_s: float) -> float:
        """Variance of the part of the error that is new after ``interval_s`` s, m² per axis.

        ``σ_b² (1 - φ²)``, ``φ = exp(-Δt / τ)``: the driving noise of the discretised process.
        """
        if not (math.isfinite(interval_s) and interval_s > 0):
            raise EstimatorConfigError(f"interval_s={interval_s!r} must be finite and > 0")
        phi = math.exp(-interval_s / self.corr_time_s)
        return self.sigma_m**2 * (1.0 - phi * phi)

    def white_equivalent_sigma_m(self, interval_s: float) -> float:
        """σ of the white noise whose reports ``interval_s`` s apart carry as much information as
        the correlated ones, ``σ_b √coth(Δt / 2τ)`` (equal sums of the autocovariance): the
        "inflate R by the correlation time" alternative, compared in the benchmark."""
        if not (math.isfinite(interval_s) and interval_s > 0):
            raise EstimatorConfigError(f"interval_s={interval_s!r} must be finite and > 0")
        return self.sigma_m * math.sqrt(1.0 / math.tanh(interval_s / (2.0 * self.corr_time_s)))

    @property
    def floor_variance_m2(self) -> float:
        """The autopilot's own error variance per axis, m², added to the published variance."""
        return self.sigma_m**2


def autopilot_config(
    base: EstimatorConfig, noise: AutopilotNoise, interval_s: float
) -> EstimatorConfig:
    """``base`` with the position noise of an autopilot's reports ``interval_s`` s apart.

    Everything else (process model, velocity and heading noise, gate) is ``base``'s.
    """
    sigma = math.sqrt(noise.new_variance_m2(interval_s))
    return replace(base, noise=replace(base.noise, position_sigma_m=sigma))
