"""Seeded, in-process runs of one simulated boat through the GCS's fusion, for consistency checks.

One SITL boat (:class:`~simulator.fleet.SimFleet`) sails the bundled Limfjord mission on the
simulator's clock; what the GCS would receive from it is handed to :class:`~gcs.core.fusion.Fusion`
directly, with each message lost independently with probability ``loss`` (a seeded stand-in
for the lossy radio). No sockets, no wall clock: a seed fixes the whole run, so the filter's
consistency (RMS |e| / RMS σ, 2-D position NEES) and its RMSE can be compared between
estimator tunings on exactly the same data.

- ``kind="standard"``: a stock autopilot. Its GLOBAL_POSITION_INT (its own navigation filter's
  estimate), ATTITUDE and GPS_RAW_INT are built by the vehicle's own telemetry at the given
  stream rates (default: the rates the GCS sets, :data:`dialect.budget.REDUCED_STREAM_HZ`),
  turned into field dicts as MAVSDK hands them over, and made into samples by
  :class:`~gcs.standard.samples.SampleBuilder`.
- ``kind="oceano"``: an oceano boat, whose samples are its raw sensor readings at
  ``oceano_rate_hz``, as its telemetry batches them.

:func:`record` sails the boat once; :func:`fuse` runs a recording through the GCS's fusion
with one of three models of a stock boat's positions (``MODELS``), so they are compared on the
same data. The truth is the boat's physics track at each sample time (boot time on the
vehicle's clock).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

import dialect as mav
from dialect.budget import REDUCED_STREAM_HZ
from dialect.messages import Valid, VesselSample
from dialect.units import e7_to_deg
from estimator.autopilot import AutopilotNoise
from estimator.config import EstimatorConfig
from gcs.core.fusion import Fusion, boat_envelope_config, report_interval_s
from planner import bundled_mission_path, load_mission, to_local
from simulator.fleet import SimFleet
from simulator.vehicle import VehicleConfig

from ..standard.samples import SampleBuilder

_MSGIDS = {
    "GLOBAL_POSITION_INT": mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    "ATTITUDE": mav.MAVLINK_MSG_ID_ATTITUDE,
    "GPS_RAW_INT": mav.MAVLINK_MSG_ID_GPS_RAW_INT,
}


@dataclass(frozen=True)
class SeededRun:
    """The fused states of one run against the truth at their times.

    Attributes
    ----------
    t_s : ndarray, (K,)
        Sample times (s since the boat booted).
    err_m : ndarray, (K, 2)
        True minus fused position (east, north), m.
    sigma_m : ndarray, (K, 2)
        Fused 1-σ of east and north, m (the fleet filter keeps the axes uncorrelated).
    reported_t_s : ndarray, (J,)
        Times of the samples with a position, s.
    reported_err_m : ndarray, (J, 2)
        Reported (sample) minus true position, m: for a stock boat its autopilot's error.
    """

    t_s: np.ndarray
    err_m: np.ndarray
    sigma_m: np.ndarray
    reported_t_s: np.ndarray
    reported_err_m: np.ndarray

    @property
    def nees(self) -> np.ndarray:
        """2-D position NEES per fused state, (K,): χ²(2) for a consistent filter."""
        return np.sum((self.err_m / self.sigma_m) ** 2, axis=1)

    @property
    def rmse_m(self) -> float:
        """RMS of the position error's norm, m."""
        return float(np.sqrt(np.mean(np.sum(self.err_m**2, axis=1))))

    @property
    def sigma_ratio(self) -> float:
        """RMS |e| / RMS σ_pos (σ_pos = √(σx² + σy²)); 1 for a consistent filter."""
        return self.rmse_m / float(np.sqrt(np.mean(np.sum(self.sigma_m**2, axis=1))))


#: Models of a stock boat's positions: its reports as white noise of σ 0.5 m (the GCS before
#: :mod:`estimator.autopilot`), as white noise inflated by the correlation time
#: (:meth:`~estimator.autopilot.AutopilotNoise.white_equivalent_sigma_m`), as an autopilot's
#: estimate with Gauss–Markov error, or only the receiver's GPS_RAW_INT fixes (white) with
#: velocity and heading from the reports.
MODELS = ("white", "inflated", "autopilot", "raw")


@dataclass(frozen=True)
class Recording:
    """What the GCS would receive from one seeded run, and the truth.

    Attributes
    ----------
    kind : str
        ``"standard"`` or ``"oceano"``.
    samples : list of VesselSample
        In time order.
    raw_samples : list of VesselSample
        A stock boat's samples with positions from GPS_RAW_INT only (empty for an oceano boat).
    truth_t_s, truth_xy_m : ndarray, (T,), (T, 2)
        The true track, boot time and reported frame.
    interval_s : float
        Nominal interval of the position reports, s.
    """

    kind: str
    samples: list
    raw_samples: list
    truth_t_s: np.ndarray
    truth_xy_m: np.ndarray
    interval_s: float

    def truth(self, t_s: np.ndarray) -> np.ndarray:
        """True position at times ``t_s``, (K, 2)."""
        return np.stack(
            [np.interp(t_s, self.truth_t_s, self.truth_xy_m[:, i]) for i in (0, 1)], axis=1
        )


def _stock_samples(
    sim: SimFleet,
    rng: np.random.Generator,
    duration_s: float,
    loss: float,
    rates_hz: dict[str, float],
    builder: SampleBuilder,
) -> tuple[list, list]:
    core = sim.cores[0]
    intervals = {name: 1.0 / hz for name, hz in rates_hz.items() if name in _MSGIDS and hz > 0}
    due = dict.fromkeys(intervals, sim.t_s)
    out, raw = [], []
    while True:
        # As the boat's loop does: the physics is stepped up to the time a stream is due, and the
        # message is stamped with that time.
        name = min(intervals, key=lambda n: due[n])
        now = due[name]
        if now >= duration_s:
            return out, raw
        due[name] += intervals[name]
        sim.advance_to(now)
        msg = core.telemetry.message(_MSGIDS[name], now)
        if rng.random() < loss:
            continue
        fields = msg.to_dict()
        smp = builder.on_message(name, fields)
        if smp is not None:
            out.append(smp)
        smp = _raw_position(smp, name, fields, builder)
        if smp is not None:
            raw.append(smp)


def _raw_position(
    smp: VesselSample | None, name: str, fields: dict, builder: SampleBuilder
) -> VesselSample | None:
    """The alternative "prefer GPS_RAW_INT": positions from the receiver's fixes only (white,
    σ 0.5 m, at the GPS_RAW_INT rate), velocity and heading still from the autopilot's reports."""
    if smp is not None:  # a GLOBAL_POSITION_INT: keep all but the position
        return replace(
            smp, x_m=math.nan, y_m=math.nan, valid=int(smp.valid) & ~int(Valid.X | Valid.Y)
        )
    if name != "GPS_RAW_INT":
        return None
    x, y = to_local(e7_to_deg(int(fields["lat"])), e7_to_deg(int(fields["lon"])), builder.origin)
    vals = [float(x), float(y)] + [math.nan] * 6
    return VesselSample.from_readings(int(fields["time_usec"]) // 1000, vals, Valid.ALL)


def _oceano_samples(
    sim: SimFleet, rng: np.random.Generator, duration_s: float, loss: float, rate_hz: float
) -> list[VesselSample]:
    core = sim.cores[0]
    out, last = [], -math.inf
    while sim.t_s < duration_s:
        sim.step()
        r = sim.fleet.readings.reading(0)
        if r.t_s - last < 1.0 / rate_hz - 1e-6:
            continue
        last = r.t_s
        if rng.random() < loss:
            continue
        out.append(VesselSample.from_readings(core.time_boot_ms(r.t_s), r.as_array(), r.valid))
    return out


def _in_time_order(samples: list[VesselSample]) -> list[VesselSample]:
    """Samples sorted by time; two of the same millisecond merged (the later's valid values win)."""
    out: list[VesselSample] = []
    for smp in sorted(samples, key=lambda s: s.time_boot_ms):
        if out and out[-1].time_boot_ms == smp.time_boot_ms:
            prev = out.pop()
            vals = [
                b if int(smp.valid) >> i & 1 else a
                for i, (a, b) in enumerate(zip(prev.values, smp.values))
            ]
            smp = VesselSample.from_readings(
                smp.time_boot_ms, vals, int(prev.valid) | int(smp.valid)
            )
        out.append(smp)
    return out


def record(
    seed: int,
    *,
    kind: str = "standard",
    duration_s: float = 300.0,
    loss: float = 0.05,
    rates_hz=REDUCED_STREAM_HZ,
    oceano_rate_hz: float = 5.0,
) -> Recording:
    """Sail one seeded run of a ``kind`` boat ("standard" or "oceano") and record what the GCS gets.

    Parameters
    ----------
    seed : int
        Seeds the boat (sensor noise, dropouts) and the message losses.
    duration_s : float
        Simulated time sailed, s.
    loss : float
        Probability that each message is lost, in [0, 1).
    rates_hz : sequence of (message name, Hz)
        A stock boat's stream rates (GLOBAL_POSITION_INT, ATTITUDE, GPS_RAW_INT are used).
    oceano_rate_hz : float
        An oceano boat's sample rate, Hz.
    """
    if kind not in ("standard", "oceano"):
        raise ValueError(f"kind={kind!r}: must be 'standard' or 'oceano'")
    if not 0.0 <= loss < 1.0:
        raise ValueError(f"loss={loss!r}: must be in [0, 1)")
    mission = load_mission(bundled_mission_path())
    sim = SimFleet(
        1,
        mission.origin,
        mission=mission,
        seed=seed,
        config=VehicleConfig(standard_only=kind == "standard"),
    )
    rng = np.random.default_rng([seed, 20])
    if kind == "standard":
        samples, raw = _stock_samples(
            sim, rng, duration_s, loss, dict(rates_hz), SampleBuilder(mission.origin)
        )
        interval_s = report_interval_s(rates_hz)
    else:
        samples, raw = _oceano_samples(sim, rng, duration_s, loss, oceano_rate_hz), []
        interval_s = 1.0 / oceano_rate_hz
    # The log holds each tick's start; the physics is already at the next. Physics frame =
    # reported frame here (the origin never moves).
    log = sim.truth(0)
    t_s = np.append(log.t_s, sim.t_s) - sim.cores[0].boot_s
    xy = np.vstack([np.stack([log.x_m, log.y_m], axis=1), sim.fleet.x[0, :2]])
    return Recording(kind, _in_time_order(samples), _in_time_order(raw), t_s, xy, interval_s)


def fuse(
    rec: Recording,
    model: str = "autopilot",
    *,
    config: EstimatorConfig | None = None,
    autopilot: AutopilotNoise | None = None,
) -> SeededRun:
    """Run a recording through :class:`~gcs.core.fusion.Fusion`; ``model`` (one of :data:`MODELS`)
    says how a stock boat's positions are taken (an oceano boat's are raw fixes whatever it
    says)."""
    if model not in MODELS:
        raise ValueError(f"model={model!r}: must be one of {', '.join(MODELS)}")
    config = config or boat_envelope_config()
    if rec.kind == "standard" and model == "inflated":
        sigma = (autopilot or AutopilotNoise()).white_equivalent_sigma_m(rec.interval_s)
        config = replace(config, noise=replace(config.noise, position_sigma_m=sigma))
    fusion = Fusion(config, autopilot=autopilot, standard_interval_s=rec.interval_s)
    samples = rec.samples
    if rec.kind == "standard" and model == "autopilot":
        fusion.set_kind(1, "standard")
    elif rec.kind == "standard" and model == "raw":
        samples = rec.raw_samples
    states = [s for s in fusion.fuse({1: samples}) if math.isfinite(s.x_m)]
    t = np.array([s.t_s for s in states])
    err = rec.truth(t) - np.array([[s.x_m, s.y_m] for s in states]).reshape(-1, 2)
    sig = np.array([[s.sigma_x_m, s.sigma_y_m] for s in states]).reshape(-1, 2)
    rep = np.array(
        [
            (smp.t_s, smp.x_m, smp.y_m)
            for smp in rec.samples
            if int(smp.valid) & Valid.X and int(smp.valid) & Valid.Y
        ]
    ).reshape(-1, 3)
    return SeededRun(t, err, sig, rep[:, 0], rep[:, 1:] - rec.truth(rep[:, 0]))
