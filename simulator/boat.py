"""A fleet of simulated boats: dynamics, sensors, navigation, LQR and guidance together.

:class:`Fleet` advances ``N`` boats on a simulated clock in control periods (one sensor
tick, 0.2 s by default). At each tick it reads the sensors, updates each boat's own
navigation filter, runs guidance per boat and the LQR for all boats at once, then
integrates the physics with fixed RK4 steps while holding the inputs (zero-order hold).
Everything vectorisable is done on arrays of shape (N, ...); only guidance, which is a
small state machine per boat, loops. A seed fixes the whole run. A truth log records the
true states, inputs, references and estimates at each tick for plots and checks.
A single boat is ``Fleet(1)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dialect.angles import wrap_angle
from simulator.control import LqrGains, LqrWeights, control_law, design_lqr
from simulator.dynamics import CALM, BoatParams, Environment, f, rk4_step, wind_loads
from simulator.errors import SimulatorParameterError, SimulatorShapeError
from simulator.guidance import GuidanceParams, Mode, PathFollower
from simulator.navigation import NavFilter, NavParams
from simulator.sensors import FleetReadings, SensorParams, SensorSuite


@dataclass(frozen=True, eq=False)
class BoatLog:
    """Logged time series of one boat, one row per control tick.

    Attributes
    ----------
    t_s : ndarray, shape (T,)
    x_m, y_m, speed_mps, heading_rad, yaw_rate_radps : ndarray, shape (T,)
        True state.
    thrust_n, torque_nm : ndarray, shape (T,)
        Inputs applied from this tick on (after saturation).
    speed_ref_mps, heading_ref_rad, yaw_rate_ref_radps : ndarray, shape (T,)
        Guidance references.
    est_x_m, est_y_m, est_heading_rad : ndarray, shape (T,)
        The boat's own estimate.
    mode : ndarray of int, shape (T,)
        :class:`simulator.guidance.Mode` values.
    """

    t_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    speed_mps: np.ndarray
    heading_rad: np.ndarray
    yaw_rate_radps: np.ndarray
    thrust_n: np.ndarray
    torque_nm: np.ndarray
    speed_ref_mps: np.ndarray
    heading_ref_rad: np.ndarray
    yaw_rate_ref_radps: np.ndarray
    est_x_m: np.ndarray
    est_y_m: np.ndarray
    est_heading_rad: np.ndarray
    mode: np.ndarray


class TruthLog:
    """Per-tick record of a fleet; rows are appended, arrays built on request."""

    def __init__(self) -> None:
        self._t: list[float] = []
        self._rows: list[np.ndarray] = []

    def append(
        self,
        t_s: float,
        x: np.ndarray,
        u: np.ndarray,
        ref: np.ndarray,
        est: np.ndarray,
        mode: np.ndarray,
    ) -> None:
        self._t.append(t_s)
        self._rows.append(np.concatenate([x, u, ref, est, mode[:, None]], axis=1))

    def __len__(self) -> int:
        return len(self._t)

    def boat(self, i: int) -> BoatLog:
        """Time series of boat ``i``."""
        t = np.asarray(self._t)
        if not self._rows:
            r = np.zeros((0, 14))
        else:
            r = np.stack([row[i] for row in self._rows])
        return BoatLog(
            t,
            r[:, 0],
            r[:, 1],
            r[:, 2],
            r[:, 3],
            r[:, 4],
            r[:, 5],
            r[:, 6],
            r[:, 7],
            r[:, 8],
            r[:, 9],
            r[:, 10],
            r[:, 11],
            r[:, 12],
            r[:, 13].astype(int),
        )


class Fleet:
    """``n_boats`` simulated boats sharing one environment and one random seed.

    Parameters
    ----------
    n_boats : int
    x0 : ndarray, shape (n_boats, 5), optional
        Initial true states ``[x_m, y_m, v_mps, θ_rad, ω_radps]``; default all at rest at
        the origin, heading east.
    boat : BoatParams
    sensors : SensorParams
        Its tick is the control period.
    env : Environment
    weights : LqrWeights, optional
    guidance : GuidanceParams, optional
    nav : NavParams, optional
        Default: matched to ``sensors``.
    seed : int
    physics_dt_s : float
        RK4 step (s); the control period must be a whole number of steps.
    t0_s : float
    log : bool
        Keep a :class:`TruthLog`.
    """

    def __init__(
        self,
        n_boats: int = 1,
        *,
        x0: np.ndarray | None = None,
        boat: BoatParams | None = None,
        sensors: SensorParams | None = None,
        env: Environment = CALM,
        weights: LqrWeights | None = None,
        guidance: GuidanceParams | None = None,
        nav: NavParams | None = None,
        seed: int = 0,
        physics_dt_s: float = 0.05,
        t0_s: float = 0.0,
        log: bool = True,
    ) -> None:
        if n_boats < 1:
            raise SimulatorParameterError(f"n_boats = {n_boats!r}: must be >= 1")
        self.n = int(n_boats)
        self.boat = BoatParams() if boat is None else boat
        self.sensor_params = SensorParams() if sensors is None else sensors
        self.env = env
        self.gains: LqrGains = design_lqr(self.boat, weights)
        self.dt_s = self.sensor_params.dt_s
        n_sub = self.dt_s / physics_dt_s
        if not (physics_dt_s > 0 and abs(n_sub - round(n_sub)) < 1e-9):
            raise SimulatorParameterError(
                f"physics_dt_s = {physics_dt_s!r}: must divide the control period {self.dt_s} s"
            )
        self.n_sub = int(round(n_sub))
        self.physics_dt_s = self.dt_s / self.n_sub
        if x0 is None:
            x0 = np.zeros((self.n, 5))
        x0 = np.array(x0, dtype=float, ndmin=2)
        if x0.shape != (self.n, 5):
            raise SimulatorShapeError(f"x0 has shape {x0.shape}: need ({self.n}, 5)")
        self.x = x0.copy()
        self.u = np.zeros((self.n, 2))
        self.ref = np.zeros((self.n, 3))
        self.ref[:, 1] = x0[:, 3]
        self.t_s = float(t0_s)
        self.rng = np.random.default_rng(seed)
        self.sensors = SensorSuite(self.n, self.sensor_params, self.rng)
        self.nav = NavFilter(x0, NavParams.from_sensors(self.sensor_params) if nav is None else nav)
        self.followers = [PathFollower(guidance) for _ in range(self.n)]
        self.cross_track_m = np.full(self.n, np.nan)
        self.log: TruthLog | None = TruthLog() if log else None
        self.readings: FleetReadings | None = None

    def step(self) -> FleetReadings:
        """Run one control period; return the sensor readings taken at its start."""
        t = self.t_s
        xdot = f(t, self.x, self.u, self.boat, self.env)
        v_lee = None if self.env.calm else wind_loads(t, self.x, self.boat, self.env)[2]
        readings = self.sensors.sample(t, self.x, xdot, v_lee)
        self.nav.update(readings)
        pos, vel, theta = self.nav.position, self.nav.velocity, self.nav.theta
        mode = np.empty(self.n, dtype=int)
        for i, fol in enumerate(self.followers):
            out = fol.update(t, pos[i], vel[i], float(theta[i]))
            self.ref[i] = (out.speed_mps, out.heading_rad, out.yaw_rate_radps)
            self.cross_track_m[i] = out.cross_track_m
            mode[i] = int(out.mode)
        x_hat = np.stack([self.nav.surge_speed, theta, self.nav.omega], axis=1)
        self.u = control_law(x_hat, self.ref, self.gains, self.boat)
        idle = mode == Mode.IDLE
        if np.any(idle):
            self.u[idle] = 0.0
        if self.log is not None:
            est = np.stack([pos[:, 0], pos[:, 1], theta], axis=1)
            self.log.append(t, self.x, self.u, self.ref, est, mode)
        x = self.x
        h = self.physics_dt_s
        for j in range(self.n_sub):
            x = rk4_step(f, t + j * h, x, self.u, h, self.boat, self.env)
        x[:, 3] = wrap_angle(x[:, 3])
        self.x = x
        self.t_s = t + self.dt_s
        self.readings = readings
        return readings

    def advance_to(self, t_s: float) -> list[FleetReadings]:
        """Step until the fleet's time reaches ``t_s``; return the readings taken."""
        out = []
        while self.t_s < t_s - 1e-9:
            out.append(self.step())
        return out

    def run(self, duration_s: float) -> list[FleetReadings]:
        """Step for ``duration_s`` of simulated time."""
        return self.advance_to(self.t_s + duration_s)
