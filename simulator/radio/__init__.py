"""The radio between the boats and the GCS, sans-IO on simulated time: the channel and the radios.

:mod:`simulator.radio.channel` is the shared half-duplex channel every profile flies over (airtime,
collisions or listen-before-talk, random and burst loss, bit errors, latency, outages): on its
own it is the ``transparent`` profile, a radio that is a pipe, byte for byte what the emulator
has always been. :mod:`simulator.radio.sik` is a SiK radio pair (3DR, RFD900: TDM, packets of
252 bytes, a 1 850-byte serial buffer, RADIO_STATUS) and RFD's multipoint network;
:mod:`simulator.radio.xbee` the XBee API frame codec and XBee radios. Every profile has the
channel's face (``transmit`` what a host wrote, ``deliveries`` up to a time, ``next_event_s``,
``stats.as_dict``, ``capacity_bytes_per_s``), so :class:`simulator.radio_relay.RelayCore` drives
any of them; :func:`simulator.radio.profiles.make_radio` builds one by name. No I/O here: the pty
devices and sockets are the relay shell's (:mod:`gcs.sitl.relay`).
"""

from simulator.radio.channel import (
    BOATS,
    GCS,
    SIDES,
    Delivery,
    GilbertElliott,
    RadioChannel,
    RadioParams,
    RadioStats,
    other_side,
)
from simulator.radio.profiles import PROFILES, RadioModel, make_radio

__all__ = [
    "BOATS",
    "GCS",
    "PROFILES",
    "SIDES",
    "Delivery",
    "GilbertElliott",
    "RadioChannel",
    "RadioModel",
    "RadioParams",
    "RadioStats",
    "make_radio",
    "other_side",
]
