"""Inner-loop control: LQR on the paper's surge and yaw model (eq. 19-21).

The linear model of eq. (19) has the state ``x = [v, θ, ω]`` and the input
``u = [thrust, torque]``::

    A = [[−β_v/m, 0, 0], [0, 0, 1], [0, 0, −β_ω/I]],   B = [[1/m, 0], [0, 0], [0, 1/I]]

The optimal state feedback ``F_opt = R⁻¹ Bᵀ P`` comes from the continuous algebraic Riccati
equation (``scipy.linalg.solve_continuous_are``), weights in Bryson's form (one over the
square of the acceptable error or effort). The reference gain of eq. (21) makes the
tracked outputs ``r = [v, θ]`` reach their reference in steady state::

    N = −(C (A − B F_opt)⁻¹ B)⁻¹,   C = [[1, 0, 0], [0, 1, 0]]

so the control law ``u = N r − F_opt x`` of the paper. Path following also needs a yaw
rate reference and a feed-forward that makes a steady turn cost no error, so the law used
is the equivalent error form ``u = u_ff(r) − F_opt (x − x_ref)`` with the heading error
wrapped to (−π, π]; with a constant reference and zero yaw rate it equals ``N r − F_opt x``
(a test checks this). Inputs are then clipped to the actuator limits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from dialect.angles import wrap_angle
from simulator.dynamics import BoatParams, saturate
from simulator.errors import SimulatorParameterError


@dataclass(frozen=True)
class LqrWeights:
    """Bryson weights: the acceptable size of each error and input.

    Attributes
    ----------
    speed_err_mps, heading_err_rad, yaw_rate_err_radps : float
        State errors that cost as much as ``thrust_n`` and ``torque_nm`` of effort.
    thrust_n, torque_nm : float
    """

    speed_err_mps: float = 0.1
    heading_err_rad: float = 0.1
    yaw_rate_err_radps: float = 0.1
    thrust_n: float = 40.0
    torque_nm: float = 4.0

    def __post_init__(self) -> None:
        for name in (
            "speed_err_mps",
            "heading_err_rad",
            "yaw_rate_err_radps",
            "thrust_n",
            "torque_nm",
        ):
            if not getattr(self, name) > 0:
                raise SimulatorParameterError(
                    f"LqrWeights.{name} = {getattr(self, name)!r}: must be > 0"
                )

    @property
    def Q(self) -> np.ndarray:
        return np.diag(
            [self.speed_err_mps**-2, self.heading_err_rad**-2, self.yaw_rate_err_radps**-2]
        )

    @property
    def R(self) -> np.ndarray:
        return np.diag([self.thrust_n**-2, self.torque_nm**-2])


@dataclass(frozen=True, eq=False)
class LqrGains:
    """The linear model and its LQR gains.

    Attributes
    ----------
    A : ndarray, shape (3, 3)
    B : ndarray, shape (3, 2)
    C : ndarray, shape (2, 3)
        Tracked outputs ``[v, θ]``.
    F_opt : ndarray, shape (2, 3)
        State feedback, eq. (20).
    N : ndarray, shape (2, 2)
        Reference gain, eq. (21).
    P : ndarray, shape (3, 3)
        Riccati solution.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    F_opt: np.ndarray
    N: np.ndarray
    P: np.ndarray

    @property
    def closed_loop_poles(self) -> np.ndarray:
        """Eigenvalues of ``A − B F_opt`` (rad/s)."""
        return np.linalg.eigvals(self.A - self.B @ self.F_opt)


def linear_model(params: BoatParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C)`` of eq. (19) for ``params``."""
    m, bv = params.mass_kg, params.surge_drag_nspm
    inertia, bw = params.yaw_inertia_kgm2, params.yaw_drag_nmspr
    A = np.array([[-bv / m, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -bw / inertia]])
    B = np.array([[1.0 / m, 0.0], [0.0, 0.0], [0.0, 1.0 / inertia]])
    C = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    return A, B, C


def design_lqr(params: BoatParams, weights: LqrWeights | None = None) -> LqrGains:
    """Compute ``F_opt`` (eq. 20) and ``N`` (eq. 21) for the boat ``params``."""
    weights = LqrWeights() if weights is None else weights
    A, B, C = linear_model(params)
    Q, R = weights.Q, weights.R
    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    F_opt = np.linalg.solve(R, B.T @ P)
    N = -np.linalg.inv(C @ np.linalg.solve(A - B @ F_opt, B))
    return LqrGains(A=A, B=B, C=C, F_opt=F_opt, N=N, P=P)


def feedforward(
    ref: np.ndarray, params: BoatParams, ref_rate: np.ndarray | None = None
) -> np.ndarray:
    """Inputs that hold the reference ``[v, θ, ω]`` in steady state (and follow its rate).

    Parameters
    ----------
    ref : ndarray, shape (..., 3)
        ``[speed_mps, heading_rad, yaw_rate_radps]``.
    ref_rate : ndarray, shape (..., 3), optional
        Its time derivative; adds ``m v̇_ref`` and ``I ω̇_ref``.

    Returns
    -------
    ndarray, shape (..., 2)
    """
    ref = np.asarray(ref, dtype=float)
    u = np.empty(ref.shape[:-1] + (2,))
    u[..., 0] = params.surge_drag_nspm * ref[..., 0]
    u[..., 1] = params.yaw_drag_nmspr * ref[..., 2]
    if ref_rate is not None:
        u[..., 0] += params.mass_kg * ref_rate[..., 0]
        u[..., 1] += params.yaw_inertia_kgm2 * ref_rate[..., 2]
    return u


def control_law(
    x_hat: np.ndarray,
    ref: np.ndarray,
    gains: LqrGains,
    params: BoatParams,
    ref_rate: np.ndarray | None = None,
) -> np.ndarray:
    """Saturated LQR tracking law ``u = sat(u_ff(ref) − F_opt (x̂ − ref))``.

    Parameters
    ----------
    x_hat : ndarray, shape (..., 3)
        Estimated ``[v_mps, θ_rad, ω_radps]``.
    ref : ndarray, shape (..., 3)
        Reference ``[v_mps, θ_rad, ω_radps]``.
    gains : LqrGains
    params : BoatParams
    ref_rate : ndarray, shape (..., 3), optional

    Returns
    -------
    ndarray, shape (..., 2)
        ``[thrust_n, torque_nm]`` within the actuator limits.
    """
    err = np.asarray(x_hat, dtype=float) - np.asarray(ref, dtype=float)
    err[..., 1] = wrap_angle(err[..., 1])
    u = feedforward(ref, params, ref_rate) - err @ gains.F_opt.T
    return saturate(u, params)
