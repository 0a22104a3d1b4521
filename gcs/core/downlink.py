"""What an OCEANO_TELEMETRY frame's status tells the core about a vessel.

The frame folds in what a HEARTBEAT and an OCEANO_PATH_ACK progress report would say (see
:mod:`dialect.telemetry_codec`): the core keeps the vessel's mode, arming and status as a
HEARTBEAT would set them (so the MAVLink output still speaks a HEARTBEAT for each vessel to
standard tools) and hands the path progress to the vessel's window uplink as a PATH_ACK. And
:func:`same_slot`: whether a vessel already keeps to its slot of a new plan; :class:`SampleAges`:
how old its samples are when fused (and the GCS time of its boot clock); :func:`plan_summary`: a
plan for the GCS summary; :func:`soundings`: a depth frame as the survey grid's action.
"""

from __future__ import annotations

import math
from array import array
from collections.abc import Iterable
from dataclasses import replace
from typing import Any

import numpy as np

import dialect as mav
from dialect import messages as dm
from dialect.wrap import unwrap_boot_ms

from ..errors import ConfigError
from ..uplink import PathUplink
from .linkplan import ChannelPlan
from .model import Soundings, Vessel


class SampleAges:
    """How old a vessel's samples are when they reach the fusion (s), in a fixed ring of the last
    ``keep``.

    The vessel's clock is its own (time since it booted), so an age is measured against the
    freshest sample seen: ``lag = arrival - sample time`` holds the clock offset, and
    ``lag - min(lag)`` is how much older than the freshest sample this one is. The freshest
    is the last sample of a frame, received an airtime after it was taken (60 ms at 9600 baud),
    which is added back as the floor.

    The ring is one C array of ``keep`` doubles, allocated whole on the first sample: 8 B a sample
    kept, and no growth after. (A ``deque`` of 4 096 Python floats cost ~40 B a sample and kept
    filling for 14 minutes at 5 Hz: 160 MB for 1 000 vessels, the "leak" of issue 30.)
    """

    def __init__(self, keep: int = 1024, floor_s: float = 0.06) -> None:
        if keep < 1:
            raise ConfigError(f"sample age window keep={keep!r}: must be >= 1")
        self._lags = array("d", bytes(8 * keep))
        self._next = 0  # samples added, all time; the ring's next index is this modulo keep
        self._min = math.inf
        self.floor_s = floor_s

    def add(self, arrival_s: float, sample_times_s: Iterable[float]) -> None:
        lags, keep = self._lags, len(self._lags)
        for t in sample_times_s:
            lag = arrival_s - t
            lags[self._next % keep] = lag
            self._next += 1
            if lag < self._min:
                self._min = lag

    def gcs_time_s(self, boot_s: float) -> float | None:
        """The GCS time (s) of the vessel's (unwrapped) boot time ``boot_s``: its clock plus the
        smallest lag seen less the airtime floor, the alignment :meth:`percentile` measures ages
        by (None before the first sample)."""
        if not self._next:
            return None
        return boot_s + self._min - self.floor_s

    def __len__(self) -> int:
        """Lags held (at most ``keep``)."""
        return min(self._next, len(self._lags))

    def percentile(self, q: float) -> float | None:
        if not self._next:
            return None
        held = np.frombuffer(self._lags, dtype=float)[: len(self)]
        return round(float(np.percentile(held, q)) - self._min + self.floor_s, 3)


def plan_summary(plan: ChannelPlan) -> dict[str, Any]:
    """A channel plan as the GCS summary shows it (a :class:`gcs.core.linkplan.ChannelPlan`)."""
    return {
        "plan_id": plan.plan_id,
        "vessels": len(plan.slots),
        "rate_hz": plan.rate_hz,
        "cycle_s": plan.cycle_s,
        "batch_len": plan.batch_len,
        "utilisation": round(plan.utilisation, 4),
        "uplink_s": round(plan.gcs_slot_s, 3),
        "join_window_s": round(plan.join_len_s, 3),
        "step_mult": list(plan.step_mult),
    }


def same_slot(acked: object, new: dm.LinkPlan) -> bool:
    """Whether a vessel that acknowledged plan message ``acked`` keeps to ``new`` already (all but
    the id)."""
    return isinstance(acked, dm.LinkPlan) and replace(acked, plan_id=new.plan_id) == new


def soundings(v: Vessel, frame: dm.DepthCells, now_s: float) -> Soundings:
    """The :class:`Soundings` action of a depth frame from ``v``, counted in ``v.depth``.

    ``t_s`` is the frame's ``time_boot_ms`` on the GCS clock: unwrapped past 2**32 ms against the
    vessel's latest sample (without moving it: a depth frame may be older than the telemetry) and
    aligned as its samples' ages are (:meth:`SampleAges.gcs_time_s`); before any sample, the
    arrival time ``now_s``. ``horizontal_sigma_m`` is the fused 1σ of the larger horizontal axis
    of the vessel's latest estimate (NaN before its first).
    """
    report = frame.report
    t_s = now_s
    if v.ages is not None:
        times, _, rebooted = unwrap_boot_ms([report.time_boot_ms], v.last_boot_ms)
        aligned = None if rebooted else v.ages.gcs_time_s(times[0] * 1e-3)
        t_s = now_s if aligned is None else min(aligned, now_s)
    fused = v.fused
    sigma = math.nan if fused is None else max(fused.sigma_x_m, fused.sigma_y_m)
    v.depth["frames"] += 1
    v.depth["cells"] += len(report.cells)
    return Soundings(v.vid, report, round(t_s, 3), sigma)


def apply_status(v: Vessel, frame: dm.Telemetry, now_s: float) -> bool:
    """Take ``frame``'s status into ``v``; True when the path progress the core shows changed."""
    st = frame.status
    v.mode = st.mode
    v.armed = st.armed
    if st.failsafe:
        v.system_status = mav.MAV_STATE_CRITICAL
    else:
        v.system_status = mav.MAV_STATE_ACTIVE if st.armed else mav.MAV_STATE_STANDBY
    v.mav_type = mav.MAV_TYPE_SURFACE_BOAT  # an oceano vessel is a boat
    ack = frame.path_ack()
    if ack is None or not isinstance(v.path, PathUplink):  # an oceano vessel's: a PathUplink
        return False
    before = (v.path.held_end, v.path.current_index)
    v.path.on_ack(ack, now_s)
    return (v.path.held_end, v.path.current_index) != before


__all__ = ["SampleAges", "apply_status", "plan_summary", "same_slot", "soundings"]
