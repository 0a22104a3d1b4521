"""The survey desk inside the running GCS: the config's survey, the state DB, the bus (thin I/O).

:class:`SurveyShell` is what :class:`gcs.service.GcsService` holds: it registers the
``survey`` verb with the core, feeds the desk the core's actions, starts the configured survey
(``[survey]`` in the GCS config) once every vessel it names has a position, puts the desk's payloads
on ``oceano/<fleet>/survey/<id>/...``, and writes the survey records to the state DB at most every
:data:`PERSIST_PERIOD_S` (and at close), so a GCS killed with ``kill -9`` resumes the survey
from its last record: the tracks up to then count as covered, nothing done is sailed again.
A record that cannot be restored is logged and counted, never a reason to stop the GCS.

**Plans off the loop.** The desk asks its plans as pure jobs (:class:`~gcs.survey.plan_job.PlanJob`,
0.35-0.41 s of CPU for a 64-boat survey; :attr:`SurveyDesk.runner`), and here they run inline on
the loop. On a worker thread they cut the in-process found second's longest step from 415 to
23 ms (``benchmarks/gcs.py --in-process``) but made the real process worse: the planner holds the
GIL, the loop gives it up at every socket call and waits up to a switch interval (5 ms) to get it
back (the convoy effect), so 1 000 vessels' frames queued behind it (``benchmarks/gcs.py
--seconds 20``, quiet: seconds 0/1/2 p99 1 383/1 021/371 ms on the worker against 794/183/43 ms
inline). So the service gives the desk a process of its own as its runner
(:class:`gcs.service.plans.PlanProcess`, a GIL of its own); here, without one, plans run inline.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

from planner.files import TRUSTED

from ..errors import CommandError, StoreError, SurveyError
from .desk import DeskConfig, SurveyDesk
from .record import from_record, to_record

log = logging.getLogger("oceano.gcs.survey")
PERSIST_PERIOD_S = 2.0


class SurveyShell:
    """See the module docstring. ``config`` is a :class:`gcs.config.SurveyConfig`."""

    def __init__(
        self,
        core,
        config,
        store=None,
        bus=None,
        execute: Callable[[list], None] = lambda actions: None,
        fault: Callable[[str, BaseException], None] = lambda where, exc: None,
    ) -> None:
        self.config = config
        self.desk = SurveyDesk(
            core,
            DeskConfig(
                policy=config.policy,
                update_period_s=config.update_period_s,
                reallocate_after_s=config.reallocate_after_s,
                order=config.order,
                target_coverage=config.target_coverage,
                infill_settle_s=config.infill_settle_s,
                min_depth_m=config.min_depth_m,
                vessel_min_depth_m=tuple((k.vessel, k.min_depth_m) for k in config.keel),
                keel_replan=config.keel_replan,
            ),
        )
        core.verb_handlers["survey"] = self.desk.command
        self.core = core
        self.store = store
        self.bus = bus
        self._execute = execute
        self._fault = fault
        self._next_persist_s = 0.0
        self.started = not config.area  # nothing configured: nothing to start
        self._resume: set[str] = set()
        self.stats = {"restored": 0, "restore_errors": 0, "published": 0}

    def close(self) -> None:
        """Write the last record (:meth:`persist`)."""
        self.persist()

    def restore(self) -> None:
        """Take back the surveys of the state DB (a configured one that is there is not
        restarted)."""
        if self.store is None:
            return
        books = []
        for sid, doc in self.store.surveys().items():
            try:
                books.append(from_record(doc))
            except SurveyError as exc:
                self.stats["restore_errors"] += 1
                log.error("state DB: survey %r not restored: %s", sid, exc)
        self.desk.restore(books)
        self._resume |= {b.survey_id for b in books if b.boats and not b.complete}
        self.stats["restored"] += len(books)
        if self.config.area and self.config.id in self.desk.surveys:
            self.started = True
        if books:
            log.info(
                "resumed %d survey(s): %s",
                len(books),
                ", ".join(f"{b.survey_id} {100 * b.coverage():.1f} % covered" for b in books),
            )

    def observe(self, actions: list, now_s: float) -> None:
        for a in actions:
            self.desk.on_action(a, now_s)

    def tick(self, now_s: float) -> None:
        """Start the configured survey when it can, update, publish, persist."""
        if not self.started and all(self.desk.position(v) is not None for v in self.config.vessels):
            self.started = True
            request = {
                "verb": "survey",
                "id": self.config.id,
                "area": self.config.area,
                "vessels": list(self.config.vessels),
                "swath_m": self.config.swath_m,
                "overlap": self.config.overlap,
                "order": self.config.order,
            }
            if self.config.line_heading_deg is not None:
                request["line_heading_deg"] = self.config.line_heading_deg
            try:
                _, actions = self.core.command(
                    request, now_s, files=TRUSTED
                )  # the config's own: trusted
                self._execute(actions)
            except CommandError as exc:
                log.error("configured survey %r: %s", self.config.id, exc)
        for sid in list(
            self._resume
        ):  # a resumed survey whose boats lost their routes: share again
            book = self.desk.surveys[sid]
            if not all(self.desk.position(v) is not None for v in book.boats):
                continue  # once they are heard
            self._resume.discard(sid)
            if book.boats and not all(self.core.has_mission(v) for v in book.boats):
                try:
                    _, actions = self.core.command(
                        {"verb": "survey", "action": "reallocate", "id": sid}, now_s
                    )
                    self._execute(actions)
                except CommandError as exc:
                    log.warning("survey %r: cannot resume: %s", sid, exc)
        self._execute(self.desk.tick(now_s))
        self._publish()
        if now_s >= self._next_persist_s:
            self._next_persist_s = now_s + PERSIST_PERIOD_S
            self.persist()

    def _publish(self) -> None:
        for sid, kind, payload in self.desk.take_published():
            if self.bus is None:
                continue
            try:
                self.bus.put_survey(sid, kind, payload)
                self.stats["published"] += 1
            except Exception as exc:  # a bus failure never stops the GCS
                self._fault(f"survey.publish.{kind}", exc)

    def persist(self) -> None:
        if self.store is None or not self.desk.dirty:
            return
        dirty, self.desk.dirty = self.desk.dirty, set()
        try:
            self.store.save_surveys({sid: to_record(self.desk.surveys[sid]) for sid in dirty})
        except StoreError as exc:
            self.desk.dirty |= dirty
            self._fault("survey.persist", exc)

    def status(self) -> dict[str, Any]:
        return {sid: self.desk.status(b) for sid, b in self.desk.surveys.items()}


__all__ = ["PERSIST_PERIOD_S", "SurveyShell"]
