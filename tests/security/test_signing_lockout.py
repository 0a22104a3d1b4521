"""The issue's lock-out, in-process on the simulated clock: a holder of the fleet key sends vessel
1's stream a frame every 9.5 s dated 9.9 s ahead (inside the 10 s lead bound). It used to refuse the
boat's telemetry for 9.9 s of every 9.5 s (5.0 -> 0.25 states/s, vessel declared lost); the verifier
now moves the stream only to the GCS's clock, so the boat's rate stays what it was (600 of 600
samples; 5 of 600 on the code before). The same on a boat, against the GCS's heartbeats: 600 of 600
taken and no failsafe (266 of 600 and the GCS-loss failsafe before)."""

from __future__ import annotations

import dataclasses

import dialect as mav
from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder
from gcs.core import CoreConfig, GcsCore

FLEET = bytes(range(32))
T0_UNIX = 1.8e9
RUN_S = 120
HB = mav.MAVLink_heartbeat_message(
    mav.MAV_TYPE_SURFACE_BOAT,
    mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
    mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    10,
    mav.MAV_STATE_ACTIVE,
    3,
)


def _run(attack: bool) -> tuple[GcsCore, int, int]:
    """Vessel 1 sends 5 samples a second for RUN_S simulated seconds, one batch a second; returns
    the core, the samples it took from vessel 1 and the forged frames sent."""
    now = [0.0]
    wall = lambda: T0_UNIX + now[0]  # noqa: E731  (the GCS's UTC, on the simulated clock)
    core = GcsCore(CoreConfig(), signing_key=FLEET, wall=wall)
    core.add_link("radio")
    boat = Encoder(1, 1, signing_key=FLEET, clock=wall)
    holder = Encoder(1, 1, signing_key=FLEET, clock=lambda: wall() + 9.9)
    base = realistic_samples(5)
    forged = 0
    for k in range(RUN_S * 10):  # 0.1 s steps
        now[0] = k / 10
        if k % 10 == 0:
            t_ms = k * 100
            batch = dm.SampleBatch(
                tuple(
                    dataclasses.replace(s, time_boot_ms=t_ms + 200 * i) for i, s in enumerate(base)
                )
            )
            core.receive("radio", ("boat", 1), boat.encode(batch), now[0])
        if attack and k % 95 == 5:  # every 9.5 s, between two of the boat's batches
            core.receive("radio", ("holder", 9), holder.encode(HB), now[0])
            forged += 1
        core.tick(now[0])
    return core, core.stats["samples"], forged


def test_a_key_holder_every_9_5_s_dated_9_9_s_ahead_does_not_lock_vessel_1_out() -> None:
    _, quiet, _ = _run(attack=False)
    core, attacked, forged = _run(attack=True)
    assert forged >= 12 and quiet >= 5 * RUN_S * 0.95
    assert attacked >= 0.95 * quiet, f"{attacked} of {quiet} samples under attack"
    assert core.refused["replay"] == 0 and core.refused["future"] == 0
    assert not core.registry.vessels[1].lost


def _boat_run(attack: bool) -> tuple[int, int, bool]:
    """A SITL boat (sans-IO, simulated UTC) hears the GCS's heartbeat 5 times a second for RUN_S
    s; returns the GCS frames it took, the forged ones sent, and whether its failsafe fired."""
    from planner import GeoOrigin
    from simulator.fleet import SimFleet
    from simulator.guidance import GuidanceParams

    sim = SimFleet(
        1,
        GeoOrigin(57.0525, 9.9270),
        guidance=GuidanceParams(gcs_timeout_s=5.0),
        seed=3,
        signing_key=FLEET,
        utc_at_boot_s=T0_UNIX,
    )
    boat, now = sim.cores[0], [0.0]
    gcs = Encoder(255, 190, signing_key=FLEET, clock=lambda: T0_UNIX + now[0])
    holder = Encoder(255, 190, signing_key=FLEET, clock=lambda: T0_UNIX + now[0] + 9.9)
    beacon = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    forged, failsafe = 0, False
    for k in range(RUN_S * 10):  # 0.1 s steps
        now[0] = k / 10
        sim.advance_to(now[0])
        boat.poll(now[0])
        if k % 2 == 0:
            boat.receive(gcs.encode(beacon), now[0])
        if attack and k % 95 == 5:  # every 9.5 s, between two heartbeats
            boat.receive(holder.encode(beacon), now[0])
            forged += 1
        failsafe |= boat.follower.failsafe
    return boat.stats["frames_in"] - forged, forged, failsafe


def test_the_same_key_holder_does_not_lock_the_gcs_out_of_a_boat() -> None:
    quiet, _, _ = _boat_run(attack=False)
    taken, forged, failsafe = _boat_run(attack=True)
    assert forged >= 12 and quiet == 5 * RUN_S
    assert taken >= 0.95 * quiet, f"{taken} of {quiet} GCS frames under attack"
    assert not failsafe
