"""The fleet's MAVLink 2 signing keys: who may sign telemetry, and which key signs an uplink frame.

With a fleet key only, every boat holds it, every uplink frame is signed with it and it verifies
every boat's telemetry: any holder can speak for any boat (the weaker model, documented in the
README's key table). With per-boat keys (``<vessel id>.key``) a boat's own key signs what goes
to it and is the only key that verifies its telemetry: the fleet key then verifies only the
telemetry of boats without a key of their own, so neither another boat nor a holder of the fleet
key can forge a boat's samples or acknowledgements. Without a fleet key each boat holds only its
own, so the beacon goes once per vessel, signed for it.

A key rotation (``oceano keys rotate``, then a reload: :meth:`FleetKeys.update`) keeps each
previous key beside its successor: both verify until ``oceano keys retire`` drops the previous
one, while the GCS signs with the new key at once (the boats verify with both, see the README's
rotation procedure). ``wall`` (Unix s) bounds how far a signed timestamp may lead and how old a
new stream may start; without it (a simulated clock) only the order within a stream is checked.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping

from dialect.signing import SignatureVerifier, fingerprint
from dialect.stream import Encoder

from ..vessel_id import STRIDE


class FleetKeys:
    """The fleet key and the per-vessel keys (32 bytes each) of one GCS, with the keys they replace.

    ``previous_fleet`` and ``previous_vessels``: the keys of a rotation's overlap, which still
    verify telemetry (never sign) until retired.
    """

    def __init__(self, fleet: bytes | None = None, vessels: Mapping[int, bytes] | None = None,
                 wall: Callable[[], float] | None = None, max_lead_s: float | None = None, *,
                 previous_fleet: bytes | None = None, previous_vessels: Mapping[int, bytes] | None = None) -> None:
        self.wall = wall
        self.max_lead_s = max_lead_s
        self.update(fleet, vessels, previous_fleet, previous_vessels)

    def update(self, fleet: bytes | None, vessels: Mapping[int, bytes] | None = None,
               previous_fleet: bytes | None = None, previous_vessels: Mapping[int, bytes] | None = None) -> None:
        """Hold these keys from now on (a reload); the core re-keys its verifiers after it."""
        self.fleet = fleet
        self.vessels = dict(vessels or {})
        self.previous_fleet = previous_fleet if fleet is not None else None
        self.previous_vessels = {v: k for v, k in (previous_vessels or {}).items() if v in self.vessels}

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

    def key_map(self, network: int) -> dict[int | None, tuple[bytes, ...]]:
        """``{sysid: keys}`` that may sign ``network``'s telemetry (``None``: boats without a key)."""
        fleet = tuple(k for k in (self.fleet, self.previous_fleet) if k is not None)
        keys: dict[int | None, tuple[bytes, ...]] = {None: fleet}
        for vid, key in self.vessels.items():
            if vid // STRIDE == network:
                prev = self.previous_vessels.get(vid)
                keys[vid % STRIDE] = (key,) if prev is None else (key, prev)
        return keys

    def verifier(self, network: int, accept_unsigned: bool = False) -> SignatureVerifier | None:
        """A verifier of ``network``'s telemetry (None: no key, nothing can be checked)."""
        keys = self.key_map(network)
        if not any(keys.values()):
            return None
        return SignatureVerifier(keys, accept_unsigned=accept_unsigned, clock=self.wall, max_lead_s=self.max_lead_s)

    def rekey(self, fleet: bytes | None, vessels: Mapping[int, bytes] | None,
              previous_fleet: bytes | None, previous_vessels: Mapping[int, bytes] | None,
              verifiers: Iterable[tuple[int, SignatureVerifier | None]], encoders: Iterable[Encoder]) -> None:
        """:meth:`update`, then re-key each link's verifier (``(network, verifier)`` pairs) and encoder.

        The previous keys still verify telemetry; uplink is signed with the new ones at once.
        The verifiers keep their streams (a replay refused before is refused after), so nothing
        is dropped and nothing replayed gets in.

        Raises
        ------
        ConfigError
            When the reload would turn signing on or off (that takes a restart); nothing changes.
        """
        from ..errors import ConfigError

        if self.any != (fleet is not None or bool(vessels)):
            raise ConfigError(f"key reload: turning signing {'off' if self.any else 'on'} needs a restart; "
                              "keys unchanged")
        self.update(fleet, vessels, previous_fleet, previous_vessels)
        for network, verifier in verifiers:
            if verifier is not None:
                verifier.rekey(self.key_map(network))
        for encoder in encoders:
            encoder.signing_key = self.encoder_key

    def summary(self, verifiers: Iterable[SignatureVerifier | None] = ()) -> dict:
        """Fingerprints (never keys) of what is held, for ``status``, and ``previous_key_frames``:
        the telemetry frames the previous keys verified (retire them once it stops growing)."""
        fp = lambda k: None if k is None else fingerprint(k)  # noqa: E731
        old = {self.previous_fleet, *self.previous_vessels.values()} - {None}
        return {"fleet": fp(self.fleet), "previous_fleet": fp(self.previous_fleet),
                "vessels": {str(v): fp(k) for v, k in sorted(self.vessels.items())},
                "previous_vessels": {str(v): fp(k) for v, k in sorted(self.previous_vessels.items())},
                "previous_key_frames": sum(n for v in verifiers if v is not None
                                           for k, n in v.accepted_by_key.items() if k in old)}


__all__ = ["FleetKeys"]
