"""Typed, immutable tuning of the estimator: sensor noise (R), process noise (Q), gating.

Defaults are tied to the simulated ~2 m survey boat of the project conventions: GNSS
position σ 0.5 m and velocity σ 0.05 m/s per axis, IMU acceleration σ 0.05 m/s² per body
axis, gyro σ 0.005 rad/s, compass σ 0.02 rad, sampled at 5 Hz; lateral acceleration limit
a_max = 0.5 m/s², yaw acceleration limit α_max = 0.1 rad/s².

Process noise is a continuous white-noise spectral density on the derivative of the
acceleration state (jerk, per axis). For the default drag model the acceleration is a
first-order Gauss-Markov process ``ȧ = -k a + w`` whose stationary variance is ``q / (2k)``;
the default ``q`` makes that stationary σ equal to half the boat's acceleration limit
(``q = 2 k (a_max / 2)²``), i.e. ordinary manoeuvres are well inside 2σ. The paper model
uses the same ``q`` so the two models are compared at equal process noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from estimator.errors import EstimatorConfigError

#: Default linear-drag rates ``β/m`` (x, y) and ``β_ω/I`` (yaw) of the simulated boat, 1/s.
DEFAULT_DRAG_PER_S: tuple[float, float, float] = (0.5, 0.5, 1.0)
#: Boat acceleration limits used to derive the default jerk spectral densities.
A_MAX_MPS2 = 0.5
ALPHA_MAX_RADPS2 = 0.1


def _default_jerk_psd() -> tuple[float, float, float]:
    kx, ky, kw = DEFAULT_DRAG_PER_S
    return (
        2.0 * kx * (A_MAX_MPS2 / 2.0) ** 2,
        2.0 * ky * (A_MAX_MPS2 / 2.0) ** 2,
        2.0 * kw * (ALPHA_MAX_RADPS2 / 2.0) ** 2,
    )


def _positive(name: str, value: float, *, allow_zero: bool = False) -> None:
    ok = math.isfinite(value) and (value >= 0.0 if allow_zero else value > 0.0)
    if not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise EstimatorConfigError(f"{name}={value!r} must be finite and {bound}")


@dataclass(frozen=True)
class NoiseConfig:
    """Measurement noise standard deviations (the diagonal of ``R`` before rotation).

    Attributes
    ----------
    position_sigma_m : float
        GNSS position σ per ENU axis, m.
    velocity_sigma_mps : float
        GNSS velocity σ per ENU axis, m/s.
    accel_sigma_mps2 : tuple of float
        IMU acceleration σ along body (surge, sway), m/s².
    heading_sigma_rad : float
        Compass heading σ, rad.
    yaw_rate_sigma_radps : float
        Gyro yaw-rate σ, rad/s.
    """

    position_sigma_m: float = 0.5
    velocity_sigma_mps: float = 0.05
    accel_sigma_mps2: tuple[float, float] = (0.05, 0.05)
    heading_sigma_rad: float = 0.02
    yaw_rate_sigma_radps: float = 0.005

    def __post_init__(self) -> None:
        _positive("position_sigma_m", self.position_sigma_m)
        _positive("velocity_sigma_mps", self.velocity_sigma_mps)
        if len(self.accel_sigma_mps2) != 2:
            raise EstimatorConfigError(
                f"accel_sigma_mps2={self.accel_sigma_mps2!r} must hold (surge, sway)"
            )
        for i, s in enumerate(self.accel_sigma_mps2):
            _positive(f"accel_sigma_mps2[{i}]", s)
        _positive("heading_sigma_rad", self.heading_sigma_rad)
        _positive("yaw_rate_sigma_radps", self.yaw_rate_sigma_radps)


@dataclass(frozen=True)
class ModelConfig:
    """Process model choice and parameters.

    Attributes
    ----------
    kind : {"drag", "paper"}
        ``"drag"`` (default): continuous-time linear drag with random-walk thrust,
        discretised exactly; ``"paper"``: eq. (13)-(14) of the paper verbatim.
    drag_per_s : tuple of float
        ``(β_x/m, β_y/m, β_ω/I)``, 1/s, each >= 0.
    jerk_psd : tuple of float
        Continuous white-noise spectral density on the acceleration derivative per axis,
        (m²/s⁵, m²/s⁵, rad²/s⁵).
    """

    kind: str = "drag"
    drag_per_s: tuple[float, float, float] = DEFAULT_DRAG_PER_S
    jerk_psd: tuple[float, float, float] = field(default_factory=_default_jerk_psd)

    def __post_init__(self) -> None:
        if self.kind not in ("drag", "paper"):
            raise EstimatorConfigError(f"kind={self.kind!r} must be 'drag' or 'paper'")
        if len(self.drag_per_s) != 3 or len(self.jerk_psd) != 3:
            raise EstimatorConfigError(
                f"drag_per_s={self.drag_per_s!r} and jerk_psd={self.jerk_psd!r} "
                "must each hold three values (x, y, yaw)"
            )
        for i, k in enumerate(self.drag_per_s):
            _positive(f"drag_per_s[{i}]", k, allow_zero=True)
        for i, q in enumerate(self.jerk_psd):
            _positive(f"jerk_psd[{i}]", q)


@dataclass(frozen=True)
class InitConfig:
    """Prior σ for state entries that the first sample does not measure.

    The state order is ``[x, ẋ, ẍ, y, ẏ, ÿ, θ, ω, α]`` (m, m/s, m/s², ..., rad, rad/s,
    rad/s²).
    """

    sigma: tuple[float, ...] = (50.0, 2.0, 0.5, 50.0, 2.0, 0.5, math.pi, 0.3, 0.1)

    def __post_init__(self) -> None:
        if len(self.sigma) != 9:
            raise EstimatorConfigError(f"sigma has {len(self.sigma)} entries, needs 9")
        for i, s in enumerate(self.sigma):
            _positive(f"InitConfig.sigma[{i}]", s)


@dataclass(frozen=True)
class EstimatorConfig:
    """Everything that tunes one vessel's (or the fleet's) filter.

    Attributes
    ----------
    noise : NoiseConfig
        Sensor noise, builds ``R``.
    model : ModelConfig
        Process model, builds ``F`` and ``Q``.
    init : InitConfig
        Prior for unmeasured states at initialisation.
    gate_probability : float or None
        χ² gate per measurement component (1 degree of freedom): a component whose
        normalised innovation squared ``y_i² / S_ii`` exceeds the ``gate_probability``
        quantile is masked. ``None`` disables gating (the paper's filter has none).
    max_heading_sigma_rad : float
        When the measured heading is unusable, body accelerations are rotated with the
        predicted heading only if its σ is at most this; otherwise they are masked.
    """

    noise: NoiseConfig = field(default_factory=NoiseConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    init: InitConfig = field(default_factory=InitConfig)
    gate_probability: float | None = 0.999
    max_heading_sigma_rad: float = 0.1

    def __post_init__(self) -> None:
        if self.gate_probability is not None and not 0.0 < self.gate_probability < 1.0:
            raise EstimatorConfigError(
                f"gate_probability={self.gate_probability!r} must be in (0, 1) or None"
            )
        _positive("max_heading_sigma_rad", self.max_heading_sigma_rad)

    @property
    def gate_threshold(self) -> float:
        """χ²(1 dof) quantile for ``gate_probability``; ``inf`` when gating is off."""
        if self.gate_probability is None:
            return math.inf
        from scipy.stats import chi2

        return float(chi2.ppf(self.gate_probability, 1))
