"""Stock MAVLink boats (ArduPilot Rover, PX4) in the fleet, driven through MAVSDK.

A boat that knows no oceano dialect still reports GLOBAL_POSITION_INT, ATTITUDE and perhaps
SCALED_IMU / HIGHRES_IMU, and still flies a standard mission. This module turns those into
what the rest of the GCS handles: :class:`SampleBuilder` makes a
:class:`~dialect.messages.VesselSample` at each position report (validity bits from what
arrived and how fresh it is), :func:`decimate` picks the planned sub-waypoints worth a
MISSION_ITEM_INT, and :class:`StandardMission` keeps a window of them on the boat ahead of its
progress (MISSION_CURRENT / MISSION_ITEM_REACHED), the way :class:`gcs.uplink.PathUplink`
keeps OCEANO_PATH_WINDOWs. All three are sans-IO. :class:`StandardLink` and
:class:`StandardVessel` are the thin MAVSDK shell, run as tasks in the service's loop.

Decisions where the issue left a choice:

- Sample time is the vehicle's ``time_boot_ms`` of GLOBAL_POSITION_INT, as for oceano boats:
  the estimator then sees the boat's own sampling instants, not the radio's queueing and
  MAVSDK's thread hops. A clock that runs backwards by more than 10 s restarts the estimate.
- Heading and yaw rate come from the ATTITUDE nearest in boot time if within ``fresh_s``,
  else heading from GLOBAL_POSITION_INT ``hdg`` (yaw rate invalid); body accelerations from
  SCALED_IMU(2) or HIGHRES_IMU if as fresh, else invalid. RAW_IMU is ignored (uncalibrated).
- Mission item 0 is home (ArduPilot's convention), items 1.. the window's waypoints. The
  next window starts at the waypoint the boat is heading to, and is uploaded when
  ``refill_items`` or fewer remain ahead; after an upload during a running mission the GCS
  sets item 1 current, so the boat goes on with the same waypoint whatever its firmware does
  with the index on an upload.
"""

from __future__ import annotations

import asyncio
import ctypes
import json
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from dialect.angles import wrap_angle
from dialect.modes import RoverMode
from dialect.messages import Valid, VesselSample
from planner import GeoOrigin, to_geodetic, to_local

from .errors import GcsError

log = logging.getLogger("oceano.gcs.standard")

G = 9.80665
MODE_HOLD, MODE_AUTO = int(RoverMode.HOLD), int(RoverMode.AUTO)
MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_FRAME_GLOBAL_INT = 5
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
MISSION_STATE_COMPLETE = 5
MAV_RESULT_ACCEPTED = 0
#: Message ids of the streams the GCS sets (SET_MESSAGE_INTERVAL takes ids, not names).
STREAM_IDS = {"GLOBAL_POSITION_INT": 33, "ATTITUDE": 30, "VFR_HUD": 74, "GPS_RAW_INT": 24, "SYS_STATUS": 1,
              "MISSION_CURRENT": 42, "SCALED_IMU": 26, "HIGHRES_IMU": 105}


class StandardError(GcsError, RuntimeError):
    """A standard boat refused or failed a request (command, mission upload); says which and why."""


class StandardTimeout(StandardError, TimeoutError):
    """A standard boat did not answer within the link-scaled timeout."""


# ------------------------------------------------------------------------------ samples
@dataclass
class _Stamped:
    t_ms: int
    values: tuple[float, ...]


class SampleBuilder:
    """Standard telemetry of one vehicle → :class:`VesselSample`, one per position report.

    Parameters
    ----------
    origin : GeoOrigin
        The fleet's origin: positions come out in its local ENU frame (m).
    fresh_s : float
        ATTITUDE and IMU readings further than this (s of boot time) from the position report
        are not used.
    """

    def __init__(self, origin: GeoOrigin, fresh_s: float = 0.5) -> None:
        self.origin = origin
        self.fresh_ms = int(round(fresh_s * 1000))
        self._att: _Stamped | None = None
        self._imu: _Stamped | None = None
        self.counts = {"positions": 0, "attitude_used": 0, "imu_used": 0, "hdg_used": 0}

    def on_message(self, name: str, f: dict) -> VesselSample | None:
        """Take one message (its name and fields, as pymavlink or MAVSDK's JSON give them)."""
        if name == "ATTITUDE":
            self._att = _Stamped(int(f["time_boot_ms"]), (float(f["yaw"]), float(f["yawspeed"])))
        elif name in ("SCALED_IMU", "SCALED_IMU2"):
            # mG, body FRD: forward stays, right becomes left (our body frame is x fwd, y port).
            self._imu = _Stamped(int(f["time_boot_ms"]), (float(f["xacc"]) * G / 1000, -float(f["yacc"]) * G / 1000))
        elif name == "HIGHRES_IMU":
            self._imu = _Stamped(int(f["time_usec"]) // 1000, (float(f["xacc"]), -float(f["yacc"])))
        elif name == "GLOBAL_POSITION_INT":
            return self._sample(f)
        return None

    def _fresh(self, s: _Stamped | None, t_ms: int) -> bool:
        return s is not None and abs(s.t_ms - t_ms) <= self.fresh_ms

    def _sample(self, f: dict) -> VesselSample:
        t_ms = int(f["time_boot_ms"])
        lat, lon = int(f["lat"]) * 1e-7, int(f["lon"]) * 1e-7
        vals = [math.nan] * 8
        if not (lat == 0 and lon == 0):  # 0, 0 is "no fix" to ArduPilot and PX4
            x, y = to_local(lat, lon, self.origin)
            vals[0], vals[1] = float(x), float(y)
        vals[2], vals[3] = int(f["vy"]) / 100.0, int(f["vx"]) / 100.0  # NED north/east → ENU east/north
        if self._fresh(self._att, t_ms):
            yaw, yawspeed = self._att.values
            vals[6] = wrap_angle(math.pi / 2 - yaw)
            vals[7] = -yawspeed
            self.counts["attitude_used"] += 1
        elif int(f.get("hdg", 65535)) != 65535:
            vals[6] = wrap_angle(math.pi / 2 - math.radians(int(f["hdg"]) / 100.0))
            self.counts["hdg_used"] += 1
        if self._fresh(self._imu, t_ms):
            vals[4], vals[5] = self._imu.values
            self.counts["imu_used"] += 1
        self.counts["positions"] += 1
        return VesselSample.from_readings(t_ms, vals, Valid.ALL)



# ------------------------------------------------------------------------------ missions
def decimate(xy_m: np.ndarray, every: int = 10, max_turn_rad: float = 0.35) -> np.ndarray:
    """Indices of the sub-waypoints that become mission items.

    Every ``every``-th point on a straight, and wherever the course has turned by more than
    ``max_turn_rad`` since the last kept point (so turns keep their shape); first and last
    always.

    Parameters
    ----------
    xy_m : ndarray, (M, 2)
        Sub-waypoints, local ENU (m).

    Returns
    -------
    ndarray of int, (K,)
        Increasing indices into ``xy_m``.
    """
    xy = np.asarray(xy_m, float)
    if xy.ndim != 2 or xy.shape[1] != 2 or len(xy) == 0:
        raise StandardError(f"decimate: xy_m must have shape (M, 2) with M >= 1, got {xy.shape}")
    if every < 1:
        raise StandardError(f"decimate: every={every}: must be >= 1")
    n = len(xy)
    if n <= 2:
        return np.arange(n)
    d = np.diff(xy, axis=0)
    course = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))  # course of the leg leaving point i
    keep = [0]
    for i in range(1, n - 1):
        last = keep[-1]
        if i - last >= every or abs(course[i] - course[last]) > max_turn_rad:
            keep.append(i)
    keep.append(n - 1)
    return np.asarray(keep)


@dataclass(frozen=True)
class Upload:
    """One window of mission items: ``waypoints[k]`` is item ``k + 1`` (item 0 is home)."""

    first_k: int  # index into the mission's waypoint list of item 1
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    speed_mps: np.ndarray
    last: bool  # the final window of the mission

    def __len__(self) -> int:
        return len(self.lat_deg)


class StandardMission:
    """A planned path flown as standard missions in windows (sans-IO).

    Exposes what the core's payloads read from an oceano :class:`~gcs.uplink.PathUplink`:
    ``path_id``, ``points``, ``total``, ``current_index``, ``held_first``, ``held_end``,
    ``finished``, ``windows_sent``, ``windows_acked``, ``retries_total``, ``failures``,
    ``last_ack_delay_s``.

    Parameters
    ----------
    sysid, path_id : int
    points : ndarray, (M, 3)
        Sub-waypoints: x, y (local ENU, m), speed (m/s).
    origin : GeoOrigin
        Of the local frame.
    window_items : int
        Waypoints per upload (plus item 0, home).
    refill_items : int
        Upload the next window when this many waypoints or fewer remain ahead of the boat.
    every, max_turn_rad :
        Decimation (:func:`decimate`).
    retry_s : float
        After a failed upload, wait this long (GCS clock) before the next attempt.
    """

    def __init__(self, sysid: int, path_id: int, points: np.ndarray, origin: GeoOrigin, *, window_items: int = 8,
                 refill_items: int = 2, every: int = 10, max_turn_rad: float = 0.35, retry_s: float = 5.0) -> None:
        pts = np.asarray(points, float)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 1:
            raise StandardError(f"vessel {sysid}: path {path_id} needs points of shape (M, 3), got {pts.shape}")
        if not 1 <= refill_items < window_items:
            raise StandardError(f"window_items={window_items}, refill_items={refill_items}: "
                                "need 1 <= refill_items < window_items")
        self.sysid, self.path_id, self.points = sysid, path_id, pts
        self.keep = decimate(pts[:, :2], every, max_turn_rad)
        lat, lon = to_geodetic(pts[self.keep, 0], pts[self.keep, 1], origin)
        self.lat_deg, self.lon_deg = np.atleast_1d(np.asarray(lat)), np.atleast_1d(np.asarray(lon))
        self.window_items, self.refill_items, self.retry_s = window_items, refill_items, retry_s
        self.window: Upload | None = None  # on the boat
        self.uploading: Upload | None = None
        self.current_k = 0  # waypoint (index into keep) the boat is heading to
        self.done = False
        # After a new window, reports of the old one may still arrive; the old one's carry a seq
        # at least this (where the boat was when the upload began), the new one's start at 1.
        self._resync_below = 0
        # A window whose upload failed for want of an answer (the MISSION_ACK may be the frame
        # that was lost), and the seq the boat headed to in the old window when it began:
        # while the boat holds the old window it never reports a lower one.
        self._unconfirmed: tuple[Upload, int] | None = None
        self._retry_at = -math.inf
        self._upload_started = 0.0
        self.held_first = 0
        self.windows_sent = self.windows_acked = self.retries_total = self.failures = 0
        self.acks_inferred = 0  # failed uploads the boat's reports showed it had taken
        self.last_ack_delay_s: float | None = None
        self.items_sent = 0

    # -- the PathUplink face
    @property
    def total(self) -> int:
        return len(self.points)

    @property
    def current_index(self) -> int:
        return self.total - 1 if self.done else int(self.keep[max(self.current_k - 1, 0)])

    @property
    def held_end(self) -> int:
        if self.window is None:
            return 0
        return int(self.keep[self.window.first_k + len(self.window) - 1]) + 1

    @property
    def finished(self) -> bool:
        return self.done

    @property
    def waypoints(self) -> int:
        return len(self.keep)

    # -- uploads
    def next_upload(self, now_s: float) -> Upload | None:
        """The window to upload now, if one is due (then :meth:`on_uploaded` must follow)."""
        if self.done or self.uploading is not None or now_s < self._retry_at:
            return None
        w = self.window
        if w is not None:
            end = w.first_k + len(w)
            if w.last or end - self.current_k > self.refill_items:
                return None
        self._unconfirmed = None
        first = self.current_k
        end = min(first + self.window_items, len(self.keep))
        sl = slice(first, end)
        self.uploading = Upload(first, self.lat_deg[sl], self.lon_deg[sl], self.points[self.keep[sl], 2],
                                end == len(self.keep))
        self._upload_started = now_s
        self.windows_sent += 1
        self.items_sent += len(self.uploading) + 1
        return self.uploading

    def on_uploaded(self, ok: bool, now_s: float) -> None:
        """The upload :meth:`next_upload` gave finished (``ok``: MISSION_ACK accepted)."""
        up, self.uploading = self.uploading, None
        if up is None:
            return
        if not ok:
            self.failures += 1
            self.retries_total += 1
            self._retry_at = now_s + self.retry_s
            if self.window is not None and up.first_k > self.window.first_k:
                self._unconfirmed = (up, self._seq_at(up))
            return
        self.last_ack_delay_s = now_s - self._upload_started
        self._take(up)

    def _seq_at(self, up: Upload) -> int:
        """The seq the boat heads to in the window it holds when ``up`` (which starts there) begins."""
        return max(2, up.first_k - self.window.first_k + 1)

    def _take(self, up: Upload) -> None:
        self._resync_below = 0 if self.window is None else self._seq_at(up)
        self.window = up
        self.windows_acked += 1

    def _confirm(self, seq: int, reached: bool) -> None:
        """Take the unconfirmed window if a report of ``seq`` can only be of it (``reached``:
        a MISSION_ITEM_REACHED, whose item before the upload is one below the threshold).

        A MISSION_ACK lost on the way back fails the upload at the GCS (MAVSDK waits for it and
        gives up) while the boat flies the new window. Its reports then start again at item 1,
        below anything the old window could report: from the first of them the GCS reads
        progress in the window the boat really holds, and plans the next one from there.
        """
        if self._unconfirmed is None or self.uploading is not None:
            return
        up, below = self._unconfirmed
        if not 1 <= seq < below - reached:
            return
        self._unconfirmed = None
        self._retry_at = -math.inf
        self.acks_inferred += 1
        self._take(up)
        self._resync_below = 0  # this report is of the new window

    def _trusted(self, seq: int) -> bool:
        if not self._resync_below:
            return True
        if seq >= self._resync_below:
            return False
        self._resync_below = 0
        return True

    # -- progress
    def on_current(self, seq: int, mission_state: int | None = None) -> bool:
        """MISSION_CURRENT: the boat heads to item ``seq`` of the window it holds; True on a change."""
        self._confirm(seq, reached=False)
        w = self.window
        if w is None or self.uploading is not None or not self._trusted(seq):
            return False  # the seq may be of the old or the new window
        before = (self.current_k, self.done)
        if mission_state == MISSION_STATE_COMPLETE and w.last:
            self.done = True
        elif 1 <= seq <= len(w):
            self.current_k = max(self.current_k, w.first_k + seq - 1)
        return (self.current_k, self.done) != before

    def on_reached(self, seq: int) -> bool:
        """MISSION_ITEM_REACHED of item ``seq``; True on a change."""
        self._confirm(seq, reached=True)
        w = self.window
        if w is None or self.uploading is not None or not 1 <= seq <= len(w) or not self._trusted(seq):
            return False
        before = (self.current_k, self.done)
        self.current_k = max(self.current_k, w.first_k + seq)
        if w.last and seq == len(w):
            self.done = True
        return (self.current_k, self.done) != before


def mission_items(up: Upload, home: tuple[float, float]) -> list[tuple]:
    """MISSION_ITEM_INT fields ``(seq, frame, command, current, autocontinue, p1..p4, x, y, z)`` of a window."""
    items = [(0, MAV_FRAME_GLOBAL_INT, MAV_CMD_NAV_WAYPOINT, 0, 1, 0.0, 0.0, 0.0, math.nan,
              int(round(home[0] * 1e7)), int(round(home[1] * 1e7)), 0.0)]
    for k in range(len(up)):
        # param2 is the acceptance radius (m); ArduPilot uses WP_RADIUS when it is 0.
        items.append((k + 1, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, MAV_CMD_NAV_WAYPOINT, 1 if k == 0 else 0, 1, 0.0,
                      2.0, 0.0, math.nan, int(round(up.lat_deg[k] * 1e7)), int(round(up.lon_deg[k] * 1e7)), 0.0))
    return items


def link_timeout_s(items: int, bytes_per_s: float = 960.0, base_s: float = 1.5, per_item_s: float = 0.25,
                   retries: int = 5) -> float:
    """Wall time to allow for an exchange of ``items`` mission items over a slow link.

    The MAVLink mission protocol's 1.5 s acknowledgement and 250 ms per item, each stretched
    by the round trip's airtime (a MISSION_REQUEST_INT and a MISSION_ITEM_INT, ~65 bytes),
    times the retries the protocol allows.
    """
    air = 65.0 / bytes_per_s
    return (base_s + items * (per_item_s + air)) * (1 + retries) / 2


#: MAVSDK's own wait for each answer in a transfer or command (wall seconds).
MAVSDK_DEFAULT_TIMEOUT_S = 0.5


def transfer_timeout_s(time_scale: float = 1.0, base_s: float = 1.5) -> float:
    """Wall seconds MAVSDK should wait for each answer of a mission transfer or command.

    The MAVLink mission protocol's 1.5 s, divided by ``time_scale`` (simulated seconds per
    wall second: a sped-up link's airtime and slots pass that much faster), never below
    MAVSDK's own 0.5 s. A real 9.6 kbps radio, whose boat answers in its slot of a 1 s cycle,
    gets 1.5 s; the demo at 10x keeps MAVSDK's 0.5 s.
    """
    if not time_scale > 0:
        raise StandardError(f"time_scale={time_scale!r}: must be > 0")
    return max(MAVSDK_DEFAULT_TIMEOUT_S, base_s / time_scale)


def set_transfer_timeout(sdk, seconds: float) -> bool:
    """Set MAVSDK's answer timeout (``Mavsdk::set_timeout_s``) on a ``mavsdk.asyncio.Mavsdk``.

    The C library exports ``mavsdk_set_timeout_s(mavsdk_t, double)``; the Python binding
    (4.x) does not wrap it, so it is called on the binding's own library and handle. Returns
    False (MAVSDK keeps its default) when the binding does not have them.
    """
    core = getattr(sdk, "_mavsdk", sdk)
    lib, handle = getattr(core, "_lib", None), getattr(core, "_handle", None)
    setter = getattr(lib, "mavsdk_set_timeout_s", None)
    if setter is None or not handle:
        return False
    setter.argtypes = [ctypes.c_void_p, ctypes.c_double]
    setter.restype = None
    setter(handle, float(seconds))
    return True


# ------------------------------------------------------------------------------ MAVSDK shell
def mavsdk_url(url: str) -> str:
    """``udpin:HOST:PORT`` (pymavlink style) → ``udpin://HOST:PORT`` (MAVSDK); serial too."""
    if "://" in url:
        return url
    scheme, _, rest = url.partition(":")
    if scheme == "serial":
        dev, _, baud = rest.rpartition(":")
        return f"serial://{dev}:{baud}"
    return f"{scheme}://{rest}"


@dataclass
class StandardOp:
    """An operator request for a standard vessel: ``arm``, ``mode`` (arg: custom mode)."""

    what: str
    arg: int = 0


@dataclass
class VesselIO:
    """What the shell needs from the service for one vessel (callbacks on the loop's thread)."""

    samples: Callable[[int, list[VesselSample], dict], None]  # sysid, samples, heartbeat info
    mission: Callable[[int], StandardMission | None]
    progress: Callable[[int], None]
    notice: Callable[[str, str, int], None]  # level, text, sysid
    clock: Callable[[], float]
    origin: GeoOrigin
    rates_hz: tuple[tuple[str, float], ...]
    bytes_per_s: float = 960.0
    ops: dict[int, asyncio.Queue] = field(default_factory=dict)
    timeout_s: float = 1.5  # MAVSDK's wait for each answer (wall s): transfer_timeout_s()
    raw_fix: Callable[[int, float, float, float], None] | None = None  # sysid, t_s, x_m, y_m (GPS_RAW_INT)


class StandardVessel:
    """One MAVSDK system: telemetry in, rates, mission windows and commands out."""

    def __init__(self, system, sysid: int, io: VesselIO) -> None:
        from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync
        from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync

        self.system, self.sysid, self.io = system, sysid, io
        self.direct = MavlinkDirectAsync(system)
        self.mission = MissionRawAsync(system)
        self.builder = SampleBuilder(io.origin)
        self.heartbeat: dict = {}
        self.ops: asyncio.Queue = io.ops.setdefault(sysid, asyncio.Queue())
        self.ready = asyncio.Event()  # the first mission window is on the boat
        self.stats = {"messages": 0, "uploads": 0, "upload_failures": 0, "commands": 0, "command_failures": 0}

    async def run(self) -> None:
        tasks = [asyncio.ensure_future(c) for c in (self._telemetry(), self._rates(), self._missions(),
                                                      self._commands())]
        try:
            await asyncio.gather(*tasks)
        finally:
            for t in tasks:
                t.cancel()

    async def _telemetry(self) -> None:
        from mavsdk.asyncio.plugins.mavlink_direct import MavlinkMessage  # noqa: F401 (API check)

        # One subscription to everything keeps the messages in their order on the link (a
        # MISSION_CURRENT before the MISSION_ACK of a new window stays before it).
        async for msg in self.direct.subscribe_message(""):
            if msg.system_id != self.sysid:
                continue
            self.stats["messages"] += 1
            name = msg.message_name
            try:
                f = json.loads(msg.fields_json)
            except json.JSONDecodeError:
                continue
            try:
                self._on_message(name, f)
            except (KeyError, ValueError, TypeError) as exc:
                self.io.notice("warning", f"vessel {self.sysid}: bad {name}: {exc}", self.sysid)

    def _on_message(self, name: str, f: dict) -> None:
        if name == "HEARTBEAT":
            self.heartbeat = {"mode": int(f["custom_mode"]), "armed": bool(int(f["base_mode"]) & 128),
                              "system_status": int(f["system_status"]), "mav_type": int(f["type"])}
            self.io.samples(self.sysid, [], self.heartbeat)
            return
        m = self.io.mission(self.sysid)
        if name == "MISSION_CURRENT" and m is not None:
            if m.on_current(int(f["seq"]), int(f["mission_state"]) if "mission_state" in f else None):
                self.io.progress(self.sysid)
            return
        if name == "MISSION_ITEM_REACHED" and m is not None:
            if m.on_reached(int(f["seq"])):
                self.io.progress(self.sysid)
            return
        if name == "STATUSTEXT":
            self.io.notice("info", f"vessel {self.sysid}: {f.get('text', '')}", self.sysid)
            return
        if name == "GPS_RAW_INT" and self.io.raw_fix is not None and int(f.get("fix_type", 0)) >= 2:
            x, y = to_local(int(f["lat"]) * 1e-7, int(f["lon"]) * 1e-7, self.io.origin)
            self.io.raw_fix(self.sysid, int(f["time_usec"]) * 1e-6, float(x), float(y))
            return
        sample = self.builder.on_message(name, f)
        if sample is not None:
            self.io.samples(self.sysid, [sample], self.heartbeat)

    async def command_long(self, command: int, *params: float, timeout_s: float | None = None,
                           attempts: int = 3) -> None:
        """:meth:`command_once`, again after a timeout (MAVSDK's own retries are few and short)."""
        for k in range(attempts):
            try:
                return await self.command_once(command, *params, timeout_s=timeout_s)
            except StandardTimeout:
                if k == attempts - 1:
                    raise
            except StandardError as exc:
                if "TIMEOUT" not in str(exc) or k == attempts - 1:
                    raise

    async def command_once(self, command: int, *params: float, timeout_s: float | None = None) -> None:
        """COMMAND_LONG through MAVSDK (retried by MAVSDK); raises :class:`StandardError` unless accepted."""
        from mavsdk.asyncio.plugins.mavlink_direct import MavlinkMessage
        from mavsdk.exceptions import MavsdkError

        p = list(params) + [0.0] * (7 - len(params))
        fields = {"target_system": self.sysid, "target_component": 1, "command": command, "confirmation": 0,
                  **{f"param{i + 1}": float(v) for i, v in enumerate(p)}}
        msg = MavlinkMessage("COMMAND_LONG", 0, 0, self.sysid, 1, json.dumps(fields))
        self.stats["commands"] += 1
        timeout = timeout_s or link_timeout_s(1, self.io.bytes_per_s)
        try:
            ack = await asyncio.wait_for(self.direct.send_command(msg), timeout)
        except asyncio.TimeoutError:
            self.stats["command_failures"] += 1
            raise StandardTimeout(f"vessel {self.sysid}: command {command} unanswered after {timeout:.1f} s") from None
        except MavsdkError as exc:
            self.stats["command_failures"] += 1
            raise StandardError(f"vessel {self.sysid}: command {command}: {exc}") from exc
        result = json.loads(ack.fields_json).get("result", -1) if ack.fields_json else -1
        if result != MAV_RESULT_ACCEPTED:
            self.stats["command_failures"] += 1
            raise StandardError(f"vessel {self.sysid}: command {command} refused (MAV_RESULT {result})")

    async def _rates(self) -> None:
        for name, hz in self.io.rates_hz:
            interval_us = -1 if hz <= 0 else int(round(1e6 / hz))
            try:
                await self.command_long(MAV_CMD_SET_MESSAGE_INTERVAL, STREAM_IDS[name], interval_us)
            except StandardError as exc:  # a boat may refuse a stream it does not have: fusion copes
                self.io.notice("warning", f"{exc} (SET_MESSAGE_INTERVAL {name} {hz:g} Hz)", self.sysid)

    async def _missions(self) -> None:
        from mavsdk.asyncio.plugins.mission_raw import MissionItem
        from mavsdk.exceptions import MavsdkError

        while True:
            await asyncio.sleep(0.1)
            m = self.io.mission(self.sysid)
            if m is None:
                continue
            up = m.next_upload(self.io.clock())
            if up is None:
                continue
            home = (float(m.lat_deg[0]), float(m.lon_deg[0]))
            items = [MissionItem(*it, 0) for it in mission_items(up, home)]
            timeout = link_timeout_s(len(items), self.io.bytes_per_s)
            ok = False
            self.stats["uploads"] += 1
            try:
                await asyncio.wait_for(self.mission.upload_mission(items), timeout)
                ok = True
                if m.windows_acked >= 1 and self.heartbeat.get("mode") == MODE_AUTO:
                    await asyncio.wait_for(self.mission.set_current_mission_item(1), timeout)
            except asyncio.TimeoutError:
                self.io.notice("warning", f"vessel {self.sysid}: mission window {up.first_k}+{len(up)} "
                                          f"unacknowledged after {timeout:.1f} s", self.sysid)
            except MavsdkError as exc:
                self.io.notice("warning", f"vessel {self.sysid}: mission window {up.first_k}+{len(up)}: {exc}",
                               self.sysid)
            if not ok:
                self.stats["upload_failures"] += 1
            m.on_uploaded(ok, self.io.clock())
            if ok:
                self.ready.set()
                self.io.progress(self.sysid)

    async def _commands(self) -> None:
        while True:
            op: StandardOp = await self.ops.get()
            try:
                if op.what == "arm":
                    await self.command_long(MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
                elif op.what == "mode":
                    if op.arg == MODE_AUTO and self.io.mission(self.sysid) is not None:
                        # AUTO without a mission on board is refused: wait for the first window.
                        await self.ready.wait()
                    await self.command_long(MAV_CMD_DO_SET_MODE, 1.0, float(op.arg))
                else:
                    raise StandardError(f"vessel {self.sysid}: unknown operation {op.what!r}")
            except StandardError as exc:
                self.io.notice("warning", str(exc), self.sysid)


class StandardLink:
    """One MAVSDK instance on one link URL; a :class:`StandardVessel` per autopilot it finds."""

    def __init__(self, name: str, url: str, io: VesselIO, poll_s: float = 0.5) -> None:
        self.name, self.url, self.io, self.poll_s = name, url, io, poll_s
        self.vessels: dict[int, StandardVessel] = {}
        self._tasks: list[asyncio.Task] = []
        self._sdk = None

    async def run(self) -> None:
        from mavsdk.asyncio import ComponentType, Configuration, Mavsdk

        config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        self._sdk = Mavsdk(config)
        if not set_transfer_timeout(self._sdk, self.io.timeout_s):
            log.warning("link %s: this MAVSDK binding cannot set its timeout; it waits %.1f s for each "
                        "answer", self.name, MAVSDK_DEFAULT_TIMEOUT_S)
        try:
            await self._sdk.add_any_connection(mavsdk_url(self.url))
            log.info("link %s: MAVSDK on %s", self.name, mavsdk_url(self.url))
            while True:
                for system in await self._sdk.get_systems():
                    if not await system.has_autopilot():
                        continue
                    sysid = await system.get_system_id()
                    if sysid in self.vessels:
                        continue
                    v = StandardVessel(system, sysid, self.io)
                    self.vessels[sysid] = v
                    self._tasks.append(asyncio.ensure_future(self._run_vessel(v)))
                await asyncio.sleep(self.poll_s)
        finally:
            self.close()

    async def _run_vessel(self, v: StandardVessel) -> None:
        try:
            await v.run()
        except asyncio.CancelledError:
            raise
        except Exception:
            log.exception("standard vessel %d failed", v.sysid)

    def close(self) -> None:
        for t in self._tasks:
            t.cancel()
        self._tasks.clear()
        if self._sdk is not None:
            self._sdk.destroy()
            self._sdk = None


__all__ = ["SampleBuilder", "StandardError", "StandardLink", "StandardMission", "StandardOp", "StandardTimeout",
           "StandardVessel", "Upload", "VesselIO", "decimate", "link_timeout_s", "mavsdk_url", "mission_items",
           "set_transfer_timeout", "transfer_timeout_s"]
