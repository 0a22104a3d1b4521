"""Several GCS processes on one Zenoh mesh: who owns which network, a standby, and the takeover.

The package is the mesh feature whole, in the order the data goes:

- :mod:`~gcs.mesh.presence`: this GCS's tokens on the bus (alive, one claim per network) and
  what it sees of the others, as events on a queue (I/O: zenoh).
- :mod:`~gcs.mesh.role`: :class:`MeshRole`, the sans-IO decision (owner, standby, fenced; a
  takeover, a fence, a conflict) and the transmit gate the core's transmitter reads.
- :mod:`~gcs.mesh.shell`: :class:`MeshShell`, the role's bus side (claims at start, the
  standby's feed of the primary's paths, the events drained on the service's loop).
- :mod:`~gcs.mesh.adopt`: sans-IO, on a core's tables: a standby's copy of the primary's
  missions, and the takeover of their uplink.
- :mod:`~gcs.mesh.watch`: :class:`MeshWatch`, what the service does of it all once a tick.

The claims themselves, as every bus client reads them (:class:`Claim`, the owners, the replies
of every GCS merged), are :mod:`gcs.bus.claims`: the bus's command client routes by them.
``role`` and ``adopt`` import no I/O; this face loads zenoh (through ``presence``).
"""

from __future__ import annotations

from ..bus.claims import Claim, alive_names, merge_replies, owners, winners
from .adopt import adopt_path, take_over
from .presence import Presence, default_name, wait_for_transport
from .role import (
    ClaimConflict,
    ClaimSeen,
    Fenced,
    GcsSeen,
    MeshEvent,
    MeshRole,
    RoleEvent,
    TookOver,
)
from .shell import MeshShell
from .watch import MeshWatch

__all__ = [
    "Claim",
    "ClaimConflict",
    "ClaimSeen",
    "Fenced",
    "GcsSeen",
    "MeshEvent",
    "MeshRole",
    "MeshShell",
    "MeshWatch",
    "Presence",
    "RoleEvent",
    "TookOver",
    "adopt_path",
    "alive_names",
    "default_name",
    "merge_replies",
    "owners",
    "take_over",
    "wait_for_transport",
    "winners",
]
