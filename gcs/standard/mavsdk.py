"""The MAVSDK shell of the stock-boat support: one MAVSDK instance per link, a task per boat.

:class:`StandardLink` finds the autopilots on a link URL and runs a :class:`StandardVessel`
for each in the service's loop: telemetry in (through :class:`~gcs.standard.samples.SampleBuilder`),
stream rates, mission windows (from :class:`~gcs.standard.mission.StandardMission`) and operator
commands out. :class:`VesselIO` is what it needs of the service. The timeouts are the MAVLink
mission protocol's, stretched by the slow link (:func:`link_timeout_s`) and by a sped-up
simulation (:func:`transfer_timeout_s`). All the protocol's decisions live in the sans-IO
modules; this one only awaits.
"""

from __future__ import annotations

import asyncio
import ctypes
import json
import logging
from collections.abc import Callable
from dataclasses import dataclass, field

from dialect.messages import VesselSample
from dialect.modes import RoverMode
from dialect.units import BYTES_PER_S, e7_to_deg
from gcs.link.urls import parse_url
from planner import GeoOrigin, to_local

from .errors import StandardError, StandardTimeout
from .mission import StandardMission, mission_items
from .samples import SampleBuilder

log = logging.getLogger("oceano.gcs.standard")

MODE_HOLD, MODE_AUTO = int(RoverMode.HOLD), int(RoverMode.AUTO)
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_RESULT_ACCEPTED = 0
#: Message ids of the streams the GCS sets (SET_MESSAGE_INTERVAL takes ids, not names).
STREAM_IDS = {
    "GLOBAL_POSITION_INT": 33,
    "ATTITUDE": 30,
    "VFR_HUD": 74,
    "GPS_RAW_INT": 24,
    "SYS_STATUS": 1,
    "MISSION_CURRENT": 42,
    "SCALED_IMU": 26,
    "HIGHRES_IMU": 105,
}


def link_timeout_s(
    items: int,
    bytes_per_s: float = BYTES_PER_S,
    base_s: float = 1.5,
    per_item_s: float = 0.25,
    retries: int = 5,
) -> float:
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


def mavsdk_url(url: str) -> str:
    """``udpin:HOST:PORT`` (pymavlink style) → ``udpin://HOST:PORT`` (MAVSDK); serial too."""
    if "://" in url:
        return url
    link = parse_url(url)
    if link.scheme == "serial":
        return f"serial://{link.device}:{link.baud}"
    return f"{link.scheme}://{link.host}:{link.port}"


@dataclass
class StandardOp:
    """An operator request for a standard vessel: ``arm``, ``disarm``, ``mode`` (arg: custom
    mode)."""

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
    bytes_per_s: float = BYTES_PER_S
    ops: dict[int, asyncio.Queue] = field(default_factory=dict)
    timeout_s: float = 1.5  # MAVSDK's wait for each answer (wall s): transfer_timeout_s()
    raw_fix: Callable[[int, float, float, float], None] | None = (
        None  # sysid, t_s, x_m, y_m (GPS_RAW_INT)
    )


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
        self.stats = {
            "messages": 0,
            "uploads": 0,
            "upload_failures": 0,
            "commands": 0,
            "command_failures": 0,
        }

    async def run(self) -> None:
        tasks = [
            asyncio.ensure_future(c)
            for c in (self._telemetry(), self._rates(), self._missions(), self._commands())
        ]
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
            self.heartbeat = {
                "mode": int(f["custom_mode"]),
                "armed": bool(int(f["base_mode"]) & 128),
                "system_status": int(f["system_status"]),
                "mav_type": int(f["type"]),
            }
            self.io.samples(self.sysid, [], self.heartbeat)
            return
        m = self.io.mission(self.sysid)
        if name == "MISSION_CURRENT" and m is not None:
            if m.on_current(
                int(f["seq"]), int(f["mission_state"]) if "mission_state" in f else None
            ):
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
            x, y = to_local(e7_to_deg(int(f["lat"])), e7_to_deg(int(f["lon"])), self.io.origin)
            self.io.raw_fix(self.sysid, int(f["time_usec"]) * 1e-6, float(x), float(y))
            return
        sample = self.builder.on_message(name, f)
        if sample is not None:
            self.io.samples(self.sysid, [sample], self.heartbeat)

    async def command_long(
        self, command: int, *params: float, timeout_s: float | None = None, attempts: int = 3
    ) -> None:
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

    async def command_once(
        self, command: int, *params: float, timeout_s: float | None = None
    ) -> None:
        """COMMAND_LONG through MAVSDK (retried by MAVSDK); raises :class:`StandardError` unless
        accepted."""
        from mavsdk.asyncio.plugins.mavlink_direct import MavlinkMessage
        from mavsdk.exceptions import MavsdkError

        p = list(params) + [0.0] * (7 - len(params))
        fields = {
            "target_system": self.sysid,
            "target_component": 1,
            "command": command,
            "confirmation": 0,
            **{f"param{i + 1}": float(v) for i, v in enumerate(p)},
        }
        msg = MavlinkMessage("COMMAND_LONG", 0, 0, self.sysid, 1, json.dumps(fields))
        self.stats["commands"] += 1
        timeout = timeout_s or link_timeout_s(1, self.io.bytes_per_s)
        try:
            ack = await asyncio.wait_for(self.direct.send_command(msg), timeout)
        except TimeoutError:
            self.stats["command_failures"] += 1
            raise StandardTimeout(
                f"vessel {self.sysid}: command {command} unanswered after {timeout:.1f} s"
            ) from None
        except MavsdkError as exc:
            self.stats["command_failures"] += 1
            raise StandardError(f"vessel {self.sysid}: command {command}: {exc}") from exc
        result = json.loads(ack.fields_json).get("result", -1) if ack.fields_json else -1
        if result != MAV_RESULT_ACCEPTED:
            self.stats["command_failures"] += 1
            raise StandardError(
                f"vessel {self.sysid}: command {command} refused (MAV_RESULT {result})"
            )

    async def _rates(self) -> None:
        for name, hz in self.io.rates_hz:
            interval_us = -1 if hz <= 0 else int(round(1e6 / hz))
            try:
                await self.command_long(MAV_CMD_SET_MESSAGE_INTERVAL, STREAM_IDS[name], interval_us)
            except (
                StandardError
            ) as exc:  # a boat may refuse a stream it does not have: fusion copes
                self.io.notice(
                    "warning", f"{exc} (SET_MESSAGE_INTERVAL {name} {hz:g} Hz)", self.sysid
                )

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
            except TimeoutError:
                self.io.notice(
                    "warning",
                    f"vessel {self.sysid}: mission window {up.first_k}+{len(up)} "
                    f"unacknowledged after {timeout:.1f} s",
                    self.sysid,
                )
            except MavsdkError as exc:
                self.io.notice(
                    "warning",
                    f"vessel {self.sysid}: mission window {up.first_k}+{len(up)}: {exc}",
                    self.sysid,
                )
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
                elif op.what == "disarm":
                    await self.command_long(MAV_CMD_COMPONENT_ARM_DISARM, 0.0)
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
            log.warning(
                "link %s: this MAVSDK binding cannot set its timeout; it waits %.1f s for each "
                "answer",
                self.name,
                MAVSDK_DEFAULT_TIMEOUT_S,
            )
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
