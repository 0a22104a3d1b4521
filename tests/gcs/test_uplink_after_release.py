"""The uplink after a slot is released (issue 26), in process on the simulated clock (GCS core,
SITL boats, radio): the survey demo's plan, 4 boats with the depth slot and the 10x demo's guard
(0.04 s), which keeps 84 B a cycle for the GCS's uplink.

A join window that names a released slot is 53 B, and it went every cycle for the 120 s of
:data:`gcs.core.channel.RELEASED_LISTED_S`: no path window (48 B at least) fitted after it, and
no boat got one for 120 s after the dropped boat's slot was released (0 B of path windows from
31 s to 151 s after the boat went silent, seed 5). The survey's replanned boats waited for it.
"""

from __future__ import annotations

import itertools

import dialect as mav
from dialect.messages import JoinWindow
from dialect.stream import Frame, FrameParser
from gcs.core import CoreConfig, GcsCore, Notice, Send
from gcs.core.channel import RELEASED_EVERY_CYCLES, RELEASED_LISTED_S
from gcs.core.join import MAX_JOINED
from gcs.core.linkplan import SURVEY_DEPTH_BYTES_PER_S
from gcs.core.transmit import JOIN_FRAME_BYTES, SMALLEST_WINDOW_BYTES
from gcs.sitl.harness import Harness
from planner import bundled_mission_path, load_mission
from simulator.fleet import SimFleet
from simulator.radio import RadioChannel, RadioParams

MISSION = load_mission(bundled_mission_path())
DEMO_10X_GUARD_S = 0.04  # gcs.demo.config.DEMO_GUARD_WALL_S at --speed 10


def test_a_released_slot_never_starves_the_path_windows_and_its_boat_still_drops_it() -> None:
    core = GcsCore(
        CoreConfig(
            origin=MISSION.origin,
            guard_s=DEMO_10X_GUARD_S,
            depth_bytes_per_s=SURVEY_DEPTH_BYTES_PER_S,
        )
    )
    sim = SimFleet(4, MISSION.origin, seed=5)
    h = Harness(core, sim, RadioChannel(RadioParams(loss_p=0.05), seed=5), keep_states=False)
    parser = FrameParser(datagram=True)
    windows: list[tuple[float, int]] = []  # (GCS time s, bytes) of each path window sent
    listings: list[float] = []  # when a join window named a released slot
    released_at: list[float] = []
    tick = core.tick

    def spy(now_s: float) -> list:
        actions = tick(now_s)
        for a in actions:
            if isinstance(a, Notice) and a.text.startswith("link plan") and "3 vessels" in a.text:
                released_at.append(now_s)
            if not isinstance(a, Send):
                continue
            for f in parser.feed(a.data):
                if not isinstance(f, Frame):
                    continue
                if f.msgid == mav.MAVLINK_MSG_ID_OCEANO_PATH_WINDOW:
                    windows.append((now_s, len(a.data)))
                elif (
                    f.msgid == mav.MAVLINK_MSG_ID_OCEANO_JOIN_WINDOW
                    and JoinWindow.from_mavlink(f.message).released
                ):
                    listings.append(now_s)
        return actions

    core.tick = spy  # type: ignore[method-assign]
    while h.t_s < 10.0 and sum(v.fused is not None for v in core.vessels.values()) < 4:
        h.run(0.1)
    plan = core.plan
    assert plan is not None
    assert (len(plan.slots), plan.cycle_s, plan.uplink_bytes_per_cycle) == (4, 1.0, 84)
    # The window that names one released slot leaves less than the smallest path window.
    assert plan.uplink_bytes_per_cycle - (JOIN_FRAME_BYTES + MAX_JOINED + 1) < SMALLEST_WINDOW_BYTES
    for k, vid in enumerate(sorted(core.vessels)):  # 2 km lines: windows go all the run
        core.command(
            {
                "verb": "assign",
                "vessel": vid,
                "waypoints": [[20.0 * k, 0.0], [20.0 * k, 2e3]],
                "start": True,
            },
            h.t_s,
        )
    h.run(20.0)
    h.muted_boats.add(4)  # heard no more; it still hears the GCS
    h.run(40.0)
    assert len(released_at) == 1, released_at  # released 30 s after its last frame
    t0 = released_at[0]
    h.run(RELEASED_LISTED_S + 10.0 - (h.t_s - t0))
    during = [(t, n) for t, n in windows if t0 <= t < t0 + RELEASED_LISTED_S]
    # Path windows go all through the listing: before, 0 B for its whole 120 s; now 3339 B, the
    # longest wait between two windows 5.0 s (4.0 s in the 10 s after the listing ends: the
    # windows go when the boats need them).
    assert sum(n for _, n in during) >= 2000, sum(n for _, n in during)
    times = [t0] + [t for t, _ in during] + [t0 + RELEASED_LISTED_S]
    assert max(b - a for a, b in itertools.pairwise(times)) <= 6.0
    # The guarantee the listing exists for: named every RELEASED_EVERY_CYCLES cycles for
    # 120 s (24 times), and the boat that hears the GCS but is not heard dropped its slot.
    named = [t for t in listings if t0 <= t < t0 + RELEASED_LISTED_S + 1.0]
    assert len(named) == RELEASED_LISTED_S / RELEASED_EVERY_CYCLES, len(named)
    assert sim.cores[3].schedule.plans_dropped == {"released": 1}
    assert sim.cores[3].schedule.plan is None
