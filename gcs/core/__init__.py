"""The GCS protocol core (sans-IO): link bytes in, fused states, uplink frames and payloads out.

:class:`GcsCore` (:mod:`gcs.core.core`) composes the parts: the inbound frames
(:mod:`gcs.core.inbound`), the fleet's membership (:mod:`gcs.core.membership`), the outbound
cycles (:mod:`gcs.core.outbound`), path assignment (:mod:`gcs.core.assignment`), status and
durable records (:mod:`gcs.core.ledger`, :mod:`gcs.core.durability`), a
:class:`~gcs.core.channel.Channel` per network, the payload builders (:mod:`gcs.core.payloads`),
the path checks (:mod:`gcs.core.paths`), the operator verb table (:mod:`gcs.core.commands`) and,
per vessel with a path, a :class:`~gcs.core.mission.MissionUplink`. This face exports what the
service, the replay, the simulator harness and the tests use.
"""

from .channel import REPLAN_MIN_INTERVAL_S, Channel
from .commands import CommandError
from .core import GcsCore
from .mission import MissionSettings, MissionUplink, mission_type
from .model import (
    Action,
    Alive,
    CoreConfig,
    Drive,
    Forget,
    Notice,
    Publish,
    Send,
    Soundings,
    Vessel,
)
from .paths import MAX_POSITION_M
from .payloads import SCHEMA_LINK, SCHEMA_PATH, SCHEMA_STATE, Payloads
from .replan import LOST_CYCLES
from .transmit import MIN_FRAME_BYTES

__all__ = [
    "LOST_CYCLES",
    "MAX_POSITION_M",
    "MIN_FRAME_BYTES",
    "REPLAN_MIN_INTERVAL_S",
    "SCHEMA_LINK",
    "SCHEMA_PATH",
    "SCHEMA_STATE",
    "Action",
    "Alive",
    "Channel",
    "CommandError",
    "CoreConfig",
    "Drive",
    "Forget",
    "GcsCore",
    "MissionSettings",
    "MissionUplink",
    "Notice",
    "Payloads",
    "Publish",
    "Send",
    "Soundings",
    "Vessel",
    "mission_type",
]
