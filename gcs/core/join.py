"""Where vessels without a slot may ask for one: the join window of each cycle (sans-IO).

Boats switched on together must not talk over the planned slots, nor over each other for long.
Each cycle the GCS announces, right after its beacon, a window of minislots (an OCEANO_JOIN_WINDOW)
in which a vessel without a slot sends its HEARTBEAT in one minislot chosen at random, after a
random number of windows that doubles with every unanswered try (binary exponential backoff, as
802.11 and slotted ALOHA do). The window is the one the plan keeps after the vessel slots while
there is room (:func:`gcs.core.linkplan.plan_channel`: a fleet that is still joining has most of
the cycle), else two minislots taken from the end of the GCS's uplink slot every
``every_cycles`` cycles (the others carry the link plans). The same message lists the vessels
heard and given a slot whose OCEANO_LINK_PLAN is still on its way: they stop asking, and those
whose slot was released (not heard for long), which drop it. It goes every cycle while the plan
keeps a window or anyone joins, else every ``every_cycles`` cycles, so that a boat switched on
later still finds one. The released slots are named only in the cycles the transmitter picks
(:data:`gcs.core.channel.RELEASED_EVERY_CYCLES`): the list makes the frame 33 B longer, which a
full channel's uplink cannot give every cycle without starving the path windows.
"""

from __future__ import annotations

from dataclasses import dataclass

from dialect.messages import JoinWindow

from .linkplan import HEARTBEAT_BYTES, ChannelPlan

MAX_MINISLOTS = 64
MAX_JOINED = 32


@dataclass(frozen=True)
class JoinOffer:
    """The window of one cycle and the share of the GCS's uplink slot it takes (s)."""

    window: JoinWindow
    uplink_taken_s: float


def join_window(
    plan: ChannelPlan,
    cycle_index: int,
    joining: list[int],
    unplanned: bool,
    minislot_s: float,
    every_cycles: int,
    released: tuple[int, ...] = (),
) -> JoinOffer | None:
    """The join window of this cycle (None: none offered).

    Parameters
    ----------
    plan : ChannelPlan
        The plan in force.
    cycle_index : int
        How many cycles the channel has run (the window is offered every ``every_cycles``).
    joining : list of int
        System ids with a slot in ``plan`` that have not acknowledged it.
    unplanned : bool
        Whether vessels heard on the channel have no slot yet (a replan is coming).
    minislot_s : float
        One request's airtime and guard (s).
    released : tuple of int
        System ids whose slot was released lately: named in the window, they drop it.
    """
    busy = bool(joining) or unplanned
    due = cycle_index % max(1, every_cycles) == 0
    roomy = (
        plan.join_len_s >= 2 * minislot_s - 1e-9
    )  # the plan keeps a window: offer it every cycle
    if minislot_s <= 0 or not (busy or due or roomy):
        return None
    start = plan.join_start_s
    n = int(plan.join_len_s / minislot_s + 1e-9)
    if busy and n >= 2:
        # Vessels are joining: the window takes all the free time after the slots but one
        # minislot (the plan keeps a share of it free otherwise). Its minislots are what the
        # requests of a fleet switched on together spread over; at 9 of 12 planned, the plan's
        # share gave 4 minislots to 3-5 requests.
        beacon_s = HEARTBEAT_BYTES / plan.bytes_per_s
        n = max(
            n, int((plan.cycle_s - beacon_s - plan.contention_s - start) / minislot_s + 1e-9) - 1
        )
    taken = 0.0
    if n < 2:
        # The channel is full: the window comes out of the GCS's slot, and only every few
        # cycles, so the link plans of the vessels just heard still go out in the others.
        if not due or plan.gcs_slot_s < 4 * minislot_s:
            return None
        beacon_s = HEARTBEAT_BYTES / plan.bytes_per_s
        n, start, taken = 2, plan.gcs_slot_s - 2 * minislot_s - beacon_s, 2 * minislot_s
    window = JoinWindow(
        plan.plan_id,
        round(start, 3),
        min(n, MAX_MINISLOTS),
        minislot_s,
        tuple(sorted(joining))[:MAX_JOINED],
        released,
    )
    return JoinOffer(window, taken)


__all__ = ["JoinOffer", "join_window"]
