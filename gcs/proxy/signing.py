"""The proxy's MAVLink 2 signing: the endpoint's key and verifier, and what may be read unsigned.

:class:`ProxySigning` is the signing of one MAVLink-out endpoint (the operators' key of
:mod:`gcs.proxy.keys`); :func:`read_only` tells a request that changes nothing, which an unsigned
client may make when the endpoint lets unsigned clients read. Sans-IO: no socket, no clock but
the one handed in.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import dialect as mav
from dialect.signing import SignatureVerifier
from dialect.stream import Frame


@dataclass(frozen=True)
class ProxySigning:
    """MAVLink 2 signing on the endpoint: what clients must sign, and who may only read.

    With a key (the operators' own, ``[mavlink_out] signing_key``), every frame the proxy sends
    is signed, and only a signed frame (with a fresh timestamp) may change anything: unsigned
    commands, mode changes, mission uploads and PARAM_SETs are dropped and counted
    (``ProxyStats.unsigned_refused``), as ArduPilot drops them. With ``read_only_unsigned`` an
    unsigned client still gets telemetry and its read-only requests answered (parameters,
    mission download, home, TIMESYNC); without it an unsigned client gets nothing.

    Timestamps are judged as the MAVLink 2 signing spec says, once per endpoint (the link), not
    per client address: one :class:`dialect.signing.SignatureVerifier` holds the last timestamp
    of every ``(link id, system, component)`` stream, whichever address or connection a frame
    came from, so a frame captured and sent again from another port is a REPLAY. A stream seen
    for the first time may start at most ``replay_window_s`` behind the wall clock (the spec's
    one minute), and no frame may lead it by more than ``max_lead_s``. So two clients must not
    share a system id, component id and link id (the spec's rule: each has its own stream).
    """

    key: bytes
    read_only_unsigned: bool = False
    clock: Callable[[], float] = time.time  # Unix s: signing timestamps
    replay_window_s: float = 60.0  # how far behind the clock a new stream may start (s)
    max_lead_s: float = 10.0  # how far a signed timestamp may lead the clock (s)

    def verifier(self) -> SignatureVerifier:
        """The endpoint's one verifier (unsigned frames pass it, to be judged by what they ask)."""
        return SignatureVerifier(
            self.key,
            accept_unsigned=True,
            clock=self.clock,
            replay_window_s=self.replay_window_s,
            max_lead_s=self.max_lead_s,
        )


#: What an unsigned client may ask for when ``read_only_unsigned`` (nothing here changes a vessel).
READ_ONLY_MESSAGES = frozenset(
    {
        mav.MAVLINK_MSG_ID_HEARTBEAT,
        mav.MAVLINK_MSG_ID_REQUEST_DATA_STREAM,
        mav.MAVLINK_MSG_ID_TIMESYNC,
        mav.MAVLINK_MSG_ID_PING,
        mav.MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL,
        mav.MAVLINK_MSG_ID_PARAM_REQUEST_LIST,
        mav.MAVLINK_MSG_ID_PARAM_REQUEST_READ,
        mav.MAVLINK_MSG_ID_MISSION_REQUEST_LIST,
        mav.MAVLINK_MSG_ID_MISSION_REQUEST_INT,
        mav.MAVLINK_MSG_ID_MISSION_REQUEST,
        mav.MAVLINK_MSG_ID_MISSION_ACK,
    }
)
READ_ONLY_COMMANDS = frozenset(
    {
        mav.MAV_CMD_REQUEST_MESSAGE,
        mav.MAV_CMD_SET_MESSAGE_INTERVAL,
        mav.MAV_CMD_GET_HOME_POSITION,
        mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
        mav.MAV_CMD_REQUEST_PROTOCOL_VERSION,
    }
)


def read_only(ev: Frame) -> bool:
    """Whether frame ``ev`` only asks to read (what an unsigned client may when
    ``read_only_unsigned``)."""
    if ev.msgid in (mav.MAVLINK_MSG_ID_COMMAND_LONG, mav.MAVLINK_MSG_ID_COMMAND_INT):
        return ev.message.command in READ_ONLY_COMMANDS
    return ev.msgid in READ_ONLY_MESSAGES


__all__ = ["READ_ONLY_COMMANDS", "READ_ONLY_MESSAGES", "ProxySigning", "read_only"]
