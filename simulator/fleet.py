"""The SITL fleet as MAVLink vehicles: N :class:`~simulator.vehicle.VehicleCore` on one Fleet.

:class:`SimFleet` is sans-IO: it owns one :class:`simulator.boat.Fleet` and one vehicle core
per boat, steps the physics tick by tick up to a time it is given and hands each core its
boat's sensor reading and navigation estimate, so a test can run it on a
:class:`~simulator.clock.SimClock` and feed the cores bytes directly. :func:`drive` runs it on
a :class:`~simulator.clock.PacedClock` over links that are already open (a :class:`BoatLink`
per boat: bytes out, and whether anybody listens yet); what arrives on a link is handed to
``core.receive`` by whoever opened it. Opening sockets and serial ports is the process shell's
business (:mod:`gcs.sitl.vehicle_io`), so the simulator knows no URL and no transport.
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import BinaryIO, Protocol

import numpy as np

from dialect.soundings import DEFAULT_CELL_M
from planner import GeoOrigin, Mission, plan_mission
from simulator.boat import BoatLog, Fleet
from simulator.clock import PacedClock
from simulator.errors import SimulatorParameterError
from simulator.guidance import GuidanceParams
from simulator.sensors import SensorParams
from simulator.sonar import SeabedLike, SonarSpec
from simulator.sounder import BoatSounder
from simulator.vehicle import BoatState, VehicleConfig, VehicleCore
from simulator.vehicle.state import Following


class SimFleet:
    """``n_boats`` simulated boats with their MAVLink vehicle cores.

    Parameters
    ----------
    n_boats : int
    origin : GeoOrigin
        Origin of the physics frame, and every boat's origin until a GCS sends one.
    mission : planner.Mission, optional
        When given, every boat starts armed in AUTO on the planned mission: with ``lane_m`` 0
        all on the one path (boat ``k`` ``10·k`` m behind its start on the first leg's line),
        else boat ``k`` on its own copy of it (:meth:`lane_offset`). Without it the boats lie
        disarmed in HOLD at ``(0, −10·k)`` m, heading east.
    lane_m : float
        The lateral distance between the paths of boats that share ``mission`` (m, >= 0): boat
        ``k``'s waypoints are the mission's moved ``k · lane_m`` to the left of its first leg
        (a shift, as the GCS's ``offset_m`` moves a mission: beside each other on legs parallel to
        the first, one behind the other on legs across it), planned and fenced on their own.
        ``oceano sim --lane-spacing`` (10 m by default).
    sysid_base : int
        System id of boat 0; boat ``k`` is ``sysid_base + k``.
    seed : int
    config : VehicleConfig
    guidance : GuidanceParams
    sensors : SensorParams, optional
    datagram : bool
        Whether each ``receive`` holds whole frames (UDP) or a byte stream (serial).
    x0 : ndarray, shape (n_boats, 5), optional
        Initial true states ``[x_m, y_m, v_mps, θ_rad, ω_radps]`` (physics frame), instead
        of the placements above.
    signing_key : bytes, optional
        The fleet's 32-byte MAVLink 2 signing key: every boat then accepts only frames signed
        with it (or with its own key from ``boat_keys``).
    boat_keys : mapping of int to bytes, optional
        Per-boat keys by system id; a boat with one requires its own key, and takes the fleet
        key only for the GCS's broadcasts (``simulator.vehicle.core.BROADCAST_MSGIDS``).
    sign_telemetry : bool
        Boats with a key sign what they send (with their own key if they have one).
    signing_clock : callable, optional
        The boats' UTC, Unix time (s), for their replay windows, lead bound and telemetry
        timestamps (``oceano sim``: :func:`time.time`).
    utc_at_boot_s : float, optional
        Instead, in a simulated-clock run: the Unix time at the fleet's start; each boat's UTC
        is then this plus the simulated time since (see :class:`~simulator.vehicle.VehicleCore`).
    switch_on_s : sequence of float, optional
        When each boat is switched on (s, not before the fleet's start; default: all at the
        start). Until then its vehicle core is off: :meth:`on` is False, and a harness neither
        polls it nor hands it frames (its boat floats, as a boat at its mooring does).
    log : bool
        Keep the true track of every tick (:meth:`truth`); it grows with the run (~1.5 kB a 5 Hz
        tick for 12 boats), so a run of days goes without.
    seabed : SeabedLike, optional
        The sea floor (:mod:`simulator.seabed`); with ``sonar``, every boat carries that
        echosounder (:class:`simulator.sounder.BoatSounder`): its closed cells go to its vehicle
        core's OCEANO_DEPTH_CELLS frames (:meth:`VehicleCore.queue_depth`).
    sonar : SonarSpec, optional
    sounding_log : callable, optional
        ``sounding_log(sysid)`` opens the binary file a boat's full-rate sounding log goes to
        (:class:`simulator.vehicle.soundings.SoundingLog`); None: no logs.
    cell_m : float
        The survey lattice's cell size the boats grid on (m).
    """

    def __init__(
        self,
        n_boats: int,
        origin: GeoOrigin,
        *,
        mission: Mission | None = None,
        sysid_base: int = 1,
        seed: int = 0,
        config: VehicleConfig | None = None,
        guidance: GuidanceParams | None = None,
        sensors: SensorParams | None = None,
        datagram: bool = True,
        x0: np.ndarray | None = None,
        signing_key: bytes | None = None,
        boat_keys: dict[int, bytes] | None = None,
        sign_telemetry: bool = False,
        signing_clock: Callable[[], float] | None = None,
        utc_at_boot_s: float | None = None,
        switch_on_s: Sequence[float] | None = None,
        log: bool = True,
        seabed: SeabedLike | None = None,
        sonar: SonarSpec | None = None,
        sounding_log: Callable[[int], BinaryIO] | None = None,
        cell_m: float = DEFAULT_CELL_M,
        lane_m: float = 0.0,
    ) -> None:
        if not lane_m >= 0:
            raise SimulatorParameterError(f"lane_m = {lane_m!r}: must be >= 0 (m)")
        if n_boats < 1:
            raise SimulatorParameterError(f"n_boats = {n_boats!r}: must be >= 1")
        if switch_on_s is not None and (
            len(switch_on_s) != n_boats or not all(t >= 0 for t in switch_on_s)
        ):
            raise SimulatorParameterError(
                f"switch_on_s = {switch_on_s!r}: need {n_boats} times >= 0 (s)"
            )
        if not (sysid_base >= 1 and sysid_base + n_boats - 1 <= 254):
            raise SimulatorParameterError(
                f"sysid_base = {sysid_base!r} with {n_boats} boats: system ids must stay in 1..254"
            )
        cfg = VehicleConfig() if config is None else config
        self.path = None
        self.paths: list = []  # each boat's planned path (with a mission)
        self.lane_m = float(lane_m)
        start, x0 = x0, np.zeros((n_boats, 5))
        if mission is not None:
            cfg = replace(cfg, limits=mission.limits, spacing_m=mission.spacing_m)
            self.path = plan_mission(mission)
            th = self.path.heading_rad[0]
            self.paths = [self.path] + [
                self._lane_path(mission, self.lane_offset(k, th), sysid_base + k)
                if lane_m
                else self.path
                for k in range(1, n_boats)
            ]
            k = np.arange(n_boats)
            behind = 0.0 if lane_m else 10.0  # one path: the boats in a file along it
            x0[:, 0] = [p.x_m[0] for p in self.paths] - behind * k * np.cos(th)
            x0[:, 1] = [p.y_m[0] for p in self.paths] - behind * k * np.sin(th)
            x0[:, 3] = [p.heading_rad[0] for p in self.paths]
        else:
            x0[:, 1] = -10.0 * np.arange(n_boats)
        if start is not None:
            x0 = np.array(start, dtype=float, ndmin=2)
        self.fleet = Fleet(n_boats, x0=x0, sensors=sensors, guidance=guidance, seed=seed, log=log)
        self.origin = origin
        self.cores: list[VehicleCore] = []
        boat_keys = dict(boat_keys or {})
        for i in range(n_boats):
            sysid = sysid_base + i
            own = boat_keys.get(sysid)
            # A boat's own key signs everything to it; the fleet key then only its broadcasts.
            keys = [own] if own is not None else [signing_key] if signing_key is not None else []
            boot_s = self.fleet.t_s + (float(switch_on_s[i]) if switch_on_s is not None else 0.0)
            core = VehicleCore(
                sysid,
                self.fleet.followers[i],
                origin,
                cfg,
                boot_s=boot_s,
                datagram=datagram,
                signing_keys=keys or None,
                sign_telemetry=sign_telemetry and bool(keys),
                signing_clock=signing_clock,
                broadcast_keys=[signing_key] if own is not None and signing_key is not None else (),
                utc_at_boot_s=utc_at_boot_s,
            )
            self.fleet.followers[i] = core.guidance  # the fleet's loop now runs through the vehicle
            core.state = self._state(i)
            self.cores.append(core)
        # Each boat's echosounder over the seabed (simulator.sounder), with its full-rate log in
        # the file ``sounding_log(sysid)`` opens (the owner's: this module opens nothing).
        self.sounders: list[BoatSounder] = []
        self._unsounded: list[tuple] = []  # ticks stepped, not yet sounded (step(sound=False))
        if sonar is not None and seabed is not None:
            self.sounders = [
                BoatSounder(
                    core.sysid,
                    sonar,
                    seabed,
                    origin,
                    seed=seed,
                    cell_m=cell_m,
                    log_file=None if sounding_log is None else sounding_log(core.sysid),
                )
                for core in self.cores
            ]
        if mission is not None:
            from planner import to_geodetic

            for i, (core, path) in enumerate(zip(self.cores, self.paths)):
                wps = np.asarray(mission.waypoints_xy_m, float) + self.lane_offset(i, th)
                lat, lon = to_geodetic(wps[:, 0], wps[:, 1], origin)
                core.home = core.frame.latlon(core.state.x_m, core.state.y_m)
                core.load_mission_waypoints(lat, lon)
                core.set_armed(True)
                core.follow_planned(path, list(range(1, len(wps) + 1)), wps)

    def lane_offset(self, k: int, heading_rad: float) -> np.ndarray:
        """Boat ``k``'s shift of the shared mission (local ENU, m): ``k · lane_m`` along the left
        normal of a first leg heading ``heading_rad`` (from east, counter-clockwise)."""
        d = k * self.lane_m
        return np.array([-d * np.sin(heading_rad), d * np.cos(heading_rad)])

    @staticmethod
    def _lane_path(mission: Mission, offset: np.ndarray, sysid: int):
        """The mission moved by ``offset`` (m), planned; a shift off the geofence's water is a
        :class:`SimulatorParameterError` naming the boat and the shift."""
        from planner import PlannerError

        moved = replace(mission, waypoints_xy_m=np.asarray(mission.waypoints_xy_m) + offset)
        try:
            return plan_mission(moved)
        except PlannerError as exc:
            raise SimulatorParameterError(
                f"boat {sysid}: its lane, the mission moved {float(np.hypot(*offset)):.0f} m to "
                f"the left of its first leg, cannot be sailed ({exc}); a smaller lane spacing "
                "(lane_m) keeps it on the water"
            ) from None

    @property
    def t_s(self) -> float:
        """Time of the physics (s): the start of the next control tick."""
        return self.fleet.t_s

    def on(self, i: int, t_s: float) -> bool:
        """Whether boat ``i``'s vehicle core is switched on at ``t_s``."""
        return t_s >= self.cores[i].boot_s - 1e-9

    def _state(self, i: int) -> BoatState:
        # The navigation filter has fused the readings of the tick that started one period ago:
        # its estimate is of that time, not of the next tick's start.
        readings = self.fleet.readings
        nav = self.fleet.nav
        return BoatState(
            self.fleet.t_s if readings is None else readings.t_s,
            float(nav.position[i, 0]),
            float(nav.position[i, 1]),
            float(nav.velocity[i, 0]),
            float(nav.velocity[i, 1]),
            float(nav.theta[i]),
            float(nav.omega[i]),
        )

    def step(self, sound: bool = True) -> None:
        """One control tick of the physics; every core observes its boat (and its sounder pings
        the seabed: its closed cells go to the core's depth frames). ``sound`` False keeps the
        tick's poses for :meth:`sound_pending` instead: the sonar is the heavy part of a tick
        (the multibeam's rays over the seabed), and a paced loop sends its frames before it."""
        t0, true = self.fleet.t_s, self.fleet.x.copy()
        readings = self.fleet.step()
        for i, core in enumerate(self.cores):
            core.observe(readings.reading(i), self._state(i))
        if self.sounders:
            nav = self.fleet.nav
            tick = (
                t0,
                self.fleet.t_s,
                true,
                np.array(nav.position, float),
                np.array(nav.velocity, float),
                np.array(nav.theta, float),
                np.sqrt(np.maximum(np.asarray(nav.P)[:, 0, 0], 0.0)),
            )
            self._unsounded.append(tick)
            if sound:
                self.sound_pending()

    def sound_pending(self, between: Callable[[], object] | None = None) -> None:
        """Ping the seabed for the ticks stepped without (:meth:`step`), in their order;
        ``between()`` is called after each boat's sounder (a paced loop sends what fell due)."""
        ticks, self._unsounded = self._unsounded, []
        for tick in ticks:
            self._sound(*tick, between=between)

    def _sound(
        self,
        t0_s: float,
        t1_s: float,
        true: np.ndarray,
        pos: np.ndarray,
        vel: np.ndarray,
        theta: np.ndarray,
        sigma_m: np.ndarray,
        between: Callable[[], object] | None = None,
    ) -> None:
        """Every switched-on boat's sounder over the tick ``[t0_s, t1_s)``: ``true`` the true
        states at its start, the rest the navigation estimate at its end (local ENU: m, m/s,
        rad)."""
        for i, (core, sounder) in enumerate(zip(self.cores, self.sounders)):
            if not self.on(i, t0_s):
                continue
            x, y, v, th, om = (float(a) for a in true[i])
            report = sounder.step(
                t0_s,
                t1_s,
                (x, y, v * np.cos(th), v * np.sin(th), th, om),
                (
                    float(pos[i, 0]),
                    float(pos[i, 1]),
                    float(vel[i, 0]),
                    float(vel[i, 1]),
                    float(theta[i]),
                ),
                core.boot_s,
                float(sigma_m[i]),
            )
            if report is not None:
                core.queue_depth(report, t1_s)
            if between is not None:
                between()

    def finish_soundings(self) -> None:
        """The run's end: every boat's open cells closed and queued, its log flushed."""
        self.sound_pending()
        for core, sounder in zip(self.cores, self.sounders):
            report = sounder.finish(self.fleet.t_s, core.boot_s)
            if report is not None:
                core.queue_depth(report, self.fleet.t_s)

    def advance_to(self, t_s: float, sound: bool = True) -> None:
        """Step the physics until its time reaches ``t_s`` (``sound``: see :meth:`step`)."""
        while self.fleet.t_s < t_s - 1e-9:
            self.step(sound)

    def truth(self, i: int) -> BoatLog:
        """Truth log of boat ``i`` (physics frame)."""
        if self.fleet.log is None:
            raise SimulatorParameterError("the fleet keeps no truth log (log=False)")
        return self.fleet.log.boat(i)

    def truth_arrays(self) -> dict[str, np.ndarray]:
        """Each boat's true track in the local frame of the origin it ended with.

        Keys: ``sysids`` (K,), and per boat ``t_s_<sysid>``, ``x_m_<sysid>``, ``y_m_<sysid>``,
        ``heading_rad_<sysid>``, ``speed_mps_<sysid>`` (T,), ``origin_<sysid>`` (3,) =
        latitude, longitude (deg), altitude (m). ``t_s`` is simulated time since boot.
        """
        out: dict[str, np.ndarray] = {"sysids": np.array([c.sysid for c in self.cores])}
        for i, core in enumerate(self.cores):
            log = self.truth(i)
            s = core.sysid
            out[f"t_s_{s}"] = log.t_s - core.boot_s
            out[f"x_m_{s}"] = log.x_m - core.frame.offset[0]
            out[f"y_m_{s}"] = log.y_m - core.frame.offset[1]
            out[f"heading_rad_{s}"] = log.heading_rad
            out[f"speed_mps_{s}"] = log.speed_mps
            out[f"origin_{s}"] = np.array(
                [core.origin.lat_deg, core.origin.lon_deg, core.origin.alt_m]
            )
        return out

    def write_truth(self, path: str | Path) -> Path:
        """Write :meth:`truth_arrays` as ``.npz``, or as JSON lines (one boat a line) for
        ``.jsonl``."""
        p = Path(path)
        arrays = self.truth_arrays()
        if p.suffix.lower() in (".jsonl", ".json"):
            with p.open("w", encoding="utf-8") as fh:
                for s in arrays["sysids"]:
                    row = {"sysid": int(s)}
                    for name in ("t_s", "x_m", "y_m", "heading_rad", "speed_mps", "origin"):
                        row[name] = [round(float(v), 4) for v in arrays[f"{name}_{s}"]]
                    fh.write(json.dumps(row) + "\n")
        else:
            np.savez_compressed(p, **arrays)
            if p.suffix != ".npz":
                p = p.with_name(p.name + ".npz")
        return p

    def plot(self, out_dir: str | Path) -> list[Path]:
        """:func:`simulator.plots.plot_tracking` for each boat into ``out_dir/boat<sysid>``."""
        from simulator.plots import plot_tracking

        files = []
        for i, core in enumerate(self.cores):
            ref = core.reference_xy
            path = {"x_m": ref[:, 0], "y_m": ref[:, 1]}
            files += plot_tracking(self.truth(i), path, Path(out_dir) / f"boat{core.sysid}")
        return files


def mission_complete(core: VehicleCore) -> bool:
    """Whether the boat has come to the end of what it was sent to do.

    A boat flies either a standard mission (its last item reached: the MISSION_CURRENT flag
    ``core.mission_complete``) or an oceano path from the GCS. The latter never sets that flag:
    the path is the GCS's, and the boat only knows it holds the last window
    (``WINDOW_LAST``) and how far along it is. It counts as complete by the test the GCS makes
    of the boat's PATH_ACK (:attr:`gcs.uplink.PathUplink.finished`): the last window is held
    and the boat is on its final leg, so both ends of the link agree on it.
    """
    if core.active is Following.PATH:
        prog = core.helm.follower.progress
        return (
            core.helm.path_last and prog.last_index >= 0 and prog.current_index >= prog.last_index
        )
    return bool(core.mission_complete)


class BoatLink(Protocol):
    """An opened link as :func:`drive` needs it."""

    @property
    def ready(self) -> bool:
        """False while nobody can be sent to (a listening link that has heard no peer yet)."""

    def send(self, data: bytes, at_s: float) -> object:
        """Send one frame (a datagram, or bytes on a stream) that the boat's transmitter meant to
        start at ``at_s`` (simulated s; before now when the loop came late: a link that stamps
        its datagrams says so, see :mod:`simulator.radio_relay`)."""


#: Most polls of one core in one turn of :func:`drive` while it catches up: a loop that is
#: behind must not spend more on catching up than the turn it is late by (it would only fall
#: further behind).
MAX_CATCH_UP_POLLS = 8


def _catch_up(core: VehicleCore, t_s: float, now_s: float, horizon_s: float) -> list:
    """Poll ``core`` from ``t_s`` (when it asked to be woken) up to ``now_s``: each frame with
    the time its transmitter gave it (``(t, frame)``), as if the loop had come on time."""
    out = []
    for k in range(MAX_CATCH_UP_POLLS):
        if k == MAX_CATCH_UP_POLLS - 1:
            t_s = now_s  # out of polls: the rest leaves at now, as without catching up
        out += [(t_s, f) for f in core.poll(t_s, horizon_s=horizon_s)]
        if t_s >= now_s:
            break
        nxt = core.next_wakeup_s(t_s)
        t_s = now_s if not nxt > t_s else min(nxt, now_s)
    return out


async def drive(
    sim: SimFleet,
    links: Sequence[BoatLink],
    clock: PacedClock,
    stop: asyncio.Event,
    *,
    duration_s: float | None = None,
    max_wait_wall_s: float = 0.01,
    catch_up_wall_s: float = 0.0,
) -> None:
    """Run ``sim`` over opened ``links`` (one per boat, in the order of ``sim.cores``) until
    ``stop`` is set (or ``duration_s`` of simulated time).

    A turn steps the physics to now, then polls every core and sends, and only then pings the
    seabed for the ticks just stepped (:meth:`SimFleet.sound_pending`): the sonar is the heavy
    part of a step, and a frame must not wait behind it; the cores that fall due while it runs
    are polled and sent between its boats. With ``catch_up_wall_s`` a core is polled from the
    time it asked to be woken at (:meth:`VehicleCore.next_wakeup_s`), at most that long ago,
    catching up to now: when the loop came late, each frame leaves with the time its slot gave it
    (``link.send(frame, at_s)``), and the turn's frames go out in that order whichever boat they
    are from; without, every frame leaves at now.

    Parameters
    ----------
    sim : SimFleet
    links : sequence of BoatLink
        Boat ``k`` sends on ``links[k]``; boats that share a medium may share one link.
    clock : PacedClock
        Simulated time; the physics is stepped to it.
    stop : asyncio.Event
    duration_s : float, optional
        Stop when the clock reaches ``clock.now() + duration_s`` at the start.
    max_wait_wall_s : float
        Longest wall-clock pause between two turns of the loop.
    catch_up_wall_s : float
        How far back (wall s) a late turn polls from: a link that stamps its datagrams is
        believed that far (the relay's bound, ``oceano link --stamp-bound``); 0: poll at now.
    """
    t_end = None if duration_s is None else clock.now() + duration_s
    # Frames may leave this much (wall time) before they are due: the loop cannot wake
    # more precisely than the event loop's timers, and a sped-up clock must still fill
    # the channel. Kept small, since an early frame may start before its slot.
    horizon_wall_s = 0.001
    due: list[float | None] = [None] * len(sim.cores)  # when each core asked to be polled
    catch_up_s = catch_up_wall_s * clock.speed

    def send(now: float, only_due: bool) -> None:
        """Poll the cores (``only_due``: those whose due time has come) and send, in time order."""
        sends: list[tuple[float, int, bytes, BoatLink]] = []
        for k, (core, link) in enumerate(zip(sim.cores, links)):
            if not link.ready or (only_due and (due[k] is None or due[k] > now)):
                continue  # nobody to talk to yet (keep the frames queued), or not yet due
            # due >= the last turn's now: a core's polls never go back in time
            t0 = now if due[k] is None else min(max(due[k], now - catch_up_s), now)
            for t, frame in _catch_up(core, t0, now, horizon_wall_s * clock.speed):
                sends.append((t, len(sends), frame, link))
            due[k] = core.next_wakeup_s(now)
        for t, _, frame, link in sorted(sends, key=lambda s: (s[0], s[1])):
            link.send(frame, t)

    def send_due() -> None:
        now = clock.now()
        if any(d is not None and d <= now for d in due):
            send(now, only_due=True)

    while not stop.is_set():
        now = clock.now()
        if t_end is not None and now >= t_end:
            break
        sim.advance_to(now, sound=False)
        send(now, only_due=False)
        # The sonar after the sends, and what falls due while it runs sent between its boats.
        sim.sound_pending(between=send_due)
        wake = min([sim.t_s] + [d for k, d in enumerate(due) if d is not None and links[k].ready])
        delay = min(max(clock.wall_delay_s(wake), 0.0005), max_wait_wall_s)
        try:
            await asyncio.wait_for(stop.wait(), delay)
        except TimeoutError:
            pass


__all__ = ["MAX_CATCH_UP_POLLS", "BoatLink", "SimFleet", "drive", "mission_complete"]
