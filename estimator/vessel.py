"""The per-vessel filter: a small stateful class over the pure ``predict``/``update``.

:class:`VesselFilter` holds one boat's nine-state estimate and consumes
:class:`~estimator.measurement.Measurement` samples one at a time. Each sample's own
timestamp sets the step ``ts``. Policy for time (documented choice): a sample whose
``t_s`` is not strictly after the last fused time is late (out of order or duplicated)
and is dropped and counted; put a :class:`~estimator.reorder.ReorderBuffer` in front
to re-order within a short window instead. A lost frame (``Measurement.lost``) advances
the prediction to its time and masks all eight components.

With ``history=`` (a :class:`~estimator.smoother.FilterHistory`) every accepted step's prior,
posterior and transition is recorded, for the RTS smoother after the run
(:mod:`estimator.smoother`); without it nothing is kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dialect.angles import wrap_angle
from estimator.config import EstimatorConfig
from estimator.kalman import H_SELECT, predict, update
from estimator.measurement import (
    REASONS,
    Measurement,
    initial_state,
    prepare,
)
from estimator.models import make_model
from estimator.smoother import FilterHistory

#: Measurement matrix ``[I₈ | 0]``: each component observes the state entry of the same index.
#: The same object as :data:`estimator.kalman.H_SELECT`, so :func:`update` indexes with it.
H: np.ndarray = H_SELECT
_ANGULAR = np.zeros(8, dtype=bool)
_ANGULAR[6] = True
_SAMPLE_COUNTERS = ("updates", "late", "uninitialised")


@dataclass(frozen=True)
class StepInfo:
    """What happened to one sample.

    Attributes
    ----------
    accepted : bool
        The sample was fused (or initialised the filter); False if late or unusable.
    mask : ndarray of bool, (8,)
        Components used.
    reason : ndarray of int8, (8,)
        0 where used, else ``REASONS[code - 1]``.
    nis : float
        Normalised innovation squared over the used components.
    dof : int
        Number of used components.
    """

    accepted: bool
    mask: np.ndarray
    reason: np.ndarray
    nis: float = 0.0
    dof: int = 0


class VesselFilter:
    """Masked Kalman filter for one vessel.

    Parameters
    ----------
    config : EstimatorConfig, optional
        Tuning; defaults match the simulated boat.
    x0 : ndarray, (9,), optional
        Initial state; with ``P0`` and ``t0_s`` it skips initialisation from the first
        sample.
    P0 : ndarray, (9, 9), optional
    t0_s : float, optional
        Time of ``x0``.
    gain : {"subset", "paper"}
        Masked-gain variant, see :func:`estimator.kalman.update`.
    history : FilterHistory, optional
        Records every accepted step (initialisation included) for smoothing.
    """

    def __init__(
        self,
        config: EstimatorConfig | None = None,
        x0: np.ndarray | None = None,
        P0: np.ndarray | None = None,
        t0_s: float | None = None,
        *,
        gain: str = "subset",
        history: FilterHistory | None = None,
    ) -> None:
        self.config = config or EstimatorConfig()
        self.history = history
        self.model = make_model(self.config.model)
        self.gate_threshold = self.config.gate_threshold
        self.gain = gain
        self.x: np.ndarray | None = None
        self.P: np.ndarray | None = None
        self.t_s: float | None = None
        if x0 is not None:
            self.x = np.array(x0, dtype=float).reshape(9)
            self.P = (
                np.array(P0, dtype=float).reshape(9, 9)
                if P0 is not None
                else np.diag(np.asarray(self.config.init.sigma) ** 2)
            )
            self.t_s = float(t0_s) if t0_s is not None else 0.0
            if history is not None:
                history.start(self.t_s, self.x, self.P)
        self._transitions: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self._masked = np.zeros(len(REASONS), dtype=np.int64)
        self._samples = dict.fromkeys(_SAMPLE_COUNTERS, 0)

    @property
    def counts(self) -> dict[str, int]:
        """Masked components per reason and sample counters (updates, late, uninitialised)."""
        out = {name: int(n) for name, n in zip(REASONS, self._masked)}
        out.update(self._samples)
        return out

    def _transition(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        # Timestamps come quantised (ms or µs), so the same dt recurs: cache exact results.
        hit = self._transitions.get(dt)
        if hit is None:
            if len(self._transitions) >= 512:
                self._transitions.clear()
            hit = self._transitions[dt] = self.model.transition(dt)
        return hit

    def step(self, m: Measurement) -> StepInfo:
        """Predict to ``m.t_s`` and fuse ``m``.

        Returns
        -------
        StepInfo
        """
        zT = m.z[:, None]
        vT = m.valid[:, None]
        lost = np.array([m.lost])
        if self.x is None or self.P is None or self.t_s is None:
            ok, x0, pd0 = initial_state(zT, vT, lost, self.config, isotropic=False)
            if not ok[0]:
                self._samples["uninitialised"] += 1
                return StepInfo(False, np.zeros(8, bool), np.zeros(8, np.int8))
            self.x = x0[:, 0]
            self.P = np.diag(pd0[:, 0])
            self.t_s = m.t_s
            self._samples["updates"] += 1
            if self.history is not None:
                self.history.start(m.t_s, self.x, self.P)
            return StepInfo(True, np.zeros(8, bool), np.zeros(8, np.int8))
        dt = m.t_s - self.t_s
        if not dt > 0.0:
            self._samples["late"] += 1
            return StepInfo(False, np.zeros(8, bool), np.zeros(8, np.int8))
        F, Q = self._transition(dt)
        x, P = predict(self.x, self.P, F, Q)
        x_prior, P_prior = x, P
        prep = prepare(
            zT,
            vT,
            lost,
            x[:8, None],
            np.diag(P)[:8, None],
            self.config,
            self.gate_threshold,
            isotropic=False,
        )
        R = np.diag(prep.r[:, 0])
        R[2, 5] = R[5, 2] = prep.rxy[0]
        mask = prep.mask[:, 0]
        x, P, info = update(x, P, prep.z[:, 0], R, H, mask, angular=_ANGULAR, gain=self.gain)
        x[6] = wrap_angle(x[6])
        self.x, self.P, self.t_s = x, P, m.t_s
        if self.history is not None:
            self.history.append(m.t_s, F, Q, x_prior, P_prior, x, P)
        reason = prep.reason[:, 0]
        self._masked += np.bincount(reason, minlength=len(REASONS) + 1)[1:]
        self._samples["updates"] += 1
        return StepInfo(True, mask, reason, info.nis, info.dof)
