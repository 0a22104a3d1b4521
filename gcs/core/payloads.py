"""The payloads the core publishes and reports: a vessel's state, path, link and status.

:class:`Payloads` builds the ``oceano.state/1``, ``oceano.path/1`` and ``oceano.link/1``
objects (their schema names and contract: :mod:`gcs.schemas`, defined once there) and the
per-vessel entry of the ``status`` command, from what the core hands it: vessels, fused
states, registry records, channel plans, fusion counts. States are rounded and placed on the
globe together, a flush's worth at once (:func:`gcs.core.display.display_rows`), with the
linearised geodetic constants of the fleet's origin computed once. Nothing here changes the
core's state.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from dialect.modes import mode_name
from planner import GeoOrigin, PlannedPath

from ..schemas import SCHEMA_LINK, SCHEMA_PATH, SCHEMA_STATE
from .display import display_rows
from .fusion import FusedState
from .linkplan import ChannelPlan
from .model import Vessel
from .registry import LinkPresence


class Payloads:
    """Payload builders of one fleet, in the local frame of ``origin``."""

    def __init__(self, fleet: str, origin: GeoOrigin) -> None:
        self.fleet = fleet
        self.origin = origin

    def states(
        self, vessels: Sequence[Vessel], states: Sequence[FusedState]
    ) -> list[dict[str, Any]]:
        """One ``oceano.state/1`` payload per state (of ``vessels[i]``), rounded for display.

        The numbers of all states are rounded and converted together (a flush publishes
        thousands a second; per value, ``round`` was a third of a payload's cost).
        """
        rows = display_rows(np.array(states, dtype=float), self.geo).tolist()
        fleet = self.fleet
        out = []
        for v, s, (t, x, y, vx, vy, speed, sx, sy, spos, hdg, yaw, shdg, la, lo) in zip(
            vessels, states, rows
        ):
            payload = {
                "schema": SCHEMA_STATE,
                "fleet": fleet,
                "vessel": v.vid,
                "network": v.network,
                "sysid": v.sysid,
                "kind": v.kind,
                "t_s": t,
                "x_m": x,
                "y_m": y,
                "lat_deg": la,
                "lon_deg": lo,
                "vx_mps": vx,
                "vy_mps": vy,
                "speed_mps": speed,
                "heading_rad": hdg,
                "yaw_rate_radps": yaw,
                "sigma_x_m": sx,
                "sigma_y_m": sy,
                "sigma_pos_m": spos,
                "sigma_heading_rad": shdg,
                "masked": s.masked,
                "mode": mode_name(v.mode),
                "armed": v.armed,
            }
            if v.path is not None:
                path = v.path
                payload["mission"] = {
                    "path_id": path.path_id,
                    "current_index": path.current_index,
                    "total": path.total,
                    "held_end": path.held_end,
                    "progress": round(path.current_index / max(1, path.total - 1), 4),
                    "finished": path.finished,
                }
            out.append(payload)
        return out

    def path(self, v: Vessel, path: PlannedPath, path_id: int, points: int) -> dict[str, Any]:
        """The ``oceano.path/1`` payload of a planned path (:class:`planner.Path`) of ``points``
        sub-waypoints."""
        lat, lon = self.geodetic_arrays(path.x_m, path.y_m)
        return {
            "schema": SCHEMA_PATH,
            "fleet": self.fleet,
            "vessel": v.vid,
            "network": v.network,
            "sysid": v.sysid,
            "path_id": path_id,
            "spacing_m": path.spacing_m,
            "length_m": round(float(path.length_m), 2),
            "points": points,
            "x_m": np.round(path.x_m, 2).tolist(),
            "y_m": np.round(path.y_m, 2).tolist(),
            "lat_deg": np.round(lat, 7).tolist(),
            "lon_deg": np.round(lon, 7).tolist(),
            "speed_mps": np.round(path.speed_mps, 2).tolist(),
            "notes": list(path.notes),
        }

    def link(
        self,
        v: Vessel,
        rec: LinkPresence,
        plan: ChannelPlan | None,
        counts: dict[str, Any],
        now_s: float,
    ) -> dict[str, Any]:
        """The ``oceano.link/1`` payload: the vessel's frames and loss, its slot, its uplink."""
        slot = plan.slot_of(v.sysid) if plan else None
        out = {
            "schema": SCHEMA_LINK,
            "fleet": self.fleet,
            "vessel": v.vid,
            "network": v.network,
            "sysid": v.sysid,
            "kind": v.kind,
            "frames": rec.frames,
            "frames_missing": rec.seq_lost,
            "loss": round(rec.loss, 4),
            "last_seen_s": round(now_s - rec.last_seen_s, 3),
            "lost": rec.lost,
            "duplicate_id": rec.duplicate,
            "samples": v.samples,
            "decode_errors": v.bad_decode,
            "depth": dict(v.depth),
            "masked": {
                k: counts[k]
                for k in ("lost", "invalid", "nonfinite", "no_heading", "gate")
                if k in counts
            },
            "late_samples": counts.get("late", 0),
            "slot": None
            if slot is None or plan is None
            else {
                "start_s": slot.start_s,
                "len_s": slot.len_s,
                "cycle_s": plan.cycle_s,
                "airtime_share": round(slot.len_s / plan.cycle_s, 4),
            },
            "plan_acked": v.plan_id_acked == (plan.plan_id if plan else -2),
        }
        if v.path is not None:
            out["uplink"] = v.path.counters()
        return out

    @staticmethod
    def status(v: Vessel, rec: LinkPresence | None, now_s: float) -> dict[str, Any]:
        """A vessel's entry in the ``status`` command's reply."""
        out = {
            "vessel": v.vid,
            "network": v.network,
            "sysid": v.sysid,
            "kind": v.kind,
            "mode": mode_name(v.mode),
            "armed": v.armed,
            "lost": rec.lost if rec else True,
            "samples": v.samples,
            "last_seen_s": None if rec is None else round(now_s - rec.last_seen_s, 2),
            "join_s": v.join_s,
            "sample_age_p99_s": v.ages.percentile(99) if v.ages is not None else None,
        }
        m = v.path
        if m is not None:
            out["path"] = {
                "path_id": m.path_id,
                "current_index": m.current_index,
                "total": m.total,
                "held_end": m.held_end,
                "finished": m.finished,
                "lowest_index_sent": m.lowest_index_sent,
            }
            out["uplink"] = m.counters() | m.details()
        return out

    # ------------------------------------------------------------------ the globe
    def geodetic_arrays(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """WGS-84 (degrees) of local ENU points, by the full conversion (paths)."""
        from planner import to_geodetic

        lat, lon = to_geodetic(np.asarray(x), np.asarray(y), self.origin)
        return np.asarray(lat), np.asarray(lon)

    @functools.cached_property
    def geo(self) -> np.ndarray:
        """Constants of the linearised geodetic position of states
        (:func:`gcs.core.display.display_rows`).

        The degrees per metre come from the same pymap3d conversion the paths use, so states
        and paths agree; with the two second-order terms (the tangent plane's east axis leaving
        the parallel by x² tan φ / 2R, a degree of longitude shrinking with the cosine of the
        point's latitude) the error is under 1 mm at 1 km from the origin and about 1 cm at
        4 km (a full conversion costs 0.1 ms).
        """
        lat0 = math.radians(self.origin.lat_deg)
        return np.array(
            [
                self.origin.lat_deg,
                self.origin.lon_deg,
                self._deg_per_m[1],
                self._deg_per_m[0],
                math.tan(lat0) / (2 * 6_371_000.0),
                math.cos(lat0),
            ]
        )

    @functools.cached_property
    def _deg_per_m(self) -> tuple[float, float]:
        from planner import to_geodetic

        lat_n, _ = to_geodetic(np.asarray(0.0), np.asarray(1.0), self.origin)
        _, lon_e = to_geodetic(np.asarray(1.0), np.asarray(0.0), self.origin)
        o = self.origin
        return float(lon_e) - o.lon_deg, float(lat_n) - o.lat_deg


__all__ = ["SCHEMA_LINK", "SCHEMA_PATH", "SCHEMA_STATE", "Payloads"]
