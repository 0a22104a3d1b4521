"""The GCS as a MAVLink vehicle for every vessel it fuses: a sans-IO proxy core.

Ground stations (QGroundControl, MAVProxy, MAVSDK) connect to one endpoint and see each vessel
of a network as an ArduPilot Rover boat with its own system id. :class:`ProxyCore` takes the
bytes a client sent (:meth:`~ProxyCore.receive`) and the time (:meth:`~ProxyCore.tick`) and
returns :class:`Datagram` values for the shell to send; it never opens a socket or reads a
clock. It keeps, per client, its parser, its telemetry rates (:mod:`gcs.proxy.streams`) and an
encoder per vessel (so each client sees gap-free sequence numbers), and per vessel a
:class:`ClientMission`: the mission as uploaded (the protocol is the SITL boat's own
:class:`simulator.vehicle.missions.MissionServer`) and where its waypoints fall on the planned
path.

What a client asks is answered in three ways. Telemetry, parameters, the home position,
TIMESYNC, PING, PROTOCOL_VERSION, MAVFTP (a prompt NAK: not supported), fence and rally lists
(empty) are answered by the GCS from what it knows. Commands that change a vessel
(:mod:`gcs.proxy.commands`) become operator verbs run through the fleet (the same validated path
as the Zenoh ``command`` queryable): a refused verb is DENIED at once; an accepted one is
answered at once, in the way each stock client keeps waiting on (MAVSDK's
``mavlink_command_sender.cpp`` and QGroundControl's ``MavCommandQueue.cc`` were read for it):

* Arming, DO_REPOSITION, RTL: IN_PROGRESS at once, again every :data:`PROGRESS_EVERY_S` of
  wall time and to every retry, then the final result: the boat's own COMMAND_ACK as the radio
  brought it back, or FAILED with a STATUSTEXT saying why (the uplink's retries spent, or no
  answer in ``ack_timeout_s``). MAVSDK restarts a 3 s timeout at each IN_PROGRESS (and its
  action plugin waits on past them) and QGroundControl its 1.2 s one (without retrying), so
  neither gives up while the boat is being reached.
* Mode changes (DO_SET_MODE, SET_MODE) and MISSION_START (:data:`PROVISIONAL`): ACCEPTED at
  once (and to every retry) with a STATUSTEXT that the boat's answer follows. MAVSDK 4.1's
  ``mission_raw.start_mission`` (DO_SET_MODE AUTO, then MISSION_START) and ``pause_mission``
  end at an IN_PROGRESS as BUSY, then crash setting their result again on the real answer, and
  its ``action.arm`` from AUTO arms after one. If the boat then refuses or never confirms, a
  STATUSTEXT (severity ERROR) says so; no late COMMAND_ACK is sent, as MAVSDK matches an ack
  by command id alone and would end a later call of that command with it. The HEARTBEAT shows
  the mode the boat reports.

An uploaded mission becomes waypoints for the planner (verb ``assign``, its MISSION_ACK at once):
the GCS plans the Euler-spiral path and uplinks it in windows; MISSION_CURRENT and
MISSION_ITEM_REACHED follow the boat's progress along it. A vessel the GCS holds lost sends
nothing on the endpoint (no HEARTBEAT, no frozen position with a fresh time), so ground stations
judge its link lost as they do a vehicle's; its telemetry resumes when it is heard again.

The core's events and state (:class:`Heard`, :class:`Datagram`, :class:`Client`,
:class:`ClientMission`, :class:`ProxyStats`, the :class:`ProxyFleet` protocol) are in
:mod:`gcs.proxy.state`, as h11 keeps its events apart from its connection; the bookkeeping of
uploaded missions against the planned path (what is planned, counted, reached, ended with HOLD)
is the :class:`~gcs.proxy.missions.ProxyMissions` collaborator. This module keeps the
behaviour: clients, receiving and dispatching frames, commands in flight, parameters, the
mission protocol's messages, and the tick.
"""

from __future__ import annotations

import math
from collections.abc import Hashable

import dialect as mav
from dialect.modes import RoverMode
from dialect.params import Param
from dialect.services import ftp_nak
from dialect.stream import REJECTED_KINDS, BadFrame, Frame, FrameParser
from dialect.units import e7_to_deg
from simulator.vehicle.missions import (
    MISSION_MESSAGES,
    MissionCleared,
    MissionItem,
    MissionStored,
)
from simulator.vehicle.missions import Reply as MissionReply

from ..errors import CommandError
from . import params as prm
from .commands import Answer, goto, op_name, satisfied, set_mode, translate
from .habits import change_speed
from .missions import ProxyMissions
from .signing import ProxySigning, read_only
from .state import Client, ClientMission, Datagram, Heard, Pending, ProxyFleet, ProxyStats
from .telemetry import VesselView, build

ACK_TIMEOUT_S = 60.0  # an operated command without the boat's answer this long: FAILED (GCS s)
PROGRESS_EVERY_S = (
    0.5  # wall s between IN_PROGRESS repeats (under QGroundControl's 1.2 s ack timeout)
)
_POSITION_IGNORED = 0b111  # SET_POSITION_TARGET_* type_mask: x, y, z not given


#: Answered ACCEPTED at once, never IN_PROGRESS (SET_MODE by its message id): see the module
#: docstring.
PROVISIONAL = frozenset(
    {mav.MAV_CMD_DO_SET_MODE, mav.MAVLINK_MSG_ID_SET_MODE, mav.MAV_CMD_MISSION_START}
)


def _text(
    sysid_text: str, severity: int = mav.MAV_SEVERITY_WARNING
) -> mav.MAVLink_statustext_message:
    return mav.MAVLink_statustext_message(severity, sysid_text[:50].encode("ascii", "replace"))


class ProxyCore:
    """See the module docstring. ``fleet`` is the GCS; times are GCS seconds."""

    def __init__(
        self,
        fleet: ProxyFleet,
        ack_timeout_s: float = ACK_TIMEOUT_S,
        signing: ProxySigning | None = None,
    ) -> None:
        self.fleet = fleet
        self.signing = signing
        self.ack_timeout_s = ack_timeout_s
        self.clients: dict[Hashable, Client] = {}
        self.stats = ProxyStats()
        self.missions = ProxyMissions(fleet, self.stats)
        self.sessions = self.missions.sessions  # by vessel id: the uploaded missions
        self.pending: list[Pending] = []
        self._views: dict[int, VesselView] = {}  # by endpoint system id, as of the last call
        self._boot_s: float | None = None
        #: The endpoint's timestamps, shared by every client (see :class:`ProxySigning`).
        self.verifier = None if signing is None else signing.verifier()
        self._strangers = FrameParser(
            datagram=True, verifier=self.verifier
        )  # keeps nothing between datagrams

    # ------------------------------------------------------------------ clients
    def add_client(self, key: Hashable, now_s: float, datagram: bool = True) -> Client:
        """A client the shell admitted (see :class:`gcs.proxy.shell.ProxyEndpoint`: who may be
        one)."""
        c = self.clients.get(key)
        if c is None:
            c = self.clients[key] = Client(
                key,
                FrameParser(datagram=datagram, verifier=self.verifier),
                now_s,
                signing=self.signing,
            )
            self.stats.clients_admitted += 1
        return c

    def drop(self, key: Hashable) -> None:
        """A client gone (silent, evicted, disconnected): its rates and pending answers with it."""
        if self.clients.pop(key, None) is not None:
            self.stats.clients_dropped += 1
        self.pending = [p for p in self.pending if p.client != key]

    # ------------------------------------------------------------------ receive
    def receive(self, key: Hashable, data: bytes, now_s: float) -> list[Datagram]:
        """Bytes from client ``key`` (one it added); returns the answers."""
        if key not in self.clients:
            self.stats.not_a_client += 1
            return []
        return self.act(self.hear(key, data), now_s)

    def hear(self, key: Hashable, data: bytes) -> Heard:
        """Parse and verify bytes from ``key``, a client or a stranger (a datagram), counting what
        is refused.

        Acts on nothing: :meth:`act` does, once the sender is a client.
        """
        client = self.clients.get(key)
        frames, rejected = [], 0
        for ev in (client.parser if client is not None else self._strangers).feed(data):
            if isinstance(ev, Frame) and ev.message is not None:
                frames.append(ev)
            elif isinstance(ev, BadFrame) and ev.kind in REJECTED_KINDS:
                rejected += 1
            else:
                self.stats.bad_frames += 1
        self.stats.bad_signatures += rejected
        return Heard(key, tuple(frames), rejected)

    def act(self, heard: Heard, now_s: float) -> list[Datagram]:
        """Answer what :meth:`hear` found, from a client (a stranger's is counted, not acted on)."""
        client = self.clients.get(heard.key)
        if client is None:
            self.stats.not_a_client += 1
            return []
        out: list[Datagram] = []
        self._refresh(now_s)
        for ev in heard.frames:
            client.heard_s = now_s
            self.stats.frames_in += 1
            if self.signing is not None:
                client.authenticated |= ev.authenticated
                if not ev.authenticated and not (self.signing.read_only_unsigned and read_only(ev)):
                    self.stats.unsigned_refused += 1
                    continue
            try:
                out += self._message(client, ev, now_s)
            except (
                ValueError,
                TypeError,
                OverflowError,
            ) as exc:  # a field the builders cannot take
                self.stats.bad_frames += 1
                out.append(self._to(client, next(iter(self._views), 1), _text(f"refused: {exc}")))
        return out

    def _to(self, client: Client, sysid: int, message) -> Datagram:
        return Datagram(client.key, client.encode(sysid, message))

    def _targets(self, m) -> list[VesselView]:
        target = m.target_system if "target_system" in m.fieldnames else 0
        if target == 0:
            return list(self._views.values())
        v = self._views.get(target)
        if v is None:
            self.stats.unknown_target += 1
            return []
        return [v]

    def _message(self, client: Client, ev: Frame, now_s: float) -> list[Datagram]:
        m, msgid, src = ev.message, ev.msgid, (ev.sysid, ev.compid)
        if msgid == mav.MAVLINK_MSG_ID_HEARTBEAT:
            return []
        if msgid == mav.MAVLINK_MSG_ID_REQUEST_DATA_STREAM:
            client.streams.request_stream(m.req_stream_id, m.req_message_rate, bool(m.start_stop))
            return []
        if msgid == mav.MAVLINK_MSG_ID_TIMESYNC:
            if m.tc1 != 0:
                return []  # an answer, not a request
            return [
                self._to(
                    client, v.sysid, mav.MAVLink_timesync_message(max(1, int(now_s * 1e9)), m.ts1)
                )
                for v in self._views.values()
            ]
        if msgid == mav.MAVLINK_MSG_ID_PING:
            if m.target_system != 0:
                return []
            return [
                self._to(client, v.sysid, mav.MAVLink_ping_message(m.time_usec, m.seq, *src))
                for v in self._views.values()
            ]
        out: list[Datagram] = []
        for v in self._targets(m):
            out += self._for_vessel(client, v, ev, src, now_s)
        return out

    def _for_vessel(
        self, client: Client, v: VesselView, ev: Frame, src: tuple[int, int], now_s: float
    ) -> list[Datagram]:
        m, msgid = ev.message, ev.msgid
        if msgid == mav.MAVLINK_MSG_ID_COMMAND_LONG:
            p = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
            return self._command(client, v, m.command, p, False, src, now_s)
        if msgid == mav.MAVLINK_MSG_ID_COMMAND_INT:
            p = (m.param1, m.param2, m.param3, m.param4, float(m.x), float(m.y), m.z)
            return self._command(client, v, m.command, p, True, src, now_s)
        if msgid == mav.MAVLINK_MSG_ID_SET_MODE:
            return self._operate(
                client,
                v,
                set_mode(v.vid, m.base_mode, m.custom_mode),
                mav.MAVLINK_MSG_ID_SET_MODE,
                src,
                now_s,
            )
        if msgid in (
            mav.MAVLINK_MSG_ID_PARAM_REQUEST_LIST,
            mav.MAVLINK_MSG_ID_PARAM_REQUEST_READ,
            mav.MAVLINK_MSG_ID_PARAM_SET,
        ):
            return self._param(client, v, m, msgid, src, now_s)
        if msgid == mav.MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL:
            return [self._ftp_nak(client, v, m, src)]
        if msgid == mav.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT:
            # A position target in GUIDED (as ArduPilot takes it): a goto; the message has no
            # answer.
            if v.mode == int(RoverMode.GUIDED) and not m.type_mask & _POSITION_IGNORED:
                t = goto(v.vid, e7_to_deg(m.lat_int), e7_to_deg(m.lon_int), self.fleet.to_local)
                out = self._start(client, v, t, mav.MAV_CMD_DO_REPOSITION, src, now_s, asked=False)[
                    1
                ]
                return (
                    out[1:] if isinstance(t, Answer) else out
                )  # a refusal's STATUSTEXT, not its ack
            return []
        if (
            msgid in (mav.MAVLINK_MSG_ID_MISSION_ITEM_INT, mav.MAVLINK_MSG_ID_MISSION_ITEM)
            and m.current == 2
        ):
            return self._guided_item(client, v, m, src, now_s)
        if msgid in MISSION_MESSAGES:
            return self._mission(client, v, m, src, now_s)
        return []

    # ------------------------------------------------------------------ commands
    def _ack(
        self,
        client: Client,
        v: VesselView,
        command: int,
        result: int,
        src: tuple[int, int],
        progress: int = 0,
    ) -> Datagram:
        return self._to(
            client, v.sysid, mav.MAVLink_command_ack_message(command, result, progress, 0, *src)
        )

    def _command(
        self,
        client: Client,
        v: VesselView,
        command: int,
        p: tuple,
        is_int: bool,
        src: tuple[int, int],
        now_s: float,
    ) -> list[Datagram]:
        self.stats.commands += 1
        if command == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            msgid = int(p[0]) if math.isfinite(p[0]) else -1
            return [self._ack(client, v, command, client.streams.set_interval(msgid, p[1]), src)]
        if command == mav.MAV_CMD_DO_CHANGE_SPEED:
            return self._change_speed(client, v, p, src, now_s)
        return self._operate(
            client, v, translate(v, command, p, is_int, self.fleet.to_local), command, src, now_s
        )

    def _operate(
        self, client: Client, v: VesselView, t, answers: int, src: tuple[int, int], now_s: float
    ) -> list[Datagram]:
        return self._start(client, v, t, answers, src, now_s)[1]

    def _start(
        self,
        client: Client,
        v: VesselView,
        t,
        answers: int,
        src: tuple[int, int],
        now_s: float,
        asked: bool = True,
    ) -> tuple[int, list[Datagram]]:
        """The first answer to a command (its MAV_RESULT) and the messages to send.

        ``asked`` False: the client sent no command (a guided item, a position target) and
        waits on no COMMAND_ACK, so none is sent before the final one."""
        if isinstance(t, Answer):
            if t.result == mav.MAV_RESULT_UNSUPPORTED:
                self.stats.commands_unsupported += 1
            out = [self._ack(client, v, answers, t.result, src)]
            for msgid in t.follow_up:
                msg = build(msgid, v, self._boot_ms(now_s))
                if msg is not None:
                    out.append(self._to(client, v.sysid, msg))
            return t.result, out
        key = (client.key, v.vid, answers)
        same = [q for q in self.pending if (q.client, q.vid, q.answers) == key]
        # The client's retry of a command in flight is answered again (a stream of position targets
        # waits for the goto in flight: one goto at a time goes up the radio).
        if same and (same[0].op == t or not asked):
            self.stats.commands_retried += 1
            return self._first(client, v, same[0], src)
        others = [q for q in self.pending if q.vid == v.vid]
        twin = next(
            (q for q in others if q.op.request == t.request), None
        )  # the same verb in flight
        if twin is None and satisfied(v, t, [q.op for q in others]):
            self.stats.commands_satisfied += 1
            return mav.MAV_RESULT_ACCEPTED, [
                self._ack(client, v, answers, mav.MAV_RESULT_ACCEPTED, src)
            ]
        # A verb in flight (DO_SET_MODE AUTO, then MISSION_START) goes up the radio once: this
        # command waits on the same answer of the boat.
        mark = twin.mark if twin is not None else self.fleet.radio_mark(v.vid)
        try:
            if twin is None:
                self.fleet.command(t.request, now_s)
        except CommandError as exc:
            self.stats.commands_refused += 1
            return mav.MAV_RESULT_DENIED, [
                self._ack(client, v, answers, mav.MAV_RESULT_DENIED, src),
                self._to(client, v.sysid, _text(str(exc))),
            ]
        # The same command with other parameters (HOLD, then AUTO) replaces the one in flight.
        self.pending = [q for q in self.pending if (q.client, q.vid, q.answers) != key]
        q = Pending(
            client.key,
            v.vid,
            v.sysid,
            answers,
            src,
            t,
            v.kind == "oceano",
            mark,
            now_s + self.ack_timeout_s,
            asked=asked,
            provisional=asked and answers in PROVISIONAL,
        )
        self.pending.append(q)
        if q.provisional:
            self.stats.commands_provisional += 1
        result, out = self._first(client, v, q, src)
        if q.provisional:
            out.append(
                self._to(
                    client,
                    v.sysid,
                    _text(f"{op_name(t)}: sent, the boat's answer follows", mav.MAV_SEVERITY_INFO),
                )
            )
        return result, out

    def _first(
        self, client: Client, v: VesselView, q: Pending, src: tuple[int, int]
    ) -> tuple[int, list[Datagram]]:
        """What a command in flight is answered now (first, or again to a retry); see the module
        docstring."""
        if not q.asked:
            return mav.MAV_RESULT_IN_PROGRESS, []
        if q.provisional:
            return mav.MAV_RESULT_ACCEPTED, [
                self._ack(client, v, q.answers, mav.MAV_RESULT_ACCEPTED, src)
            ]
        self.stats.progress_sent += 1
        return mav.MAV_RESULT_IN_PROGRESS, [
            self._ack(client, v, q.answers, mav.MAV_RESULT_IN_PROGRESS, src)
        ]

    def _settle(self, now_s: float, wall_s: float) -> list[Datagram]:
        """Final answers of the operated commands whose outcome is known; IN_PROGRESS again for the
        rest."""
        out, still = [], []
        for q in self.pending:
            done = self._outcome(q, now_s)
            client = self.clients.get(q.client)
            v = self._views.get(q.sysid)
            if done is None:
                still.append(q)
                if q.progress_s is None:
                    q.progress_s = wall_s + PROGRESS_EVERY_S
                elif wall_s >= q.progress_s and client is not None and v is not None:
                    q.progress_s = wall_s + PROGRESS_EVERY_S
                    if q.asked and not q.provisional:
                        out += self._first(client, v, q, q.src)[1]
                continue
            result, why = done
            if result == mav.MAV_RESULT_FAILED:
                self.stats.commands_failed += 1
            if client is None or v is None:
                continue
            if q.provisional:
                if result != mav.MAV_RESULT_ACCEPTED:
                    self.stats.commands_unconfirmed += 1
                    out.append(
                        self._to(
                            client,
                            v.sysid,
                            _text(f"{op_name(q.op)} not done: {why}", mav.MAV_SEVERITY_ERROR),
                        )
                    )
                continue
            out.append(self._ack(client, v, q.answers, result, q.src))
            if why is not None and result == mav.MAV_RESULT_FAILED:
                out.append(self._to(client, v.sysid, _text(f"{op_name(q.op)} failed: {why}")))
        self.pending = still
        return out

    def _outcome(self, q: Pending, now_s: float) -> tuple[int, str | None] | None:
        """The final MAV_RESULT of ``q`` and why it is not ACCEPTED, or None while unknown."""
        if q.oceano and q.op.radio_command is not None:
            r = self.fleet.radio_result(q.vid, q.mark, q.op.radio_command)
            if r is not None:
                if r < 0:
                    return mav.MAV_RESULT_FAILED, "uplink retries spent"
                return r, None if r == mav.MAV_RESULT_ACCEPTED else f"boat answered {r}"
        else:
            v = self._views.get(q.sysid)
            if (
                v is not None
                and (q.op.mode is None or v.mode == q.op.mode)
                and (q.op.armed is None or v.armed == q.op.armed)
            ):
                return mav.MAV_RESULT_ACCEPTED, None
        if now_s >= q.deadline_s:
            return mav.MAV_RESULT_FAILED, f"no answer in {self.ack_timeout_s:.0f} s"
        return None

    # ------------------------------------------------------------------ parameters
    def _param(
        self, client: Client, v: VesselView, m, msgid: int, src: tuple[int, int], now_s: float
    ) -> list[Datagram]:
        def set_rates(name: str, value: float) -> tuple[Param, ...]:
            self.fleet.command({"verb": "set_rates", prm.SETTABLE[name]: value}, now_s)
            return self.fleet.params(v.vid)

        a = prm.answer(self.fleet.params(v.vid), m, msgid, src, set_rates)
        self.stats.params_unknown += a.unknown
        self.stats.params_refused += a.why is not None
        msgs = a.messages if a.why is None else (a.messages[0], _text(a.why), *a.messages[1:])
        return [self._to(client, v.sysid, msg) for msg in msgs]

    def _change_speed(
        self, client: Client, v: VesselView, p: tuple, src: tuple[int, int], now_s: float
    ) -> list[Datagram]:
        """DO_CHANGE_SPEED within the vessel's limit (:func:`gcs.proxy.habits.change_speed`): the
        speed of the uploaded mission, re-planned from the boat over the waypoints not yet
        reached."""
        s, path = self.missions.session(v.vid), self.fleet.path(v.vid)
        result, why, speed_mps = change_speed(
            p, prm.value_of(self.fleet.params(v.vid), "CRUISE_SPEED")
        )
        if speed_mps is not None:
            before, s.speed_mps = s.speed_mps, speed_mps
            if s.path_id is not None and path is not None and path[0] == s.path_id and not path[3]:
                why = self.missions.assign(
                    s,
                    v,
                    [it for it in s.missions.items if it.seq in s.nav_seqs[s.reached :]],
                    now_s,
                )
            if why is not None:
                s.speed_mps, result = before, mav.MAV_RESULT_DENIED
        self.stats.speeds_refused += why is not None
        return [self._ack(client, v, mav.MAV_CMD_DO_CHANGE_SPEED, result, src)] + (
            [self._to(client, v.sysid, _text(why))] if why is not None else []
        )

    def _ftp_nak(self, client: Client, v: VesselView, m, src: tuple[int, int]) -> Datagram:
        self.stats.ftp_naks += 1
        return self._to(client, v.sysid, ftp_nak(m.payload, *src))

    # ------------------------------------------------------------------ missions
    def _guided_item(
        self, client: Client, v: VesselView, m, src: tuple[int, int], now_s: float
    ) -> list[Datagram]:
        item = MissionItem.from_mavlink(m)
        t = goto(v.vid, e7_to_deg(item.x), e7_to_deg(item.y), self.fleet.to_local)
        first, out = self._start(client, v, t, mav.MAV_CMD_DO_REPOSITION, src, now_s, asked=False)
        # ArduPilot answers a guided item with a MISSION_ACK, not a COMMAND_ACK: the pending
        # command's final COMMAND_ACK still follows (clients ignore one they did not ask for).
        result = (
            mav.MAV_MISSION_ACCEPTED
            if first == mav.MAV_RESULT_IN_PROGRESS
            else mav.MAV_MISSION_ERROR
        )
        notes = (
            out if first == mav.MAV_RESULT_IN_PROGRESS else out[1:]
        )  # a refusal's STATUSTEXT, not its ack
        return notes + [
            self._to(client, v.sysid, mav.MAVLink_mission_ack_message(*src, result, m.mission_type))
        ]

    def _mission(
        self, client: Client, v: VesselView, m, src: tuple[int, int], now_s: float
    ) -> list[Datagram]:
        s = self.missions.session(v.vid)
        before = list(s.missions.items)
        s.client = client.key
        out: list[Datagram] = []
        events = s.missions.receive(m, *src, now_s)
        for ev in events:
            if isinstance(ev, MissionStored):
                why = self.missions.plan_upload(s, v, ev.items, now_s)
                if why is not None:
                    s.missions.items = before
                    self.stats.missions_refused += 1
                    out.append(self._to(client, v.sysid, _text(why)))
                    out.append(
                        self._to(
                            client,
                            v.sysid,
                            mav.MAVLink_mission_ack_message(*src, mav.MAV_MISSION_ERROR),
                        )
                    )
                    return out
                self.stats.missions_uploaded += 1
            elif isinstance(ev, MissionCleared):
                s.nav_seqs, s.marks, s.path_id, s.reached = [], [], None, 0
            elif isinstance(ev, MissionReply):
                out.append(self._to(client, v.sysid, ev.message))
        return out

    # ------------------------------------------------------------------ time
    def _boot_ms(self, now_s: float) -> int:
        if self._boot_s is None:
            self._boot_s = now_s
        return int((now_s - self._boot_s) * 1000)

    def _refresh(self, now_s: float) -> None:
        self._views = {v.sysid: self.missions.progress(v) for v in self.fleet.views(now_s)}

    def tick(self, now_s: float, wall_s: float | None = None) -> list[Datagram]:
        """Telemetry due, mission retries, IN_PROGRESS repeats and final answers.

        ``wall_s``: the wall clock (s), that clients time their commands by (``now_s`` if None)."""
        self._refresh(now_s)
        out = self._settle(now_s, now_s if wall_s is None else wall_s)
        boot_ms = self._boot_ms(now_s)
        reached = {v.sysid: self.missions.reached(v) for v in self._views.values()}
        by_vid = {v.vid: v for v in self._views.values()}
        # HOLD at a mission's end (gcs.proxy.habits)
        self.missions.mission_ends({vid: v.mode for vid, v in by_vid.items()}, now_s)
        for vid, s in self.sessions.items():
            c, v = self.clients.get(s.client), by_vid.get(vid)
            for ev in s.missions.tick(now_s):
                if isinstance(ev, MissionReply) and c is not None and v is not None:
                    out.append(self._to(c, v.sysid, ev.message))
        for c in self.clients.values():
            if not c.reads:
                continue
            due = c.streams.due(now_s)
            for v in self._views.values():
                if (
                    v.lost
                ):  # silent on the endpoint, as the boat is on the radio (see the module docstring)
                    continue
                for seq in reached[v.sysid]:
                    out.append(self._to(c, v.sysid, mav.MAVLink_mission_item_reached_message(seq)))
                for msgid in due:
                    msg = build(msgid, v, boot_ms)
                    if msg is not None:
                        out.append(self._to(c, v.sysid, msg))
        return out


__all__ = ["Client", "ClientMission", "Datagram", "Heard", "ProxyCore", "ProxyFleet", "ProxyStats"]
