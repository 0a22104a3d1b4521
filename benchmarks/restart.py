"""A GCS killed mid-mission and restarted: what the channel does after, restored plan against
cold start.

    python benchmarks/restart.py [--boats 4] [--gap 3] [--seeds 1 2 3] [--after 60]

In process and seeded (GCS core, SITL boats and the radio model on one simulated clock,
:class:`gcs.sitl.harness.Harness`), at 5 % frame loss: the boats join, get a mission each and
sail 40 s; the GCS dies (its durable records as the state DB last had them), the boats sail on
``--gap`` s without it, and a new core takes the records back. Two restarts from the same state,
side by side (the peer is the restart before issue 32, which took the vessels and missions only):

- ``restored``: the vessels and missions and each network's link plan with what every boat
  acknowledged (:mod:`gcs.core.durability`); the new core listens for the phase the boats keep
  and beacons at it.
- ``cold``: the vessels and missions only: the new core plans anew and beacons at a phase of
  its own.

Printed per seed and summed: collisions and lost declarations in the ``--after`` s after the
restart, OCEANO_LINK_PLAN frames sent, the boats' slots dropped, the time to the first beacon,
the cycles from it until every boat is heard in its slot every cycle (back to plan: each of the
4 boats heard in 2 cycles in a row, counted from the first beacon), and the sub-waypoints the
missions advanced.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(
    0, str(Path(__file__).resolve().parents[1])
)  # the repository, before benchmarks/gcs.py

import dialect as mav
from dialect.stream import Frame, FrameParser
from gcs.core import Alive, CoreConfig, GcsCore, Send
from gcs.sitl.harness import Harness
from simulator.fleet import SimFleet
from simulator.radio import RadioChannel, RadioParams


def _run(seed: int, boats: int, gap_s: float, after_s: float, restored: bool) -> dict:
    cfg = CoreConfig()
    core = GcsCore(cfg)
    sim = SimFleet(boats, cfg.origin, seed=seed)
    radio = RadioChannel(RadioParams(loss_p=0.05), seed=seed)
    h = Harness(core, sim, radio, keep_states=False)
    h.run(15.0)
    for s in range(1, boats + 1):
        core.command(
            {
                "verb": "assign",
                "vessel": s,
                "start": True,
                "waypoints": [[0.0, 20.0 * s], [400.0, 20.0 * s], [400.0, 20.0 * s + 60.0]],
            },
            h.t_s,
        )
    h.run(40.0)
    vessels = core.snapshot(sorted(core.vessels))
    core.dirty_channels = set(core.channels)
    channels = core.take_dirty_channels() if restored else []
    h.gcs_muted = True
    h.run(gap_s)
    new = GcsCore(cfg)
    new.add_link("radio", datagram=True)
    new.restore(vessels, channels)
    at = {v.vid: v.path.current_index for v in new.vessels.values()}
    counts = {"lost": 0, "plans_sent": 0}
    parser = FrameParser(datagram=True)

    def on_action(a, t_s: float) -> None:
        if isinstance(a, Alive) and not a.alive:
            counts["lost"] += 1
        elif isinstance(a, Send):
            counts["plans_sent"] += sum(
                isinstance(e, Frame) and e.msgid == mav.MAVLINK_MSG_ID_OCEANO_LINK_PLAN
                for e in parser.feed(a.data)
            )

    h.gcs, h.gcs_muted, h.on_action = new, False, on_action
    collisions0, restart_s = radio.stats.collisions, h.t_s
    first_beacon = None
    heard_cycles: list[set[int]] = []
    back = None
    while h.t_s < restart_s + after_s:
        h.run(0.05)
        if first_beacon is None and new.stats["beacons"]:
            first_beacon = h.t_s
        plan = new.plan
        if first_beacon is None or plan is None:
            continue
        k = int((h.t_s - first_beacon) / plan.cycle_s)
        while len(heard_cycles) <= k:
            heard_cycles.append(set())
        heard_cycles[k] |= {
            vid
            for vid, r in new.registry.vessels.items()
            if r.heard
            and h.t_s - r.last_seen_s < 0.05 + 1e-9
            and plan.slot_of(vid) is not None
            and new.vessels[vid].plan_id_acked == plan.plan_id
        }
        if (
            back is None
            and k >= 1
            and len(heard_cycles[k - 1]) == boats
            and len(heard_cycles[k]) == boats
        ):
            back = k
    return {
        "collisions": radio.stats.collisions - collisions0,
        "lost": counts["lost"],
        "plans_sent": counts["plans_sent"],
        "slots_dropped": sum(sum(c.schedule.plans_dropped.values()) for c in sim.cores),
        "first_beacon_s": None if first_beacon is None else round(first_beacon - restart_s, 2),
        "back_cycles": back,
        "advanced": sum(v.path.current_index - at[v.vid] for v in new.vessels.values()),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--boats", type=int, default=4)
    ap.add_argument("--gap", type=float, default=3.0, help="seconds the boats sail without a GCS")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--after", type=float, default=60.0, help="seconds judged after the restart")
    args = ap.parse_args()
    print(
        f"{args.boats} boats at 5 % loss, GCS killed mid-mission, {args.gap:g} s without it, "
        f"{args.after:g} s judged after the restart"
    )
    total = {"restored": {}, "cold": {}}
    for seed in args.seeds:
        for how in ("restored", "cold"):
            r = _run(seed, args.boats, args.gap, args.after, how == "restored")
            print(
                f"  seed {seed} {how:>8}: {r['collisions']:4d} collisions, {r['lost']:2d} lost, "
                f"{r['plans_sent']:3d} link plans sent, {r['slots_dropped']:2d} slots dropped, "
                f"first beacon {r['first_beacon_s']} s, back to plan in {r['back_cycles']} cycles, "
                f"{r['advanced']} sub-waypoints advanced"
            )
            for key in ("collisions", "lost", "plans_sent", "slots_dropped", "advanced"):
                total[how][key] = total[how].get(key, 0) + r[key]
    a, b = total["restored"], total["cold"]
    print(f"total restored: {a}")
    print(f"total cold:     {b}")
    print(
        f"cold / restored: collisions {b['collisions']}/{a['collisions']}, "
        f"lost {b['lost']}/{a['lost']}, "
        f"missions advanced x{a['advanced'] / max(1, b['advanced']):.2f} when restored"
    )


if __name__ == "__main__":
    main()
