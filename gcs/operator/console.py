"""The operator console's model: the fleet as the Zenoh payloads describe it.

:class:`FleetView` is sans-IO: the caller (``oceano console``) decodes what zenoh delivers
and feeds it here with :meth:`FleetView.apply` and :meth:`FleetView.liveliness`, passing the
wall clock in; :meth:`FleetView.render` turns the latest state, link and path of every
vessel into a fixed-width table. Payloads of an unknown schema (another version, another
kind), keys outside the fleet's key space and non-object payloads are counted and ignored,
so a newer GCS never crashes an older console. Of a fleet survey the table shows the track's
coverage and line states and, once the GCS puts the survey's bathymetry summary
(:func:`gcs.operator.depth.check_bathymetry`), the data coverage: the share of the area's cells
with IHO S-44 compliant data, and the least depth; the live grid's tiles are the web console's
(:mod:`gcs.operator.web.feed`) and are only counted here. The fields read are listed in
:mod:`gcs.schemas`. When the fleet shows no vessel, :meth:`FleetView.saw_fleets` takes the
vessel keys of every fleet on the bus (the caller's sweep of ``oceano/*/vessel/*/alive``)
so the table can say which fleets are there: a console started with the wrong ``--fleet``
says so instead of showing an empty table. With several GCS processes on the mesh
(:mod:`gcs.bus.claims`), :meth:`FleetView.gcs_token` follows their claims: the table names the GCS
that owns each vessel and lists the latest takeovers under it. :class:`ConsoleFeed` takes the events
of a :class:`gcs.bus.FleetWatch` (the console's zenoh side) and says what to print and what to
query again; ``oceano console`` only moves events and lines between the two.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from dialect.units import compass_deg as _compass_deg
from gcs.bus.claims import Claim, winners
from gcs.bus.client import (
    FleetsSeen,
    GcsPresence,
    PresenceSynced,
    Received,
    SourceMatching,
    VesselPresence,
    WatchEvent,
)
from gcs.bus.keys import (
    ALIVE,
    KINDS,
    check_fleet,
    parse_claim_key,
    parse_gcs_alive_key,
    parse_network_key,
    parse_survey_key,
    parse_vessel_key,
)
from gcs.operator.depth import (
    DepthPayloadError,
    check_bathymetry,
    parse_grid_key,
)
from gcs.schemas import SCHEMA_RADIO, SCHEMAS, SURVEY_SCHEMAS
from gcs.vessel_id import network_of

_COLUMNS = (
    # (title, width); numbers right-aligned, text left-aligned.
    ("vessel", 6),
    ("kind", 8),
    ("x_m", 9),
    ("y_m", 9),
    ("lat_deg", 11),
    ("lon_deg", 12),
    ("spd_m/s", 7),
    ("hdg_compass°", 12),
    ("sig_m", 6),
    ("loss_%", 6),
    ("mission", 13),
    ("seen_s", 7),
    ("gcs", 10),
    ("status", 6),
)
_LEFT = {"kind", "status", "mission", "gcs"}
#: How many of the latest GCS events (a takeover, a GCS gone) the table shows under it.
GCS_EVENTS_SHOWN = 4


@dataclass
class WatchedVessel:
    """What the console knows about one vessel (keyed by vessel id, :mod:`gcs.vessel_id`)."""

    vessel: int
    state: dict | None = None
    path: dict | None = None
    link: dict | None = None
    alive: bool | None = None
    last_seen_s: float | None = None
    #: Per kind, the order stamp (e.g. zenoh timestamp in ns) of the payload held.
    stamps: dict[str, int] = field(default_factory=dict)


def _num(payload: dict | None, *names: str) -> float | None:
    if not payload:
        return None
    for name in names:
        value = payload.get(name)
        if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
            return float(value)
    return None


def compass_deg(heading_rad: float) -> float:
    """ENU yaw (rad, CCW from east) → compass heading (deg, clockwise from north, [0, 360)).

    Every surface a person reads (this console, :mod:`simulator.plots`) shows the heading as a
    compass heading labelled ``hdg (compass)°``; the payloads and the dialect carry ENU yaw in
    radians (``heading_rad``), converted here at the edge.
    """
    deg = _compass_deg(heading_rad)
    return 0.0 if deg >= 359.95 else deg


def _fmt(value: float | None, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def fleets_on_bus(keys: Iterable[str]) -> dict[str, int]:
    """How many vessels each fleet has among vessel keys of any fleet, by fleet name.

    ``keys`` are e.g. the liveliness tokens ``oceano/<fleet>/vessel/<vessel>/alive`` that a
    sweep of ``oceano/*/vessel/*/alive`` returns; a vessel counts once whatever its kinds,
    and keys outside the key space are skipped.
    """
    vessels: dict[str, set[int]] = {}
    for key in keys:
        parsed = parse_vessel_key(key)
        if parsed is not None:
            vessels.setdefault(parsed[0], set()).add(parsed[1])
    return {fleet: len(vessels[fleet]) for fleet in sorted(vessels)}


#: Surveys a view keeps (more ids on the bus are counted and dropped: a put costs memory).
MAX_SURVEYS = 16


def parse_fleet_survey_key(key: str) -> tuple[str, str, str] | None:
    """``(fleet, id, kind)`` of a survey's ``plan``, ``lines``, ``coverage`` or ``bathymetry`` key
    (:func:`gcs.bus.keys.parse_survey_key`, :func:`gcs.operator.depth.parse_bathymetry_key`); None
    for any other key (a grid tile's included: :func:`gcs.operator.depth.parse_grid_key`)."""
    survey = parse_survey_key(key)
    return None if survey is None or survey[2].startswith("grid/") else survey


class FleetView:
    """Latest state, path, link and presence of every vessel of one fleet.

    Parameters
    ----------
    fleet : str
        Only keys under ``oceano/<fleet>/`` are applied; others are counted as foreign.
    stale_after_s : float
        A vessel not heard from for longer than this (s) shows ``stale`` instead of
        ``alive`` (its liveliness token may outlive a stuck GCS loop).
    """

    def __init__(self, fleet: str = "default", stale_after_s: float = 5.0) -> None:
        self.fleet = check_fleet(fleet)
        self.stale_after_s = float(stale_after_s)
        self.vessels: dict[int, WatchedVessel] = {}
        #: Ignored payloads by reason: ``schema:<value>``, ``foreign_key``, ``not_object``,
        #: ``stale`` (older than the one held).
        self.ignored: Counter[str] = Counter()
        self.applied = 0
        #: Set by :meth:`presence_synced` once the caller has the full set of tokens.
        self.presence_known = False
        #: Vessels per other fleet on the bus (:meth:`saw_fleets`); None until asked.
        self.other_fleets: dict[str, int] | None = None
        #: Fleet surveys: id -> kind (plan, lines, coverage, bathymetry) -> latest payload (the
        #: bathymetry summary as :func:`gcs.operator.depth.check_bathymetry` returns it).
        self.surveys: dict[str, dict[str, dict]] = {}
        #: Grid tiles of this fleet's surveys received (kept by the web console, not here).
        self.grid_tiles_seen = 0
        #: The GCS processes' claims on the bus, each network's owner now and its last one.
        self.claims: set[Claim] = set()
        self.owned: dict[int, Claim] = {}
        self.last_owner: dict[int, Claim] = {}
        #: What happened among the GCS processes, newest last (takeovers, a GCS gone).
        self.gcs_events: list[str] = []
        #: Each radio's latest report (``network/<n>/radio``), by (network, radio name).
        self.radios: dict[tuple[int, str], dict] = {}

    def _vessel(self, vid: int) -> WatchedVessel:
        view = self.vessels.get(vid)
        if view is None:
            view = self.vessels[vid] = WatchedVessel(vid)
        return view

    def apply(self, key: str, payload: Any, now_s: float, stamp: int | None = None) -> bool:
        """Take one decoded payload received on ``key`` at wall time ``now_s`` (s).

        ``stamp`` orders payloads of one key (the zenoh timestamp, as ns): a payload with a
        smaller stamp than the one held is older (a late query reply racing a newer put)
        and is ignored. Returns whether the payload was applied.
        """
        survey = parse_fleet_survey_key(key)
        if survey is not None and survey[0] == self.fleet:
            return self._apply_survey(survey[1], survey[2], payload)
        net = parse_network_key(key)
        if net is not None and net[0] == self.fleet:
            if not isinstance(payload, dict) or payload.get("schema") != SCHEMA_RADIO:
                schema = payload.get("schema") if isinstance(payload, dict) else None
                self.ignored[f"schema:{schema}"] += 1
                return False
            # (not counted in ``applied``: the web feed reads that as a vessel's or survey's put)
            self.radios[(net[1], str(payload.get("radio")))] = payload
            return True
        tile = parse_grid_key(key)
        if tile is not None and tile[0] == self.fleet:
            # The live grid's tiles are the web console's (gcs.operator.web.feed, which keeps them);
            # this table shows the grid's summary (bathymetry) and counts the tiles that came.
            self.grid_tiles_seen += 1
            return False
        parsed = parse_vessel_key(key)
        if parsed is None or parsed[0] != self.fleet or parsed[2] not in KINDS:
            self.ignored["foreign_key"] += 1
            return False
        _, vid, kind = parsed
        if not isinstance(payload, dict):
            self.ignored["not_object"] += 1
            return False
        schema = payload.get("schema")
        if schema != SCHEMAS[kind]:
            self.ignored[f"schema:{schema}"] += 1
            return False
        view = self._vessel(vid)
        if stamp is not None:
            held = view.stamps.get(kind)
            if held is not None and stamp < held:
                self.ignored["stale"] += 1
                return False
            view.stamps[kind] = stamp
        setattr(view, kind, payload)
        view.last_seen_s = now_s if view.last_seen_s is None else max(view.last_seen_s, now_s)
        self.applied += 1
        return True

    def _apply_survey(self, sid: str, kind: str, payload: Any) -> bool:
        if kind == "bathymetry":
            try:
                payload = check_bathymetry(payload, sid)
            except DepthPayloadError as exc:
                self.ignored[exc.reason] += 1
                return False
        elif not isinstance(payload, dict) or payload.get("schema") != SURVEY_SCHEMAS[kind]:
            self.ignored[
                f"schema:{payload.get('schema') if isinstance(payload, dict) else None}"
            ] += 1
            return False
        if sid not in self.surveys and len(self.surveys) >= MAX_SURVEYS:
            self.ignored["too_many_surveys"] += 1
            return False
        self.surveys.setdefault(sid, {})[kind] = payload
        self.applied += 1
        return True

    def survey_lines(self) -> list[str]:
        """One line per survey: coverage %, line states (done/running/partial/pending), its
        boats; and, once the GCS puts the survey's bathymetry, a second: the data coverage %
        (the share of the area's cells with S-44 compliant data, :meth:`data_line`)."""
        out = []
        for sid in sorted(self.surveys):
            got = self.surveys[sid]
            cov = _num(got.get("coverage"), "coverage_pct")
            counts = (got.get("lines") or got.get("coverage") or {}).get("counts") or {}
            states = ", ".join(
                f"{counts.get(k, 0)} {k}"
                for k in ("done", "running", "partial", "pending")
                if isinstance(counts.get(k, 0), int)
            )
            boats = (got.get("coverage") or {}).get("boats")
            who = (
                f"; boats {', '.join(str(b) for b in boats)}"
                if isinstance(boats, list) and boats
                else ""
            )
            out.append(f"survey {sid}: {_fmt(cov, '.1f')} % covered; lines {states}{who}")
            if got.get("bathymetry") is not None:
                out.append(self.data_line(got["bathymetry"]))
        return out

    @staticmethod
    def data_line(b: dict) -> str:
        """``  data coverage 87.3 % (S-44 1a: 1231 of 1410 cells compliant, 1300 with data);
        least depth 2.41 m`` of a checked bathymetry summary."""
        least = b["least_depth_m"]
        where = b["least_depth_xy_m"]
        at = "" if where is None else f" at x {where[0]:.1f} m, y {where[1]:.1f} m"
        return (
            f"  data coverage {100.0 * b['compliant_share']:.1f} % (S-44 {b['order']}: "
            f"{b['compliant']} of {b['cells']} cells compliant, {b['with_data']} with data); "
            f"least depth {_fmt(least, '.2f')} m{at}"
        )

    def liveliness(self, key: str, alive: bool) -> bool:
        """A liveliness token ``vessel/<vessel>/alive`` appeared (True) or went (False).

        Returns whether the vessel's presence changed (a token learnt twice, from the
        subscriber's history and from a query, changes it once).
        """
        parsed = parse_vessel_key(key)
        if parsed is None or parsed[0] != self.fleet or parsed[2] != ALIVE:
            self.ignored["foreign_key"] += 1
            return False
        view = self._vessel(parsed[1])
        changed = view.alive is not bool(alive)
        view.alive = bool(alive)
        return changed

    def gcs_token(self, key: str, alive: bool) -> list[str]:
        """A GCS's ``alive`` or claim token appeared or went; returns the events it makes.

        ``network 0: GCS 'bravo' took over from 'alpha' (term 2)`` when a network gets a new
        owner, ``network 0: no GCS owns it now ('alpha' gone)`` when its owner's claim goes.
        """
        parsed = parse_claim_key(key)
        if parsed is None:
            if parse_gcs_alive_key(key) is None:
                self.ignored["foreign_key"] += 1
            return []
        c = Claim(parsed[1], parsed[2], parsed[0])
        (self.claims.add if alive else self.claims.discard)(c)
        n = c.network
        now, before = winners(x for x in self.claims if x.network == n).get(n), self.owned.get(n)
        if now == before:
            return []
        if now is None:
            del self.owned[n]
            event = f"network {n}: no GCS owns it now ({before.name!r} gone)"
        else:
            self.owned[n] = now
            previous = before or self.last_owner.get(n)
            if previous is None:
                event = f"network {n}: owned by GCS {now.name!r} (term {now.term})"
            elif previous.name != now.name:
                event = (
                    f"network {n}: GCS {now.name!r} took over from {previous.name!r} (term "
                    f"{now.term})"
                )
            else:
                event = None  # the same GCS again
            self.last_owner[n] = now
        if event is None:
            return []
        self.gcs_events = (self.gcs_events + [event])[-GCS_EVENTS_SHOWN:]
        return [event]

    def owner(self, vid: int) -> str | None:
        """The GCS that owns vessel ``vid``'s network now, or None."""
        c = self.owned.get(network_of(vid))
        return None if c is None else c.name

    def presence_synced(self) -> None:
        """The caller has learnt every existing token (its liveliness query is complete).

        From then on a vessel without a token is shown ``lost``: the GCS withdrew it (or
        the GCS is gone), rather than ``-`` (presence not known yet).
        """
        self.presence_known = True

    def saw_fleets(self, keys: Iterable[str]) -> str | None:
        """Learn which fleets are on the bus from their vessel keys (see :func:`fleets_on_bus`).

        Returns :meth:`hint`, the line to show while this fleet has no vessel.
        """
        counts = fleets_on_bus(keys)
        counts.pop(self.fleet, None)
        self.other_fleets = counts
        return self.hint()

    def hint(self) -> str | None:
        """``no vessel of fleet 'default'; fleets on the bus: limfjord (3 vessels)``.

        None while this fleet has a vessel, or before :meth:`saw_fleets`.
        """
        if self.vessels or self.other_fleets is None:
            return None
        if not self.other_fleets:
            return f"no vessel of fleet {self.fleet!r}, and no other fleet visible on the bus"
        fleets = ", ".join(
            f"{name} ({n} vessel{'s' if n != 1 else ''})" for name, n in self.other_fleets.items()
        )
        return f"no vessel of fleet {self.fleet!r}; fleets on the bus: {fleets}"

    def status(self, view: WatchedVessel, now_s: float) -> str:
        """``alive``, ``lost``, ``stale`` (token held, data old) or ``-`` (not known yet).

        ``lost``: the token was withdrawn, or there is none after :meth:`presence_synced`,
        or (presence unknown) the link payload says ``lost``.
        """
        if view.alive is False or (view.alive is None and self.presence_known):
            return "lost"
        if view.alive is None and (view.link or {}).get("lost") is True:
            return "lost"
        if view.last_seen_s is not None and now_s - view.last_seen_s > self.stale_after_s:
            return "stale"
        return "alive" if view.alive else "-"

    @staticmethod
    def mission(view: WatchedVessel) -> str:
        """``index/total pct%`` of the mission, or ``pct%``, or ``-``.

        Read from the state's ``mission`` object (``current_index``, ``total``,
        ``progress``), else flat ``mission_index``/``mission_total``/``progress`` fields,
        else the path's ``active_index`` and its number of ``points``.
        """
        s = view.state or {}
        mission = s.get("mission") if isinstance(s.get("mission"), dict) else None
        index = _num(mission, "current_index", "index")
        total = _num(mission, "total")
        progress = _num(mission, "progress")
        if index is None:
            index, total = _num(s, "mission_index"), _num(s, "mission_total")
        if progress is None:
            progress = _num(s, "progress")
        if index is None and view.path:
            index = _num(view.path, "active_index", "current_index")
            points = view.path.get("points")
            total = float(len(points)) if isinstance(points, list) else _num(view.path, "points")
        if index is not None and total:
            pct = 100.0 * progress if progress is not None else 100.0 * index / total
            return f"{int(index)}/{int(total)} {pct:3.0f}%"
        return "-" if progress is None else f"{100.0 * progress:.0f}%"

    def row(self, view: WatchedVessel, now_s: float) -> tuple[str, ...]:
        """The table cells of one vessel, formatted, in :data:`_COLUMNS` order."""
        s = view.state
        heading = _num(s, "heading_rad")
        sigma = _num(s, "sigma_pos_m", "pos_sigma_m")
        if sigma is None:
            sx, sy = _num(s, "sigma_x_m"), _num(s, "sigma_y_m")
            if sx is not None and sy is not None:
                sigma = math.sqrt(0.5 * (sx * sx + sy * sy))  # RMS per axis
        # loss_%: the frames the GCS missed by sequence number, every cause on the air together
        # (random loss and collisions: only the radio tells them apart); "/N": N frames the GCS
        # received and refused (undecodable), counted apart
        loss = _num(view.link, "loss_pct")
        if loss is None:
            fraction = _num(view.link, "loss", "loss_fraction")
            loss = None if fraction is None else 100.0 * fraction
        refused = int(_num(view.link, "decode_errors") or 0)
        kind = (s or {}).get("kind") or (s or {}).get("dialect")
        seen = None if view.last_seen_s is None else max(0.0, now_s - view.last_seen_s)
        return (
            str(view.vessel),
            str(kind)[:8] if kind else "-",
            _fmt(_num(s, "x_m"), ".1f"),
            _fmt(_num(s, "y_m"), ".1f"),
            _fmt(_num(s, "lat_deg"), ".6f"),
            _fmt(_num(s, "lon_deg"), ".6f"),
            _fmt(_num(s, "speed_mps"), ".2f"),
            "-" if heading is None else f"{compass_deg(heading):.1f}",
            _fmt(sigma, ".2f"),
            _fmt(loss, ".1f") + (f"/{refused}" if refused else ""),
            self.mission(view),
            _fmt(seen, ".1f"),
            self.owner(view.vessel) or "-",  # whole: gcs-vm-222 and gcs-vm-223 differ at the end
            self.status(view, now_s),
        )

    def render(self, now_s: float) -> str:
        """The fleet as a fixed-width table at wall time ``now_s`` (s), one row per vessel."""

        rows = [self.row(self.vessels[k], now_s) for k in sorted(self.vessels)]
        # a column is as wide as its widest cell, so no cell is cut (a long GCS name)
        widths = [max([w] + [len(r[i]) for r in rows]) for i, (_, w) in enumerate(_COLUMNS)]

        def line(cells: tuple[str, ...]) -> str:
            out = []
            for (title, _), width, cell in zip(_COLUMNS, widths, cells):
                out.append(cell.ljust(width) if title in _LEFT else cell.rjust(width))
            return " ".join(out).rstrip()

        n = len(self.vessels)
        lines = [
            f"oceano fleet {self.fleet!r}: {n} vessel{'' if n == 1 else 's'}; "
            "x/y local ENU (m); hdg (compass)° 0 = north, clockwise (payloads: ENU yaw rad); "
            "loss_% missed on the air (random and collided), /N refused",
            line(tuple(title for title, _ in _COLUMNS)),
        ]
        lines += [line(r) for r in rows]
        lines += self.survey_lines()
        lines += [radio_line(n, name, p) for (n, name), p in sorted(self.radios.items())]
        hint = self.hint()
        if hint is not None:
            lines.append(hint)
        lines += [f"gcs: {event}" for event in self.gcs_events]
        if self.ignored:
            parts = ", ".join(f"{reason} {n}" for reason, n in sorted(self.ignored.items()))
            lines.append(f"ignored: {parts}")
        return "\n".join(lines)


def radio_line(network: int, name: str, p: dict) -> str:
    """``radio net 0 link0/51.68: rssi -71.2 dBm, remote -70.2 dBm, noise -115.4/-115.9 dBm,
    txbuf 97 % free, 0 rx errors, 0 fixed`` of a radio's report."""
    dbm = [_fmt(_num(p, f"{k}_dbm"), ".1f") for k in ("rssi", "remrssi", "noise", "remnoise")]
    count = [_fmt(_num(p, k), ".0f") for k in ("txbuf_pct", "rxerrors", "fixed")]
    return (
        f"radio net {network} {name}: rssi {dbm[0]} dBm, remote {dbm[1]} dBm, noise "
        f"{dbm[2]}/{dbm[3]} dBm, txbuf {count[0]} % free, {count[1]} rx errors, {count[2]} fixed"
    )


@dataclass
class Reaction:
    """What one event asks of the console: ``lines`` for stdout (JSON records), ``notes`` for
    stderr, and the kinds to ``ask`` again."""

    lines: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    ask: list[str] = field(default_factory=list)


class ConsoleFeed:
    """Sans-IO: the events of a :class:`gcs.bus.FleetWatch` in, a :class:`FleetView` kept and
    the console's output out.

    With ``json_lines`` every payload received becomes one compact JSON line
    ``{"key", "via", "payload", "recv_wall_s"}`` (``via`` ``get``, ``sub`` or ``liveliness``,
    the latter with ``alive`` instead of ``payload``). ``matching`` is each kind's querier
    status when it was declared; when a kind's source (re)appears it is asked again, so what
    a GCS put while the console was apart from it is not missed.
    """

    def __init__(self, view: FleetView, json_lines: bool, matching: Mapping[str, bool]) -> None:
        self.view = view
        self.json_lines = bool(json_lines)
        self.matching = dict(matching)
        #: A sweep of every fleet's tokens is under way (:meth:`sweep_started`).
        self.sweeping = False
        self._hint_shown: str | None = None

    def sweep_started(self) -> None:
        self.sweeping = True

    def handle(self, event: WatchEvent, now_s: float) -> Reaction:
        """Apply one event received at wall time ``now_s`` (s)."""
        out = Reaction()
        view = self.view
        if isinstance(event, Received):
            try:
                payload = json.loads(event.data)
            except ValueError:
                view.ignored["bad_json"] += 1
                self._record(
                    out,
                    {
                        "key": event.key,
                        "via": event.via,
                        "payload": None,
                        "error": "bad_json",
                        "recv_wall_s": now_s,
                    },
                )
                return out
            view.apply(event.key, payload, now_s, event.stamp)
            self._record(
                out, {"key": event.key, "via": event.via, "payload": payload, "recv_wall_s": now_s}
            )
        elif isinstance(event, VesselPresence):
            if view.liveliness(event.key, event.alive):
                self._record(
                    out,
                    {
                        "key": event.key,
                        "via": "liveliness",
                        "alive": event.alive,
                        "recv_wall_s": now_s,
                    },
                )
        elif isinstance(event, GcsPresence):
            for text in view.gcs_token(event.key, event.alive):
                out.notes.append(f"oceano console: {text}")
                self._record(
                    out,
                    {
                        "key": event.key,
                        "via": "liveliness",
                        "alive": event.alive,
                        "event": text,
                        "recv_wall_s": now_s,
                    },
                )
        elif isinstance(event, PresenceSynced):
            view.presence_synced()
        elif isinstance(event, FleetsSeen):
            hint = view.saw_fleets(event.keys)
            self.sweeping = False
            if self.json_lines and hint is not None and hint != self._hint_shown:
                out.notes.append(f"oceano console: {hint}")
            self._hint_shown = hint
        elif isinstance(event, SourceMatching):
            kind, now_matching = event.kind, event.matching
            if now_matching and not self.matching[kind]:
                out.notes.append(f"oceano console: {kind} source appeared; querying it")
                out.ask.append(kind)
            elif not now_matching and self.matching[kind]:
                out.notes.append(f"oceano console: {kind} source gone; waiting for it")
            self.matching[kind] = now_matching
        return out

    def _record(self, out: Reaction, record: dict) -> None:
        if self.json_lines:
            out.lines.append(json.dumps(record, separators=(",", ":")))
