"""The radio profiles by name, and the face every one of them has (:class:`RadioModel`).

``transparent`` is :class:`~simulator.radio.channel.RadioChannel` itself (the default, unchanged:
the same draws for the same seed); ``sik`` and ``sik-multipoint`` are
:class:`~simulator.radio.sik.SikLink`; ``xbee`` is :class:`~simulator.radio.xbee.XBeeNetwork`. The
profile modules load when asked for: the transparent channel costs no MAVLink tables.
"""

from __future__ import annotations

from collections.abc import Hashable
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from simulator.errors import SimulatorParameterError
from simulator.radio.channel import Delivery, RadioChannel, RadioParams

if TYPE_CHECKING:
    from simulator.radio.sik import SikParams
    from simulator.radio.xbee import XBeeParams

PROFILES = ("transparent", "sik", "sik-multipoint", "xbee")
#: The longest frame each radio carries whole (B): a SiK packet's data (252 B on the air less its
#: 2-byte trailer; 118 with Golay ECC), an XBee 900HP's payload. The GCS's ``[radio]
#: max_frame_bytes`` and the boats' ``VehicleConfig.max_frame_bytes`` take these.
MAX_FRAME_BYTES = {"sik": 250, "sik-multipoint": 250, "xbee": 256}
SIK_ECC_FRAME_BYTES = 118


def max_frame_bytes(profile: str, ecc: bool = False) -> int | None:
    """The radio's packet (B) for ``profile`` (None: a transparent pipe has none)."""
    if profile.startswith("sik") and ecc:
        return SIK_ECC_FRAME_BYTES
    return MAX_FRAME_BYTES.get(profile)


class RadioModel(Protocol):
    """What the relay core needs of a radio: bytes a host wrote in, what the radios deliver out."""

    @property
    def stats(self) -> Any:
        """Counters with ``as_dict(elapsed_s=None) -> dict`` (the relay's report)."""

    @property
    def capacity_bytes_per_s(self) -> float: ...

    def transmit(
        self, t_s: float, side: str, data: bytes, station: Hashable | None = None
    ) -> int | None: ...

    def deliveries(self, until_t_s: float) -> list[Delivery]: ...

    def next_event_s(self) -> float | None: ...


def make_radio(
    profile: str,
    channel: RadioParams | None = None,
    seed: int | np.random.Generator = 0,
    *,
    sik: SikParams | None = None,
    xbee: XBeeParams | None = None,
) -> RadioModel:
    """The radio of ``profile`` (one of :data:`PROFILES`) over ``channel``."""
    if profile == "transparent":
        return RadioChannel(channel, seed)
    if profile in ("sik", "sik-multipoint"):
        from simulator.radio.sik import SikLink

        return SikLink(sik, channel, seed, multipoint=profile == "sik-multipoint")
    if profile == "xbee":
        from simulator.radio.xbee import XBeeNetwork

        return XBeeNetwork(xbee, channel, seed)
    raise SimulatorParameterError(f"radio profile {profile!r}: one of {PROFILES}")


__all__ = [
    "MAX_FRAME_BYTES",
    "PROFILES",
    "SIK_ECC_FRAME_BYTES",
    "RadioModel",
    "make_radio",
    "max_frame_bytes",
]
