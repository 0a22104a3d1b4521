"""Central fusion: every vessel's samples through the fleet estimator, masks included.

The dialect orders a sample's measurements ``[x, y, vx, vy, ax, ay, heading, yaw_rate]``
(validity bit i = measurement i); the estimator orders them as the paper's eq. (16),
``[x, vx, ax, y, vy, ay, heading, yaw_rate]``. This module is the one place that permutes.
A batch of samples from several vessels is fused in rounds (the k-th sample of every vessel
together), so one vectorised step serves the whole fleet.

A stock boat's positions are its autopilot's own estimate, whose error is correlated over
seconds (:mod:`estimator.autopilot`): such vessels (:meth:`Fusion.set_kind` ``"standard"``) go
through a second fleet filter tuned for reports of that estimate at the GCS's stream interval,
and their published position σ adds the autopilot's own error back.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np

from dialect.messages import VesselSample
from estimator.autopilot import AutopilotNoise, autopilot_config
from estimator.config import EstimatorConfig, ModelConfig
from estimator.fleet import FleetFilter
from estimator.measurement import REASONS

_GATE = REASONS.index("gate") + 1
_WATCHED = np.array([0, 3, 6])  # x, y, heading in the estimator's order
_STATE_FIELDS = np.array([0, 3, 1, 4, 2, 5, 6, 7])  # x, y, vx, vy, ax, ay, heading, yaw rate
_SIGMA_FIELDS = np.array([0, 3, 6])


def boat_envelope_config(
    a_max_mps2: float = 1.5,
    alpha_max_radps2: float = 0.6,
    drag_per_s: tuple[float, float, float] = (0.9, 0.9, 1.0),
) -> EstimatorConfig:
    """Estimator tuning for what a ~2 m survey boat can actually do, not what the planner asks.

    The planner keeps turns gentle (0.1 rad/s^2), but a boat joining a path, holding station or
    pushed by a gust turns and brakes much harder (the simulated Otter: 0.8 rad/s^2, 2.8 m/s^2).
    A process noise tied to the planner's limits makes the chi-square gate reject the real
    manoeuvre, and the filter locks itself out; this tuning covers the boat's envelope.
    Drag rates are the simulated boat's beta/m and beta_omega/I.
    """
    kx, ky, kw = drag_per_s
    psd = (
        2 * kx * (a_max_mps2 / 2) ** 2,
        2 * ky * (a_max_mps2 / 2) ** 2,
        2 * kw * (alpha_max_radps2 / 2) ** 2,
    )
    return EstimatorConfig(model=ModelConfig(drag_per_s=drag_per_s, jerk_psd=psd))


def report_interval_s(rates_hz: Sequence[tuple[str, float]]) -> float:
    """Interval (s) of a stock boat's position reports at stream rates ``rates_hz`` (name, Hz):
    its GLOBAL_POSITION_INT's, 0.5 s if that stream is off or not named."""
    hz = dict(rates_hz).get("GLOBAL_POSITION_INT") or 0.0
    return 1.0 / hz if hz > 0 else 0.5


# estimator component j comes from dialect measurement DIALECT_OF[j]
DIALECT_OF = np.array([0, 2, 4, 1, 3, 5, 6, 7])


class FusedState(NamedTuple):
    """A vessel's fused state (local ENU, SI units) at one of its sample times.

    ``t_s`` is the vessel's own clock (time since it booted); ``sigma_*`` are 1-sigma. A named
    tuple: the GCS builds one per received sample (a frozen dataclass cost 3x as much).
    """

    vid: int  # vessel id (gcs.vessel_id)
    t_s: float
    x_m: float
    y_m: float
    vx_mps: float
    vy_mps: float
    ax_mps2: float
    ay_mps2: float
    heading_rad: float
    yaw_rate_radps: float
    sigma_x_m: float
    sigma_y_m: float
    sigma_heading_rad: float
    masked: int  # components masked in this update (invalid, lost, gated)

    @property
    def speed_mps(self) -> float:
        return math.hypot(self.vx_mps, self.vy_mps)

    @property
    def sigma_pos_m(self) -> float:
        return math.sqrt(self.sigma_x_m**2 + self.sigma_y_m**2)


def to_estimator(samples: Sequence[VesselSample]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(t_s (B,), z (B, 8), valid (B, 8))`` in the estimator's component order."""
    rows = np.array([(s.time_boot_ms, *s.values, s.valid) for s in samples], dtype=float).reshape(
        len(samples), 10
    )
    valid = ((rows[:, 9].astype(np.int64)[:, None] >> DIALECT_OF) & 1).astype(
        bool
    )  # bit i: wire field i
    return rows[:, 0] * 1e-3, rows[:, 1 + DIALECT_OF], valid


class Fusion:
    """Fleet filters keyed by vessel id (:mod:`gcs.vessel_id`): one for oceano boats, one for stock
    boats.

    Parameters
    ----------
    config : EstimatorConfig, optional
        Tuning for oceano boats (their samples are raw sensor readings); default
        :func:`boat_envelope_config`.
    max_gap_s : float
        A silence longer than this (s) restarts a vessel's estimate (10 s: a boat that joined
        late, 25 s after its first samples, was predicted 42 m off and took 10 gated samples to
        restart).
    max_gated_in_a_row : int
        So many samples in a row with position or heading gated restart an oceano boat's
        estimate too (a stock boat's restarts at its first gated report, see ``_fuse_round``).
    autopilot : AutopilotNoise, optional
        The error of a stock autopilot's reported position (default: the simulated stock boat's).
    standard_interval_s : float
        Interval of a stock boat's GLOBAL_POSITION_INT as the GCS sets it, s.
    """

    def __init__(
        self,
        config: EstimatorConfig | None = None,
        max_gap_s: float = 10.0,
        max_gated_in_a_row: int = 10,
        autopilot: AutopilotNoise | None = None,
        standard_interval_s: float = 0.5,
    ) -> None:
        self.filter = FleetFilter(config or boat_envelope_config())
        self.autopilot = autopilot or AutopilotNoise()
        self.standard_filter = FleetFilter(
            autopilot_config(self.filter.config, self.autopilot, standard_interval_s)
        )
        self.max_gap_s = max_gap_s
        self.max_gated_in_a_row = max_gated_in_a_row
        self.restarts = 0
        self.gate_restarts = 0
        self._gated: dict[int, int] = {}
        self._slot: dict[int, int] = {}
        self._standard: set[int] = set()
        self.samples_fused = 0
        self.samples_late = 0

    def set_kind(self, vid: int, kind: str) -> None:
        """Say what a vessel's samples are: ``"oceano"`` (raw sensors) or ``"standard"`` (an
        autopilot's estimate). A change of kind restarts its estimate in the other filter."""
        standard = kind == "standard"
        if standard == (vid in self._standard):
            return
        self.reset(vid)
        if standard:
            self._standard.add(vid)
        else:
            self._standard.discard(vid)

    def _filter(self, vid: int) -> FleetFilter:
        return self.standard_filter if vid in self._standard else self.filter

    def slot(self, vid: int) -> int:
        if vid not in self._slot:
            self._slot[vid] = self._filter(vid).add()
        return self._slot[vid]

    def reset(self, vid: int) -> None:
        """Forget a vessel's estimate (it rebooted: its clock went back); its filter slot is free
        for another."""
        self._gated.pop(vid, None)
        if vid in self._slot:
            self._filter(vid).remove(self._slot.pop(vid))

    def forget(self, vid: int) -> None:
        """Forget a vessel altogether (gone for the retention time): nothing of it is kept, so the
        fusion's memory is bounded by the vessels on the link, not by every vessel ever heard."""
        self.reset(vid)
        self._standard.discard(vid)

    def last_time(self, vid: int) -> float | None:
        if vid not in self._slot:
            return None
        return self._filter(vid).time(self._slot[vid])

    def _restart_after_gaps(
        self, vid: int, samples: Sequence[VesselSample]
    ) -> Sequence[VesselSample]:
        """Samples to fuse; a silence longer than ``max_gap_s`` restarts the estimate.

        Predicting across a long gap is meaningless (and numerically hopeless for the matrix
        exponential), so the filter starts again from the first sample after the gap.
        """
        gap_ms = self.max_gap_s * 1e3
        cut = 0
        for k in range(1, len(samples)):
            if samples[k].time_boot_ms - samples[k - 1].time_boot_ms > gap_ms:
                cut = k
        last = self.last_time(vid)
        if cut or (last is not None and samples[cut].time_boot_ms * 1e-3 - last > self.max_gap_s):
            self.reset(vid)
            self.restarts += 1
        return samples[cut:]

    def fuse(self, batches: Mapping[int, Sequence[VesselSample]]) -> list[FusedState]:
        """Fuse every vessel's samples (each in time order); return one state per fused sample.

        One :meth:`~estimator.fleet.FleetFilter.step_sequence` call per filter takes every
        sample of its vessels, so a burst from the whole fleet costs one compiled pass each.
        """
        out: list[FusedState] = []
        todo = {vid: self._restart_after_gaps(vid, s) for vid, s in batches.items() if s}
        for standard in (False, True):
            group = {vid: s for vid, s in todo.items() if (vid in self._standard) == standard}
            floor = self.autopilot.floor_variance_m2 if standard else 0.0
            filt = self.standard_filter if standard else self.filter
            while group:
                group = self._fuse_round(filt, group, floor, out, standard)
        return out

    def _fuse_round(
        self,
        filt: FleetFilter,
        todo: dict[int, Sequence[VesselSample]],
        floor_m2: float,
        out: list[FusedState],
        standard: bool = False,
    ) -> dict[int, Sequence[VesselSample]]:
        """One pass of ``filt`` over ``todo``; the samples left to fuse after a gate restart.

        A stock boat's report is its autopilot's estimate, which knows the boat's manoeuvres
        (an abrupt stop at a waypoint, a pivot) far better than our process model: one report
        gated on position or heading restarts its estimate from that very report.
        """
        limit = 1 if standard else self.max_gated_in_a_row
        vids = list(todo)
        counts = [len(todo[vid]) for vid in vids]
        t, z, valid = to_estimator([smp for vid in vids for smp in todo[vid]])
        idx = np.repeat(np.array([self.slot(vid) for vid in vids], dtype=np.intp), counts)
        r = filt.step_sequence(idx, t, z, valid)
        assert r.x is not None and r.var is not None  # step_sequence always returns both
        gated = np.any(r.reason[:, _WATCHED] == _GATE, axis=1).tolist()
        rows = self._rows(t, r.x, r.var, floor_m2)
        masked = (~r.mask).sum(axis=1).tolist()
        accepted, late = r.accepted.tolist(), r.late.tolist()
        again: dict[int, Sequence[VesselSample]] = {}
        start = 0
        for vid, n in zip(vids, counts):
            for j in range(start, start + n):
                self.samples_late += late[j]
                if not accepted[j]:
                    continue
                # A gate that keeps rejecting position or heading means the estimate, not
                # the sensor, is wrong (a manoeuvre beyond the model): start it again from
                # the data, with this vessel's later samples fused into the new estimate.
                self._gated[vid] = self._gated.get(vid, 0) + 1 if gated[j] else 0
                restart = self._gated[vid] >= limit
                if not (
                    restart and standard
                ):  # a stock boat's gated report starts the new estimate
                    self.samples_fused += 1
                    out.append(FusedState._make((vid, *rows[j], masked[j])))
                if restart:
                    self._gated[vid] = 0
                    self.gate_restarts += 1
                    self.reset(vid)
                    rest = j if standard else j + 1
                    if rest < start + n:
                        again[vid] = todo[vid][rest - start :]
                    break
            start += n
        return again

    @staticmethod
    def _rows(
        t: np.ndarray, x: np.ndarray, var: np.ndarray, floor_m2: float = 0.0
    ) -> list[list[float]]:
        """FusedState fields after the vessel id, one row per sample (NaN where not fused).

        The filter keeps the heading wrapped to (-π, π]; variances are clipped at 0, and the
        positions' get ``floor_m2`` (a stock autopilot's own error variance) added.
        """
        out = np.empty((t.size, 12))
        out[:, 0] = t
        out[:, 1:9] = x[:, _STATE_FIELDS]
        v = np.maximum(var[:, _SIGMA_FIELDS], 0.0)
        v[:, :2] += floor_m2
        np.sqrt(v, out=out[:, 9:])
        return out.tolist()

    def counts(self, vid: int) -> dict[str, int]:
        return self._filter(vid).counts(self._slot[vid]) if vid in self._slot else {}
