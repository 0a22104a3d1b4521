"""The fleet's MAVLink 2 signing keys: who may sign telemetry, and which key signs an uplink frame.

With a fleet key, every boat holds it and every uplink frame is signed with it; with per-boat
keys (``<vessel id>.key``), a boat's own key signs what goes to it and is the only key besides
the fleet's that may sign its telemetry, so one boat's key cannot speak for another. Without a
fleet key each boat holds only its own, so the beacon goes once per vessel, signed for it.
``wall`` (Unix s) bounds how far a signed timestamp may lead and how old a new stream may
start; without it (a simulated clock) only the order within a stream is checked.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

from dialect.signing import SignatureVerifier

from ..vessel_id import STRIDE


class FleetKeys:
    """The fleet key and the per-vessel keys (32 bytes each) of one GCS."""

    def __init__(self, fleet: bytes | None = None, vessels: Mapping[int, bytes] | None = None,
                 wall: Callable[[], float] | None = None, max_lead_s: float | None = None) -> None:
        self.fleet = fleet
        self.vessels = dict(vessels or {})
        self.wall = wall
        self.max_lead_s = max_lead_s

    @property
    def any(self) -> bool:
        return self.fleet is not None or bool(self.vessels)

    @property
    def beacon_per_vessel(self) -> bool:
        """No fleet key but boats' own: each boat can only check a beacon signed with its key."""
        return self.fleet is None and bool(self.vessels)

    @property
    def encoder_key(self) -> bytes | None:
        """The key an encoder starts with (each frame then names its own, :meth:`key_for`)."""
        return self.fleet if self.fleet is not None else next(iter(self.vessels.values()), None)

    def key_for(self, vid: int) -> bytes | None:
        """The key that signs frames for vessel ``vid``: its own, else the fleet's."""
        return self.vessels.get(vid, self.fleet)

    def verifier(self, network: int, accept_unsigned: bool = False) -> SignatureVerifier | None:
        """A verifier of ``network``'s telemetry (None: no key, nothing can be checked)."""
        fleet = () if self.fleet is None else (self.fleet,)
        keys: dict[int | None, tuple[bytes, ...]] = {None: fleet}
        for vid, key in self.vessels.items():
            if vid // STRIDE == network:
                keys[vid % STRIDE] = (key, *fleet)
        if not any(keys.values()):
            return None
        return SignatureVerifier(keys, accept_unsigned=accept_unsigned, clock=self.wall, max_lead_s=self.max_lead_s)


__all__ = ["FleetKeys"]
