"""Splices: where a boat replanned under way is planned from, and when the link lets it be.

A route replanned for a boat under way reaches it only with its first window; the
boat sails on along the path it holds meanwhile. So it is planned from where the boat will be
then (:meth:`Splicer.start_pose`): the held path walked ahead by the first window's expected
latency (:func:`gcs.uplink.first_window_latency_s`: half a cycle, then the slots the windows and
ARM/AUTO commands of the boats replanned together take, for the last of them (one served sooner
is short of the point, on the path the new one continues; one served later would be past it);
the slot less its share of a join window naming released slots), never past the last
sub-waypoint held (where it stops: no window fits, ``splices_to_held_end``), on its heading there.
The core plans a path that begins on the held path as a splice
(:func:`gcs.core.paths.splice_heading`).
Counted: ``splices``, ``spliced_m``. A loss/back reallocation also waits while a survey boat has
not taken its channel's plan or its uplink has no room for a window (``link_waits``, at most
:data:`LINK_WAIT_MAX_S`): in the survey demo, after the lost boat's slot was given back, no
window went to any boat for 90-120 simulated s (the join window named the released slot every
cycle: the core now names it only where a window still fits, or every
:data:`gcs.core.channel.RELEASED_EVERY_CYCLES` cycles); one stopped 36 m off its new path.

:class:`Splicer` is the survey desk's (:mod:`gcs.survey.desk`) part that reads the core's links
and paths for these two questions; it counts into the desk's ``stats`` (sans-IO, no clock of its
own: every answer is for the ``now_s`` it is given).
"""

from __future__ import annotations

import math

from ..core.channel import RELEASED_EVERY_CYCLES
from ..core.core import MODE_AUTO
from ..core.join import MAX_JOINED
from ..core.paths import ahead_on_path
from ..core.transmit import (
    JOIN_FRAME_BYTES,
    SMALLEST_WINDOW_BYTES,
    WINDOW_OVERHEAD_BYTES,
    WINDOW_POINT_BYTES,
)
from ..uplink import PathUplink, first_window_latency_s
from .book import SurveyBook

#: A splice shorter than this (m) is none: the route starts where the boat is.
SPLICE_MIN_M = 1.0
#: The ARM and AUTO commands that the core's ``start`` queues with a replanned boat's first window
#: (two COMMAND_LONG frames, B on the air: MAVLink 2 header and checksum, trailing zeros trimmed).
COMMAND_FRAME_BYTES = 2 * 44
#: Cycles added to the first window's expected latency: one lost window's retry
#: (:meth:`gcs.uplink.UplinkTiming.timeout`, two cycles). Planned from short of where the boat is
#: when its window lands, the new path starts behind it (a survey e2e: 4 of 18 windows retried on
#: a flickering sped-up link, a boat 5.7 m off at its splice); planned from further on, the boat
#: only sails its held path a little longer, and stops at its held end at worst.
RETRY_CYCLES = 2.0
#: A loss/back reallocation waits at most this long (s) for the survey's boats to take their
#: channel's current link plan and for their uplink to have room for a window again.
LINK_WAIT_MAX_S = 150.0


class Splicer:
    """Start poses and link waits of the survey desk's replanned boats (module docstring);
    ``stats`` is the desk's counters (``splices``, ``spliced_m``, ``splices_to_held_end``,
    ``link_waits``)."""

    def __init__(self, core, stats: dict) -> None:
        self.core = core
        self.stats = stats
        self._wait_from: dict[str, float] = {}  # survey -> since when it waits for the link (s)

    def position(self, vid: int) -> tuple[float, float, float] | None:
        """Vessel ``vid``'s fused position and heading (local ENU m, rad), or None."""
        v = self.core.vessels.get(vid)
        if v is None or v.fused is None:
            return None
        return float(v.fused.x_m), float(v.fused.y_m), float(v.fused.heading_rad)

    def start_pose(
        self, vid: int, now_s: float, replanned: int = 1
    ) -> tuple[float, float, float] | None:
        """Where to plan boat ``vid``'s new route from (local ENU m, rad): where it will be when
        the first window of it lands, one of ``replanned`` boats planned together (module
        docstring); a boat not sailing (AUTO) a path it holds: :meth:`position`."""
        here = self.position(vid)
        v = self.core.vessels.get(vid)
        path = None if v is None else v.path
        if (
            here is None
            or not isinstance(path, PathUplink)
            or path.finished
            or v.mode != MODE_AUTO  # (any speed: one stopped for windows sets off when they come)
        ):
            return here
        ch = self.core.channels.get(v.network)
        plan = None if ch is None else ch.plan
        if plan is None:
            return here
        per_cycle = _window_room(ch, plan, now_s)
        if per_cycle < SMALLEST_WINDOW_BYTES:  # none fits for now: it stops at its held end
            latency_s = math.inf
            self.stats["splices_to_held_end"] = self.stats.get("splices_to_held_end", 0) + 1
        else:
            window = WINDOW_OVERHEAD_BYTES + WINDOW_POINT_BYTES * path.window_points
            latency_s = (
                first_window_latency_s(
                    plan.cycle_s,
                    per_cycle,
                    plan.gcs_slot_s,
                    min(window, per_cycle) + COMMAND_FRAME_BYTES,
                    max(replanned, 1),
                )
                + RETRY_CYCLES * plan.cycle_s
            )
        end = path.may_hold_end  # a window in flight is sailed on (it came before the new one)
        ahead = ahead_on_path(path.points, path.current_index, here[:2], latency_s, end)
        if ahead.ahead_m < SPLICE_MIN_M:
            return here
        self.stats["splices"] += 1
        self.stats["spliced_m"] = round(self.stats["spliced_m"] + ahead.ahead_m, 1)
        return ahead.x_m, ahead.y_m, ahead.heading_rad

    def link_settled(self, book: SurveyBook, now_s: float, gone: set[int]) -> bool:
        """Whether every boat of ``book`` but the ``gone`` has taken its channel's current link
        plan (or the survey has waited :data:`LINK_WAIT_MAX_S` for it): until then the uplink
        carries the plan, not windows."""
        sid = book.survey_id
        channels = getattr(self.core, "channels", None)
        if not channels:  # no link planned (a core without one): nothing to wait for
            return True
        for vid in sorted(book.boats - gone):  # one lost a moment too: it still gets its slot
            v = self.core.vessels.get(vid)
            ch = None if v is None else channels.get(v.network)
            plan = None if ch is None else ch.plan
            if plan is not None and (
                (plan.slot_of(v.sysid) is not None and v.plan_id_acked != plan.plan_id)
                or _window_room(ch, plan, now_s) < SMALLEST_WINDOW_BYTES
            ):
                since = self._wait_from.setdefault(sid, now_s)
                if now_s - since < LINK_WAIT_MAX_S:
                    self.stats["link_waits"] = self.stats.get("link_waits", 0) + 1
                    return False
        self._wait_from.pop(sid, None)
        return True


def _window_room(ch, plan, now_s: float) -> int:
    """The bytes a cycle's GCS slot leaves for windows on average (``ch``'s channel, ``plan`` its
    plan): less the share of a join window naming released slots (53 B for one slot) that comes
    to a cycle. The core names them only in a cycle where the smallest window still fits after
    it, or every :data:`~gcs.core.channel.RELEASED_EVERY_CYCLES` cycles, for
    :data:`~gcs.core.channel.RELEASED_LISTED_S` after a slot is given back."""
    released = ch.released_ids(now_s)
    join = JOIN_FRAME_BYTES + MAX_JOINED + len(released) if released else 0
    return plan.uplink_bytes_per_cycle - math.ceil(join / RELEASED_EVERY_CYCLES)


__all__ = [
    "COMMAND_FRAME_BYTES",
    "LINK_WAIT_MAX_S",
    "RETRY_CYCLES",
    "SMALLEST_WINDOW_BYTES",
    "SPLICE_MIN_M",
    "Splicer",
]
