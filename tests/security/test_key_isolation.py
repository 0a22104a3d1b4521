"""Keys that isolate, in the sans-IO core: with per-boat keys, the fleet key (which every boat
holds) no longer verifies a boat's telemetry, so it can neither move vessel 1 nor acknowledge
its path; vessels without a key of their own still verify with it (the weaker model)."""

from __future__ import annotations

import dataclasses

from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder
from gcs.core import CoreConfig, GcsCore, Publish

FLEET, OWN1 = bytes(range(32)), bytes(range(40, 72))
T0_UNIX = 1.8e9


def _batch(enc: Encoder, t_ms: int, x_m: float = 0.0) -> bytes:
    samples = [
        dataclasses.replace(s, time_boot_ms=t_ms + 200 * i, x_m=s.x_m + x_m)
        for i, s in enumerate(realistic_samples(5))
    ]
    return enc.encode(dm.SampleBatch(tuple(samples)))


def test_the_fleet_key_cannot_speak_for_a_vessel_with_its_own_key() -> None:
    now = [0.0]
    core = GcsCore(
        CoreConfig(), signing_key=FLEET, vessel_keys={1: OWN1}, wall=lambda: T0_UNIX + now[0]
    )
    core.add_link("radio")
    boat1 = Encoder(1, 1, signing_key=OWN1, clock=lambda: T0_UNIX + now[0])
    boat2 = Encoder(2, 1, signing_key=FLEET, clock=lambda: T0_UNIX + now[0])  # no key of its own
    holder = Encoder(
        1, 1, signing_key=FLEET, clock=lambda: T0_UNIX + now[0]
    )  # boat 2, say, as vessel 1
    published = []
    for k in range(10):
        now[0] = float(k)
        for data in (_batch(boat1, 1000 * k), _batch(boat2, 1000 * k)):
            published += core.receive("radio", "boats", data, now[0])
        core.tick(now[0])
    assert sorted(core.vessels) == [1, 2]
    _, actions = core.command(
        {"verb": "assign", "vessel": 1, "waypoints": [[0.0, 0.0], [40.0, 0.0]], "start": True},
        now[0],
    )
    path = next(a.payload for a in actions if isinstance(a, Publish) and a.what == "path")
    # The holder: samples 3 km off, dated later than the boat's, and an acknowledgement of the
    # whole path, all in vessel 1's name and signed with the fleet key.
    now[0] = 10.5
    uplink = core.vessels[1].path
    total = uplink.total
    forged = [
        _batch(holder, 11_000, x_m=3000.0),
        holder.encode(dm.PathAck(path["path_id"], 0, total, total - 1)),
    ]
    for data in forged:
        published += core.receive("radio", "holder", data, now[0])
    assert core.refused["bad_signature"] == 2
    states = [
        a.payload
        for a in published
        if isinstance(a, Publish) and a.what == "state" and a.payload["vessel"] == 1
    ]
    genuine_max_m = (
        max(abs(s.x_m) for s in realistic_samples(5)) + 100.0
    )  # the fused track, not 3 km off
    assert states and max(abs(s["x_m"]) for s in states) < genuine_max_m
    # Its path is not taken for done: the uplink still has the rest of it to send.
    assert core.vessels[1].path is uplink and not uplink.finished and uplink.held_end < total
