"""The web console's model: the events of a fleet watch in, messages for browsers out (sans-IO).

:class:`WebFeed` keeps the fleet as :class:`gcs.operator.console.FleetView` does for the terminal
console (the same validation: schema, key space, stale replies; the same re-query when a GCS's
queryables come back, via :class:`gcs.operator.console.ConsoleFeed`) and turns each change into a
message a browser understands, a JSON object with a type ``t``:

- ``state``, ``path``, ``link`` (``v``: vessel id, ``d``: the bus payload as the GCS put it; a
  state also ``ell``: its 2σ position ellipse ``[major_m, minor_m, angle_rad]``, the angle of the
  major axis from east, counter-clockwise, local ENU,
  :func:`gcs.operator.web.geometry.position_ellipse`; absent when the payload has no usable σ),
- ``alive`` (``v``, ``alive``: the vessel's liveliness token),
- ``alert`` (``level`` ``warn``/``info``, ``text``, ``utc``): a vessel lost or back, out of the
  geofence or back inside, a refused command (:meth:`WebFeed.alert`), the GCS's command
  queryable gone or back,
- ``access`` (``command``: whether this server's account reaches the ``command`` queryable),
- ``track`` (``v``, ``xy``: the last :data:`TRACK_POINTS` positions, local ENU m), in the snapshot
  only: a browser that connects late sees where the vessels have been,
- ``owners`` (``owners``: network -> the name of the GCS that owns it now, ``stride``: vessel
  ids per network, when several GCS
  share the mesh, :mod:`gcs.bus.claims`); a takeover or an owner gone is an ``alert`` too,
- ``survey`` (``id``: the survey, ``k``: ``plan``, ``lines``, ``coverage`` or ``bathymetry``,
  ``d``: the bus payload, :mod:`gcs.survey.record`'s compact form; the bathymetry summary as
  :func:`gcs.operator.depth.check_bathymetry` returns it): the page draws the area, each line in
  its state and the largest holidays, and lists the coverage, the data coverage and least depth,
- ``grid`` (``id``, ``tile`` ``[ti, tj]``, ``seq``, ``full``, ``cell_m``, ``origin``, ``order``,
  ``cells``: the columns of the cells it lists, :meth:`gcs.operator.depth.TileUpdate.message`):
  the survey's live depth grid, one tile at a time, checked and merged here
  (:class:`gcs.operator.depth.DepthGrids`); a delta lists only the cells that changed, and the
  snapshot sends every tile held as a ``full`` one.

Each message comes with its coalescing key (:class:`gcs.operator.web.outbox.Outbox`):
``(kind, vessel)`` for the latest-value kinds (``("survey", id, kind)`` for a survey's), None for
alerts; a grid tile's ``full`` message coalesces by tile (``("grid", id, ti, tj)``) and each delta
has its own key (``("grid", id, ti, tj, seq)``): a browser's outbox never drops a delta in favour of
another, and a newer full tile takes the place of an older one pending, ahead of the deltas queued
after it, which the page then ignores as older (it applies a delta only above the tile's ``seq``).
:meth:`WebFeed.snapshot` is everything a browser that (re)connects needs at once. The
geofence test runs here, on the water polygon in the fleet's local frame (m), with shapely.
"""

from __future__ import annotations

import json
import math
import time
from collections import deque
from collections.abc import Hashable
from typing import Any

import shapely

from gcs.bus.client import GcsPresence, Received, VesselPresence, WatchEvent
from gcs.bus.keys import parse_vessel_key
from gcs.operator.console import ConsoleFeed, FleetView, parse_fleet_survey_key
from gcs.operator.depth import DepthGrids, DepthPayloadError, check_tile, parse_grid_key
from gcs.vessel_id import STRIDE

from .geometry import position_ellipse

Message = tuple[Hashable | None, dict]
#: Alerts a browser that connects late still sees.
RECENT_ALERTS = 50
#: Positions kept per vessel (the track a browser that connects late is sent; the page's length).
TRACK_POINTS = 400


def vessel_message(kind: str, vid: int, payload: dict) -> dict:
    """A vessel's ``state``, ``path`` or ``link`` message (a state with its ellipse ``ell``)."""
    msg = {"t": kind, "v": vid, "d": payload}
    if kind == "state" and (ell := position_ellipse(payload)) is not None:
        msg["ell"] = ell.to_json()
    return msg


def utc_text(wall_s: float) -> str:
    """``2026-12-17T04:38:07Z`` of a wall time (s since the epoch)."""
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(wall_s))


class WebFeed:
    """Watch events in, browser messages out, for one fleet.

    Parameters
    ----------
    fleet : str
        The fleet watched.
    fence : shapely geometry or None
        The water polygon in the fleet's local ENU frame (m): a vessel outside raises an alert.
    stale_after_s : float
        As :class:`gcs.operator.console.FleetView`.
    lost_alert_after_s : float
        A vessel must stay lost this long (wall s) before the alert: a GCS that declares a
        vessel lost and found again within a second (a few frames lost on the radio) would
        otherwise flood the operator with alerts. The table shows ``lost`` at once.
    """

    def __init__(
        self,
        fleet: str,
        fence=None,
        stale_after_s: float = 5.0,
        matching: dict[str, bool] | None = None,
        lost_alert_after_s: float = 2.0,
    ) -> None:
        self.view = FleetView(fleet, stale_after_s=stale_after_s)
        self.console = ConsoleFeed(self.view, json_lines=False, matching=matching or {})
        self.fence = fence
        if fence is not None:
            shapely.prepare(fence)
        self.can_command = False
        self._had_access = False
        self.alerts: deque[dict] = deque(maxlen=RECENT_ALERTS)
        self._outside: set[int] = set()
        self._lost: set[int] = set()
        self._tracks: dict[int, deque[tuple[float, float]]] = {}
        self.lost_alert_after_s = float(lost_alert_after_s)
        #: Vessels lost but not yet alerted: since when (wall s) and why.
        self._lost_pending: dict[int, tuple[float, str]] = {}
        #: The surveys' live depth grids (what is dropped counts in the view's ``ignored``).
        self.grids = DepthGrids(self.view.ignored)

    @property
    def fleet(self) -> str:
        return self.view.fleet

    def set_matching(self, matching: dict[str, bool]) -> None:
        """Each kind's querier status when the watch declared it (see :class:`ConsoleFeed`)."""
        self.console.matching = dict(matching)

    def handle(self, event: WatchEvent, now_s: float) -> tuple[list[Message], list[str]]:
        """Apply one event at wall time ``now_s`` (s); returns the messages and the kinds to ask
        again."""
        if isinstance(event, Received):
            tile = parse_grid_key(event.key)
            if tile is not None and tile[0] == self.fleet:
                return self.tick(now_s) + self._grid(event, tile[1], tile[2], tile[3]), []
        applied = self.view.applied
        reaction = self.console.handle(event, now_s)
        out: list[Message] = self.tick(now_s)
        if (
            isinstance(event, Received)
            and self.view.applied != applied
            and (survey := parse_fleet_survey_key(event.key)) is not None
        ):
            _, sid, kind = survey  # applied: so a survey key of this fleet
            out.append(
                (
                    ("survey", sid, kind),
                    {"t": "survey", "id": sid, "k": kind, "d": self.view.surveys[sid][kind]},
                )
            )
        elif isinstance(event, Received) and self.view.applied != applied:
            _, vid, kind = parse_vessel_key(event.key)  # applied: so a vessel key of this fleet
            view = self.view.vessels[vid]
            payload = getattr(view, kind)
            out.append(((kind, vid), vessel_message(kind, vid, payload)))
            if kind == "state":
                self._track(vid, payload)
                out += self._check_fence(vid, payload, now_s)
            elif kind == "link":
                out += self._check_link(vid, payload, now_s)
        elif isinstance(event, GcsPresence):
            for text in reaction.notes:
                if text.startswith("oceano console: network "):
                    out.append(
                        self.alert(
                            "warn" if "no GCS owns" in text else "info",
                            "GCS: " + text.removeprefix("oceano console: "),
                            now_s,
                        )
                    )
            out.append((("owners",), self.owners()))
        elif isinstance(event, VesselPresence):
            parsed = parse_vessel_key(event.key)
            if parsed is not None and parsed[1] in self.view.vessels:
                vid = parsed[1]
                out.append(
                    (
                        ("alive", vid),
                        {"t": "alive", "v": vid, "alive": self.view.vessels[vid].alive},
                    )
                )
                out += self._lost_changed(
                    vid, not event.alive, "its liveliness token was withdrawn", now_s
                )
        return out, reaction.ask

    def _grid(self, event: Received, sid: str, ti: int, tj: int) -> list[Message]:
        """A grid tile of this fleet: checked, merged, and its message (none if dropped)."""
        try:
            update = check_tile(json.loads(event.data), sid, ti, tj)
        except (ValueError, RecursionError) as exc:  # bad JSON, or DepthPayloadError
            reason = exc.reason if isinstance(exc, DepthPayloadError) else "bad_json"
            self.view.ignored[reason] += 1
            return []
        if not self.grids.apply(update, event.stamp):
            return []
        key = ("grid", sid, ti, tj) if update.full else ("grid", sid, ti, tj, update.seq)
        return [(key, update.message())]

    def owners(self) -> dict:
        """The ``owners`` message: each network's owning GCS now (by name)."""
        return {
            "t": "owners",
            "stride": STRIDE,
            "owners": {str(n): c.name for n, c in sorted(self.view.owned.items())},
        }

    def set_access(self, can_command: bool, now_s: float) -> list[Message]:
        """Whether this server's account reaches the ``command`` queryable (the ACL says so).

        Losing it after having had it means the GCS (or the way to its router) went: an alert.
        """
        was, self.can_command = self.can_command, bool(can_command)
        out: list[Message] = [(("access",), {"t": "access", "command": self.can_command})]
        if was and not self.can_command:
            out.append(
                self.alert(
                    "warn",
                    "the GCS's command queryable is gone (GCS stopped, or its router "
                    "unreachable): commands are off",
                    now_s,
                )
            )
        elif self._had_access and self.can_command and not was:
            out.append(
                self.alert("info", "the GCS's command queryable is back: commands are on", now_s)
            )
        self._had_access = self._had_access or self.can_command
        return out

    def alert(self, level: str, text: str, now_s: float, vessel: int | None = None) -> Message:
        """An alert for every browser (kept for late joiners)."""
        msg = {"t": "alert", "level": level, "text": text, "utc": utc_text(now_s), "v": vessel}
        self.alerts.append(msg)
        return None, msg

    def snapshot(self) -> list[dict]:
        """Every message a browser needs on (re)connecting: access, recent alerts, each vessel, each
        survey."""
        out: list[dict] = [
            {"t": "access", "command": self.can_command},
            self.owners(),
            *self.alerts,
        ]
        for vid in sorted(self.view.vessels):
            view = self.view.vessels[vid]
            if view.alive is not None:
                out.append({"t": "alive", "v": vid, "alive": view.alive})
            track = self._tracks.get(vid)
            if track:
                out.append({"t": "track", "v": vid, "xy": [list(p) for p in track]})
            for kind in ("path", "link", "state"):
                payload = getattr(view, kind)
                if payload is not None:
                    out.append(vessel_message(kind, vid, payload))
        for sid in sorted(self.view.surveys):
            for kind, payload in self.view.surveys[sid].items():
                out.append({"t": "survey", "id": sid, "k": kind, "d": payload})
        out += self.grids.snapshot()
        return out

    def _track(self, vid: int, state: dict) -> None:
        x, y = state.get("x_m"), state.get("y_m")
        if not (_finite(x) and _finite(y)):
            return
        track = self._tracks.get(vid)
        if track is None:
            track = self._tracks[vid] = deque(maxlen=TRACK_POINTS)
        if not track or track[-1] != (x, y):
            track.append((x, y))

    # ------------------------------------------------------------------ alerts
    def _check_fence(self, vid: int, state: dict, now_s: float) -> list[Message]:
        if self.fence is None:
            return []
        x, y = state.get("x_m"), state.get("y_m")
        if not (_finite(x) and _finite(y)):
            return []
        inside = bool(shapely.contains_xy(self.fence, x, y))
        if not inside and vid not in self._outside:
            self._outside.add(vid)
            return [
                self.alert(
                    "warn",
                    f"vessel {vid} is outside the geofence at x {x:.1f} m, y {y:.1f} m",
                    now_s,
                    vid,
                )
            ]
        if inside and vid in self._outside:
            self._outside.discard(vid)
            return [self.alert("info", f"vessel {vid} is back inside the geofence", now_s, vid)]
        return []

    def _check_link(self, vid: int, link: dict, now_s: float) -> list[Message]:
        lost = link.get("lost")
        if not isinstance(lost, bool):
            return []
        return self._lost_changed(vid, lost, "the GCS hears nothing from it", now_s)

    def tick(self, now_s: float) -> list[Message]:
        """The lost alerts now due (call it about twice a second when no event comes)."""
        due = [
            vid
            for vid, (since, _) in self._lost_pending.items()
            if now_s - since >= self.lost_alert_after_s
        ]
        out = []
        for vid in due:
            since, why = self._lost_pending.pop(vid)
            self._lost.add(vid)
            out.append(
                self.alert("warn", f"vessel {vid} lost since {utc_text(since)}: {why}", now_s, vid)
            )
        return out

    def _lost_changed(self, vid: int, lost: bool, why: str, now_s: float) -> list[Message]:
        if lost:
            if vid not in self._lost and vid not in self._lost_pending:
                self._lost_pending[vid] = (now_s, why)
            return self.tick(now_s)
        self._lost_pending.pop(vid, None)  # back before the alert: none
        if vid in self._lost:
            self._lost.discard(vid)
            return [self.alert("info", f"vessel {vid} is back", now_s, vid)]
        return []


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
