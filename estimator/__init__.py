"""Centralized state estimation for the fleet: the paper's masked Kalman filter.

Pure filter math on numpy arrays and dataclasses (no MAVLink, no sockets): pure
:func:`predict`/:func:`update` functions, process models, the per-vessel
:class:`VesselFilter`, the vectorised :class:`FleetFilter` (its step compiled with numba
when available, numpy otherwise), consistency metrics, the RTS smoother over a filter's
recorded history (:mod:`estimator.smoother`), noise estimation, and the model of a stock
autopilot's reported position (:mod:`estimator.autopilot`).
"""

from dialect.angles import wrap_angle
from estimator.autopilot import AutopilotNoise, autopilot_config
from estimator.config import EstimatorConfig, InitConfig, ModelConfig, NoiseConfig
from estimator.errors import (
    EstimatorConfigError,
    EstimatorError,
    EstimatorShapeError,
    EstimatorVesselError,
)
from estimator.fleet import FleetFilter, FleetStepResult
from estimator.kalman import UpdateInfo, predict, update
from estimator.measurement import COMPONENTS, REASONS, STATE, Measurement
from estimator.models import DragModel, PaperModel, make_model
from estimator.reorder import ReorderBuffer
from estimator.smoother import FilterHistory, FilterRun, rts_smooth
from estimator.vessel import H, StepInfo, VesselFilter

__all__ = [
    "COMPONENTS",
    "REASONS",
    "STATE",
    "AutopilotNoise",
    "DragModel",
    "EstimatorConfig",
    "EstimatorConfigError",
    "EstimatorError",
    "EstimatorShapeError",
    "EstimatorVesselError",
    "FilterHistory",
    "FilterRun",
    "FleetFilter",
    "FleetStepResult",
    "H",
    "InitConfig",
    "Measurement",
    "ModelConfig",
    "NoiseConfig",
    "PaperModel",
    "ReorderBuffer",
    "StepInfo",
    "UpdateInfo",
    "VesselFilter",
    "autopilot_config",
    "make_model",
    "predict",
    "rts_smooth",
    "update",
    "wrap_angle",
]
