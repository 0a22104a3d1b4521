"""What the MAVLink proxy's sans-IO core takes, returns and keeps: its events and its state.

As h11 keeps its events apart from its connection, :class:`~gcs.proxy.core.ProxyCore`'s
vocabulary lives here and its behaviour in :mod:`gcs.proxy.core`: the events it takes and gives
(:class:`Heard`, the frames of one datagram verified but not acted on; :class:`Datagram`, bytes
for one client), what it keeps per client (:class:`Client`: its parser, its rates, an encoder
per vessel), per command in flight (:class:`Pending`) and per vessel's uploaded mission
(:class:`ClientMission`), its counters (:class:`ProxyStats`), and the one collaborator it
drives (:class:`ProxyFleet`, what it needs of the GCS). Plain dataclasses and a protocol, no
I/O; import them from :mod:`gcs.proxy.core` or the package, which re-export them.
"""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

import dialect as mav
from dialect.params import Param
from dialect.stream import Encoder, Frame, FrameParser
from simulator.vehicle.missions import MissionServer

from .commands import Operate
from .signing import ProxySigning
from .streams import ClientStreams
from .telemetry import VesselView


class ProxyFleet(Protocol):
    """What the proxy needs of the GCS (:class:`gcs.proxy.fleet.CoreFleet`, or a test's fake)."""

    def views(self, now_s: float) -> list[VesselView]: ...
    def command(self, request: dict, now_s: float) -> dict: ...
    def radio_mark(self, vid: int) -> int: ...
    def radio_result(self, vid: int, mark: int, command: int) -> int | None: ...
    def path(self, vid: int) -> tuple[int, int, int, bool] | None: ...
    def marks(self, vid: int, waypoints_xy_m: np.ndarray) -> list[int]: ...
    def to_local(self, lat_deg: float, lon_deg: float) -> tuple[float, float]: ...
    def params(self, vid: int) -> tuple[Param, ...]: ...


@dataclass(frozen=True)
class Heard:
    """One datagram (or stream chunk) parsed and its signatures checked, not yet acted on.

    The shell admits a stranger by what it holds (:meth:`ProxyCore.hear`); the core then acts
    on these same events (:meth:`ProxyCore.act`), so no frame is verified twice.
    """

    key: Hashable
    frames: tuple[Frame, ...]  # whole frames that passed the verifier (signed or not)
    rejected: int = 0  # whole frames the verifier refused (foreign key, replayed, from the future)

    @property
    def authenticated(self) -> bool | None:
        """True: a frame passed the signature check; False: valid frames, none signed; None: no
        frame."""
        if not self.frames:
            return None
        return any(f.authenticated for f in self.frames)


@dataclass(frozen=True)
class Datagram:
    """Bytes for one client."""

    client: Hashable
    data: bytes


@dataclass
class Client:
    key: Hashable
    parser: FrameParser
    heard_s: float
    streams: ClientStreams = field(default_factory=ClientStreams)
    encoders: dict[int, Encoder] = field(default_factory=dict)
    signing: ProxySigning | None = None
    authenticated: bool = False  # a signed frame of it passed the check

    def encode(self, sysid: int, message) -> bytes:
        enc = self.encoders.get(sysid)
        if enc is None:
            s = self.signing
            enc = self.encoders[sysid] = Encoder(
                sysid,
                mav.MAV_COMP_ID_AUTOPILOT1,
                signing_key=s.key if s else None,
                clock=s.clock if s else None,
            )
        return enc.encode(message)

    @property
    def reads(self) -> bool:
        """Whether it is sent telemetry and answered at all."""
        s = self.signing
        return s is None or self.authenticated or s.read_only_unsigned


@dataclass
class Pending:
    """An operated command waiting for the boat's answer."""

    client: Hashable
    vid: int
    sysid: int
    answers: int  # the command id (or SET_MODE's message id) the final COMMAND_ACK names
    src: tuple[int, int]  # the client's system and component
    op: Operate
    oceano: bool
    mark: int
    deadline_s: float
    asked: bool = (
        True  # the client asked by a command and waits on a COMMAND_ACK (not a guided item)
    )
    provisional: bool = False  # answered ACCEPTED before the boat's answer (:data:`PROVISIONAL`)
    progress_s: float | None = None  # wall s of the next IN_PROGRESS (None: set at the next tick)


@dataclass
class ClientMission:
    """One vessel's mission as a client uploaded it, and where its waypoints are on the path."""

    missions: MissionServer = field(default_factory=MissionServer)
    nav_seqs: list[int] = field(default_factory=list)  # item seqs the planner was given
    marks: list[int] = field(default_factory=list)  # their sub-waypoint indices on the path
    path_id: int | None = None
    reached: int = 0  # nav items reported reached
    held_path_id: int | None = None  # the mission path whose end the GCS answered with HOLD
    speed_mps: float | None = (
        None  # a DO_CHANGE_SPEED's cruise speed for its mission (None: the limit)
    )
    client: Hashable = (
        None  # who spoke the mission protocol last (an upload's re-requests go there)
    )


@dataclass
class ProxyStats:
    clients_admitted: int = 0
    clients_dropped: int = 0
    not_a_client: int = 0  # bytes from a sender the shell had not admitted
    frames_in: int = 0
    bad_frames: int = 0
    unknown_target: int = 0
    commands: int = 0
    commands_refused: int = 0  # a verb refused (CommandError): DENIED
    commands_unsupported: int = 0
    commands_retried: int = 0  # a client's retry of a command in flight (answered again)
    commands_failed: int = 0  # no answer from the boat in time, or the retries spent
    commands_satisfied: int = 0  # the vessel showed what was asked already: ACCEPTED, nothing sent
    commands_provisional: int = (
        0  # mode changes and starts answered ACCEPTED before the boat's answer
    )
    commands_unconfirmed: int = (
        0  # of those, the boat refused or never confirmed (a STATUSTEXT said so)
    )
    progress_sent: int = 0  # IN_PROGRESS answers, first, repeated and to retries
    missions_uploaded: int = 0
    missions_refused: int = 0
    missions_held: int = 0  # an uploaded mission ended in AUTO: the GCS switched the boat to HOLD
    speeds_refused: int = (
        0  # DO_CHANGE_SPEED over the vessel's limit, or refused by the planner: DENIED
    )
    params_refused: int = 0  # a PARAM_SET refused (read-only, or a value the verb refused)
    params_unknown: int = 0  # a PARAM_SET or PARAM_REQUEST_READ of a parameter not in the table
    ftp_naks: int = 0
    unsigned_refused: int = 0  # with signing: an unsigned frame that asked for a change, dropped
    bad_signatures: int = 0  # signed with another key, replayed, or from the future


__all__ = [
    "Client",
    "ClientMission",
    "Datagram",
    "Heard",
    "Pending",
    "ProxyFleet",
    "ProxyStats",
]
