"""The XBee API frame codec as the GCS's links use it, and the ``xbee:`` link.

The codec is sans-IO (bytes in, frames out; frames in, bytes out) and lives in
:mod:`simulator.radio.xbee`, because the emulator's XBee speaks it too and the simulator imports
nothing of ``gcs``; this module is its face on the GCS's side, next to
:class:`~gcs.link.transports.XBeeLink` (``xbee:DEVICE:BAUD``, API mode 1; ``xbee2:DEVICE:BAUD``,
API mode 2), which opens the serial port, speaks API frames to the radio and hands MAVLink bytes
to the core, so that the GCS uses an XBee without a change to its core.
"""

from gcs.link.transports import XBeeLink
from simulator.radio.xbee import (
    BROADCAST,
    MAX_PAYLOAD,
    ApiDecoder,
    ApiFrame,
    BadApiFrame,
    OtherFrame,
    ReceivePacket,
    TransmitRequest,
    TransmitStatus,
    encode,
)

__all__ = [
    "BROADCAST",
    "MAX_PAYLOAD",
    "ApiDecoder",
    "ApiFrame",
    "BadApiFrame",
    "OtherFrame",
    "ReceivePacket",
    "TransmitRequest",
    "TransmitStatus",
    "XBeeLink",
    "encode",
]
