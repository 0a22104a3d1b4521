"""The proxy's window on the GCS core: vessel views, operator verbs, the boats' answers.

:class:`CoreFleet` is the one place the proxy touches :class:`gcs.core.GcsCore`. It makes a
:class:`~gcs.proxy.telemetry.VesselView` of every vessel of one network from the core's
vessel model (mode, armed, lost, path progress) and fused state; it runs operator verbs
through :meth:`GcsCore.command` (the same validated path as the Zenoh ``command`` queryable)
and hands the actions to the service; and it reads the boat's answer to a radio command from
the vessel's :class:`gcs.uplink.CommandUplink` results. It never parses radio frames.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np

from dialect.params import Param
from planner import to_local

from ..core import GcsCore, Vessel
from ..vessel_id import split, vessel_id
from .params import vessel_params
from .telemetry import VesselView


def vessel_view(core: GcsCore, v: Vessel, state: dict | None) -> VesselView:
    """Vessel ``v`` of ``core`` as the proxy shows it, at ``state`` (an ``oceano.state/1`` payload;
    None: no fix)."""
    origin = core.config.origin
    rec = core.registry.vessels.get(v.vid)
    base = {
        "vid": v.vid,
        "sysid": v.sysid,
        "kind": v.kind,
        "mode": v.mode,
        "armed": v.armed,
        "lost": core.is_lost(v.vid),
        "home_lat_deg": origin.lat_deg,
        "home_lon_deg": origin.lon_deg,
        "home_alt_m": origin.alt_m,
        "link_loss": rec.loss if rec else 0.0,
        "frames_missing": rec.seq_lost if rec else 0,
    }
    if state is not None:
        base.update(
            {
                k: state[k]
                for k in (
                    "lat_deg",
                    "lon_deg",
                    "vx_mps",
                    "vy_mps",
                    "heading_rad",
                    "yaw_rate_radps",
                    "sigma_pos_m",
                    "t_s",
                )
            }
        )
    return VesselView(**base)


class CoreFleet:
    """The vessels of ``network`` of ``core``; ``execute`` carries out the core's actions."""

    def __init__(
        self, core: GcsCore, execute: Callable[[Iterable], None], network: int = 0
    ) -> None:
        self.core = core
        self.execute = execute
        self.network = network

    def views(self, now_s: float) -> list[VesselView]:
        core = self.core
        return [
            vessel_view(core, v, core.state_payload(v) if v.fused is not None else None)
            for v in core.vessels.values()
            if v.network == self.network
        ]

    def vid(self, sysid: int) -> int:
        return vessel_id(self.network, sysid)

    def command(self, request: dict, now_s: float) -> dict:
        """Run an operator verb (raises :class:`gcs.errors.CommandError`); its actions are carried
        out."""
        result, actions = self.core.command(request, now_s)
        self.execute(actions)
        return result

    def radio_mark(self, vid: int) -> int:
        """How many radio commands of ``vid`` have an outcome so far (see :meth:`radio_result`)."""
        v = self.core.vessels.get(vid)
        return len(v.commands.results) if v is not None and v.commands is not None else 0

    def radio_result(self, vid: int, mark: int, command: int) -> int | None:
        """The boat's MAV_RESULT for ``command`` since ``mark`` (-1: unacknowledged after the
        retries)."""
        v = self.core.vessels.get(vid)
        if v is None or v.commands is None:
            return None
        for cmd, result in v.commands.results[mark:]:
            if cmd == command:
                return result
        return None

    def path(self, vid: int) -> tuple[int, int, int, bool] | None:
        """``(path_id, current_index, total, finished)`` of the vessel's path, or None."""
        v = self.core.vessels.get(vid)
        if v is None or v.path is None:
            return None
        return v.path.path_id, v.path.current_index, v.path.total, v.path.finished

    def marks(self, vid: int, waypoints_xy_m: np.ndarray) -> list[int]:
        """The sub-waypoint index where the vessel's path passes each waypoint (in order)."""
        v = self.core.vessels.get(vid)
        if v is None or v.path is None or len(waypoints_xy_m) == 0:
            return []
        pts = np.asarray(v.path.points)[:, :2]
        out, start = [], 0
        for wp in np.asarray(waypoints_xy_m, float):
            d = np.hypot(*(pts[start:] - wp).T)
            start = start + int(np.argmin(d))
            out.append(start)
        return out

    def to_local(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        x, y = to_local(np.array([lat_deg]), np.array([lon_deg]), self.core.config.origin)
        return float(np.atleast_1d(x)[0]), float(np.atleast_1d(y)[0])

    def params(self, vid: int) -> tuple[Param, ...]:
        cfg = self.core.config
        plan = self.core.plans.get(self.network)
        return vessel_params(
            split(vid)[1],
            cfg.limits.speed_mps,
            cfg.limits.lateral_accel_mps2,
            plan.rate_hz if plan else cfg.rate_hz,
            plan.cycle_s if plan else cfg.cycle_s,
        )


__all__ = ["CoreFleet", "vessel_view"]
