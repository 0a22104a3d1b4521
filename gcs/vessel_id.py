"""Vessel ids: one number per boat across every MAVLink network the GCS listens to.

A MAVLink network (one radio channel, or one group of links that share its system ids)
holds at most 254 vessels: system ids 1..254, 255 being the GCS. A fleet larger than that
runs on several networks, each a channel of its own with its own link plan, and the same
system id may then appear on two networks as two boats. The GCS therefore keys every vessel
by a *vessel id*::

    vessel_id = network * 1000 + system_id        (network 0..999, system id 1..254)

so that on network 0 (the default, and every single-channel fleet) the vessel id *is* the
system id, and elsewhere it reads as both: vessel 2017 is system 17 on network 2. Zenoh
keys, operator commands, the console and the state store use the vessel id; MAVLink frames
(targets, link plans, MAVLink out) use the system id of the vessel's own network.

Links that carry the *same* boats (redundant radios) belong on the same network: a boat heard
on both is one vessel. Links declared on different networks never share a vessel.
"""

from __future__ import annotations

from .errors import VesselIdError

STRIDE = 1000
MAX_NETWORK = 999
MAX_SYSID = 254


def vessel_id(network: int, sysid: int) -> int:
    """The vessel id of system ``sysid`` on ``network``; raises :class:`VesselIdError`."""
    check_network(network)
    if isinstance(sysid, bool) or not isinstance(sysid, int) or not 1 <= sysid <= MAX_SYSID:
        raise VesselIdError(f"system id {sysid!r}: a vessel's must be in 1..{MAX_SYSID}")
    return network * STRIDE + sysid


def split(vid: int) -> tuple[int, int]:
    """``(network, system id)`` of a vessel id; raises :class:`VesselIdError`."""
    check(vid)
    return divmod(vid, STRIDE)


def network_of(vid: int) -> int:
    """The network of vessel id ``vid`` (an id already checked: no check here, for the hot
    paths)."""
    return vid // STRIDE


def sysid_of(vid: int) -> int:
    """The system id of vessel id ``vid`` on its own network (an id already checked: no check
    here)."""
    return vid % STRIDE


def check(vid: object) -> int:
    """Return ``vid`` if it is a vessel id (``network * 1000 + sysid``, sysid 1..254), else
    raise."""
    if (
        isinstance(vid, bool)
        or not isinstance(vid, int)
        or not (0 < vid < (MAX_NETWORK + 1) * STRIDE and 1 <= vid % STRIDE <= MAX_SYSID)
    ):
        raise VesselIdError(
            f"vessel id {vid!r}: expected network * {STRIDE} + system id (1..{MAX_SYSID}), "
            f"e.g. 17 or 2017"
        )
    return vid


def check_network(network: object) -> int:
    if isinstance(network, bool) or not isinstance(network, int) or not 0 <= network <= MAX_NETWORK:
        raise VesselIdError(f"network {network!r}: must be an int in 0..{MAX_NETWORK}")
    return network


def describe(vid: int) -> str:
    """``vessel 17``, or ``vessel 2017 (system 17 on network 2)``."""
    network, sysid = network_of(vid), sysid_of(vid)
    return (
        f"vessel {vid}" if network == 0 else f"vessel {vid} (system {sysid} on network {network})"
    )
