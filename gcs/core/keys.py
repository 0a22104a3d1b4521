"""The fleet's MAVLink 2 signing keys: who may sign telemetry, and which key signs an uplink frame.

With a fleet key only, every boat holds it, every uplink frame is signed with it and it verifies
every boat's telemetry: any holder can speak for any boat (the weaker model, documented in the
README's key table). With per-boat keys (``<vessel id>.key``) a boat's own key signs what goes
to it and is the only key that verifies its telemetry: the fleet key then verifies only the
telemetry of boats without a key of their own, so neither another boat nor a holder of the fleet
key can forge a boat's samples or acknowledgements. Without a fleet key each boat holds only its
own, so the beacon goes once per vessel, signed for it.

A key rotation (``oceano keys rotate``, then a reload: :meth:`FleetKeys.rekey`) keeps each
previous key beside its successor: both verify telemetry until ``oceano keys retire`` drops the
previous one. The GCS reloads first and goes on signing a vessel's uplink with the previous key
until that vessel's telemetry shows the new one (a boat reloaded after the GCS signs with the new
key at once and verifies with both), so neither side refuses the other at any step; the beacon
and the join window, which every boat hears, keep the previous fleet key until it is retired
(the README's rotation procedure). ``wall`` (Unix s) bounds how far a signed timestamp may lead
and how old a new stream may start, and dates what the GCS signs; without it only the order
within a stream is checked.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from typing import Any

from dialect.signing import SignatureVerifier, fingerprint
from dialect.stream import Encoder

from ..vessel_id import network_of, sysid_of
from .radio import RADIO_STATUS_ID


class FleetKeys:
    """The fleet key and the per-vessel keys (32 bytes each) of one GCS, with the keys they replace.

    ``previous_fleet`` and ``previous_vessels``: the keys of a rotation's overlap, which still
    verify telemetry (never sign) until retired.
    """

    def __init__(
        self,
        fleet: bytes | None = None,
        vessels: Mapping[int, bytes] | None = None,
        wall: Callable[[], float] | None = None,
        max_lead_s: float | None = None,
        *,
        previous_fleet: bytes | None = None,
        previous_vessels: Mapping[int, bytes] | None = None,
    ) -> None:
        self.wall = wall
        self.max_lead_s = max_lead_s
        self.update(fleet, vessels, previous_fleet, previous_vessels)

    def update(
        self,
        fleet: bytes | None,
        vessels: Mapping[int, bytes] | None = None,
        previous_fleet: bytes | None = None,
        previous_vessels: Mapping[int, bytes] | None = None,
    ) -> None:
        """Hold these keys from now on (a reload); the core re-keys its verifiers after it."""
        self.fleet = fleet
        self.vessels = dict(vessels or {})
        self.previous_fleet = (
            previous_fleet if fleet is not None and previous_fleet != fleet else None
        )
        self.previous_vessels = {
            v: k
            for v, k in (previous_vessels or {}).items()
            if v in self.vessels and k != self.vessels[v]
        }
        self._moved: set[int] = set()  # vessels of the overlap whose telemetry showed the new key
        if not hasattr(self, "_verifiers"):
            self._verifiers: dict[
                int, list[SignatureVerifier]
            ] = {}  # network -> its links' verifiers

    @property
    def any(self) -> bool:
        return self.fleet is not None or bool(self.vessels)

    @property
    def beacon_per_vessel(self) -> bool:
        """No fleet key but boats' own: each boat can only check a beacon signed with its key."""
        return self.fleet is None and bool(self.vessels)

    @property
    def encoder_key(self) -> bytes | None:
        """The key an encoder starts with (each frame then names its own, :meth:`key_for`): the
        beacon's, the previous fleet key until it is retired, since every boat hears it."""
        if self.fleet is not None:
            return self.previous_fleet or self.fleet
        return next(iter(self.vessels.values()), None)

    def key_for(self, vid: int) -> bytes | None:
        """The key that signs frames for vessel ``vid``: its own, else the fleet's; during a
        rotation's overlap the previous one until ``vid``'s telemetry shows the new one."""
        own = vid in self.vessels
        current = self.vessels[vid] if own else self.fleet
        previous = self.previous_vessels.get(vid) if own else self.previous_fleet
        if previous is None or current is None or self.moved(vid):
            return current
        return previous

    def moved(self, vid: int) -> bool:
        """Whether vessel ``vid``'s latest telemetry was signed with its current key (checked once
        per vessel and rotation: a vessel that moved to the new key does not move back)."""
        if vid in self._moved:
            return True
        current = self.vessels.get(vid, self.fleet)
        if any(
            v.key_of.get(sysid_of(vid)) == current for v in self._verifiers.get(network_of(vid), ())
        ):
            self._moved.add(vid)
            return True
        return False

    def on_previous_key(self, vids: Iterable[int]) -> list[int]:
        """Of ``vids``, those whose uplink still goes with a previous key (no new-key frame heard
        yet)."""
        return [v for v in vids if self.key_for(v) not in (None, self.vessels.get(v, self.fleet))]

    def key_map(self, network: int) -> dict[int | None, tuple[bytes, ...]]:
        """``{sysid: keys}`` that may sign ``network``'s telemetry (``None``: boats without a
        key)."""
        fleet = tuple(k for k in (self.fleet, self.previous_fleet) if k is not None)
        keys: dict[int | None, tuple[bytes, ...]] = {None: fleet}
        for vid, key in self.vessels.items():
            if network_of(vid) == network:
                prev = self.previous_vessels.get(vid)
                keys[sysid_of(vid)] = (key,) if prev is None else (key, prev)
        return keys

    def verifier(self, network: int, accept_unsigned: bool = False) -> SignatureVerifier | None:
        """A verifier of ``network``'s telemetry (None: no key, nothing can be checked)."""
        keys = self.key_map(network)
        if not any(keys.values()):
            return None
        # A telemetry radio's own RADIO_STATUS is never signed (the radio holds no key), so it is
        # let through unsigned as ArduPilot does; what it can move is bounded: the radio's line in
        # status and the uplink gate (gcs.core.radio), which never holds the beacon back.
        v = SignatureVerifier(
            keys,
            accept_unsigned=accept_unsigned,
            allow_unsigned_msgids=(RADIO_STATUS_ID,),
            clock=self.wall,
            max_lead_s=self.max_lead_s,
        )
        self._verifiers.setdefault(network, []).append(v)
        return v

    def rekey(
        self,
        fleet: bytes | None,
        vessels: Mapping[int, bytes] | None,
        previous_fleet: bytes | None,
        previous_vessels: Mapping[int, bytes] | None,
        encoders: Iterable[Encoder] = (),
    ) -> None:
        """:meth:`update`, then re-key every verifier made by :meth:`verifier`, and ``encoders``.

        The verifiers keep their streams (a replay refused before is refused after), so nothing
        is dropped and nothing replayed gets in.

        Raises
        ------
        ConfigError
            When the reload would turn signing on or off (that takes a restart); nothing changes.
        """
        from ..errors import ConfigError

        if self.any != (fleet is not None or bool(vessels)):
            raise ConfigError(
                f"key reload: turning signing {'off' if self.any else 'on'} needs a restart; "
                "keys unchanged"
            )
        self.update(fleet, vessels, previous_fleet, previous_vessels)
        for network, verifiers in self._verifiers.items():
            for verifier in verifiers:
                verifier.rekey(self.key_map(network))
        for encoder in encoders:
            encoder.signing_key = self.encoder_key

    def summary(self, vids: Iterable[int] = ()) -> dict[str, Any]:
        """For ``status``: fingerprints (never keys) of what is held; ``previous_key_frames``, the
        telemetry frames the previous keys verified; ``on_previous_key``, the vessels of ``vids``
        whose uplink still goes with one (retire once it is empty)."""

        def fp(k: bytes | None) -> str | None:
            return None if k is None else fingerprint(k)

        old = {self.previous_fleet, *self.previous_vessels.values()} - {None}
        return {
            "fleet": fp(self.fleet),
            "previous_fleet": fp(self.previous_fleet),
            "vessels": {str(v): fp(k) for v, k in sorted(self.vessels.items())},
            "previous_vessels": {str(v): fp(k) for v, k in sorted(self.previous_vessels.items())},
            "previous_key_frames": sum(
                n
                for vs in self._verifiers.values()
                for v in vs
                for k, n in v.accepted_by_key.items()
                if k in old
            ),
            "on_previous_key": self.on_previous_key(sorted(vids)),
        }


__all__ = ["FleetKeys"]
