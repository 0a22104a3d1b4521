"""Measurements as the GCS hands them to the estimator, and their vectorised preparation.

A :class:`Measurement` carries one telemetry sample: its own timestamp, the eight values
in the order of paper eq. (16) ``[x, ẋ, ẍ, y, ẏ, ÿ, θ, ω]`` but with the two
accelerations in the BODY frame as the boat sends them (surge, sway to port), and a
validity flag per value. :func:`prepare` turns a batch of such samples, given the
filters' predicted state, into what the Kalman update needs: ENU measurements, the
final 0/1 mask with one reason per masked component, the diagonal of ``R`` and the
innovations. The same function serves the per-vessel and the fleet filter, so both mask
exactly alike.

Decisions (the paper is silent):

- A component is masked, first reason wins, when its frame was ``lost``, its validity
  bit is clear (``invalid``), it is NaN/inf (``nonfinite``), no heading can be trusted to
  rotate it (``no_heading``, accelerations only) or its innovation fails the χ² gate
  (``gate``). The gate is per component: ``y_i² / S_ii`` against the χ²(1) quantile, with
  ``S_ii = P_ii + R_ii`` from the prior. Per component (rather than per axis block) means
  one bad value does not discard its good neighbours, and it names the culprit.
- ENU accelerations need both body components; if either is masked, both are, under
  the partner's reason.
- Rotation heading: the measured heading if it passed its own checks and gate;
  otherwise the predicted heading if its σ is at most ``max_heading_sigma_rad``;
  otherwise both accelerations are masked. The heading's own uncertainty ``σθ²`` adds
  ``|a|² σθ²`` to both accelerations' variance (an isotropic bound of the rank-one term
  ``σθ² (J a)(J a)ᵀ``), which keeps the x and y axes decoupled. The small correlation
  between that error and the heading measurement itself is neglected.
- Rotated body noise: ``Rot diag(σ_surge², σ_sway²) Rotᵀ`` exactly (``isotropic=False``,
  per-vessel filter), or the isotropic bound ``max(σ_surge², σ_sway²) I``
  (``isotropic=True``, fleet filter, keeps the 3×3 blocks exact). With the default equal
  σ both are identical.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dialect.angles import wrap_angle
from estimator.config import EstimatorConfig, NoiseConfig
from estimator.errors import EstimatorShapeError

#: Names of the eight measurement components, in order.
COMPONENTS: tuple[str, ...] = (
    "x_m",
    "vx_mps",
    "ax_body_mps2",
    "y_m",
    "vy_mps",
    "ay_body_mps2",
    "heading_rad",
    "yaw_rate_radps",
)
#: Names of the nine state entries, in order.
STATE: tuple[str, ...] = (
    "x_m",
    "vx_mps",
    "ax_mps2",
    "y_m",
    "vy_mps",
    "ay_mps2",
    "heading_rad",
    "yaw_rate_radps",
    "yaw_acc_radps2",
)

OK, LOST, INVALID, NONFINITE, NO_HEADING, GATE = range(6)
#: Names of the per-component masking reasons, indexed by reason code - 1.
REASONS: tuple[str, ...] = ("lost", "invalid", "nonfinite", "no_heading", "gate")

_IAX, _IAY, _IHDG = 2, 5, 6


def _as_valid(valid: object) -> np.ndarray:
    if isinstance(valid, (int, np.integer)):
        if not 0 <= int(valid) < 256:
            raise EstimatorShapeError(f"valid bitmask={valid!r} must be in [0, 255]")
        return np.array([(int(valid) >> i) & 1 for i in range(8)], dtype=bool)
    arr = np.asarray(valid, dtype=bool)
    if arr.shape != (8,):
        raise EstimatorShapeError(f"valid has shape {arr.shape}, expected (8,) or an 8-bit int")
    return arr


@dataclass(frozen=True, eq=False)
class Measurement:
    """One telemetry sample of one vessel.

    Attributes
    ----------
    t_s : float
        Sample time, s (the boat's timestamp on the GCS clock).
    z : ndarray, (8,)
        ``[x_m, vx_mps, ax_body_mps2, y_m, vy_mps, ay_body_mps2, heading_rad,
        yaw_rate_radps]``: ENU position and velocity, BODY-frame accelerations (surge,
        sway to port), ENU heading (CCW from east), yaw rate (CCW positive).
    valid : ndarray of bool, (8,)
        Validity per component; an int is read as a bitmask (bit i = component i).
    lost : bool
        The frame never arrived (or failed its checksum): only the time is known.
    """

    t_s: float
    z: np.ndarray
    valid: np.ndarray
    lost: bool = False

    def __post_init__(self) -> None:
        z = np.array(self.z, dtype=float).reshape(-1)
        if z.shape != (8,):
            raise EstimatorShapeError(
                f"z has {z.size} values, expected 8 ({', '.join(COMPONENTS)})"
            )
        v = _as_valid(self.valid).copy()
        z.setflags(write=False)
        v.setflags(write=False)
        object.__setattr__(self, "z", z)
        object.__setattr__(self, "valid", v)
        object.__setattr__(self, "t_s", float(self.t_s))
        object.__setattr__(self, "lost", bool(self.lost))

    @classmethod
    def lost_frame(cls, t_s: float) -> Measurement:
        """A sample whose frame was lost: all components masked with reason ``lost``."""
        return cls(t_s, np.full(8, np.nan), np.zeros(8, dtype=bool), lost=True)


@dataclass(frozen=True)
class Prepared:
    """Output of :func:`prepare`, every array component-major.

    Attributes
    ----------
    z : ndarray, (8, B)
        Measurements with accelerations rotated into ENU (masked entries are 0).
    mask : ndarray of bool, (8, B)
    reason : ndarray of int8, (8, B)
        0 where used, else a code whose name is ``REASONS[code - 1]``.
    r : ndarray, (8, B)
        Diagonal of ``R``.
    rxy : ndarray, (B,)
        Covariance between the ENU x and y accelerations (0 when isotropic).
    """

    z: np.ndarray
    mask: np.ndarray
    reason: np.ndarray
    r: np.ndarray
    rxy: np.ndarray


_VARIANCES: dict[NoiseConfig, np.ndarray] = {}


def _variances(noise: NoiseConfig) -> np.ndarray:
    # NoiseConfig is frozen (hashable); the cached array is read-only.
    v = _VARIANCES.get(noise)
    if v is None:
        if len(_VARIANCES) >= 64:
            _VARIANCES.clear()
        v = _VARIANCES[noise] = sensor_variances(noise)
        v.setflags(write=False)
    return v


def sensor_variances(noise: NoiseConfig) -> np.ndarray:
    """Variances of the eight components with body accelerations, (8,)."""
    s_ax, s_ay = noise.accel_sigma_mps2
    variances: np.ndarray = (
        np.array(
            [
                noise.position_sigma_m,
                noise.velocity_sigma_mps,
                s_ax,
                noise.position_sigma_m,
                noise.velocity_sigma_mps,
                s_ay,
                noise.heading_sigma_rad,
                noise.yaw_rate_sigma_radps,
            ]
        )
        ** 2
    )
    return variances


def _precheck(
    zT: np.ndarray, validT: np.ndarray, lost: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Per-component usability before gating, (8, B) bool, and the finite flags."""
    finite = np.isfinite(zT)
    ok = validT & finite
    if lost.any():
        ok[:, lost] = False
    # ENU accelerations need both body components.
    pair = ok[_IAX] & ok[_IAY]
    ok[_IAX] = pair
    ok[_IAY] = pair
    return ok, finite


def _reasons(
    mask: np.ndarray,
    validT: np.ndarray,
    finite: np.ndarray,
    lost: np.ndarray,
    no_h: np.ndarray | None,
) -> np.ndarray:
    # int8 arithmetic instead of np.where over (8, B): where(c, a, b) = b + c (a - b) with
    # c a bool viewed as 0/1, ~1 ns per element faster each, and exact on small integers.
    code = finite.view(np.int8) * np.int8(GATE - NONFINITE)
    code += np.int8(NONFINITE - INVALID)
    code *= validT.view(np.int8)
    code += np.int8(INVALID)
    if lost.any():
        code[:, lost] = LOST
    ca, cb = code[_IAX], code[_IAY]
    # a component masked only because its partner was gets the partner's reason (where
    # both are gated, taking the partner's code changes nothing)
    na = np.where(ca == GATE, cb, ca)
    nb = np.where(cb == GATE, ca, cb)
    if no_h is not None:
        na[no_h & (na == GATE)] = NO_HEADING
        nb[no_h & (nb == GATE)] = NO_HEADING
    code[_IAX] = na
    code[_IAY] = nb
    code *= (~mask).view(np.int8)  # OK (0) where used
    out: np.ndarray = code
    return out


def _rotate(
    ax: np.ndarray,
    ay: np.ndarray,
    heading: np.ndarray,
    hvar: np.ndarray | float,
    noise: NoiseConfig,
    isotropic: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """Body accelerations to east/north and their variances; ``rxy`` None when isotropic."""
    c = np.cos(heading)
    s = np.sin(heading)
    s2_ax, s2_ay = (v * v for v in noise.accel_sigma_mps2)
    extra = (ax * ax + ay * ay) * hvar
    if isotropic:
        rx = extra + max(s2_ax, s2_ay)
        ry = rx
        rxy = None
    else:
        rx = c * c * s2_ax + s * s * s2_ay + extra
        ry = s * s * s2_ax + c * c * s2_ay + extra
        rxy = c * s * (s2_ax - s2_ay)
    return c * ax - s * ay, s * ax + c * ay, rx, ry, rxy


def prepare(
    zT: np.ndarray,
    validT: np.ndarray,
    lost: np.ndarray,
    hx: np.ndarray,
    pdiag: np.ndarray,
    config: EstimatorConfig,
    gate_threshold: float,
    *,
    isotropic: bool,
) -> Prepared:
    """Rotate, mask and gate a batch of B samples against their predicted states.

    Parameters
    ----------
    zT : ndarray, (8, B)
        Raw components (body accelerations), component-major.
    validT : ndarray of bool, (8, B)
    lost : ndarray of bool, (B,)
    hx : ndarray, (8, B)
        Predicted measurement, i.e. state entries 0..7 of the prior.
    pdiag : ndarray, (8, B)
        Prior variances of state entries 0..7.
    config : EstimatorConfig
    gate_threshold : float
        χ²(1) threshold (``inf`` disables the gate).
    isotropic : bool
        Use the isotropic acceleration noise bound (see module docstring).
    """
    noise = config.noise
    var = _variances(noise)
    B = zT.shape[1]
    ok, finite = _precheck(zT, validT, lost)
    z = np.where(ok, zT, 0.0)
    r = np.empty((8, B))
    r[:] = var[:, None]

    y_h = wrap_angle(z[_IHDG] - hx[_IHDG])
    heading_ok = ok[_IHDG] & (y_h * y_h <= gate_threshold * (pdiag[_IHDG] + var[_IHDG]))
    pred_ok = pdiag[_IHDG] <= config.max_heading_sigma_rad**2
    if heading_ok.all():
        heading, hvar = z[_IHDG], var[_IHDG]
        no_h = None
    else:
        heading = np.where(heading_ok, z[_IHDG], hx[_IHDG])
        hvar = np.where(heading_ok, var[_IHDG], pdiag[_IHDG])
        no_h = ok[_IAX] & ~heading_ok & ~pred_ok
        ok[_IAX] &= ~no_h
        ok[_IAY] &= ~no_h
    aE, aN, rx, ry, rxy = _rotate(z[_IAX], z[_IAY], heading, hvar, noise, isotropic)
    z[_IAX] = aE
    z[_IAY] = aN
    r[_IAX] = rx
    r[_IAY] = ry

    y = np.subtract(z, hx)
    y[_IHDG] = y_h
    y *= y
    lim = np.add(pdiag, r)
    lim *= gate_threshold
    mask = np.less_equal(y, lim)
    mask &= ok
    if mask.all():
        reason = np.zeros((8, B), dtype=np.int8)
    else:
        reason = _reasons(mask, validT, finite, lost, no_h)
        z = np.where(mask, z, 0.0)
    if rxy is None:
        rxy = np.zeros(B)
    else:
        rxy = np.where(mask[_IAX] & mask[_IAY], rxy, 0.0)
    return Prepared(z=z, mask=mask, reason=reason, r=r, rxy=rxy)


def initial_state(
    zT: np.ndarray,
    validT: np.ndarray,
    lost: np.ndarray,
    config: EstimatorConfig,
    *,
    isotropic: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """State and variances from first samples, for vessels without a prior.

    A vessel initialises on its first sample with valid, finite x and y positions.
    Measured components take the value and their sensor variance; accelerations only if
    the measured heading is usable to rotate them; everything else starts at 0 with the
    :class:`~estimator.config.InitConfig` σ.

    Returns
    -------
    ok : ndarray of bool, (B,)
        Which samples can initialise.
    x : ndarray, (9, B)
    pdiag : ndarray, (9, B)
        Diagonal prior covariance.
    """
    B = zT.shape[1]
    used, _ = _precheck(zT, validT, lost)
    ok = used[0] & used[3]
    init_var = np.asarray(config.init.sigma, dtype=float) ** 2
    x = np.zeros((9, B))
    pdiag = np.broadcast_to(init_var[:, None], (9, B)).copy()
    var = sensor_variances(config.noise)
    used[_IAX] &= used[_IHDG]
    used[_IAY] &= used[_IHDG]
    zz = np.where(used, zT, 0.0)
    aE, aN, rx, ry, _ = _rotate(
        zz[_IAX], zz[_IAY], zz[_IHDG], np.full(B, var[_IHDG]), config.noise, isotropic
    )
    zz[_IAX] = aE
    zz[_IAY] = aN
    zz[_IHDG] = wrap_angle(zz[_IHDG])
    rr = np.broadcast_to(var[:, None], (8, B)).copy()
    rr[_IAX] = rx
    rr[_IAY] = ry
    x[:8] = np.where(used, zz, 0.0)
    pdiag[:8] = np.where(used, rr, pdiag[:8])
    return ok, x, pdiag
