"""This GCS's role among several on one Zenoh mesh: owner of its networks, or standby for another.

:class:`MeshRole` is the sans-IO decision (this module imports no I/O): it takes what the bus
says of the other GCS processes (:class:`GcsSeen`, :class:`ClaimSeen`, put on a queue by
:class:`gcs.mesh.Presence`) and returns what this GCS must do (:class:`TookOver`,
:class:`Fenced`, :class:`ClaimConflict`). Its :attr:`MeshRole.fenced` set is the transmit gate the
core's transmitter reads: a network in it gets no beacon and no uplink.

Fencing, so that only one GCS ever transmits on a network: a standby starts with every network
fenced and opens them only when it takes over, with a term above the one it replaces; a GCS that
sees a claim of one of its networks in a higher term (a takeover it missed behind a cut link), or
in its own term while its own claim is new (two GCS started at once, and the start-up check of
:meth:`gcs.mesh.MeshShell.open` could not see the other yet), fences that network at once and
stays fenced, saying so, until it is restarted (a restarted GCS finds the networks owned and
refuses them, :class:`NetworkClaimed`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..bus.claims import Claim
from ..errors import NotOwner
from ..vessel_id import network_of


@dataclass(frozen=True)
class GcsSeen:
    """GCS ``name``'s ``alive`` token appeared (``alive``) or went."""

    name: str
    alive: bool


@dataclass(frozen=True)
class ClaimSeen:
    """A claim token appeared (``present``) or went."""

    claim: Claim
    present: bool


MeshEvent = GcsSeen | ClaimSeen


@dataclass(frozen=True)
class TookOver:
    """The standby took over ``networks`` from ``primary`` in ``term``."""

    primary: str
    term: int
    networks: tuple[int, ...]


@dataclass(frozen=True)
class Fenced:
    """``claim`` beats this GCS's own claim of its network: this GCS stops transmitting there."""

    claim: Claim


@dataclass(frozen=True)
class ClaimConflict:
    """Another GCS claims a network this one owns, with a claim this one beats (counted, said)."""

    claim: Claim


RoleEvent = TookOver | Fenced | ClaimConflict


@dataclass
class MeshRole:
    """The role of GCS ``name`` serving ``networks``; a standby when ``standby_for`` names a GCS."""

    name: str
    networks: frozenset[int]
    standby_for: str | None = None
    term: int = 1
    fenced: set[int] = field(default_factory=set)
    others: dict[tuple[str, int], Claim] = field(default_factory=dict)
    primary_seen: bool = False
    #: Unix time (s) of the takeover and of this GCS's first beacon after it, set by the service.
    took_over_wall_s: float | None = None
    first_beacon_wall_s: float | None = None
    beacons_at_takeover: int = 0
    #: When this GCS claimed its networks (:meth:`claimed`), and how long it counts as new.
    claimed_at_s: float | None = None
    grace_s: float = 3.0
    stats: dict[str, int] = field(
        default_factory=lambda: {
            "takeovers": 0,
            "claim_conflicts": 0,
            "networks_fenced": 0,
            "commands_not_owned": 0,
            "paths_refused": 0,
        }
    )

    def __post_init__(self) -> None:
        if self.standby:
            self.fenced.update(self.networks)

    @property
    def standby(self) -> bool:
        return self.standby_for is not None

    @property
    def listening(self) -> bool:
        """Whether this GCS only listens: a standby, or fenced off every network it has."""
        return self.standby or (bool(self.networks) and self.fenced >= self.networks)

    @property
    def role(self) -> str:
        return "standby" if self.standby else "fenced" if self.fenced else "primary"

    def first_term(self, taken: dict[int, Claim]) -> int:
        """The term to claim in at start: above any claim seen of these networks."""
        self.term = max([c.term for n, c in taken.items() if n in self.networks], default=0) + 1
        return self.term

    def claimed(self, now_s: float) -> None:
        """This GCS declared its claims at ``now_s`` (s, the caller's clock)."""
        self.claimed_at_s = now_s

    def _newcomer(self, now_s: float | None) -> bool:
        return (
            now_s is not None
            and self.claimed_at_s is not None
            and now_s - self.claimed_at_s < self.grace_s
        )

    def on_event(self, ev: MeshEvent, now_s: float | None = None) -> list[RoleEvent]:
        """Decide on one event seen at ``now_s`` (s, the clock of :meth:`claimed`)."""
        if isinstance(ev, GcsSeen):
            if ev.name != self.standby_for:
                return []
            if ev.alive:
                self.primary_seen = True
                return []
            return [self._take_over()] if self.primary_seen else []
        c = ev.claim
        if not ev.present:
            self.others.pop((c.name, c.network), None)
            return []
        self.others[(c.name, c.network)] = c
        if self.standby or c.network not in self.networks or c.network in self.fenced:
            return []
        # A higher term wins (a takeover); of two claims in one term the newer yields: a GCS
        # that claimed within the last grace_s yields to one it had not seen (both, if both are
        # new: nobody transmits rather than two), one that has held the network longer keeps it.
        if c.term > self.term or (c.term == self.term and self._newcomer(now_s)):
            self.fenced.add(c.network)
            self.stats["networks_fenced"] += 1
            return [Fenced(c)]
        self.stats["claim_conflicts"] += 1
        return [ClaimConflict(c)]

    def _take_over(self) -> TookOver:
        primary = self.standby_for
        assert primary is not None
        self.term = (
            max(
                [c.term for c in self.others.values() if c.network in self.networks] + [self.term],
                default=0,
            )
            + 1
        )
        self.standby_for = None
        self.fenced.clear()
        self.stats["takeovers"] += 1
        return TookOver(primary, self.term, tuple(sorted(self.networks)))

    def owner_of(self, network: int) -> str | None:
        """Who serves ``network`` now, as this GCS knows: itself, another GCS, or nobody."""
        if network in self.networks and network not in self.fenced:
            return self.name
        best = None
        for c in self.others.values():
            if c.network == network and (best is None or c.beats(best)):
                best = c
        return None if best is None else best.name

    def check_command(self, request: object) -> None:
        """Raise :class:`NotOwner` for a command about a vessel this GCS does not serve now."""
        if not isinstance(request, dict):
            return
        vid = request.get("vessel", request.get("sysid"))
        if not isinstance(vid, int) or isinstance(vid, bool) or vid < 0:
            return  # fleet-wide, or refused by the verb table
        network = network_of(vid)
        owner = self.owner_of(network)
        if owner == self.name:
            return
        if owner is None and network not in self.networks:
            return  # nobody owns it: the core says whether it knows the vessel
        self.stats["commands_not_owned"] += 1
        where = f"GCS {owner!r} owns it" if owner else "no GCS serves it now"
        raise NotOwner(
            f"vessel {vid} (network {network}): {where}; GCS {self.name!r} is "
            f"{self.role} for it"
            + (f" (send to oceano/<fleet>/gcs/{owner}/command)" if owner else "")
        )

    def describe(self) -> dict:
        """The ``mesh`` part of a status reply."""
        return {
            "name": self.name,
            "role": self.role,
            "term": self.term,
            "networks": sorted(self.networks),
            "fenced": sorted(self.fenced),
            "standby_for": self.standby_for,
            "took_over_wall_s": self.took_over_wall_s,
            "first_beacon_wall_s": self.first_beacon_wall_s,
            **self.stats,
        }


__all__ = [
    "ClaimConflict",
    "ClaimSeen",
    "Fenced",
    "GcsSeen",
    "MeshEvent",
    "MeshRole",
    "RoleEvent",
    "TookOver",
]
