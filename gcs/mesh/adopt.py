"""A standby GCS's picture of another GCS's missions, and the moment it takes their uplink over.

A standby listens on its own radio (the boats' estimates and their progress reports reach its
core as they reach the primary's) and reads the primary's ``oceano.path/1`` payloads on the bus.
:func:`adopt_path` installs such a payload as the vessel's mission uplink with the primary's path
id, so the boats' periodic PATH_ACKs (current index, held end) keep its progress exactly where
the boat is; nothing is sent while it stands by. :func:`take_over` makes each network's plan
anew (a fresh plan id), so the first cycles after the takeover carry the setup and then only
the windows past what each boat acknowledged holding. Sans-IO (this module imports no I/O): both
work on a :class:`gcs.core.GcsCore`'s tables and return its actions; :mod:`gcs.mesh.watch` calls
them.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from dialect.wrap import next_id

from ..core import paths
from ..core.mission import mission_type
from ..core.model import Action, Notice, Vessel
from ..errors import AdoptError
from ..vessel_id import VesselIdError, check


def _points(payload: dict, max_points: int) -> np.ndarray:
    try:
        x, y, v = (np.asarray(payload[k], dtype=float) for k in ("x_m", "y_m", "speed_mps"))
        spacing = float(payload["spacing_m"])
    except (KeyError, TypeError, ValueError) as exc:
        raise AdoptError(f"path payload: {exc}") from None
    if not (x.ndim == 1 and x.shape == y.shape == v.shape and 2 <= len(x) <= max_points):
        raise AdoptError(f"path payload: x_m, y_m, speed_mps must be 2..{max_points} numbers each")
    if not (
        np.isfinite(x).all()
        and np.isfinite(y).all()
        and np.isfinite(v).all()
        and math.isfinite(spacing)
        and spacing > 0
    ):
        raise AdoptError("path payload: non-finite coordinates, speeds or spacing")
    return paths.wire_points(SimpleNamespace(x_m=x, y_m=y, speed_mps=v, spacing_m=spacing))


def adopt_path(core, payload: dict) -> list[Action]:
    """Make another GCS's path ``payload`` (``oceano.path/1``) this core's mission of its vessel.

    Raises :class:`AdoptError` for a payload that is not a path of an oceano vessel. A payload
    of the path the vessel already has changes nothing.
    """
    vid, pid = payload.get("vessel"), payload.get("path_id")
    if not (isinstance(vid, int) and isinstance(pid, int) and 1 <= pid <= 65535):
        raise AdoptError(f"path payload: vessel={vid!r}, path_id={pid!r}")
    try:
        check(vid)
    except VesselIdError as exc:
        raise AdoptError(f"path payload: {exc}") from None
    v = core.vessels.get(vid)
    if v is None:
        v = core.vessels[vid] = Vessel(vid)
    if not v.oceano:
        raise AdoptError(
            f"{v.name}: a {v.kind} vessel's mission is not adopted (its MAVSDK shell holds it)"
        )
    if v.path is not None and v.path.path_id == pid:
        return []
    points = _points(payload, core.config.max_points)
    v.path = mission_type(v.kind).plan(v.sysid, pid, points, core.config.missions)
    v.path_payload = dict(payload)
    # the primary's ids are held by the boats: this core never hands them out again
    v.next_path_id = max(v.next_path_id, next_id(pid))
    core.path_id_floor(next_id(pid))
    core.dirty.add(vid)
    return [
        Notice(
            "info", f"{v.name}: path {pid} ({len(points)} sub-waypoints) adopted from the bus", vid
        )
    ]


def take_over(core, now_s: float) -> list[Action]:
    """This core starts transmitting: every network is replanned (its next cycle sends the
    setup)."""
    for ch in core.channels.values():
        ch.ask_replan(now_s)
    held = {vid: v.path.held_end for vid, v in core.vessels.items() if v.path is not None}
    return [
        Notice(
            "info",
            f"uplink taken over: {len(core.channels)} network(s), "
            f"{len(held)} mission(s) resumed from the boats' reports ({held})",
        )
    ]


__all__ = ["AdoptError", "adopt_path", "take_over"]
