"""A tlog of what the MAVLink endpoint would have served: standard messages per vessel, from a
replay.

``oceano replay --standard-tlog OUT run.tlog`` runs the fusion again from the GCS's own tlog
(as :func:`gcs.records.replay.replay_states` does) and writes, for every vessel, the standard
messages the vehicle proxy (:mod:`gcs.proxy`) streams to QGroundControl or MAVProxy: HEARTBEAT,
SYS_STATUS, GLOBAL_POSITION_INT, ATTITUDE and VFR_HUD, built by the proxy's own builders
(:mod:`gcs.proxy.telemetry`, from :func:`gcs.proxy.fleet.vessel_view`) and sent from the
vessel's system id, component MAV_COMP_ID_AUTOPILOT1, as the proxy sends them. So any tool
that reads a tlog (mavlogdump, mavgraph, MAVExplorer, QGroundControl's log replay) draws the
tracks without the oceano dialect.

Timing, by the fused states: each message is written at the proxy's default interval
(:data:`gcs.proxy.streams.DEFAULT_INTERVALS_S`: GLOBAL_POSITION_INT and ATTITUDE at 2 Hz,
the rest at 1 Hz) on the vessel's own clock (the state's ``t_s``): with the first state of each
interval, none for an interval without one; or, for the position messages, with every state
(``every_state``). ``time_boot_ms`` is the state's ``t_s`` in ms, so a message names the fused
state it shows. A record's timestamp is when the GCS received the frame behind the state (Unix
time), less the state's age within that frame (a batch holds several moments), never before
the record written last.
"""

from __future__ import annotations

import math
import os
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import dialect as mav
from dialect.messages import GCS_SYSTEM_ID
from dialect.stream import Encoder

from ..core import CoreConfig, GcsCore, Publish
from ..errors import TlogError
from ..proxy.fleet import vessel_view
from ..proxy.streams import DEFAULT_INTERVALS_S
from ..proxy.telemetry import build
from .replay import source_system
from .tlog import read_tlogs, tlog_files

#: The messages written per vessel, in the order written when several are due together.
MESSAGES = (
    mav.MAVLINK_MSG_ID_HEARTBEAT,
    mav.MAVLINK_MSG_ID_SYS_STATUS,
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    mav.MAVLINK_MSG_ID_ATTITUDE,
    mav.MAVLINK_MSG_ID_VFR_HUD,
)
#: Written with every fused state under ``every_state`` (the track at the fusion's rate).
POSITION_MESSAGES = frozenset(
    {
        mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
        mav.MAVLINK_MSG_ID_ATTITUDE,
        mav.MAVLINK_MSG_ID_VFR_HUD,
    }
)
#: A tlog record's timestamp: microseconds since the Unix epoch, big-endian.
_STAMP = struct.Struct(">Q")
#: The default configuration of a replay (one instance, frozen).
_DEFAULT_CONFIG = CoreConfig()


@dataclass
class StandardTlogSummary:
    """What :func:`write_standard_tlog` wrote: states replayed, messages per vessel id and name."""

    states: int = 0
    messages: dict[int, dict[str, int]] = field(default_factory=dict)

    @property
    def total(self) -> int:
        return sum(sum(per.values()) for per in self.messages.values())


def timed_states(
    records: Iterable[tuple[float, bytes]], config: CoreConfig = _DEFAULT_CONFIG
) -> Iterator[tuple[float, GcsCore, list[dict]]]:
    """``(record time, core, state payloads)`` of every tlog record that gave fused states,
    replayed.

    The core is the replay's, just after the record: its vessel model (mode, armed) is what the
    proxy would have read then. The GCS's own frames (system id 255) are skipped.
    """
    core = GcsCore(config)
    core.add_link("replay", datagram=True)
    for t_s, frame in records:
        if source_system(frame) == GCS_SYSTEM_ID:
            continue
        states = [
            a.payload
            for a in core.receive("replay", "tlog", frame, t_s)
            if isinstance(a, Publish) and a.what == "state"
        ]
        if states:
            yield t_s, core, states


def standard_records(
    states: Iterable[tuple[float, GcsCore, list[dict]]],
    *,
    every_state: bool = False,
    time_scale: float = 1.0,
    summary: StandardTlogSummary | None = None,
) -> Iterator[tuple[float, bytes]]:
    """The ``(record time, frame)`` of the standard messages due at each of ``states`` (as
    :func:`timed_states` gives them), in time order.

    A record of a batch holds states of several moments: each is stamped as long before the
    record as it is older (boat clock, divided by ``time_scale``: the run's ``--time-scale``) than
    the vessel's latest state in that record, and never before what was written already, so a
    tool's time axis shows them spread as they happened.
    """
    if not time_scale > 0:
        raise ValueError(f"time_scale {time_scale}: must be positive")
    summary = summary if summary is not None else StandardTlogSummary()
    encoders: dict[int, Encoder] = {}
    # (vessel id, message id) -> the interval (of the boat clock) it was last written in: one per
    # interval, whatever the fusion's rate and the boats' clock jitter, none for an interval without
    # a state.
    last_slot: dict[tuple[int, int], int] = {}
    stamp_s = -math.inf
    for t_rec, core, payloads in states:
        latest_s: dict[int, float] = {}
        for p in payloads:
            latest_s[p["vessel"]] = max(latest_s.get(p["vessel"], -math.inf), p["t_s"])
        for payload in payloads:
            summary.states += 1
            v = core.vessels.get(payload["vessel"])
            if v is None:
                continue
            view = vessel_view(core, v, payload)
            stamp_s = max(stamp_s, t_rec - (latest_s[v.vid] - view.t_s) / time_scale)
            enc = encoders.get(v.vid)
            if enc is None:
                enc = encoders[v.vid] = Encoder(v.sysid, mav.MAV_COMP_ID_AUTOPILOT1)
            counts = summary.messages.setdefault(v.vid, {})
            for msgid in MESSAGES:
                key, slot = (v.vid, msgid), math.floor(view.t_s / DEFAULT_INTERVALS_S[msgid])
                if slot == last_slot.get(key) and not (every_state and msgid in POSITION_MESSAGES):
                    continue
                msg = build(msgid, view, round(view.t_s * 1000))
                if msg is None:
                    continue
                last_slot[key] = slot
                counts[msg.get_type()] = counts.get(msg.get_type(), 0) + 1
                yield stamp_s, enc.encode(msg)


def write_standard_tlog(
    source: str | Path,
    out: str | Path,
    config: CoreConfig = _DEFAULT_CONFIG,
    *,
    every_state: bool = False,
    time_scale: float = 1.0,
) -> StandardTlogSummary:
    """Replay tlog ``source`` (one file, or a rotated log's index, base name or folder) and write
    the standard tlog ``out`` (replaced); what was written.

    Raises :class:`~gcs.errors.TlogError` for a bad source (or ``out`` naming it) and ``OSError``
    when ``out`` cannot be written.
    """
    src, dst = Path(source), Path(out)
    if dst.exists() and any(os.path.samefile(f, dst) for f in tlog_files(src)):
        raise TlogError(f"{dst}: the standard tlog would replace its own source; name another file")
    summary = StandardTlogSummary()
    records = standard_records(
        timed_states(read_tlogs(src), config),
        every_state=every_state,
        time_scale=time_scale,
        summary=summary,
    )
    tmp = dst.with_name(dst.name + ".part")
    try:
        with open(tmp, "wb") as f:
            for t_rec, frame in records:
                f.write(_STAMP.pack(max(0, round(t_rec * 1e6))) + frame)
        os.replace(tmp, dst)
    finally:
        tmp.unlink(missing_ok=True)
    return summary


__all__ = [
    "MESSAGES",
    "StandardTlogSummary",
    "standard_records",
    "timed_states",
    "write_standard_tlog",
]
