"""The boat's own navigation filter: what its autopilot believes from its sensors.

The GCS runs the paper's masked Kalman filter (package ``estimator``); the boat's inner loop
needs its own estimate too, because it steers on its sensors while the link is slow or
down. This is the usual small autopilot filter: per horizontal axis a position–velocity
Kalman filter driven by the IMU acceleration rotated into ENU (the control input of the
prediction) and corrected by GNSS position and velocity; heading integrates the gyro and is
corrected by the compass with a scalar Kalman gain. Missing readings (NaN) only predict, so
a GNSS dropout dead-reckons on the IMU. All arrays are per fleet, shape (N, ...).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dialect.angles import wrap_angle
from simulator.sensors import FleetReadings, SensorParams


@dataclass(frozen=True)
class NavParams:
    """Noise model of the navigation filter (defaults follow the sensor noise).

    Attributes
    ----------
    accel_std_mps2 : float
        Process noise of the acceleration input, per axis; larger than the IMU noise to
        cover unmodelled accelerations (leeway, gusts).
    gnss_pos_std_m, gnss_vel_std_mps, compass_std_rad : float
        Measurement noise the filter assumes.
    heading_rate_std_radps : float
        Process noise of the heading integration (gyro noise and bias).
    """

    accel_std_mps2: float = 0.1
    gnss_pos_std_m: float = 0.5
    gnss_vel_std_mps: float = 0.05
    compass_std_rad: float = 0.02
    heading_rate_std_radps: float = 0.01

    @classmethod
    def from_sensors(cls, sensors: SensorParams) -> NavParams:
        """Filter noise matched to the sensor noise (never exactly zero)."""
        return cls(
            accel_std_mps2=max(2.0 * sensors.imu_accel_std_mps2, 0.02),
            gnss_pos_std_m=max(sensors.gnss_pos_std_m, 0.01),
            gnss_vel_std_mps=max(sensors.gnss_vel_std_mps, 0.005),
            compass_std_rad=max(sensors.compass_std_rad, 0.002),
            heading_rate_std_radps=max(2.0 * sensors.gyro_std_radps, 0.002),
        )


class NavFilter:
    """Position, velocity, heading and yaw-rate estimates of ``N`` boats.

    Parameters
    ----------
    x0 : ndarray, shape (N, 5)
        Initial states; the filter starts from them with small uncertainty (the boat
        has been lying at its start point with GNSS on).
    params : NavParams
    """

    def __init__(self, x0: np.ndarray, params: NavParams) -> None:
        x0 = np.asarray(x0, dtype=float)
        n = x0.shape[0]
        self.params = params
        # Per axis (east, north): state [p, v]; shape (N, 2 axes, 2).
        self.s = np.zeros((n, 2, 2))
        self.s[:, :, 0] = x0[:, 0:2]
        self.s[:, 0, 1] = x0[:, 2] * np.cos(x0[:, 3])
        self.s[:, 1, 1] = x0[:, 2] * np.sin(x0[:, 3])
        self.P = np.tile(np.diag([params.gnss_pos_std_m**2, params.gnss_vel_std_mps**2]), (n, 1, 1))
        self.theta = x0[:, 3].copy()
        self.P_theta = np.full(n, params.compass_std_rad**2)
        self.omega = x0[:, 4].copy()
        self._a_enu = np.zeros((n, 2))
        self._t_s: float | None = None

    def update(self, r: FleetReadings) -> None:
        """Predict to ``r.t_s`` with the previous inertial readings, then fuse ``r``."""
        p = self.params
        dt = 0.0 if self._t_s is None else r.t_s - self._t_s
        self._t_s = r.t_s
        if dt > 0:
            F = np.array([[1.0, dt], [0.0, 1.0]])
            Bu = np.stack([0.5 * dt * dt * self._a_enu, dt * self._a_enu], axis=-1)
            self.s = self.s @ F.T + Bu
            G = np.array([0.5 * dt * dt, dt])
            Q = p.accel_std_mps2**2 * np.outer(G, G)
            self.P = F @ self.P @ F.T + Q
            self.theta = wrap_angle(self.theta + self.omega * dt)
            self.P_theta = self.P_theta + (p.heading_rate_std_radps * dt) ** 2
        z = r.values
        # GNSS: a 2-vector measurement of the whole axis state, H = I.
        ok = ~np.isnan(z[:, 0]) & ~np.isnan(z[:, 2])
        if np.any(ok):
            R = np.diag([p.gnss_pos_std_m**2, p.gnss_vel_std_mps**2])
            zz = np.stack([z[ok][:, 0:2], z[ok][:, 2:4]], axis=-1)  # (M, 2 axes, 2)
            P = self.P[ok]
            S = P + R
            K = P @ np.linalg.inv(S)  # (M, 2, 2), same for both axes
            innov = zz - self.s[ok]
            self.s[ok] = self.s[ok] + np.einsum("mij,maj->mai", K, innov)
            IKH = np.eye(2) - K
            # Joseph form keeps P symmetric positive definite.
            self.P[ok] = IKH @ P @ IKH.transpose(0, 2, 1) + K @ R @ K.transpose(0, 2, 1)
        hd = z[:, 6]
        ok = ~np.isnan(hd)
        if np.any(ok):
            k = self.P_theta[ok] / (self.P_theta[ok] + p.compass_std_rad**2)
            self.theta[ok] = wrap_angle(self.theta[ok] + k * wrap_angle(hd[ok] - self.theta[ok]))
            self.P_theta[ok] = (1.0 - k) * self.P_theta[ok]
        gy = z[:, 7]
        ok = ~np.isnan(gy)
        self.omega[ok] = gy[ok]
        ax, ay = z[:, 4], z[:, 5]
        ok = ~np.isnan(ax)
        c, s = np.cos(self.theta), np.sin(self.theta)
        a_enu = np.stack([c * ax - s * ay, s * ax + c * ay], axis=-1)
        self._a_enu[ok] = a_enu[ok]
        self._a_enu[~ok] = 0.0

    @property
    def position(self) -> np.ndarray:
        """Estimated position (east, north), shape (N, 2) (m)."""
        return self.s[:, :, 0]

    @property
    def velocity(self) -> np.ndarray:
        """Estimated velocity over ground (east, north), shape (N, 2) (m/s)."""
        return self.s[:, :, 1]

    @property
    def surge_speed(self) -> np.ndarray:
        """Estimated speed along the heading, shape (N,) (m/s)."""
        v = self.velocity
        return v[:, 0] * np.cos(self.theta) + v[:, 1] * np.sin(self.theta)
