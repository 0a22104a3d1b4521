"""The GCS service: the protocol core, its links, Zenoh, the records and MAVLink out, on asyncio.

:class:`GcsService` only composes: it holds the sans-IO :class:`gcs.core.GcsCore` and one
collaborator per job, and carries the core's actions to them: oceano links and tlog (``links``),
MAVSDK autopilots (``standard``), MAVLink out (``proxies``), the state DB (``persistence``), the
bus and ``--states-out`` (``publisher``, ``states``), ``words``, ``commands``, ``report`` (all in
:mod:`gcs.service`), the survey (:mod:`gcs.survey.shell`, its plans in a process of their own:
``plans``), the mesh of several GCS (:mod:`gcs.mesh`). Operator commands come on a Zenoh thread.
"""

from __future__ import annotations

import asyncio
import contextlib
import gc
import time
from collections.abc import Callable
from typing import Any

from ..config import GcsConfig
from ..core import Alive, CoreConfig, Drive, Forget, GcsCore, Notice, Publish, Send
from ..core.linkplan import price_batches
from ..errors import CommandFailed
from ..mesh import MeshWatch
from .commands import OperatorCommands, operator_files
from .links import FusePump, RadioLinks
from .persistence import Persistence
from .plans import PlanProcess
from .proxies import MavlinkOut
from .publisher import FleetPublisher
from .report import ServiceReport
from .standard import StandardLinks
from .states import StatesWriter
from .stats import ServiceStats
from .words import SUMMARY_PERIOD_S, Narrator, log, words

TICK_S = 0.01


def core_config(cfg: GcsConfig) -> CoreConfig:
    """The core's configuration of a GCS configuration, with its geofence file loaded."""
    geofence = None
    if cfg.geofence:
        from planner import load_geofence

        geofence = load_geofence(cfg.geofence, cfg.origin.geo)
    return cfg.core(geofence)


class GcsService:
    """Run with ``await service.run(stop_event)``; ``bus`` is a :class:`gcs.bus.FleetBus` or None,
    ``mesh`` this GCS's role among others (a :class:`gcs.mesh.MeshShell`) or None."""

    def __init__(
        self,
        config: GcsConfig,
        bus: Any = None,
        clock: Callable[[], float] = time.monotonic,
        wall: Callable[[], float] = time.time,
        time_scale: float = 1.0,
        summary_period_s: float = SUMMARY_PERIOD_S,
        mesh: Any = None,
    ) -> None:
        from ..keyfiles import load_key_set
        from ..proxy.keys import proxy_signings
        from ..survey.shell import SurveyShell

        self.config, self.bus, self.mesh, self.clock, self.wall = config, bus, mesh, clock, wall
        ks = load_key_set(config.signing_key, config.signing_key_dir)  # FILE.prev too, mid-rotation
        # Signing timestamps are Unix time: the verifier's clock is the wall clock, unscaled.
        cc = core_config(config)
        self.core = core = GcsCore(cc, signing_key=ks.fleet, vessel_keys=ks.vessels, wall=wall)
        core.rekey(ks.fleet, ks.vessels, ks.previous_fleet, ks.previous_vessels)
        # The operators' own keys, checked now (ConfigError), before any link or endpoint opens.
        signings = proxy_signings(config, ks.fleet, ks.vessels, wall)
        if mesh is not None:
            core.transmitter.fenced = mesh.role.fenced  # the transmit gate is the role's
        self.stats = stats = ServiceStats()
        self.ready = asyncio.Event()
        execute, fault = self._execute, stats.fault
        self.fuse = FusePump(core, execute, fault)  # one fuse after each burst of input
        ready = self.fuse.ready
        # Opened before anything runs: a tlog or state DB that cannot be used is a GcsError now
        # (TlogOpenError, StoreError), not a surprise once boats are driven.
        self.radio = radio = RadioLinks(core, config, wall, clock, stats, execute, ready)
        self.states = states = StatesWriter(config.states_out)
        self.publisher = FleetPublisher(bus, states, stats, wall, lambda: self._standing_by)
        self.persistence = db = Persistence(core, config.state_db, config.fresh_state, clock, fault)
        self.standard = StandardLinks(
            core, config, clock, time_scale, states, execute, ready, fault
        )
        self.mavlink_out = out = MavlinkOut(core, config, signings, clock, time_scale, execute)
        self.files = files = operator_files(core, config)
        self.narrator = Narrator(core, config, stats, bus, mesh, clock, summary_period_s)
        self.report = report = ServiceReport(core, stats, files, radio, db, out, bus, mesh, clock)
        status = report.service_status
        self.commands = OperatorCommands(core, config, files, stats, mesh, clock, execute, status)
        self.survey = SurveyShell(core, config.survey, db.store, bus, execute, fault)
        self.plans = PlanProcess(self.survey.desk, clock, eager=bool(config.survey.area))
        self.watch = None
        if mesh is not None:
            self.watch = MeshWatch(mesh, core, radio.links, bus, execute, self._publish, wall)

    # -------------------------------------------------------------------- setup
    async def _open(self) -> None:
        if self.mesh is not None:
            for note in self.mesh.open():  # a network another GCS owns: NetworkClaimed
                words.warning("%s", note)
        if self.persistence.store is not None:
            records, actions = self.persistence.restore()
            self._execute(actions)
            self.commands.restored(records)
            self.narrator.restored()  # said in the run that saw them end
            self.survey.restore()
        for i, lc in enumerate(self.config.links):
            if lc.kind == "standard":
                self.standard.open(f"link{i}", lc.url, lc.network)
            else:
                await self.radio.open(f"link{i}", lc)
        await self.mavlink_out.open()
        if self.bus is not None:
            from ..bus import asyncio_handler

            # Zenoh calls the handler on its own thread; the core is only touched on the loop's.
            handler = asyncio_handler(asyncio.get_running_loop(), self.command_async)
            self.bus.serve_commands(handler, gcs_name=None if self.mesh is None else self.mesh.name)

    def local_address(self, i: int = 0) -> tuple[str, int]:
        return self.radio.local_address(f"link{i}")

    def proxy_address(self, i: int = 0) -> tuple[str, int]:
        """Where MAVLink-out endpoint ``i`` listens (or sends from)."""
        return self.mavlink_out.endpoints[i].local_address

    # ------------------------------------------------------------------ actions
    def _execute(self, actions) -> None:
        # A vessel found, lost or forgotten (Alive, Forget) and its Notice: news, said without -v.
        news: set[int] = set()
        actions = list(actions)
        self.persistence.ahead_of(actions, self.clock())  # stored before it is published
        self.survey.observe(actions, self.clock())
        for a in actions:
            if isinstance(a, Send):
                self.radio.send(a)
            elif isinstance(a, Publish):
                self._publish(a)
            elif isinstance(a, Alive):
                news.add(a.vid)
                self.publisher.alive(a)
            elif isinstance(a, Drive):
                self.standard.drive(a)
            elif isinstance(a, Forget):
                news.add(a.vid)
                self._forget(a.vid)
            elif isinstance(a, Notice):
                self.narrator.notice(a, news)

    def _forget(self, vid: int) -> None:
        """A vessel gone for the retention time: off the bus and out of the state DB."""
        self.commands.forget(vid)
        self.narrator.forget(vid)
        self.publisher.forget(vid)
        self.persistence.forget(vid)

    def _publish(self, a: Publish) -> None:
        if a.what == "state" and not self._standing_by:
            self.commands.assign_configured(a.vid)  # its position known: plan from there
        self.publisher.publish(a)

    @property
    def _standing_by(self) -> bool:
        """A standby, or a GCS fenced off all its networks: it says nothing of vessels."""
        return self.watch is not None and self.watch.listening

    # ----------------------------------------------------------------- commands
    async def command_async(self, request: dict) -> dict:
        """:meth:`command`, the files it names read off the loop first (gcs.operator.files)."""
        return await self.commands.run_async(request)

    def command(self, request: dict, files: Any = None) -> dict:
        """Run an operator command on the loop's thread; its result (raises CommandError)."""
        return self.commands.run(request, files)

    def service_status(self) -> dict:
        """The service's own counters (published, faults, tlog, store, MAVLink out, bus)."""
        return self.report.service_status()

    def output_status(self) -> dict:
        """The health of what it writes: ``{"tlog": ..., "store": ...}`` (None: not used)."""
        return self.report.output_status()

    def summary(self) -> dict:
        return self.report.summary()

    # --------------------------------------------------------------------- loop
    async def start(self) -> None:
        """Open everything, then ready (:meth:`run`; a benchmark may drive ``steps`` itself)."""
        self.fuse.bind(asyncio.get_running_loop())
        await self._open()
        # Priced at the core's own steps: the default's left a found fleet 8 pricings (14-37 ms).
        cc = self.core.config
        for signed in (False, True):
            price_batches(cc.rate_hz, cc.cycle_s, signed=signed, steps=cc.steps)
        self.publisher.reserve(lc.network for lc in self.config.links)  # the bus's keys, ahead
        # What exists now (modules, tables, zenoh, the kernel, keys) lives as long as the service:
        gc.collect()  # out of the collector's sight, full collections (~100 ms) skip it
        gc.freeze()
        self.narrator.started(self.clock())
        self.ready.set()
        # A standby's MAVLink out and survey wait: the primary's speak for the fleet.
        self.steps = (
            ("alive", lambda now, quiet: self.publisher.declare_due()),  # before tick's link puts
            ("tick", lambda now, quiet: self._execute(self.core.tick(now))),
            ("mavlink_out", lambda now, quiet: quiet or self.mavlink_out.tick(now)),
            ("persist", lambda now, quiet: self.persistence.tick(now)),
            ("plans", lambda now, quiet: quiet or self._execute(self.plans.poll(now))),
            ("survey", lambda now, quiet: quiet or self.survey.tick(now)),
            ("words", lambda now, quiet: self.narrator.say(now)),
            ("mesh", lambda now, quiet: None if self.watch is None else self.watch.step(now)),
        )

    async def run(self, stop: asyncio.Event) -> ServiceStats:
        await self.start()
        try:
            while not stop.is_set():
                now, quiet = self.clock(), self._standing_by  # read once, before tick
                # One bad input or one bug never stops the loop: each step is survived and counted.
                for where, step in self.steps:
                    try:
                        step(now, quiet)
                    except Exception as exc:
                        self.stats.fault(where, exc)
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(stop.wait(), TICK_S)
        finally:
            self.close()
        return self.stats

    def close(self) -> None:
        if self.mesh is not None:
            self.mesh.close()
        self.standard.close()
        self.persistence.close(self.clock(), before=self.survey.close)  # its plans, its record
        self.plans.close()  # a plan still out is dropped (the record holds the survey's state)
        self.radio.close()
        self.mavlink_out.close()
        self.states.close()


__all__ = ["CommandFailed", "GcsService", "ServiceStats", "core_config", "log", "words"]
