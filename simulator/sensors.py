"""Simulated boat sensors: GNSS, IMU, gyro and compass with noise, rates and dropouts.

The sensor suite is sampled on a fixed tick (5 Hz by default, as the project conventions
say). At each tick every sensor either gives a fresh reading or none: GNSS runs at its own
rate (a divisor of the tick rate) and drops out in episodes (a two-state Markov chain with
exponential dwell times, as when the antenna is shadowed); the other sensors can fail a
reading at random with a small probability. A missing reading is NaN and its bit in the
validity mask is cleared. Bit order ``[x, y, vx, vy, ax, ay, heading, yaw_rate]`` = bits
0..7 is the order the MAVLink dialect uses. Noise is white Gaussian with the standard
deviations of the conventions; GNSS position error may be made a first-order Gauss–Markov
process (``gnss_corr_time_s`` > 0), as real receivers wander rather than jitter.
The suite works on a whole fleet at once: arrays of shape (N,).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dialect.angles import wrap_angle
from simulator.dynamics import OMEGA, THETA, V
from simulator.errors import SimulatorParameterError

VALID_X = 1 << 0
VALID_Y = 1 << 1
VALID_VX = 1 << 2
VALID_VY = 1 << 3
VALID_AX = 1 << 4
VALID_AY = 1 << 5
VALID_HEADING = 1 << 6
VALID_YAW_RATE = 1 << 7
VALID_GNSS_POS = VALID_X | VALID_Y
VALID_GNSS_VEL = VALID_VX | VALID_VY
VALID_GNSS = VALID_GNSS_POS | VALID_GNSS_VEL
VALID_IMU = VALID_AX | VALID_AY
VALID_ALL = 0xFF
#: Field names in validity-bit order.
FIELDS = (
    "x_m",
    "y_m",
    "vx_mps",
    "vy_mps",
    "ax_body_mps2",
    "ay_body_mps2",
    "heading_rad",
    "yaw_rate_radps",
)


@dataclass(frozen=True)
class SensorParams:
    """Noise, rates and failure behaviour of the sensor suite.

    Attributes
    ----------
    rate_hz : float
        Sampling tick of the suite (Hz).
    gnss_rate_hz : float
        GNSS fix rate (Hz); must divide ``rate_hz``.
    gnss_pos_std_m, gnss_vel_std_mps : float
        GNSS noise per axis (m, m/s).
    gnss_corr_time_s : float
        Correlation time of the GNSS position error (s); 0 means white noise.
    gnss_dropout_mean_interval_s, gnss_dropout_mean_duration_s : float
        Mean time between dropout episodes and their mean length (s); interval 0 or
        ``inf`` disables dropouts.
    imu_accel_std_mps2, gyro_std_radps, compass_std_rad : float
        Noise of the accelerometer (per body axis), gyro and compass.
    imu_fail_p, gyro_fail_p, compass_fail_p : float
        Probability that a reading of that sensor is missing at a tick.
    """

    rate_hz: float = 5.0
    gnss_rate_hz: float = 5.0
    gnss_pos_std_m: float = 0.5
    gnss_vel_std_mps: float = 0.05
    gnss_corr_time_s: float = 0.0
    gnss_dropout_mean_interval_s: float = 300.0
    gnss_dropout_mean_duration_s: float = 4.0
    imu_accel_std_mps2: float = 0.05
    gyro_std_radps: float = 0.005
    compass_std_rad: float = 0.02
    imu_fail_p: float = 0.0
    gyro_fail_p: float = 0.0
    compass_fail_p: float = 0.0

    def __post_init__(self) -> None:
        if not self.rate_hz > 0:
            raise SimulatorParameterError(f"SensorParams.rate_hz = {self.rate_hz!r}: must be > 0")
        ratio = self.rate_hz / self.gnss_rate_hz if self.gnss_rate_hz > 0 else -1.0
        if not (ratio >= 1.0 and abs(ratio - round(ratio)) < 1e-9):
            raise SimulatorParameterError(
                f"SensorParams.gnss_rate_hz = {self.gnss_rate_hz!r}: must divide "
                f"rate_hz = {self.rate_hz!r}"
            )
        for name in (
            "gnss_pos_std_m",
            "gnss_vel_std_mps",
            "gnss_corr_time_s",
            "imu_accel_std_mps2",
            "gyro_std_radps",
            "compass_std_rad",
            "gnss_dropout_mean_interval_s",
        ):
            if not getattr(self, name) >= 0:
                raise SimulatorParameterError(
                    f"SensorParams.{name} = {getattr(self, name)!r}: must be >= 0"
                )
        if not self.gnss_dropout_mean_duration_s > 0:
            raise SimulatorParameterError(
                f"SensorParams.gnss_dropout_mean_duration_s = "
                f"{self.gnss_dropout_mean_duration_s!r}: must be > 0"
            )
        for name in ("imu_fail_p", "gyro_fail_p", "compass_fail_p"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise SimulatorParameterError(
                    f"SensorParams.{name} = {getattr(self, name)!r}: need 0..1"
                )

    @property
    def dt_s(self) -> float:
        """Tick period (s)."""
        return 1.0 / self.rate_hz

    @property
    def gnss_every(self) -> int:
        """GNSS fix every this many ticks."""
        return int(round(self.rate_hz / self.gnss_rate_hz))

    @classmethod
    def noiseless(cls) -> SensorParams:
        """Perfect sensors (no noise, no dropouts), for reference runs."""
        return cls(
            gnss_pos_std_m=0.0,
            gnss_vel_std_mps=0.0,
            gnss_dropout_mean_interval_s=0.0,
            imu_accel_std_mps2=0.0,
            gyro_std_radps=0.0,
            compass_std_rad=0.0,
        )


@dataclass(frozen=True)
class SensorReading:
    """One boat's sensor sample at one tick (local ENU frame; body-frame IMU).

    Invalid fields are NaN and their bit in ``valid`` is 0 (bit order: see ``FIELDS``).
    """

    sysid_index: int
    t_s: float
    x_m: float
    y_m: float
    vx_mps: float
    vy_mps: float
    ax_body_mps2: float
    ay_body_mps2: float
    heading_rad: float
    yaw_rate_radps: float
    valid: int

    def as_array(self) -> np.ndarray:
        """The eight values in validity-bit order, shape (8,)."""
        return np.array([getattr(self, name) for name in FIELDS])


@dataclass(frozen=True, eq=False)
class FleetReadings:
    """Sensor samples of every boat at one tick.

    Attributes
    ----------
    t_s : float
    values : ndarray, shape (N, 8)
        Columns in validity-bit order (``FIELDS``); NaN where invalid.
    valid : ndarray of uint8, shape (N,)
    """

    t_s: float
    values: np.ndarray
    valid: np.ndarray

    def reading(self, i: int) -> SensorReading:
        """The sample of boat ``i`` as a :class:`SensorReading`."""
        row = self.values[i]
        return SensorReading(i, self.t_s, *map(float, row), int(self.valid[i]))


class SensorSuite:
    """The sensors of ``n_boats`` boats, drawing noise from one seeded generator.

    Parameters
    ----------
    n_boats : int
    params : SensorParams
    rng : numpy.random.Generator
        Owned by the caller so that one seed fixes a whole run.
    """

    def __init__(self, n_boats: int, params: SensorParams, rng: np.random.Generator) -> None:
        self.n = int(n_boats)
        self.params = params
        self._rng = rng
        self._tick = 0
        self._gnss_err = np.zeros((self.n, 2))
        self._in_dropout = np.zeros(self.n, dtype=bool)

    def _step_dropouts(self) -> None:
        p = self.params
        if not (0.0 < p.gnss_dropout_mean_interval_s < np.inf):
            return
        dt = p.dt_s * p.gnss_every
        start = 1.0 - np.exp(-dt / p.gnss_dropout_mean_interval_s)
        stop = 1.0 - np.exp(-dt / p.gnss_dropout_mean_duration_s)
        r = self._rng.random(self.n)
        self._in_dropout = np.where(self._in_dropout, r >= stop, r < start)

    def sample(
        self,
        t_s: float,
        x: np.ndarray,
        xdot: np.ndarray,
        v_lee_mps: np.ndarray | None = None,
    ) -> FleetReadings:
        """Read every sensor of every boat.

        Parameters
        ----------
        t_s : float
            Time of the tick (s).
        x : ndarray, shape (N, 5)
            True states.
        xdot : ndarray, shape (N, 5)
            True state derivatives at ``t_s`` (from :func:`simulator.dynamics.f`); the GNSS
            velocity is ``xdot[:, :2]`` (over ground), the surge acceleration ``xdot[:, 2]``.
        v_lee_mps : ndarray, shape (N,), optional
            Leeway speed, whose turning adds ``−v_lee ω`` to the surge acceleration.
        """
        p, rng, n = self.params, self._rng, self.n
        values = np.empty((n, 8))
        valid = np.zeros(n, dtype=np.uint8)
        # Noise is drawn for every boat at every tick whatever the validity, so that a
        # dropout in one boat does not shift the random stream of the others.
        noise = rng.standard_normal((n, 8))
        gnss_tick = self._tick % p.gnss_every == 0
        if gnss_tick:
            self._step_dropouts()
            if p.gnss_corr_time_s > 0:
                a = np.exp(-p.dt_s * p.gnss_every / p.gnss_corr_time_s)
                self._gnss_err = (
                    a * self._gnss_err + np.sqrt(1 - a * a) * p.gnss_pos_std_m * noise[:, 0:2]
                )
            else:
                self._gnss_err = p.gnss_pos_std_m * noise[:, 0:2]
            ok = ~self._in_dropout
            values[:, 0:2] = x[:, 0:2] + self._gnss_err
            values[:, 2:4] = xdot[:, 0:2] + p.gnss_vel_std_mps * noise[:, 2:4]
            values[~ok, 0:4] = np.nan
            valid |= np.where(ok, VALID_GNSS, 0).astype(np.uint8)
        else:
            values[:, 0:4] = np.nan
        v, omega = x[:, V], x[:, OMEGA]
        ax = xdot[:, V] if v_lee_mps is None else xdot[:, V] - v_lee_mps * omega
        values[:, 4] = ax + p.imu_accel_std_mps2 * noise[:, 4]
        values[:, 5] = v * omega + p.imu_accel_std_mps2 * noise[:, 5]
        values[:, 6] = wrap_angle(x[:, THETA] + p.compass_std_rad * noise[:, 6])
        values[:, 7] = omega + p.gyro_std_radps * noise[:, 7]
        fails = rng.random((n, 3)) < np.array([p.imu_fail_p, p.compass_fail_p, p.gyro_fail_p])
        values[fails[:, 0], 4:6] = np.nan
        values[fails[:, 1], 6] = np.nan
        values[fails[:, 2], 7] = np.nan
        valid |= np.where(fails[:, 0], 0, VALID_IMU).astype(np.uint8)
        valid |= np.where(fails[:, 1], 0, VALID_HEADING).astype(np.uint8)
        valid |= np.where(fails[:, 2], 0, VALID_YAW_RATE).astype(np.uint8)
        self._tick += 1
        return FleetReadings(float(t_s), values, valid)
