"""Boat dynamics: the paper's eq. (19) plus position kinematics, current and wind.

The model is the three-degree-of-freedom surge/yaw model of the paper, §5.1, eq. (19)::

    v̇ = (−β_v v + u_thrust + X_wind) / m
    θ̇ = ω
    ω̇ = (−β_ω ω + u_torque + N_wind) / I

with position kinematics in the local ENU frame (θ counter-clockwise from east)::

    ẋ = v cos θ − v_lee sin θ + c_x
    ẏ = v sin θ + v_lee cos θ + c_y

``v`` is the surge speed through the water, ``c`` a uniform water current and ``v_lee`` the
quasi-steady leeway (sway) speed the lateral wind force pushes the hull at; sway itself is
not a state (the paper's model has none). The state is ``[x_m, y_m, v_mps, θ_rad, ω_radps]``,
the input ``[thrust_n, torque_nm]``. Every function accepts one boat (shape ``(5,)``) or a
fleet (shape ``(N, 5)``) and works on whole arrays.

Default parameters are those of the Maritime Robotics *Otter* USV (length 2.0 m, beam
1.08 m), as published by T. I. Fossen in the Marine Systems Simulator (``MSS/VESSELS/otter.m``)
and the Python Vehicle Simulator (``vehicles/otter.py``), after Fossen, *Handbook of Marine
Craft Hydrodynamics and Motion Control*, 2nd ed., Wiley 2021:

* mass 55 kg hull + 25 kg payload, surge added mass 0.1 · 55 kg → ``m = 85.5 kg``;
* surge damping from the bollard pull and top speed, ``β_v = 24.4 kg·g / (6 kn) = 77.6 N·s/m``;
* yaw inertia including added mass ``I = 41.4 kg·m²`` and yaw time constant 1 s, so
  ``β_ω = 41.4 N·m·s/rad``;
* two propellers ±0.395 m off the centre line, each 0.5 · 24.4 kg·g = 119.7 N ahead and
  0.5 · 13.6 kg·g = 66.7 N astern → thrust in ``[−133.4, 239.4] N``;
* torque limit 33 N·m: the differential torque still available while the propellers deliver
  the 155 N that 2 m/s cruise needs (0.395 m · (119.7 − 35.3) N), so the box limit never
  promises more than the two propellers can give at cruise;
* sway damping ``M_22 / T_sway`` = (80 + 1.5 · 55) kg / 1 s = 162.5 N·s/m (for leeway only).

At these values the boat's top speed is 3.09 m/s; a turn of radius 8 m at 2 m/s
(ω = 0.25 rad/s) needs 10.4 N·m and a yaw acceleration of 0.1 rad/s² another 4.1 N·m,
so the planner's limits are reached with a torque margin of 2.3.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from dialect.units import G_MPS2
from simulator.errors import SimulatorParameterError, SimulatorShapeError

RHO_AIR_KGPM3 = 1.225

#: Index of each entry of the state vector.
X, Y, V, THETA, OMEGA = range(5)
#: Index of each entry of the input vector.
THRUST, TORQUE = range(2)


@dataclass(frozen=True)
class BoatParams:
    """Physical constants of one boat (defaults: the Otter USV, see module docstring).

    Attributes
    ----------
    mass_kg : float
        Surge mass including added mass (kg).
    surge_drag_nspm : float
        Linear surge drag β_v (N·s/m).
    yaw_inertia_kgm2 : float
        Yaw moment of inertia including added mass I (kg·m²).
    yaw_drag_nmspr : float
        Linear yaw drag β_ω (N·m·s/rad).
    thrust_min_n, thrust_max_n : float
        Thrust limits (N); the minimum is astern (negative).
    torque_max_nm : float
        Symmetric yaw torque limit (N·m).
    sway_drag_nspm : float
        Linear sway drag (N·s/m), used only to turn lateral wind force into leeway.
    wind_surge_coeff : float
        ½ ρ_air C_X A_front (N per (m/s)²) of the apparent wind along the hull.
    wind_sway_coeff : float
        ½ ρ_air C_Y A_lateral (N per (m/s)²) of the apparent wind across the hull.
    wind_yaw_coeff : float
        Weathervane moment coefficient (N·m per (m/s)²), moment = c · |w|² · sin 2γ.
    """

    mass_kg: float = 85.5
    surge_drag_nspm: float = 24.4 * G_MPS2 / (6.0 * 0.5144)
    yaw_inertia_kgm2: float = 41.4
    yaw_drag_nmspr: float = 41.4
    thrust_min_n: float = -13.6 * G_MPS2
    thrust_max_n: float = 24.4 * G_MPS2
    torque_max_nm: float = 33.0
    sway_drag_nspm: float = 162.5
    # Above-water areas of the Otter, roughly 0.43 m² frontal and 0.8 m² lateral.
    wind_surge_coeff: float = 0.5 * RHO_AIR_KGPM3 * 0.9 * 0.43
    wind_sway_coeff: float = 0.5 * RHO_AIR_KGPM3 * 1.0 * 0.8
    wind_yaw_coeff: float = 0.5 * RHO_AIR_KGPM3 * 1.0 * 0.8 * 0.2

    def __post_init__(self) -> None:
        for name in (
            "mass_kg",
            "surge_drag_nspm",
            "yaw_inertia_kgm2",
            "yaw_drag_nmspr",
            "thrust_max_n",
            "torque_max_nm",
            "sway_drag_nspm",
        ):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise SimulatorParameterError(f"BoatParams.{name} = {value!r}: must be > 0")
        if not self.thrust_min_n <= 0.0:
            raise SimulatorParameterError(
                f"BoatParams.thrust_min_n = {self.thrust_min_n!r}: must be <= 0"
            )

    @property
    def top_speed_mps(self) -> float:
        """Steady surge speed at full thrust (m/s)."""
        return self.thrust_max_n / self.surge_drag_nspm


@dataclass(frozen=True, eq=False)
class Environment:
    """Water current and wind acting on every boat of a fleet.

    The wind speed along its mean direction is ``w(t) = |w̄| (1 + g(t))`` where the gust
    factor ``g(t) = Σ a_k sin(Ω_k t + φ_k)`` is a deterministic function of time (so a
    fixed-step integrator sees a smooth input and a seed fixes the run). Build gusts with
    :meth:`with_gusts`.

    Attributes
    ----------
    current_enu_mps : ndarray, shape (2,)
        Uniform water current, east and north (m/s).
    wind_enu_mps : ndarray, shape (2,)
        Mean wind velocity (the direction the air moves *to*), east and north (m/s).
    gust_omega_radps, gust_amp, gust_phase_rad : ndarray, shape (K,)
        Gust components (angular frequency, relative amplitude, phase).
    """

    current_enu_mps: np.ndarray = field(default_factory=lambda: np.zeros(2))
    wind_enu_mps: np.ndarray = field(default_factory=lambda: np.zeros(2))
    gust_omega_radps: np.ndarray = field(default_factory=lambda: np.zeros(0))
    gust_amp: np.ndarray = field(default_factory=lambda: np.zeros(0))
    gust_phase_rad: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        for name in ("current_enu_mps", "wind_enu_mps"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != (2,):
                raise SimulatorShapeError(f"Environment.{name} has shape {arr.shape}, need (2,)")
            object.__setattr__(self, name, arr)
        k = np.asarray(self.gust_omega_radps).shape
        for name in ("gust_omega_radps", "gust_amp", "gust_phase_rad"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != k or arr.ndim != 1:
                raise SimulatorShapeError(
                    f"Environment.{name} has shape {arr.shape}, need {k} like gust_omega_radps"
                )
            object.__setattr__(self, name, arr)

    @classmethod
    def with_gusts(
        cls,
        *,
        current_enu_mps: tuple[float, float] = (0.0, 0.0),
        wind_enu_mps: tuple[float, float] = (0.0, 0.0),
        gust_std: float = 0.2,
        seed: int = 0,
        n_components: int = 12,
        band_hz: tuple[float, float] = (0.01, 0.3),
    ) -> Environment:
        """An environment whose gust factor has standard deviation ``gust_std``.

        Frequencies are log-spaced over ``band_hz`` with random phases from ``seed``;
        amplitudes fall as 1/f (more energy in slow gusts) and are scaled so that the
        time-averaged variance of ``g`` is ``gust_std²``.
        """
        if not 0.0 <= gust_std < 1.0:
            raise SimulatorParameterError(f"gust_std = {gust_std!r}: need 0 <= gust_std < 1")
        rng = np.random.default_rng(seed)
        f_hz = np.geomspace(band_hz[0], band_hz[1], n_components)
        amp = 1.0 / f_hz
        amp *= gust_std * np.sqrt(2.0) / np.sqrt(np.sum(amp**2))
        return cls(
            current_enu_mps=np.asarray(current_enu_mps, float),
            wind_enu_mps=np.asarray(wind_enu_mps, float),
            gust_omega_radps=2.0 * np.pi * f_hz,
            gust_amp=amp,
            gust_phase_rad=rng.uniform(0.0, 2.0 * np.pi, n_components),
        )

    def wind_at(self, t_s: float) -> np.ndarray:
        """Wind velocity (east, north) at time ``t_s`` (m/s), shape (2,)."""
        if self.gust_amp.size == 0:
            return self.wind_enu_mps
        g = float(np.sum(self.gust_amp * np.sin(self.gust_omega_radps * t_s + self.gust_phase_rad)))
        return self.wind_enu_mps * (1.0 + g)

    @property
    def calm(self) -> bool:
        """True when there is no current and no wind (the fast path of :func:`f`)."""
        return not (np.any(self.current_enu_mps) or np.any(self.wind_enu_mps))


CALM = Environment()


def saturate(u: np.ndarray, params: BoatParams) -> np.ndarray:
    """Clip inputs ``[thrust_n, torque_nm]`` (shape (2,) or (N, 2)) to the actuator limits."""
    u = np.asarray(u, dtype=float)
    out = np.empty_like(u)
    out[..., THRUST] = np.clip(u[..., THRUST], params.thrust_min_n, params.thrust_max_n)
    out[..., TORQUE] = np.clip(u[..., TORQUE], -params.torque_max_nm, params.torque_max_nm)
    return out


def wind_loads(
    t_s: float, x: np.ndarray, params: BoatParams, env: Environment
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Wind surge force (N), yaw moment (N·m) and leeway speed (m/s, to port) per boat.

    The apparent wind is the true wind minus the hull's surge velocity, in the body frame;
    each result has shape ``x.shape[:-1]``.
    """
    w = env.wind_at(t_s)
    c, s = np.cos(x[..., THETA]), np.sin(x[..., THETA])
    w_surge = c * w[0] + s * w[1] - x[..., V]
    w_sway = -s * w[0] + c * w[1]
    speed = np.hypot(w_surge, w_sway)
    force_surge = params.wind_surge_coeff * speed * w_surge
    force_sway = params.wind_sway_coeff * speed * w_sway
    # sin 2γ of the apparent wind angle γ, written without trigonometry.
    sin2g = 2.0 * w_surge * w_sway / np.maximum(speed**2, 1e-12)
    moment = params.wind_yaw_coeff * speed**2 * sin2g
    return force_surge, moment, force_sway / params.sway_drag_nspm


def f(
    t: float,
    x: np.ndarray,
    u: np.ndarray,
    params: BoatParams,
    env: Environment = CALM,
) -> np.ndarray:
    """Time derivative of the boat state (paper eq. 19 plus kinematics).

    Parameters
    ----------
    t : float
        Time (s); enters only through the wind gusts.
    x : ndarray, shape (5,) or (N, 5)
        ``[x_m, y_m, v_mps, θ_rad, ω_radps]``.
    u : ndarray, shape (2,) or (N, 2)
        ``[thrust_n, torque_nm]``; clipped to the actuator limits here as well, because a
        propeller cannot deliver more than it can, whatever a controller asks.
    params : BoatParams
    env : Environment

    Returns
    -------
    ndarray, same shape as ``x``
    """
    x = np.asarray(x, dtype=float)
    u = saturate(u, params)
    v, theta, omega = x[..., V], x[..., THETA], x[..., OMEGA]
    c, s = np.cos(theta), np.sin(theta)
    xdot = np.empty_like(x)
    if env.calm:
        xdot[..., X] = v * c
        xdot[..., Y] = v * s
        xdot[..., V] = (u[..., THRUST] - params.surge_drag_nspm * v) / params.mass_kg
        xdot[..., OMEGA] = (
            u[..., TORQUE] - params.yaw_drag_nmspr * omega
        ) / params.yaw_inertia_kgm2
    else:
        force_w, moment_w, v_lee = wind_loads(t, x, params, env)
        xdot[..., X] = v * c - v_lee * s + env.current_enu_mps[0]
        xdot[..., Y] = v * s + v_lee * c + env.current_enu_mps[1]
        xdot[..., V] = (u[..., THRUST] + force_w - params.surge_drag_nspm * v) / params.mass_kg
        xdot[..., OMEGA] = (
            u[..., TORQUE] + moment_w - params.yaw_drag_nmspr * omega
        ) / params.yaw_inertia_kgm2
    xdot[..., THETA] = omega
    return xdot


Dynamics = Callable[..., np.ndarray]


def rk4_step(fun: Dynamics, t: float, x: np.ndarray, u: np.ndarray, dt: float, *args) -> np.ndarray:
    """One classical Runge–Kutta step of ``ẋ = fun(t, x, u, *args)`` with ``u`` held.

    Parameters
    ----------
    fun : callable
        ``fun(t, x, u, *args) -> ẋ``, e.g. :func:`f`.
    t, dt : float
        Start time and step (s).
    x : ndarray
        State at ``t`` (any shape ``fun`` accepts).
    u : ndarray
        Input, held constant over the step (zero-order hold, as a digital controller).

    Returns
    -------
    ndarray
        State at ``t + dt``; heading is not wrapped here (see :func:`wrap_angle`).
    """
    k1 = fun(t, x, u, *args)
    k2 = fun(t + 0.5 * dt, x + 0.5 * dt * k1, u, *args)
    k3 = fun(t + 0.5 * dt, x + 0.5 * dt * k2, u, *args)
    k4 = fun(t + dt, x + dt * k3, u, *args)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def integrate(
    fun: Dynamics,
    t0_s: float,
    x0: np.ndarray,
    u: np.ndarray,
    dt_s: float,
    n_steps: int,
    *args,
) -> np.ndarray:
    """Integrate ``n_steps`` fixed RK4 steps with constant input; return the final state."""
    x = np.asarray(x0, dtype=float)
    t = float(t0_s)
    for _ in range(int(n_steps)):
        x = rk4_step(fun, t, x, u, dt_s, *args)
        t += dt_s
    return x
