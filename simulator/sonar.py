"""A boat's echosounder: single-beam or multibeam, pinging a :class:`~simulator.seabed.Seabed`.

:class:`SonarSpec` is what a sounder's data sheet says; :class:`Sonar` turns a ping of the boat's
**true** pose into a :class:`Ping` of per-beam slant ranges (physics: the beams hit the sea floor
where the boat really is). What the boat makes of them (where it believes the soundings are, from
its own navigation) is :mod:`simulator.vehicle.soundings`' business, not this module's.

Geometry. The transducer sits ``draft_m`` below the surface at the boat's position; the boat is
level (the dynamics have no roll or pitch). Beam ``k`` points at across-track angle ``θ_k``
(rad, + to starboard, 0 straight down): equiangular across ``swath_rad`` for a multibeam, one
beam at ``θ = 0`` for a single-beam. Starboard in the local ENU frame, for a heading ``ψ``
(ENU yaw: 0 east, counter-clockwise) is ``(sin ψ, −cos ψ)``. A beam's ray meets the seabed at the
slant range ``r`` where ``draft + r·cos θ = D(p + r·sin θ·starboard)``, found by fixed-point
iteration from the nadir depth (it contracts while the seabed's slope toward the beam stays under
``1/tan θ``: 0.58 at 60°; a beam that does not converge, or meets NaN seabed or lies beyond
``max_range_m``, gives no return). Depth is then ``r·cos θ + draft``.

The footprint. A beam ``footprint_rad`` wide sees a patch of sea floor, sampled at its centre
and at ±half the width across and along track: a multibeam's bottom detection reports the
patch's mean depth; a single-beam reports its first return, the shallowest of the patch (why a
single-beam finds a shoal's top). On a flat seabed both are the centre's depth.

Noise, as a data sheet states it (1σ): ``σ(d, θ) = (sigma_a_m + sigma_b·d) / cos θ``: e.g.
0.01 m + 0.1 % of depth at nadir, twice that at 60° (the angle's error grows the outer beams'
depth error). Gaussian, independent per beam and ping (:meth:`SonarSpec.sigma_m`).

Per-ping errors, common to the beams of a ping: what a total propagated uncertainty (TPU) model
adds to the sounder's own noise (Hare, Godin & Mayer 1995; CUBE's inputs), each a first-order
Gauss–Markov process in time (1σ, correlation time), so that the pings of one pass over a cell
share most of it and no number of soundings averages it away:

- **heave residual** ``e_h`` (m): what the motion sensor leaves of the waves' heave, 3 cm
  over 2 s by default; every beam's depth moves by ``e_h``;
- **roll residual** ``e_r`` (rad): 0.05° over 2 s; a beam meant at ``θ`` points at ``θ + e_r``,
  which reads as a depth error ``across·e_r`` (``across = r·sin θ``: 1.5 cm at 17 m out) — the
  swath tilts (its 1 cm of horizontal shift is left out);
- **sound speed** ``e_c`` (relative, δc/c): 0.07 % (1 m/s) over 120 s: the range scales by
  ``1 + e_c`` and, through Snell's law at the array, the steering angle moves by ``tan θ·e_c``,
  together ``δd = d·e_c·(1 − tan²θ)`` (:meth:`SonarSpec.ping_factors`): 7 mm at nadir over 10 m,
  −14 mm at 60°, the outer beams' "smile" of a wrong sound-speed profile.

:meth:`SonarSpec.ping_factors` and :meth:`SonarSpec.ping_sigmas` are the model a boat's
gridder uses to state its cells' uncertainty (the same numbers the simulation draws from, as a
real TPU model is the survey's own estimate of its sensors). Fliers (gross errors: multipath, fish,
bubbles) hit a fraction ``flier_p`` of soundings: the depth is moved by 20–70 % of itself,
shallower or deeper at random. Pings during a tight turn (``|yaw rate| > dropout_yaw_rate_radps``)
get no returns (the array loses the bottom). A ping's soundings are ready ``latency_s`` after
its time (its time tag is the ping's own: sounders tag pings on a PPS-disciplined clock). The
water temperature at the transducer is one value per ping (its mean plus white noise).

Everything of a ping is numpy over its K beams; the random draws per ping are the same in number
whatever happens (dropout, land), so one seed gives the same run.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Literal, Protocol

import numpy as np
import numpy.typing as npt

from simulator.errors import SimulatorParameterError

#: Fixed-point iterations for a beam's slant range, and the convergence test (m).
_RAY_ITERATIONS = 12
_RAY_TOL_M = 1e-3
#: Footprint samples: (across, along) offsets in half-widths; the first is the beam's centre.
_FOOTPRINT = np.array([(0.0, 0.0), (-1.0, 0.0), (1.0, 0.0), (0.0, -1.0), (0.0, 1.0)])


class SeabedLike(Protocol):
    """What a sonar needs of a seabed: depth (m, positive down, NaN unknown) at local ENU points."""

    def depth_m(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class SonarSpec:
    """A sounder's data sheet.

    Attributes
    ----------
    kind : "single" or "multi"
        Single-beam (one nadir beam) or multibeam.
    beams : int
        Beams across the swath (multibeam; a single-beam has 1).
    swath_rad : float
        Full across-track swath angle of a multibeam (rad), 120° by default.
    ping_rate_hz : float
        Pings per second.
    footprint_rad : float
        A beam's width (rad, full angle): 1.5° for a multibeam, 8° for a single-beam.
    sigma_a_m, sigma_b : float
        Nadir 1σ depth noise ``a + b·depth`` (m, and a fraction of depth).
    latency_s : float
        From a ping to its soundings being available (s), 10–100 ms.
    dropout_yaw_rate_radps : float
        Above this yaw rate (rad/s) a ping gets no returns.
    flier_p : float
        Probability that a sounding is a flier (gross error).
    draft_m : float
        Transducer depth below the surface (m).
    max_range_m : float
        Longest slant range the sounder reports (m).
    temp_c, temp_noise_c : float
        Water temperature at the transducer (°C) and its 1σ noise per ping.
    heave_sigma_m, heave_tau_s : float
        Heave residual common to a ping's beams: 1σ (m) and correlation time (s).
    roll_sigma_rad, roll_tau_s : float
        Roll residual common to a ping's beams: 1σ (rad) and correlation time (s).
    sound_speed_sigma, sound_speed_tau_s : float
        Relative sound-speed error δc/c common to a ping's beams: 1σ (a fraction) and
        correlation time (s).
    """

    kind: Literal["single", "multi"] = "multi"
    beams: int = 64
    swath_rad: float = math.radians(120.0)
    ping_rate_hz: float = 10.0
    footprint_rad: float = math.radians(1.5)
    sigma_a_m: float = 0.01
    sigma_b: float = 0.001
    latency_s: float = 0.05
    dropout_yaw_rate_radps: float = 0.15
    flier_p: float = 0.005
    draft_m: float = 0.3
    max_range_m: float = 200.0
    temp_c: float = 12.0
    temp_noise_c: float = 0.02
    heave_sigma_m: float = 0.03
    heave_tau_s: float = 2.0
    roll_sigma_rad: float = math.radians(0.05)
    roll_tau_s: float = 2.0
    sound_speed_sigma: float = 0.0007
    sound_speed_tau_s: float = 120.0

    def __post_init__(self) -> None:
        if self.kind not in ("single", "multi"):
            raise SimulatorParameterError(
                f"sonar kind = {self.kind!r}: must be 'single' or 'multi'"
            )
        if self.kind == "single" and self.beams != 1:
            raise SimulatorParameterError(f"single-beam sonar: beams = {self.beams!r}: must be 1")
        if self.kind == "multi" and not 2 <= self.beams <= 1024:
            raise SimulatorParameterError(f"multibeam beams = {self.beams!r}: must be in [2, 1024]")
        checks = (
            ("swath_rad", self.swath_rad, 0.0, math.radians(160.0)),
            ("ping_rate_hz", self.ping_rate_hz, 0.1, 100.0),
            ("footprint_rad", self.footprint_rad, 0.0, math.radians(30.0)),
            ("sigma_a_m", self.sigma_a_m, 0.0, 1.0),
            ("sigma_b", self.sigma_b, 0.0, 0.1),
            ("latency_s", self.latency_s, 0.0, 1.0),
            ("dropout_yaw_rate_radps", self.dropout_yaw_rate_radps, 0.0, 10.0),
            ("flier_p", self.flier_p, 0.0, 0.5),
            ("draft_m", self.draft_m, 0.0, 5.0),
            ("max_range_m", self.max_range_m, 1.0, 2000.0),
            ("temp_c", self.temp_c, -2.0, 40.0),
            ("temp_noise_c", self.temp_noise_c, 0.0, 5.0),
            ("heave_sigma_m", self.heave_sigma_m, 0.0, 2.0),
            ("heave_tau_s", self.heave_tau_s, 0.01, 3600.0),
            ("roll_sigma_rad", self.roll_sigma_rad, 0.0, 0.1),
            ("roll_tau_s", self.roll_tau_s, 0.01, 3600.0),
            ("sound_speed_sigma", self.sound_speed_sigma, 0.0, 0.05),
            ("sound_speed_tau_s", self.sound_speed_tau_s, 0.01, 86_400.0),
        )
        for name, value, lo, hi in checks:
            if not (isinstance(value, (int, float)) and lo <= value <= hi):
                raise SimulatorParameterError(f"sonar {name} = {value!r}: must be in [{lo}, {hi}]")
        if self.sigma_a_m <= 0 and self.sigma_b <= 0:
            raise SimulatorParameterError("sonar sigma_a_m and sigma_b are both 0: no noise model")

    @classmethod
    def single_beam(cls, **overrides: object) -> SonarSpec:
        """A single-beam echosounder: one nadir beam 8° wide (overrides as keywords)."""
        fields: dict[str, object] = {
            "kind": "single",
            "beams": 1,
            "footprint_rad": math.radians(8.0),
        }
        fields.update(overrides)
        return cls(**fields)  # type: ignore[arg-type]

    def angles_rad(self) -> np.ndarray:
        """Across-track beam angles (rad, + starboard), shape (beams,)."""
        if self.kind == "single":
            return np.zeros(1)
        half = 0.5 * self.swath_rad
        return np.linspace(-half, half, self.beams)

    def sigma_m(self, depth_m: npt.ArrayLike, angle_rad: npt.ArrayLike) -> np.ndarray:
        """1σ depth noise (m) of a sounding at ``depth_m`` (m) on a beam at ``angle_rad``."""
        depth = np.asarray(depth_m, dtype=float)
        return (self.sigma_a_m + self.sigma_b * depth) / np.cos(np.asarray(angle_rad, dtype=float))

    def ping_factors(self, depth_m: npt.ArrayLike, angle_rad: npt.ArrayLike) -> np.ndarray:
        """How a ping's common errors move each sounding's depth: shape (..., 3), m per unit.

        Columns are heave (1: m per m), roll (``across = (d − draft)·tan θ``: m per rad) and
        sound speed (``d·(1 − tan²θ)``: m per unit δc/c), for soundings at ``depth_m`` (m) on
        beams at ``angle_rad``; a sounding's depth error is ``factors · (e_h, e_r, e_c)``.
        """
        depth = np.asarray(depth_m, dtype=float)
        tan = np.tan(np.asarray(angle_rad, dtype=float))
        out = np.empty(np.broadcast_shapes(depth.shape, tan.shape) + (3,))
        out[..., 0] = 1.0
        out[..., 1] = (depth - self.draft_m) * tan
        out[..., 2] = depth * (1.0 - tan * tan)
        return out

    def ping_sigmas(self) -> tuple[np.ndarray, np.ndarray]:
        """The ping's common errors ``(e_h, e_r, e_c)``: their 1σ and correlation times (s)."""
        sig = np.array([self.heave_sigma_m, self.roll_sigma_rad, self.sound_speed_sigma])
        tau = np.array([self.heave_tau_s, self.roll_tau_s, self.sound_speed_tau_s])
        return sig, tau

    def tpu_sigma_m(self, depth_m: npt.ArrayLike, angle_rad: npt.ArrayLike) -> np.ndarray:
        """A single sounding's total vertical 1σ (m): the sounder's noise and the ping's errors."""
        sig, _ = self.ping_sigmas()
        common = np.sqrt(np.sum((self.ping_factors(depth_m, angle_rad) * sig) ** 2, axis=-1))
        return np.hypot(self.sigma_m(depth_m, angle_rad), common)

    def swath_width_m(self, depth_m: float) -> float:
        """Across-track width of the swath on a flat seabed ``depth_m`` deep (m)."""
        return 2.0 * (depth_m - self.draft_m) * math.tan(0.5 * self.swath_rad)

    def to_json(self) -> dict[str, object]:
        """The spec as a JSON-able dict (the sounding log's metadata)."""
        return asdict(self)


@dataclass(frozen=True, eq=False)
class Ping:
    """One ping's returns, per beam (arrays of shape (K,)).

    ``range_m`` is NaN where a beam got no return (dropout, land, out of range, unconverged);
    ``depth_m`` the measured depth ``range·cos(angle) + draft`` (m, positive down),
    ``true_depth_m`` the seabed's depth where the beam's centre hit it, ``x_m``/``y_m`` that
    point in local ENU (m, from the true pose), ``flier`` which soundings are gross errors. The
    last four are the simulator's truth, for tests and checks: a boat sees ``range_m`` and
    ``angle_rad`` only.
    """

    t_s: float
    ready_s: float
    temp_c: float
    beam: np.ndarray
    angle_rad: np.ndarray
    range_m: np.ndarray
    depth_m: np.ndarray
    true_depth_m: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    flier: np.ndarray

    @property
    def valid(self) -> np.ndarray:
        """Which beams returned."""
        return np.isfinite(self.range_m)


class Sonar:
    """Pings of a :class:`SonarSpec` over a seabed (see the module's docstring for the laws)."""

    def __init__(self, spec: SonarSpec | None = None) -> None:
        self.spec = SonarSpec() if spec is None else spec
        self._angles = self.spec.angles_rad()
        self._beam = np.arange(self._angles.size, dtype=np.uint16)
        half = 0.5 * self.spec.footprint_rad
        across = self._angles[:, None] + half * _FOOTPRINT[None, :, 0]  # (K, S)
        along = np.broadcast_to(half * _FOOTPRINT[None, :, 1], across.shape)
        # Unit ray (across, along, down) of each footprint sample.
        self._ray = np.stack(
            [np.sin(across) * np.cos(along), np.sin(along), np.cos(across) * np.cos(along)], -1
        )
        self._ping_sig, self._ping_tau = self.spec.ping_sigmas()
        self._ping_err = np.zeros(3)  # the last ping's (e_h, e_r, e_c)
        self._ping_t: float | None = None

    def ping_times(self, t0_s: float, t1_s: float) -> np.ndarray:
        """The sonar's ping times in ``[t0_s, t1_s)`` (s): whole multiples of the ping period."""
        rate = self.spec.ping_rate_hz
        k0 = math.ceil(t0_s * rate - 1e-9)
        k1 = math.ceil(t1_s * rate - 1e-9)
        return np.arange(k0, k1) / rate

    def ping(
        self,
        t_s: float,
        x_m: float,
        y_m: float,
        heading_rad: float,
        yaw_rate_radps: float,
        seabed: SeabedLike,
        rng: np.random.Generator,
    ) -> Ping:
        """One ping at time ``t_s`` from the boat's **true** pose (local ENU m, ENU yaw rad)."""
        spec = self.spec
        k = self._angles.size
        # Draws first, the same count every ping.
        noise = rng.standard_normal(k)
        is_flier = rng.random(k) < spec.flier_p
        flier_mag = rng.uniform(0.2, 0.7, k) * np.where(rng.random(k) < 0.5, -1.0, 1.0)
        temp = spec.temp_c + spec.temp_noise_c * float(rng.standard_normal())
        self._ping_err = self._next_ping_error(float(t_s), rng.standard_normal(3))

        ce, sn = math.cos(heading_rad), math.sin(heading_rad)
        starboard = np.array([sn, -ce])
        forward = np.array([ce, sn])
        ray = self._ray
        dir_e = ray[..., 0] * starboard[0] + ray[..., 1] * forward[0]
        dir_n = ray[..., 0] * starboard[1] + ray[..., 1] * forward[1]
        down = ray[..., 2]
        nadir = float(seabed.depth_m(np.array([x_m]), np.array([y_m]))[0])
        r = np.full(down.shape, (nadir - spec.draft_m)) / down
        step = np.full(down.shape, np.inf)
        for _ in range(_RAY_ITERATIONS):
            if not math.isfinite(nadir):
                break
            d = seabed.depth_m(x_m + r * dir_e, y_m + r * dir_n)
            r_new = (d - spec.draft_m) / down
            step = np.abs(r_new - r)
            r = r_new
            if not np.any(step > _RAY_TOL_M):
                break
        r = np.where((step <= _RAY_TOL_M) & (r > 0), r, np.nan)
        r_centre = r[:, 0]
        hx = x_m + r_centre * dir_e[:, 0]
        hy = y_m + r_centre * dir_n[:, 0]
        true_depth = r_centre * down[:, 0] + spec.draft_m
        if spec.kind == "single":
            seen = np.fmin.reduce(r * down, axis=1)  # fmin skips NaN samples
            seen = np.where(np.isfinite(r_centre), seen, np.nan) + spec.draft_m
        else:
            seen = np.mean(r * down, axis=1) + spec.draft_m  # NaN if any sample is NaN
            seen = np.where(np.isfinite(seen), seen, true_depth)
        measured = seen + noise * spec.sigma_m(seen, self._angles)
        measured = measured + spec.ping_factors(seen, self._angles) @ self._ping_err
        measured = np.where(is_flier, seen * (1.0 + flier_mag), measured)
        rng_m = (measured - spec.draft_m) / np.cos(self._angles)
        lost = (
            ~np.isfinite(r_centre)
            | (rng_m <= 0)
            | (rng_m > spec.max_range_m)
            | (abs(yaw_rate_radps) > spec.dropout_yaw_rate_radps)
        )
        rng_m = np.where(lost, np.nan, rng_m)
        depth = rng_m * np.cos(self._angles) + spec.draft_m
        return Ping(
            t_s=float(t_s),
            ready_s=float(t_s) + spec.latency_s,
            temp_c=temp,
            beam=self._beam,
            angle_rad=self._angles,
            range_m=rng_m,
            depth_m=depth,
            true_depth_m=true_depth,
            x_m=hx,
            y_m=hy,
            flier=is_flier & ~lost,
        )

    def _next_ping_error(self, t_s: float, z: np.ndarray) -> np.ndarray:
        """The Gauss–Markov step of the ping's common errors to ``t_s`` from the last ping's."""
        stationary = self._ping_sig * z
        if self._ping_t is None or t_s < self._ping_t:
            rho = np.zeros(3)  # the first ping (or time went back): a fresh draw
        else:
            rho = np.exp(-(t_s - self._ping_t) / self._ping_tau)
        self._ping_t = t_s
        return rho * self._ping_err + np.sqrt(1.0 - rho * rho) * stationary


__all__ = ["Ping", "SeabedLike", "Sonar", "SonarSpec"]
