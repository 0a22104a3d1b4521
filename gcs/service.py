"""The GCS service: links, the protocol core, Zenoh, the tlog and MAVLink out, on asyncio.

This is the thin I/O shell around :class:`gcs.core.GcsCore`. Every verified frame is written
to the tlog before the core processes it (garbage and failed checksums are counted, not
logged: a tlog holds frames); the core's actions are carried out here (frames to the links,
payloads to Zenoh, liveliness tokens, log lines). Operator commands arrive on a Zenoh thread
and are handed to the event loop, so the core is only ever touched from one thread.

A link of kind ``standard`` is a MAVSDK instance (:class:`gcs.standard.StandardLink`) that
listens on the link's URL and drives the stock autopilots it finds, as tasks in this loop:
their samples go to :meth:`GcsCore.ingest_samples`, the core's :class:`~gcs.core.Drive`
actions to their command queues. MAVSDK owns that socket, so the tlog holds no frames of
standard boats; with ``states_out`` their samples are written there instead (schema
``oceano.sample/1``), for the comparison against truth.
"""

from __future__ import annotations

import asyncio
import gc
import json
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from planner.files import TRUSTED, FileAccess

from .bus.payloads import SCHEMA_GNSS, SCHEMA_SAMPLE
from .config import GcsConfig
from .errors import CommandFailed, NotOwner, StoreError
from .files import OperatorFiles, allowed_folders
from .core import Alive, CommandError, CoreConfig, Drive, Forget, GcsCore, Notice, Publish, Send
from .core.downlink import plan_summary
from .linkplan import price_batches
from .lograte import RateLimitedLog
from .tlog import TlogWriter
from .link.transports import Link, UdpLink, is_datagram, open_link
from .vessel_id import split, vessel_id

log = logging.getLogger("oceano.gcs")
#: What a person running the GCS is told without ``-v``: the service is up, a vessel found, lost,
#: forgotten or done with its mission, and a periodic fleet summary (the CLI shows this logger at
#: INFO, the rest of ``oceano.gcs`` from WARNING; ``-q`` silences it).
words = logging.getLogger("oceano.gcs.events")

TICK_S = 0.01
SUMMARY_PERIOD_S = 30.0  # GCS seconds between the fleet summaries
FINISHED_CHECK_S = 1.0  # GCS seconds between looks for missions that have finished


@dataclass
class ServiceStats:
    datagrams: int = 0
    published: dict[str, int] = field(default_factory=lambda: {"state": 0, "path": 0, "link": 0})
    commands: int = 0
    command_errors: int = 0
    notices: int = 0
    publish_errors: int = 0
    #: Exceptions the loop caught and survived, by where and kind ("tick:KeyError", ...).
    faults: dict[str, int] = field(default_factory=dict)


_LEVELS = {"info": logging.INFO, "warning": logging.WARNING, "error": logging.ERROR}


@dataclass(frozen=True)
class _Tally:
    """The fleet's running totals at one moment (GCS s), for the periodic summary's differences."""

    t_s: float
    samples: int
    refused: int
    acked: int


def core_config(cfg: GcsConfig) -> CoreConfig:
    """The core's configuration of a GCS configuration, with its geofence file loaded."""
    geofence = None
    if cfg.geofence:
        from planner import load_geofence

        geofence = load_geofence(cfg.geofence, cfg.origin.geo)
    return cfg.core(geofence)


class GcsService:
    """Run with ``await service.run(stop_event)``; ``bus`` is a :class:`gcs.bus.FleetBus` or None."""

    def __init__(self, config: GcsConfig, bus: Any = None, clock: Callable[[], float] = time.monotonic,
                 wall: Callable[[], float] = time.time, time_scale: float = 1.0,
                 summary_period_s: float = SUMMARY_PERIOD_S, mesh: Any = None) -> None:
        self.config = config
        #: This GCS's role among others on the mesh (a :class:`gcs.mesh_role.MeshShell`), or None.
        self.mesh = mesh
        self.time_scale = time_scale  # GCS seconds per wall second (MAVSDK's timeouts are wall time)
        from .keyfiles import load_key_set

        ks = load_key_set(config.signing_key, config.signing_key_dir)  # FILE.prev too, mid-rotation
        # Signing timestamps are Unix time: the verifier's clock is the wall clock, unscaled.
        self.core = GcsCore(core_config(config), signing_key=ks.fleet, vessel_keys=ks.vessels, wall=wall)
        self.core.rekey(ks.fleet, ks.vessels, ks.previous_fleet, ks.previous_vessels)
        from .proxy.keys import proxy_signings

        # The operators' own keys, checked now (ConfigError), before any link or endpoint opens.
        self._proxy_signings = proxy_signings(config, ks.fleet, ks.vessels, wall)
        self.bus = bus
        if mesh is not None:
            self.core.transmitter.fenced = mesh.role.fenced  # the transmit gate is the role's
        self.clock = clock
        self.wall = wall
        self.stats = ServiceStats()
        self.links: dict[str, Link] = {}
        # Opened before anything runs: a tlog or state DB that cannot be used is a GcsError now
        # (TlogOpenError, StoreError), not a surprise once boats are driven.
        tc = config.tlog_config
        self._tlog = TlogWriter(tc.path, rotate_bytes=tc.rotate_bytes, rotate_s=tc.rotate_s, wall=wall) if tc else None
        self._states_out = open(config.states_out, "a", buffering=1) if config.states_out else None
        self._store = None
        if config.state_db:
            from .store import Store

            self._store = Store(config.state_db, fresh=config.fresh_state)
        self._store_stats = self._store.stats if self._store is not None else None  # outlives close()
        self._store_retry_at = 0.0
        self._store_said = RateLimitedLog(log, clock=clock)  # a full disk: once a minute, with a count
        self._last_store = 0.0
        self._last_estimates = 0.0
        self._proxies: list = []  # the MAVLink vehicle proxy's endpoints (gcs.proxy.ProxyEndpoint)
        self._assigned: set[int] = set()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._flush_scheduled = False
        self._boot = clock()
        self._summary_period_s = summary_period_s
        self._summary = _Tally(clock(), 0, 0, 0)
        self._next_listen_s = -1.0
        self._next_finished_check = 0.0
        self._finished_said: set[tuple[int, int]] = set()  # (vessel, path id) whose end was said
        self.ready = asyncio.Event()
        self.standard_links: dict[str, Any] = {}
        self._standard_tasks: list[asyncio.Task] = []
        self._standard_ops: dict[int, dict[int, asyncio.Queue]] = {}  # network -> system id -> operations
        paths = config.paths  # operators' names: inside these folders, read off the loop (gcs.files)
        own = [m.file for m in config.missions] + ([config.survey.area] if config.survey.area else [])
        self.core.files = FileAccess(allowed_folders(paths.missions, [f for f in own if Path(f).is_file()]),
                                     paths.max_file_bytes)
        self.files = OperatorFiles(self.core.files, self.core.config.origin, paths.read_timeout_s)
        from .survey.shell import SurveyShell

        self.survey = SurveyShell(self.core, config.survey, self._store, bus, self._execute, self._fault)

    # -------------------------------------------------------------------- setup
    async def _open(self) -> None:
        if self.mesh is not None:
            for note in self.mesh.open():  # a network another GCS owns: NetworkClaimed, before any link opens
                words.warning("%s", note)
        if self._store is not None:
            records = self._store.load()
            # Above every id a boat may hold, also of vessels deleted since or lost with a set-aside file.
            self.core.path_id_floor(self._store.next_path_id_floor())
            # (with each network's plan: the boats keep their slots, at the phase they keep)
            self._execute(self.core.restore(records, self._store.channels()))
            self._assigned.update(r.vid for r in records if r.path is not None)
            self._finished_said.update(self._finished_paths())  # said in the run that saw them end
            self.survey.restore()
        for i, lc in enumerate(self.config.links):
            name = f"link{i}"
            if lc.kind == "standard":
                self._open_standard(name, lc.url, lc.network)
                continue
            link = await open_link(lc.url, lambda data, addr, name=name: self._on_data(name, data, addr))
            self.links[name] = link
            self.core.add_link(name, datagram=is_datagram(link), network=lc.network,
                               accept_unsigned=lc.accept_unsigned)
            log.info("link %s: %s (%s, network %d)", name, lc.url, lc.kind, lc.network)
        for out, signing in zip(self.config.mavlink_outs, self._proxy_signings):
            from .proxy import CoreFleet, ProxyCore
            from .proxy.shell import ProxyEndpoint

            fleet = CoreFleet(self.core, self._execute, network=out.network)
            # Clients beat at 1 Hz of wall time: their silence is judged in wall-rate seconds.
            self._proxies.append(await ProxyEndpoint(out.url, ProxyCore(fleet, signing=signing), self.clock,
                                                     peer_clock=lambda: self.clock() / self.time_scale).open())
            log.info("MAVLink out (vehicle proxy): %s, network %d", out.url, out.network)
        if self.bus is not None:
            from .bus import asyncio_handler

            # Zenoh calls the handler on its own thread; the core is only touched on the loop's.
            self.bus.serve_commands(asyncio_handler(asyncio.get_running_loop(), self.command_async),
                                    gcs_name=self.mesh.name if self.mesh is not None else None)

    def _open_standard(self, name: str, url: str, network: int) -> None:
        from .standard import StandardLink, VesselIO, transfer_timeout_s

        def vid(sysid: int) -> int:
            return vessel_id(network, sysid)

        io = VesselIO(samples=lambda sysid, samples, hb: self._on_standard(name, network, sysid, samples, hb),
                      mission=lambda sysid: self._standard_mission(vid(sysid)),
                      progress=lambda sysid: self.core.mark_dirty([vid(sysid)]),
                      notice=lambda level, text, sysid: self._execute([Notice(level, text, vid(sysid))]),
                      clock=self.clock, origin=self.config.origin.geo, rates_hz=self.core.replanner.standard_rates_hz,
                      # MAVSDK waits in wall seconds; a sped-up link's airtime is shorter in wall time.
                      bytes_per_s=self.config.radio.baud / 10 * self.time_scale,
                      timeout_s=transfer_timeout_s(self.time_scale),
                      ops=self._standard_ops.setdefault(network, {}),
                      raw_fix=lambda sysid, t_s, x_m, y_m: self._on_raw_fix(vid(sysid), t_s, x_m, y_m))
        link = StandardLink(name, url, io)
        self.standard_links[name] = link
        self._standard_tasks.append(asyncio.ensure_future(link.run()))
        log.info("link %s: %s (standard, MAVSDK)", name, url)

    def _on_raw_fix(self, vid: int, t_s: float, x_m: float, y_m: float) -> None:
        """A stock boat's receiver fix (GPS_RAW_INT): recorded for the fused-vs-raw check only."""
        if self._states_out is not None:
            self._states_out.write(json.dumps({"schema": SCHEMA_GNSS, "vessel": vid, "sysid": split(vid)[1],
                                               "t_s": round(t_s, 3),
                                               "x_m": round(x_m, 3), "y_m": round(y_m, 3)},
                                              separators=(",", ":")) + "\n")

    def _standard_mission(self, vid: int):
        return self.core.stock_mission(vid)

    def _on_standard(self, link: str, network: int, sysid: int, samples: list, heartbeat: dict) -> None:
        try:
            actions = self.core.ingest_samples(sysid, samples, self.clock(), link=f"{link}:mavsdk",
                                               heartbeat=heartbeat, network=network)
        except Exception as exc:
            self._fault("standard_samples", exc)
            return
        if samples and self._states_out is not None:
            for smp in samples:
                self._states_out.write(json.dumps(
                    {"schema": SCHEMA_SAMPLE, "vessel": vessel_id(network, sysid), "sysid": sysid, "t_s": smp.t_s,
                     "x_m": smp.x_m, "y_m": smp.y_m,
                     "valid": int(smp.valid)}, separators=(",", ":")) + "\n")
        self._execute(actions)
        if not self._flush_scheduled and self._loop is not None:
            self._flush_scheduled = True
            self._loop.call_soon(self._flush)

    def local_address(self, i: int = 0) -> tuple[str, int]:
        link = self.links[f"link{i}"]
        assert isinstance(link, UdpLink)
        return link.local_address

    # ------------------------------------------------------------------ receive
    def _on_data(self, name: str, data: bytes, addr: Any) -> None:
        self.stats.datagrams += 1
        now_s = self.clock()
        try:
            frames = self.core.parse(name, data, addr, now_s)
        except Exception as exc:  # the service keeps running
            self._fault("parse", exc)
            return
        if self._tlog is not None and frames:
            t = self.wall()
            for f in frames:  # logged before they are processed; a failing write is counted, never raised
                self._tlog.write(t, f.raw)
        try:
            actions = self.core.handle(name, addr, frames, now_s)
        except Exception as exc:  # the service keeps running; the tlog holds the input for a post-mortem
            self._fault("handle", exc)
            return
        self._execute(actions)
        if not self._flush_scheduled and self._loop is not None:
            # Fuse after every datagram that is ready now: one vectorised pass for the burst.
            self._flush_scheduled = True
            self._loop.call_soon(self._flush)

    def _flush(self) -> None:
        self._flush_scheduled = False
        try:
            actions = self.core.flush()
        except Exception as exc:
            self._fault("flush", exc)
            return
        self._execute(actions)

    @property
    def _mav_out_peers(self):
        """Whom the first udpin MAVLink out answers (:class:`gcs.mavlink_out.PeerTable`)."""
        return self._proxies[0].peers if self._proxies else None

    def proxy_address(self, i: int = 0) -> tuple[str, int]:
        """Where MAVLink-out endpoint ``i`` listens (or sends from)."""
        return self._proxies[i].local_address

    # ------------------------------------------------------------------ actions
    def _execute(self, actions) -> None:
        # A vessel found, lost or forgotten comes as an Alive or Forget action and its Notice:
        # those notices are the fleet's news, said without -v.
        news: set[int] = set()
        actions = list(actions)
        self.survey.observe(actions, self.clock())
        for a in actions:
            if isinstance(a, Send):
                link = self.links.get(a.link)
                if link is not None:
                    link.send(a.data, a.addr)
                    if self._tlog is not None:  # both directions, as MAVProxy's tlogs
                        self._tlog.write_frames(self.wall(), a.data)
            elif isinstance(a, Publish):
                self._publish(a)
            elif isinstance(a, Alive):
                news.add(a.vid)
                if self.bus is not None and not self._standing_by:
                    (self.bus.declare_alive if a.alive else self.bus.undeclare_alive)(a.vid)
            elif isinstance(a, Drive):
                from .standard import StandardOp

                network, sysid = split(a.vid)
                ops = self._standard_ops.setdefault(network, {})
                ops.setdefault(sysid, asyncio.Queue()).put_nowait(StandardOp(a.op, a.arg))
            elif isinstance(a, Forget):
                news.add(a.vid)
                self._forget(a.vid)
            elif isinstance(a, Notice):
                self.stats.notices += 1
                to = words if a.vid is not None and a.vid in news else log
                to.log(_LEVELS.get(a.level, logging.INFO), a.text)

    def _forget(self, vid: int) -> None:
        """A vessel gone for the retention time: off the bus and out of the state DB."""
        self._assigned.discard(vid)
        self._finished_said = {k for k in self._finished_said if k[0] != vid}
        if self.bus is not None:
            try:
                self.bus.undeclare_alive(vid)
                self.bus.forget(vid)
            except Exception as exc:
                self._fault("bus.forget", exc)
        if self._store is not None:
            try:
                self._store.delete([vid])
            except Exception as exc:
                self._fault("store.delete", exc)

    def _fault(self, where: str, exc: BaseException) -> None:
        """Count an exception the service survived; log its traceback once per place and kind."""
        kind = f"{where}:{type(exc).__name__}"
        n = self.stats.faults.get(kind, 0)
        self.stats.faults[kind] = n + 1
        if n == 0:
            log.error("%s failed (logged once, counted as %r): %s", where, kind, exc, exc_info=exc)

    def _publish(self, a: Publish) -> None:
        self.stats.published[a.what] = self.stats.published.get(a.what, 0) + 1
        if a.what == "state" and a.vid not in self._assigned and not self._standing_by:
            self._assign_configured(a.vid)  # once the vessel's position is known: plan from there
        if a.what == "state":
            a.payload["wall_s"] = round(self.wall(), 6)  # when it was published (Unix s, to 1 µs)
        if a.what in ("state", "path") and self._states_out is not None:
            self._states_out.write(json.dumps(a.payload, separators=(",", ":")) + "\n")
        if self.bus is None or self._standing_by:
            return  # a standby says nothing of vessels on the bus: the primary does
        try:
            self.bus.put(a.vid, a.what, a.payload)
        except Exception as exc:  # a bus failure never stops fusion
            self.stats.publish_errors += 1
            self._fault(f"publish.{a.what}", exc)

    def _assign_configured(self, vid: int) -> None:
        if vid in self._assigned or self.core.has_mission(vid):
            return
        for m in self.config.missions:
            if m.vid == vid:
                self._assigned.add(vid)
                try:
                    _, actions = self.core.command({"verb": "assign", "vessel": vid, "mission": m.file,
                                                    "offset_m": list(m.offset_m), "start": m.start}, self.clock(),
                                                   files=TRUSTED)  # the config's own: trusted
                except CommandError as exc:
                    log.error("configured mission for vessel %d: %s", vid, exc)
                    return
                self._execute(actions)
        self._assigned.add(vid)  # nothing configured for it: do not look again

    # ----------------------------------------------------------------- commands
    async def command_async(self, request: dict) -> dict:
        """:meth:`command`, with the files it names read first off the loop (:mod:`gcs.files`)."""
        try:
            ahead = await self.files.read_ahead(request)
        except CommandError:
            self.stats.commands += 1
            self.stats.command_errors += 1
            raise
        return self.command(request, ahead)

    def command(self, request: dict, files: Any = None) -> dict:
        """Run an operator command on the loop's thread; returns the result (raises CommandError).

        ``files``: what :meth:`command_async` read ahead (else the core reads, on this thread)."""
        self.stats.commands += 1
        if self.mesh is not None:
            try:
                self.mesh.role.check_command(request)
            except NotOwner:  # another GCS serves that vessel (counted by the role too)
                self.stats.command_errors += 1
                raise
        try:
            result, actions = self.core.command(request, self.clock(), files)
        except CommandError:
            self.stats.command_errors += 1
            raise
        except Exception as exc:  # a bug: the operator gets a typed error, the service goes on
            self.stats.command_errors += 1
            self._fault("command", exc)
            raise CommandFailed(f"command {request.get('verb') if isinstance(request, dict) else request!r} "
                                f"failed inside the GCS: {type(exc).__name__}: {exc}") from exc
        self._execute(actions)
        if result.get("stats") is not None and isinstance(result.get("vessels"), list):
            result["service"] = self.service_status()  # a status: the service's counters too
            if self.mesh is not None:
                result["mesh"] = self.mesh.role.describe()
                for v in result["vessels"]:
                    v["gcs"] = self.mesh.role.owner_of(v.get("network", 0))
        return result

    def service_status(self) -> dict:
        """The service's own counters (published, faults, tlog, store, MAVLink out, bus)."""
        out: dict = {"datagrams": self.stats.datagrams, "published": dict(self.stats.published),
                     "commands": self.stats.commands, "command_errors": self.stats.command_errors,
                     "publish_errors": self.stats.publish_errors, "faults": dict(self.stats.faults),
                     "files": dict(self.files.stats)}
        out.update(self.output_status())
        if self._proxies:
            out["mavlink_out"] = [p.status() for p in self._proxies]
        if self.bus is not None:
            out["bus"] = vars(self.bus.stats())
        return out

    # -------------------------------------------------------------------- words
    def describe_startup(self) -> str:
        """The line that says the service is up: where each link listens, Zenoh, MAVLink out."""
        parts = []
        for i, lc in enumerate(self.config.links):
            kind = "stock MAVLink via MAVSDK" if lc.kind == "standard" else "oceano"
            net = f", network {lc.network}" if lc.network else ""
            parts.append(f"link{i} {lc.url} ({kind}{net})")
        z = self.config.zenoh
        if self.bus is None:
            parts.append("no Zenoh")
        elif z.connect:
            parts.append(f"Zenoh {z.mode} of {', '.join(z.connect)}, fleet {self.config.fleet}")
        else:
            parts.append(f"Zenoh {z.mode} on {', '.join(z.listen)}, fleet {self.config.fleet}")
        outs = [o.url + (f" (network {o.network})" if o.network else "") for o in self.config.mavlink_outs]
        parts.append(f"MAVLink out {', '.join(outs)}" if outs else "no MAVLink out")
        if self.mesh is not None:
            r = self.mesh.role
            nets = ", ".join(map(str, sorted(r.networks)))
            parts.append(f"GCS {r.name!r} standing by for {r.standby_for!r} (network {nets}, listening only)"
                         if r.standby else f"GCS {r.name!r} owning network {nets} (term {r.term})")
        return "GCS up: " + "; ".join(parts)

    def _finished_paths(self) -> set[tuple[int, int]]:
        return {(v.vid, v.path.path_id) for v in self.core.vessels.values()
                if v.path is not None and v.path.finished}

    def _say(self, now_s: float) -> None:
        """Say once that a mission finished, and the fleet summary every summary period."""
        if now_s >= self._next_finished_check:
            self._next_finished_check = now_s + FINISHED_CHECK_S
            finished = self._finished_paths()
            self._finished_said &= finished  # the paths vessels hold now: bounded by the fleet, not the season
            for key in sorted(finished - self._finished_said):
                self._finished_said.add(key)
                v = self.core.vessels[key[0]]
                words.info("%s finished its mission (path %d, %d sub-waypoints)", v.name, key[1], v.path.total)
        if now_s - self._summary.t_s >= self._summary_period_s:
            tally = self._tally(now_s)
            words.info("%s", self.describe_summary(self._summary, tally))
            self._summary = tally

    def _tally(self, now_s: float) -> _Tally:
        acked = sum(v.path.counters()["windows_acked"] for v in self.core.vessels.values() if v.path is not None)
        return _Tally(now_s, self.core.stats["samples"], sum(self.core.refused.values()), acked)

    def describe_summary(self, before: _Tally, now: _Tally) -> str:
        """One line of the fleet since ``before``: vessels heard and lost, samples/s, refusals, acks."""
        lost = sum(self.core.is_lost(vid) for vid in self.core.vessels)
        heard = len(self.core.vessels) - lost
        span_s = max(now.t_s - before.t_s, 1e-9)
        line = (f"fleet: {heard} vessel{'' if heard == 1 else 's'} heard, {lost} lost; "
                f"{(now.samples - before.samples) / span_s:.1f} samples/s, "
                f"{now.refused - before.refused} frames refused, "
                f"{max(now.acked - before.acked, 0)} uplink windows acked in the last {span_s:.0f} s")
        faults = sum(self.stats.faults.values())
        if faults:
            line += f"; {faults} fault{'' if faults == 1 else 's'} so far (oceano command status)"
        return line

    # --------------------------------------------------------------------- loop
    def _mavlink_out(self, now_s: float) -> None:
        if self._standing_by:
            return  # the primary's MAVLink out speaks for the fleet until a takeover
        for proxy in self._proxies:
            proxy.tick(now_s)

    async def run(self, stop: asyncio.Event) -> ServiceStats:
        self._loop = asyncio.get_running_loop()
        await self._open()
        for signed in (False, True):
            price_batches(self.core.config.rate_hz, self.core.config.cycle_s, signed=signed)
        # What exists now (modules, dialect tables, zenoh, the kernel) lives as long as the
        # service: out of the collector's sight, a full collection no longer walks it (it
        # took ~100 ms with a thousand vessels, a pause every sample then waited for).
        gc.collect()
        gc.freeze()
        words.info("%s", self.describe_startup())
        self._summary = self._tally(self.clock())
        self.ready.set()
        try:
            while not stop.is_set():
                now = self.clock()
                # One bad input or one bug never stops the loop: each step is survived and counted.
                for where, step in (("tick", lambda: self._execute(self.core.tick(now))),
                                    ("mavlink_out", lambda: self._mavlink_out(now)),
                                    ("persist", lambda: self._persist(now)),
                                    ("survey", lambda: None if self._standing_by else self.survey.tick(now)),  # the owner shares
                                    ("words", lambda: self._say(now)),
                                    ("mesh", lambda: self._mesh_step(now))):
                    try:
                        step()
                    except Exception as exc:
                        self._fault(where, exc)
                try:
                    await asyncio.wait_for(stop.wait(), TICK_S)
                except asyncio.TimeoutError:
                    pass
        finally:
            self.close()
        return self.stats

    @property
    def _standing_by(self) -> bool:
        """A standby, or a GCS fenced off all its networks: it says nothing of vessels on the bus."""
        return self.mesh is not None and self.mesh.role.listening

    def _mesh_step(self, now_s: float) -> None:
        """The others' news on the mesh: a takeover, a fence, a conflict; a standby's adopted paths."""
        if self.mesh is None:
            return
        if now_s >= self._next_listen_s:
            # "this radio listens here": a relay (gcs.sitl.relay) learns the GCS sides it forwards
            # the boats' frames to from what they send, and a standby sends nothing else
            self._next_listen_s = now_s + 1.0
            for link in self.links.values():
                if isinstance(link, UdpLink) and link.url.scheme == "udpout":
                    link.send(b"")
        from .core.adopt import adopt_path, take_over
        from .errors import AdoptError
        from .mesh_role import ClaimConflict, Fenced, TookOver

        role = self.mesh.role
        if role.took_over_wall_s is not None and role.first_beacon_wall_s is None \
                and self.core.stats["beacons"] > role.beacons_at_takeover:
            role.first_beacon_wall_s = self.wall()  # the takeover is on the air

        for payload in self.mesh.adopted_paths():
            try:
                self._execute(adopt_path(self.core, payload))
            except AdoptError as exc:  # counted; a path change is rare enough to be said each time
                self.mesh.role.stats["paths_refused"] += 1
                log.warning("standby: %s", exc)
        for ev in self.mesh.poll():
            if isinstance(ev, TookOver):
                words.warning("took over from GCS %r (its token went): term %d, network(s) %s",
                              ev.primary, ev.term, ", ".join(map(str, ev.networks)))
                role.took_over_wall_s, role.beacons_at_takeover = self.wall(), self.core.stats["beacons"]
                self._execute(take_over(self.core, now_s))
                if self.bus is not None:  # now this GCS speaks for the fleet: tokens and latest values
                    for vid in self.core.vessels:
                        if not self.core.is_lost(vid):
                            self.bus.declare_alive(vid)
                    for p in self.core.latest():
                        self._publish(p)
            elif isinstance(ev, Fenced):
                log.error("GCS %r claims network %d in term %d (ours: %d): this GCS stops transmitting there",
                          ev.claim.name, ev.claim.network, ev.claim.term, self.mesh.role.term)
            elif isinstance(ev, ClaimConflict):
                log.error("GCS %r also claims network %d (term %d); this GCS (term %d) keeps it",
                          ev.claim.name, ev.claim.network, ev.claim.term, self.mesh.role.term)

    def _persist(self, now_s: float, force: bool = False) -> None:
        """Write what changed (missions, progress) at once, estimates about once a second."""
        if self._store is None:
            return
        if force or now_s - self._last_estimates >= 1.0:
            self._last_estimates = now_s
            self.core.mark_estimates_dirty()
        if (self.core.dirty or self.core.dirty_channels) and (force or now_s >= self._store_retry_at):
            dirty, channels = self.core.take_dirty(), self.core.take_dirty_channels()
            try:
                self._store.save(self.core.snapshot(sorted(dirty)))
                self._store.save_channels(channels)
            except StoreError as exc:  # a full disk must not stop fusion: keep it dirty, retry in 1 s
                self.core.mark_dirty(dirty)
                self.core.dirty_channels.update(c.network for c in channels)
                self._store_retry_at = now_s + 1.0
                self._store_said.error(str(exc.__cause__ or exc), "%s; retrying every second", exc)

    def close(self) -> None:
        if self.mesh is not None:
            self.mesh.close()
        for task in self._standard_tasks:
            task.cancel()
        self._standard_tasks.clear()
        for link in self.standard_links.values():
            link.close()
        self.standard_links.clear()
        if self._store is not None:
            self._persist(self.clock(), force=True)  # a failure is logged and counted, never raised
            self.survey.persist()
            self._store.close()
            self._store = None
        for link in self.links.values():
            link.close()
        self.links.clear()
        for proxy in self._proxies:
            proxy.close()  # kept (closed, ticks do nothing): the exit summary shows their counters
        if self._tlog is not None:
            self._tlog.close()
        if self._states_out is not None:
            self._states_out.close()
            self._states_out = None

    def output_status(self) -> dict:
        """The health of what the service writes: ``{"tlog": ..., "store": ...}`` (None if not configured)."""
        return {"tlog": self._tlog.stats() if self._tlog is not None else None,
                "store": self._store_stats() if self._store_stats is not None else None}

    def summary(self) -> dict:
        now = self.clock()
        return {"stats": self.stats.__dict__ | {}, "core": dict(self.core.stats), **self.output_status(),
                "mesh": self.mesh.role.describe() if self.mesh is not None else None,
                "vessels": [self.core.vessel_status(v, now) for v in self.core.vessels.values()],
                "link_plans": {str(n): plan_summary(p) for n, p in self.core.plans.items()},
                "mavlink_out": [p.status() for p in self._proxies]}
