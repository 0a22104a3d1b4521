"""Link faults, in process on one simulated clock: missions over loss, a burst and bit errors,
a silent boat declared lost, and a boat that loses the GCS holds station and then resumes.

The short version of ``benchmarks/faults.py`` (which sweeps more cases and prints a table).
"""

from __future__ import annotations

import numpy as np
import pytest

from gcs.core import Alive, CoreConfig, GcsCore
from gcs.sitl.harness import Harness, truth_at
from planner import GeoOrigin
from simulator.fleet import SimFleet
from simulator.radio import RadioChannel, RadioParams

ORIGIN = GeoOrigin(57.0525, 9.9270)
ROUTE = [[0.0, 0.0], [120.0, 0.0], [120.0, 60.0]]
SETTLE_S = 10.0


def _setup(
    params: RadioParams, *, boats: int = 1, seed: int = 2
) -> tuple[Harness, GcsCore, SimFleet]:
    core = GcsCore(CoreConfig(origin=ORIGIN))
    sim = SimFleet(boats, ORIGIN, seed=seed)
    h = Harness(core, sim, RadioChannel(params, seed=seed))
    h.run(SETTLE_S)
    for s in range(1, boats + 1):
        core.command(
            {
                "verb": "assign",
                "sysid": s,
                "waypoints": [[x, y - 10.0 * (s - 1)] for x, y in ROUTE],
                "start": True,
            },
            h.t_s,
        )
    return h, core, sim


def _sail(h: Harness, core: GcsCore, max_s: float = 300.0) -> bool:
    end = h.t_s + max_s
    while h.t_s < end:
        h.run(2.0)
        if all(v.path is not None and v.path.finished for v in core.vessels.values()):
            return True
    return False


def _rmse(h: Harness, sim: SimFleet, sysid: int) -> float:
    st = [p for p in h.stats.published if p["sysid"] == sysid]
    t = np.array([p["t_s"] for p in st])
    tx, ty = truth_at(sim, sysid - 1, t)
    return float(
        np.sqrt(
            np.mean(
                (np.array([p["x_m"] for p in st]) - tx) ** 2
                + (np.array([p["y_m"] for p in st]) - ty) ** 2
            )
        )
    )


@pytest.mark.parametrize(
    "name,params",
    [
        ("clean", RadioParams()),
        ("loss 20 %", RadioParams(loss_p=0.20)),
        ("burst 2 s", RadioParams(outages=((SETTLE_S + 40.0, SETTLE_S + 42.0),))),
        ("BER 1e-4", RadioParams(ber=1e-4)),
    ],
)
def test_mission_completes_over_a_faulty_link(name, params) -> None:
    h, core, sim = _setup(params)
    assert _sail(h, core), f"{name}: mission not finished by t = {h.t_s:.0f} s"
    v = core.vessels[1]
    assert (
        v.path.windows_acked >= 5
        and v.path.last_ack_delay_s is not None
        and v.path.last_ack_delay_s < 10.0
    )
    assert _rmse(h, sim, 1) < 1.0  # fused position error against truth (GNSS alone is 0.7 m)
    radio = h.radio.stats
    if params.loss_p:
        assert radio.dropped_random > 0.1 * radio.frames_sent
    if params.outages:
        assert radio.dropped_burst > 0
    if params.ber:
        assert radio.corrupted > 0 and core.stats["bad_frames"] > 0


def test_a_silent_boat_is_declared_lost_within_3_s() -> None:
    h, core, _sim = _setup(RadioParams(), boats=2)
    h.run(20.0)
    lost: list[tuple[int, float]] = []
    h.on_action = lambda a, t: (
        lost.append((a.vid, t)) if isinstance(a, Alive) and not a.alive else None
    )
    t_mute = h.t_s
    h.muted_boats.add(2)
    h.run(6.0)
    assert [s for s, _ in lost] == [2]  # only the silent one
    delay = lost[0][1] - t_mute
    assert 0.5 < delay <= 3.0 + h.dt_s
    h.muted_boats.clear()
    h.on_action = None
    assert _sail(h, core)  # it comes back and both finish


def test_a_boat_that_loses_the_gcs_holds_station_then_resumes() -> None:
    h, core, sim = _setup(RadioParams())
    boat = sim.cores[0]
    timeout = boat.follower.params.gcs_timeout_s
    h.run(25.0)
    t0 = h.t_s
    h.gcs_muted = True
    h.run(50.0)
    t1 = h.t_s
    assert boat.follower.progress.failsafe
    log = sim.truth(0)
    t = log.t_s
    moving = (t > t0) & (t < t0 + timeout)
    assert np.mean(log.speed_mps[moving]) > 1.5  # it kept going on the points it held
    held = (t > t1 - 10.0) & (t <= t1)
    assert np.mean(log.speed_mps[held]) < 0.2
    assert np.ptp(log.x_m[held]) < 3.0 and np.ptp(log.y_m[held]) < 3.0  # near one point
    assert not core.vessels[1].path.finished
    h.gcs_muted = False
    assert _sail(h, core)
    log = sim.truth(0)
    after = log.t_s > t1 + 10.0
    assert np.max(log.speed_mps[after]) > 1.5  # under way again


def test_radio_time_based_bursts_duplicates_and_reordering() -> None:
    from simulator.radio import GilbertElliott

    def run(params: RadioParams, n: int = 4000, gap_s: float = 0.1):
        ch = RadioChannel(params, seed=3)
        for i in range(n):
            ch.transmit(i * gap_s, "boats", i.to_bytes(2, "big") * 10)
        return ch, ch.flush()

    ge = GilbertElliott.bursts(2.0, 8.0)
    ch, out = run(RadioParams(burst=ge))
    assert ge.mean_loss == pytest.approx(0.2)
    assert 0.1 < ch.stats.dropped_burst / ch.stats.frames_sent < 0.3
    runs = np.diff(np.flatnonzero(np.diff([int.from_bytes(d.data[:2], "big") for d in out]) > 1))
    assert runs.size > 10  # many separate bursts, not one
    ch, out = run(RadioParams(dup_p=0.1))
    assert len(out) == 4000 + ch.stats.duplicated and 300 < ch.stats.duplicated < 500
    ch, out = run(RadioParams(reorder_p=0.1, reorder_delay_s=0.5))
    seq = [int.from_bytes(d.data[:2], "big") for d in out]
    assert sorted(seq) == list(range(4000)) and seq != sorted(seq) and ch.stats.reordered > 300
    ch, out = run(RadioParams(outages=((10.0, 12.0),)))
    assert ch.stats.dropped_burst == 20  # frames 100..119 are on the air during [10, 12)
    _, plain = run(RadioParams(loss_p=0.1))
    _, same = run(RadioParams(loss_p=0.1, dup_p=0.0, reorder_p=0.0))
    assert [d.data for d in plain] == [d.data for d in same]
