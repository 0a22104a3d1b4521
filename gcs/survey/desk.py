"""The survey desk: a fleet survey as an assignment of the GCS core (sans-IO glue).

:class:`SurveyDesk` owns the surveys (:class:`~gcs.survey.book.SurveyBook`, one per id) and talks
to a :class:`gcs.core.GcsCore`: ``command`` runs the ``survey`` verb (start a survey on some
vessels, report it, reallocate it, stop it), ``on_action`` reads the core's actions (fused states
feed the tracks; a vessel lost or found again is a boat leaving or joining), and ``tick`` updates
the coverage every ``update_period_s`` and, with the ``auto`` policy, gives a lost boat's lines
to the others (and a share back to a boat that came back). Routes go to the boats through the
core's own ``assign_path`` and ``start``, so they are checked like any operator path.

It returns what to publish as ``(survey id, kind, payload)`` with kind ``plan``, ``lines`` or
``coverage``, and marks itself ``dirty`` when its durable record changed (:mod:`gcs.records.store`).

Soundings (the core's :class:`~gcs.core.model.Soundings` actions) go into the live grid of every
survey the vessel sails (:meth:`SurveyBook.add_soundings`); each tick then puts the grid's changed
tiles (kind ``grid/<ti>_<tj>``, :mod:`gcs.survey.tiles`) and its summary (kind ``bathymetry``).
**The rules of the ``auto`` policy** (a hydrographer's: a route a boat is sailing is never
taken from it but for a reason):

- *A boat lost* for :attr:`DeskConfig.reallocate_after_s`: everything left is allocated again to
  the others (:meth:`SurveyBook.allocate`; a boat on a line carries on along it), unless half or
  more of a survey's boats (of three or more) have been lost that long at once (that is the radio,
  not the boats: a lost boat sails on along its route; counted in ``radio_waits``; a boat lost for
  a few seconds, as a lossy link's boats often are, does not count); *a boat back* whose lines went
  to the others, once heard again for :data:`BACK_AFTER_S`: the same, with it (a link that flickers
  does not reallocate at every flicker). After one of these, the next waits
  ``reallocate_after_s`` (``calm_waits``): boats lost one after another behind a failing radio
  get one new plan, not one each. Nothing else reallocates everyone.
- *A boat idle* (at the end of its route for :attr:`DeskConfig.infill_settle_s`, and none of
  its cells came in for as long: the last cells it passed, queued on board while the radio was
  busy, are in) while the grid decides coverage: it is given infill over the holidays
  nobody holds, with the other idle boats only (:meth:`SurveyBook.allocate_infill`); the routes of
  the boats still sailing, and the cells of their lines, are left alone. An idle boat given
  nothing holds station (once) and is asked again at each update, since a busy boat finishing
  frees the cells it held.
- Without soundings, an idle boat while work it held is left (track lost across a restart of the
  GCS) shares that work again among everyone, as before.
- Nothing is allocated once the survey is settled (:attr:`SurveyBook.settled`): complete (every
  line done, or the holidays below the stated bound, :attr:`SurveyBook.complete`), or nothing a
  boat can reach left to sail; the status says which (``completion``, in words).

**Splices** (:mod:`gcs.survey.splice`): a route replanned for a boat under way is planned from
where the boat will be when its first window lands (:meth:`SurveyDesk.start_pose`), and a
loss/back reallocation waits while the survey's link is being replanned (``link_waits``).

**Planning off the loop** (:mod:`gcs.survey.plan_job`). Every allocation (a start, a
reallocation, a round of infill) is asked as a pure job; with a :attr:`SurveyDesk.runner` (the
service's worker, :mod:`gcs.survey.shell`) it is handed over and the desk returns at once, the
survey's status saying ``planning``; meanwhile nothing that would conflict runs for that survey
(no second plan: its ``auto`` policy and keel replans wait, a start, reallocate or infill is
refused with a CommandError). Back on the loop (:meth:`SurveyDesk.plan_done`) the plan is booked
if the book's generation is the job's; else (lines done, owners booked meanwhile) it is asked
again (``stale_plans``), at most :data:`STALE_TRIES` times, then made inline. A stop drops it.
Without a runner each plan is made inline, as the sans-IO tests run it.

The operator's ``{"verb": "survey", "action": "infill", "id": ...}`` gives infill at once to the
boats named (default: the survey's boats not lost), whatever they sail; ``action: "grid"`` asks
for full tiles at the next put.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dialect.units import enu_from_compass_deg
from planner.survey_alloc import SurveyPlan

from ..core import Alive, CommandError, Notice, Publish, Soundings
from ..errors import OperatorFileError, SurveyError
from .book import SurveyBook
from .desk_config import POLICIES, DeskConfig
from .keel import KeelAlert, KeelWatch
from .plan_job import PlanJob
from .record import coverage_payload, lines_payload, plan_payload
from .splice import COMMAND_FRAME_BYTES, LINK_WAIT_MAX_S, Splicer
from .tiles import TileFeed, bathymetry_payload

#: A plan that came back stale is asked again this many times, then made on the loop.
STALE_TRIES = 2
#: After a reallocation that could not be planned, the next try waits this long (s).
RETRY_S = 30.0
#: A boat whose lines went to the others is back once heard again this long without a loss (s).
BACK_AFTER_S = 20.0


@dataclass
class _Pending:
    """A plan handed to the runner: the job, its book, the boats asked, stale answers so far."""

    job: PlanJob
    book: SurveyBook
    vids: list[int]
    tries: int


class SurveyDesk:
    """The GCS's surveys (see the module docstring)."""

    def __init__(self, core, config: DeskConfig | None = None) -> None:
        self.core = core
        self.config = DeskConfig() if config is None else config
        self.surveys: dict[str, SurveyBook] = {}
        self.lost: dict[int, float] = {}  # vessel -> when it was lost (s)
        self.dirty: set[str] = set()
        self._next_update_s = -math.inf
        self._out: list[tuple[str, str, dict]] = []
        self._back: dict[int, float] = {}  # boat -> when it was found again (s)
        self.stats = {
            "reallocations": 0,
            "assign_errors": 0,
            "reallocation_errors": 0,
            "splices": 0,
            "spliced_m": 0.0,
        }
        self.last_error: str | None = None
        self._dropped: dict[
            str, set[int]
        ] = {}  # survey -> boats whose lines went to others when lost
        self._retry_at: dict[
            str, float
        ] = {}  # survey -> no reallocation before (s): after a failure
        self._feeds: dict[str, TileFeed] = {}  # survey -> what its grid has put on the bus
        self._finished_at: dict[int, float] = {}  # vessel -> when its route was first seen ended
        self._parked: set[int] = set()  # idle boats told to hold, with nothing to infill
        self._cells_at: dict[int, float] = {}  # vessel -> when its last cells came in (s)
        self._calm_until: dict[str, float] = {}  # survey -> no loss/back reallocation before (s)
        self.splice = Splicer(core, self.stats)  # start poses and link waits
        #: Runs a :class:`PlanJob` elsewhere and hands it back through :meth:`plan_done` (the
        #: service's worker, :mod:`gcs.survey.shell`); None: every plan is made here, inline.
        self.runner: Callable[[PlanJob], None] | None = None
        self._pending: dict[str, _Pending] = {}  # survey -> the plan it waits for
        self.keel = KeelWatch()  # under-keel safety of the surveys' boats (config.min_depth_m)
        self._keel_actions: list = []

    # ------------------------------------------------------------ commands
    def command(self, args: dict, now_s: float) -> tuple[dict, list]:
        """The ``survey`` verb (arguments checked by :mod:`gcs.core.commands`); raises
        CommandError."""
        action = args.get("action", "start")
        sid = args.get("id", "survey")
        if action == "start":
            return self._start(sid, args, now_s)
        book = self.surveys.get(sid)
        if book is None:
            raise CommandError(
                f"survey: no survey {sid!r} (surveys: {sorted(self.surveys) or 'none'})",
                "survey",
                "id",
            )
        if action == "status":
            return self.status(book), []
        if sid in self._pending and action in ("reallocate", "infill", "start"):
            raise CommandError(
                f"survey: {sid!r} is planning (ask again in a moment)", "survey", "id"
            )
        if action == "reallocate":
            vids = args.get("vessels")
            boats = sorted(vids) if vids else sorted(book.boats - set(self.lost))
            actions = self._reallocate(book, boats, now_s)
            return self.status(book), actions
        if action == "infill":
            return self._infill(book, args, now_s)
        if action == "grid":
            self._feeds.setdefault(sid, TileFeed()).full_due = True
            return self.status(book), []
        # stop: every boat of the survey holds station; the record stays (start again to resume)
        self._pending.pop(sid, None)  # a plan on its way is not booked
        actions = []
        for vid in sorted(book.boats):
            if vid in self.core.vessels:
                actions += self.core.set_mode(vid, 4)
        book.boats = set()
        self.dirty.add(sid)
        return self.status(book), actions

    def _start(self, sid: str, args: dict, now_s: float) -> tuple[dict, list]:
        from planner.errors import FileRefusedError, PlannerError
        from planner.survey_area import plan_lines, swath_from_depth_m
        from planner.survey_io import import_run_lines, load_area

        if sid in self._pending:
            raise CommandError(
                f"survey: {sid!r} is planning (ask again in a moment)", "survey", "id"
            )
        if sid in self.surveys and self.surveys[sid].boats:
            raise CommandError(
                f"survey: {sid!r} is under way (stop it first, or reallocate)", "survey", "id"
            )
        vids = sorted(args.get("vessels") or [])
        if not vids:
            raise CommandError(
                "survey: needs vessels: the vessel ids that sail it", "survey", "vessels"
            )
        missing = [v for v in vids if self.position(v) is None]
        if missing:
            raise CommandError(
                f"survey: {'vessel' if len(missing) == 1 else 'vessels'} "
                f"{', '.join(map(str, missing))} {'has' if len(missing) == 1 else 'have'} no "
                "position yet",
                "survey",
                "vessels",
            )
        if sid in self.surveys:  # resume a stopped survey on these boats
            return self.status(self.surveys[sid]), self._reallocate(self.surveys[sid], vids, now_s)
        try:
            files = self.core.files
            area = files.loaded("area", args["area"]) or load_area(
                args["area"], self.core.config.origin, files
            )
            swath = args.get("swath_m", 40.0)
            if "depth_m" in args:
                swath = swath_from_depth_m(
                    args["depth_m"], math.radians(args.get("swath_angle_deg", 120.0))
                )
            overlap = args.get("overlap", 0.1)
            if "lines" in args:
                lines = import_run_lines(
                    args["lines"], self.core.config.origin, swath, overlap, files=files
                )
            else:
                heading = args.get("line_heading_deg")
                lines = plan_lines(
                    area.area,
                    swath,
                    overlap,
                    water=area.water,
                    limits=self.core.config.limits,
                    heading_rad=None if heading is None else enu_from_compass_deg(heading),
                )
            book = SurveyBook(
                sid,
                area.area,
                area.water,
                lines,
                self.core.config.limits,
                order=args.get("order", self.config.order),
                target_coverage=self.config.target_coverage,
                # the first plan keeps clear of shoals too, for the deepest keel of its boats
                min_depth_m=self.config.plan_min_depth_m(vids),
            )
        except FileRefusedError as exc:
            raise OperatorFileError(
                f"survey: {exc}", "survey", "area" if exc.what == "area" else "lines"
            ) from None
        except (PlannerError, SurveyError, OSError) as exc:
            raise CommandError(f"survey: {exc}", "survey", "area") from exc
        actions = self._reallocate(book, vids, now_s)
        self.surveys[sid] = book  # planning off the loop: the survey is, and its plan comes
        self._out.append((sid, "plan", plan_payload(book)))
        return self.status(book), actions

    def _infill(self, book: SurveyBook, args: dict, now_s: float) -> tuple[dict, list]:
        """Give the grid's holidays (what is left) to the survey's boats, or the ones named."""
        sid = book.survey_id
        book.update()
        if not book.by_data:
            raise CommandError(
                f"survey: {sid!r} has no soundings of an order that needs full coverage "
                f"(order {book.order}): nothing to infill from",
                "survey",
                "action",
            )
        if book.complete or book.remaining() is None:
            raise CommandError(
                f"survey: {sid!r}: no holiday left that a boat can reach "
                f"({100 * book.coverage():.1f} % compliant, target "
                f"{100 * book.target_coverage:.1f} %)",
                "survey",
                "action",
            )
        vids = args.get("vessels")
        boats = sorted(vids) if vids else sorted(book.boats - set(self.lost))
        if not boats:
            raise CommandError(f"survey: {sid!r} has no boat to infill with", "survey", "vessels")
        return self.status(book), self._give_infill(book, boats, now_s, raise_errors=True)

    # ------------------------------------------------------------ under-keel safety
    def _keel_ahead(self, book: SurveyBook, now_s: float) -> list:
        """Hold each of ``book``'s boats whose path ahead crosses water its grid says is too
        shallow."""
        grid = book.grid
        book.min_depth_m = self.config.plan_min_depth_m(book.boats)  # the plans keep clear too
        if grid is None or book.min_depth_m is None:
            return []
        out: list = [Notice("warning", n.text()) for n in book.guard.take_notices()]
        for vid in sorted(book.boats):
            limit = self.config.min_depth_for(vid)
            if limit is None:
                continue
            self.keel.min_depth_m.setdefault(vid, limit)
            v = self.core.vessels.get(vid)
            path = getattr(v, "path", None)
            if v is None or v.fused is None or path is None:
                continue
            pts = np.asarray(path.points, float)
            ahead = pts[max(int(path.current_index), 0) :, :2]
            f = v.fused
            alert = self.keel.ahead(
                vid,
                (f.x_m, f.y_m),
                math.hypot(f.vx_mps, f.vy_mps),
                ahead,
                grid.shallowest_at,
                grid.cell_m,
            )
            if alert is not None:
                out += self._keel_hold(alert, now_s)
                if self.config.keel_replan and book.survey_id not in self._pending:
                    out += self._keel_replan(book, vid)
        return out

    def _keel_replan(self, book: SurveyBook, vid: int) -> list:
        """Boat ``vid``'s work left, replanned round the shoals (it was held ahead of one)."""
        p = self.position(vid)
        try:
            plan = [] if p is None else book.replan(vid, p)
            actions: list = []
            for a in plan:
                actions += self.core.assign_path(a.vessel, a.waypoints_xy_m, geofence=book.water)
                actions += self.core.start(a.vessel)
        except (SurveyError, CommandError) as exc:
            self.stats["keel_replan_errors"] = self.stats.get("keel_replan_errors", 0) + 1
            self.last_error = str(exc)
            return [Notice("warning", f"survey {book.survey_id}: not replanned: {exc}", vid)]
        self.stats["keel_replans"] = self.stats.get("keel_replans", 0) + len(plan)
        self.dirty.add(book.survey_id)
        self._out += [
            (book.survey_id, "plan", plan_payload(book)),
            (book.survey_id, "lines", lines_payload(book)),
        ]
        notes = [Notice("warning", n.text(), vid) for n in book.guard.take_notices()]
        return notes + actions

    def _keel_hold(self, alert: KeelAlert, now_s: float) -> list:
        v = self.core.vessels.get(alert.vid)
        name = v.name if v is not None else f"vessel {alert.vid}"
        actions: list = [Notice("warning", alert.text(name), alert.vid)]
        try:
            _, held = self.core.command({"verb": "hold", "vessel": alert.vid}, now_s)
            actions += held
        except CommandError as exc:
            self.stats["keel_hold_errors"] = self.stats.get("keel_hold_errors", 0) + 1
            self.last_error = str(exc)
        return actions

    def position(self, vid: int) -> tuple[float, float, float] | None:
        """Vessel ``vid``'s fused position and heading (local ENU m, rad), or None."""
        return self.splice.position(vid)

    def start_pose(
        self, vid: int, now_s: float, replanned: int = 1
    ) -> tuple[float, float, float] | None:
        """Where to plan boat ``vid``'s new route from (:meth:`Splicer.start_pose`)."""
        return self.splice.start_pose(vid, now_s, replanned)

    def _reallocate(self, book: SurveyBook, vids: list[int], now_s: float, tries: int = 0) -> list:
        boats = {v: p for v in vids if (p := self.start_pose(v, now_s, len(vids))) is not None}
        book.update()
        try:
            job = book.allocate_job(boats)
            if self._offload(book, job, vids, tries):
                return []
            plan = book.apply_allocate(job, job.run())
        except SurveyError as exc:
            raise CommandError(str(exc), "survey", "vessels") from exc
        return self._booked(book, plan, vids)

    def _booked(self, book: SurveyBook, plan: list, vids: list[int]) -> list:
        """The routes of a reallocation's ``plan`` to the core (raises CommandError)."""
        actions = []
        for a in plan:
            try:
                actions += self.core.assign_path(a.vessel, a.waypoints_xy_m, geofence=book.water)
                actions += self.core.start(a.vessel)
            except CommandError:
                self.stats["assign_errors"] += 1
                raise
        for a in plan:
            self._parked.discard(a.vessel)
            self._finished_at.pop(a.vessel, None)
        for vid in set(vids) - {a.vessel for a in plan}:
            if vid in self.core.vessels:
                actions += self.core.set_mode(vid, 4)  # nothing left for it: hold
        book.reallocations += 1
        self.stats["reallocations"] += 1
        self.dirty.add(book.survey_id)
        self._out += [
            (book.survey_id, "plan", plan_payload(book)),
            (book.survey_id, "lines", lines_payload(book)),
        ]
        return actions

    def status(self, book: SurveyBook) -> dict:
        grid = book.grid
        bathymetry = (
            None
            if grid is None
            else {
                "order": grid.order.name,
                "cells": grid.area_cells,
                "with_data": grid.with_data,
                "compliant_pct": round(100 * grid.compliant_share(), 2),
                "decides_coverage": book.by_data,
                "holidays": len(grid.holidays()),
                "refused_cells": book.stats["refused_cells"],
                **{k: v for k, v in grid.stats.items() if k != "merged"},
                "merged": grid.stats["merged"],
            }
        )
        return {
            "survey": book.survey_id,
            "coverage_pct": round(100 * book.coverage(), 2),
            "counts": book.counts(),
            "complete": book.complete,
            "completion": book.completion(),
            "progress": {
                v: book.progress(v) for v in sorted(book.boats)
            },  # 0..1 of its lines' metres
            "boats": sorted(book.boats),
            "lost": sorted(set(self.lost) & book.boats),
            "reallocations": book.reallocations,
            "errors": dict(self.stats),
            "last_error": self.last_error,
            "lines": {v: book.lines_of(v) for v in sorted(book.boats)},
            "bathymetry": bathymetry,
            "planning": book.survey_id in self._pending,
        }

    # ------------------------------------------------------------ the core's actions
    def on_action(self, a, now_s: float) -> None:
        """Read one of the core's actions: states feed the tracks, Alive marks boats lost/back."""
        if isinstance(a, Publish) and a.what == "state":
            x, y = a.payload.get("x_m"), a.payload.get("y_m")
            for book in self.surveys.values():
                if a.vid in book.boats or a.vid in book.tracks:
                    book.observe(a.vid, x, y)
        elif isinstance(a, Soundings):
            if a.report.cells:
                self._cells_at[a.vid] = now_s
            surveying = False
            for book in self.surveys.values():
                if a.vid in book.boats or a.vid in book.tracks:
                    book.add_soundings(a.report, a.horizontal_sigma_m)
                    surveying = surveying or a.vid in book.boats
            limit = self.config.min_depth_for(a.vid)
            if surveying and limit is not None:
                self.keel.min_depth_m.setdefault(a.vid, limit)
            if self.keel.limit(a.vid) is not None:
                p = self.position(a.vid)
                alert = self.keel.nadir(a.vid, a.report.nadir_m, None if p is None else p[:2])
                if alert is not None:
                    self._keel_actions += self._keel_hold(alert, now_s)
        elif isinstance(a, Alive):
            if a.alive:
                if self.lost.pop(a.vid, None) is not None:
                    self._back.setdefault(a.vid, now_s)
            else:
                self.lost.setdefault(a.vid, now_s)
                self._back.pop(a.vid, None)

    def tick(self, now_s: float) -> list:
        """Update coverage when due; with the ``auto`` policy, reallocate. Returns core actions."""
        held, self._keel_actions = self._keel_actions, []
        if now_s < self._next_update_s:
            return held
        self._next_update_s = now_s + self.config.update_period_s
        actions: list = held
        for sid, book in self.surveys.items():
            actions += self._keel_ahead(book, now_s)
            changed = book.update()
            grid_put = self._put_grid(book)
            if changed or grid_put:
                self.dirty.add(sid)
            if changed or (grid_put and book.by_data):
                self._out += [
                    (sid, "lines", lines_payload(book)),
                    (sid, "coverage", coverage_payload(book)),
                ]
            if self.config.policy != "auto" or book.settled or not book.boats:
                continue
            if sid in self._pending:  # its plan is on its way: nothing that would conflict
                continue
            wait = self.config.reallocate_after_s
            gone = {v for v in book.boats if v in self.lost and now_s - self.lost[v] >= wait}
            n = len(book.boats)
            if gone and n > 2 and 2 * len(gone) >= n:
                self.stats["radio_waits"] = self.stats.get("radio_waits", 0) + 1
                gone = set()  # half the boats or more silent that long: the radio, not the boats
            dropped = self._dropped.setdefault(sid, set())
            # back: a boat whose lines went to the others because it was lost (not one that simply
            # had nothing left: it would be "back" at every flicker of its link), heard again for
            # BACK_AFTER_S
            back = {
                v
                for v, t in self._back.items()
                if v in dropped and v not in self.lost and now_s - t >= BACK_AFTER_S
            }
            idle = {v for v in book.boats - gone if self._finished(v, now_s, book.by_data)}
            if now_s < self._retry_at.get(sid, -math.inf):
                continue
            if (gone or back) and now_s < self._calm_until.get(sid, -math.inf):
                self.stats["calm_waits"] = self.stats.get("calm_waits", 0) + 1
            elif (gone or back) and not self.splice.link_settled(book, now_s, gone):
                pass  # the link is being replanned (a lost boat's slot given back): next update
            elif gone or back:
                self._calm_until[sid] = now_s + wait
                dropped |= gone
                dropped -= back
                keep = sorted((book.boats - gone) | back)
                if keep:
                    try:
                        actions += self._reallocate(book, keep, now_s)
                    except CommandError as exc:
                        self.stats["reallocation_errors"] += 1  # tried again after RETRY_S
                        self.last_error = str(exc)
                        self._retry_at[sid] = now_s + RETRY_S
            elif idle and book.by_data:
                actions += self._give_infill(book, sorted(idle), now_s)
            elif idle and self._holds_work(book, idle):
                try:
                    actions += self._reallocate(book, sorted(book.boats), now_s)
                except CommandError as exc:
                    self.stats["reallocation_errors"] += 1
                    self.last_error = str(exc)
                    self._retry_at[sid] = now_s + RETRY_S
        for v in [v for v in self._back if not any(v in d for d in self._dropped.values())]:
            del self._back[v]  # found again, but nothing of its went to the others
        return actions

    @staticmethod
    def _holds_work(book: SurveyBook, idle: set[int]) -> bool:
        """Without soundings: whether work left is held by an idle boat, or by nobody."""
        left = book.remaining()
        if left is None:
            return False
        owners = {book.book[lid.split("/")[0]].vessel for lid in left.ids}
        return bool(owners & (idle | {None}))

    def _give_infill(
        self,
        book: SurveyBook,
        vids: list[int],
        now_s: float,
        raise_errors: bool = False,
        tries: int = 0,
    ) -> list:
        """Infill for the boats ``vids`` only (the others' routes untouched); boats given nothing
        hold station, once."""
        boats = {v: p for v in vids if (p := self.start_pose(v, now_s, len(vids))) is not None}
        try:
            job = book.infill_job(boats, book.boats - set(boats))
            if self._offload(book, job, vids, tries):
                return []
            plan = book.apply_infill(job, job.run())
        except SurveyError as exc:
            if raise_errors:
                raise CommandError(str(exc), "survey", "vessels") from exc
            self.stats["reallocation_errors"] += 1
            self.last_error = str(exc)
            self._retry_at[book.survey_id] = now_s + RETRY_S
            return []
        return self._infill_booked(book, plan, set(boats), raise_errors)

    def _infill_booked(self, book: SurveyBook, plan: list, boats: set, raise_errors: bool) -> list:
        """The routes of an infill ``plan`` to the core; the ``boats`` given nothing hold."""
        actions: list = []
        for a in plan:
            try:
                actions += self.core.assign_path(a.vessel, a.waypoints_xy_m, geofence=book.water)
                actions += self.core.start(a.vessel)
            except CommandError as exc:
                self.stats["assign_errors"] += 1
                if raise_errors:
                    raise
                self.last_error = str(exc)
                continue
            self._parked.discard(a.vessel)
            self._finished_at.pop(a.vessel, None)
        for vid in sorted(set(boats) - {a.vessel for a in plan} - self._parked):
            if vid in self.core.vessels:
                actions += self.core.set_mode(vid, 4)  # nothing to infill now: hold
            self._parked.add(vid)
        if plan:
            self.stats["infill_rounds"] = self.stats.get("infill_rounds", 0) + 1
            self.dirty.add(book.survey_id)
            self._out += [
                (book.survey_id, "plan", plan_payload(book)),
                (book.survey_id, "lines", lines_payload(book)),
            ]
        return actions

    # ------------------------------------------------------------ planning off the loop
    def _offload(self, book: SurveyBook, job: PlanJob, vids: list[int], tries: int) -> bool:
        """Hand ``job`` to :attr:`runner` (True), or not: no runner, nothing to plan, or asked
        :data:`STALE_TRIES` times already (then it is planned here, on the loop)."""
        if self.runner is None or job.lines is None or tries >= STALE_TRIES:
            return False
        self._pending[job.survey_id] = _Pending(job, book, list(vids), tries)
        self.runner(job)
        return True

    def plan_done(
        self, job: PlanJob, plan: SurveyPlan | None, error: SurveyError | None, now_s: float
    ) -> list:
        """A job handed to :attr:`runner` came back (on the loop): booked if its survey's book
        is still at the job's generation, else asked again; core actions."""
        p = self._pending.get(job.survey_id)
        if p is None or p.job is not job:
            return []  # the survey was stopped meanwhile: nothing of it is booked
        del self._pending[job.survey_id]
        book, sid = p.book, job.survey_id
        try:
            if book.generation != job.generation:
                self.stats["stale_plans"] = self.stats.get("stale_plans", 0) + 1
                if job.kind == "infill":
                    return self._give_infill(book, p.vids, now_s, tries=p.tries + 1)
                return self._reallocate(book, p.vids, now_s, p.tries + 1)
            if error is not None:
                raise error
            if job.kind == "infill":
                return self._infill_booked(
                    book, book.apply_infill(job, plan), set(job.boats), False
                )
            return self._booked(book, book.apply_allocate(job, plan), p.vids)
        except (SurveyError, CommandError) as exc:  # (a start's: the survey stays, without boats)
            self.stats["reallocation_errors"] += 1
            self.last_error = str(exc)
            self._retry_at[sid] = now_s + RETRY_S
            return [Notice("warning", f"survey {sid}: not planned: {exc}")]

    def _finished(self, vid: int, now_s: float = math.inf, settle: bool = False) -> bool:
        """Whether boat ``vid`` is at the end of its route (with ``settle``: for
        ``infill_settle_s`` already, and none of its cells came in for as long, so the last cells it
        passed are in)."""
        v = self.core.vessels.get(vid)
        if not (v is not None and v.path is not None and v.path.finished):
            self._finished_at.pop(vid, None)
            return False
        since = self._finished_at.setdefault(vid, now_s)
        wait = self.config.infill_settle_s
        # settled: at its end that long, and no cell of its for that long (what it queued on board
        # while the radio was busy has come in: a hole behind it is a hole, not cells in flight)
        quiet = now_s - self._cells_at.get(vid, -math.inf) >= wait
        return not settle or (now_s - since >= wait and quiet)

    def _put_grid(self, book: SurveyBook) -> bool:
        """Queue the grid's changed tiles and its summary for the bus; whether there were any."""
        if book.grid is None:
            return False
        feed = self._feeds.setdefault(book.survey_id, TileFeed())
        tiles = feed.take(book.grid, book.survey_id, self.core.config.origin)
        if not tiles:
            return False
        self._out += [(book.survey_id, kind, payload) for kind, payload in tiles]
        self._out.append(
            (book.survey_id, "bathymetry", bathymetry_payload(book.grid, book.survey_id))
        )
        return True

    def take_published(self) -> list[tuple[str, str, dict]]:
        out, self._out = self._out, []
        return out

    def restore(self, books: list[SurveyBook]) -> None:
        for b in books:
            b.min_depth_m = self.config.plan_min_depth_m(b.boats)  # a reallocation at once too
            self.surveys[b.survey_id] = b
            if b.grid is not None:  # a console gets every tile again, full
                self._feeds.setdefault(b.survey_id, TileFeed()).full_due = True
            self._out += [
                (b.survey_id, "plan", plan_payload(b)),
                (b.survey_id, "coverage", coverage_payload(b)),
            ]


__all__ = [
    "BACK_AFTER_S",
    "COMMAND_FRAME_BYTES",
    "LINK_WAIT_MAX_S",
    "POLICIES",
    "DeskConfig",
    "SurveyDesk",
]
