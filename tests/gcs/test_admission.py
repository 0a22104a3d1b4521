"""Who may join the fleet (sans-IO core): signatures, the roster, downgrades, retention, cycles."""

from __future__ import annotations

import dataclasses

import numpy as np

from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder, Frame, FrameParser
from gcs.core import CoreConfig, Forget, GcsCore, Publish, Send
from gcs.core.replan import lost_timeout_s

FLEET = bytes(range(32))
BOAT2 = bytes(range(100, 132))
OTHER = bytes(range(7, 39))
T0_UNIX = 1.8e9


def _frames(
    sysid: int, key: bytes | None = None, n: int = 10, clock=lambda: T0_UNIX, x_m: float = 0.0
) -> list:
    enc = Encoder(sysid, 1, signing_key=key, clock=clock)
    samples = [dataclasses.replace(s, x_m=s.x_m + x_m) for s in realistic_samples(n)]
    return [enc.encode(b) for b in dm.split_batches(samples, 5)]


def _published(actions, what: str = "state") -> list[dict]:
    return [a.payload for a in actions if isinstance(a, Publish) and a.what == what]


def test_a_keyed_gcs_refuses_unsigned_and_foreign_telemetry_and_takes_its_own() -> None:
    wall = [T0_UNIX]
    core = GcsCore(CoreConfig(), signing_key=FLEET, wall=lambda: wall[0])
    core.add_link("radio")
    out = []
    for f in _frames(1) + _frames(1, OTHER):
        out += core.receive("radio", ("10.0.0.9", 1), f, 1.0)
    assert not core.vessels and not _published(out) and not core.registry.vessels
    assert core.refused["unsigned"] == 2 and core.refused["bad_signature"] == 2
    for f in _frames(1, FLEET):
        out += core.receive("radio", ("boat", 1), f, 2.0)
    assert 1 in core.vessels and len(_published(out)) == 10
    assert core.status(2.0)["refused"]["unsigned"] == 2  # every counter reaches `status`


def test_per_boat_keys_cannot_sign_for_another_boat() -> None:
    core = GcsCore(CoreConfig(), vessel_keys={1: FLEET, 2: BOAT2})
    core.add_link("radio")
    for f in _frames(1, BOAT2):  # boat 2's key, in boat 1's name
        core.receive("radio", "spoofer", f, 1.0)
    assert 1 not in core.vessels and core.refused["bad_signature"] == 2
    for f in _frames(2, BOAT2):
        core.receive("radio", "boat2", f, 1.0)
    assert 2 in core.vessels
    # Its uplink is signed with its own key: a verifier holding only boat 2's key accepts it.
    sends = [a for a in core.tick(1.0) if isinstance(a, Send)]
    from dialect.signing import SignatureVerifier

    boat = FrameParser(datagram=True, verifier=SignatureVerifier(BOAT2))
    frames = [e for s in sends for e in boat.feed(s.data) if isinstance(e, Frame)]
    names = {f.message.msgname for f in frames if f.authenticated}
    assert {"HEARTBEAT", "OCEANO_ORIGIN"} <= names  # its own beacon too: it holds no fleet key


def test_an_unsigned_frame_in_a_signing_vessels_name_is_a_downgrade_and_moves_nothing() -> None:
    core = GcsCore(CoreConfig(), signing_key=FLEET)
    core.add_link("radio", accept_unsigned=True)  # stock boats without signing share this link
    for f in _frames(1, FLEET):
        core.receive("radio", ("boat", 1), f, 1.0)
    for f in _frames(1, None, x_m=4200.0):
        core.receive("radio", ("spoofer", 9), f, 1.5)
    assert core.refused["downgrade"] == 2
    assert core.registry.vessels[1].addr == ("boat", 1)  # the uplink still goes to the boat
    assert (
        abs(float(core.vessels[1].fused.x_m) - realistic_samples(10)[-1].x_m) < 5
    )  # not 4.2 km away
    for f in _frames(7, None):  # a stock boat without a key is the link's explicit choice
        core.receive("radio", ("stock", 7), f, 2.0)
    assert 7 in core.vessels


def test_the_roster_decides_who_gets_a_slot() -> None:
    core = GcsCore(CoreConfig(roster=frozenset({1, 2})))
    out = []
    for sysid in (1, 2, 10, 11, 12):
        for f in _frames(sysid):
            out += core.receive("l", ("h", sysid), f, 1.0)
    out += core.tick(1.0)
    assert sorted(core.vessels) == [1, 2] and core.refused["not_in_roster"] == 6
    assert {p["vessel"] for p in _published(out)} == {1, 2}
    assert len(core.plan.slots) == 2 and core.snapshot([10, 11, 12]) == []


def test_a_signed_timestamp_far_ahead_of_the_wall_clock_is_refused() -> None:
    wall = [T0_UNIX]
    core = GcsCore(CoreConfig(max_lead_s=10.0), signing_key=FLEET, wall=lambda: wall[0])
    core.add_link("radio")
    for f in _frames(1, FLEET, clock=lambda: wall[0] + 365 * 86400):  # a key holder a year ahead
        core.receive("radio", "ahead", f, 1.0)
    assert core.refused["future"] == 2 and 1 not in core.vessels
    for f in _frames(
        1, FLEET, clock=lambda: wall[0] + 2.0
    ):  # the genuine boat, a little ahead: fine
        core.receive("radio", "boat", f, 1.0)
    assert core.vessels[1].samples == 10


def test_a_silent_vessel_is_forgotten_and_never_gets_an_old_path_id_back() -> None:
    core = GcsCore(CoreConfig(retention_s=60.0))
    for f in _frames(3):
        core.receive("l", "b", f, 0.0)
    core.command({"verb": "assign", "vessel": 3, "waypoints": [[0, 0], [100, 0]]}, 0.0)
    first = core.vessels[3].path.path_id
    core.tick(1.0)
    assert core.plan.slot_of(3) is not None
    assert not [a for a in core.tick(59.0) if isinstance(a, Forget)]
    gone = core.tick(61.0)
    assert Forget(3) in gone and 3 not in core.vessels and 3 not in core.registry.vessels
    core.tick(62.0)
    assert core.plan.slot_of(3) is None and core.stats["vessels_forgotten"] == 1
    for f in _frames(3):
        core.receive("l", "b", f, 70.0)
    core.command({"verb": "assign", "vessel": 3, "waypoints": [[0, 0], [100, 0]]}, 70.0)
    assert core.vessels[3].path.path_id != first


def test_the_lost_timeout_follows_a_long_cycle() -> None:
    core = GcsCore(CoreConfig(lost_after_s=3.0, rate_hz=5.0))
    for sysid in range(1, 16):  # fifteen boats need a longer cycle than 1 s
        core.receive("l", ("h", sysid), _frames(sysid, n=5)[0], 0.0)
    core.tick(0.0)
    cycle = core.plan.cycle_s
    assert cycle > 1.0 and core.registry.lost_after_s >= 2.5 * cycle > 3.0
    # A vessel heard once per cycle is never declared lost.
    lost = []
    for k in range(1, 5):
        for sysid in range(1, 16):
            core.receive("l", ("h", sysid), _frames(sysid, n=5)[0], k * cycle - 0.01)
        lost += [a for a in core.tick(k * cycle) if type(a).__name__ == "Alive" and not a.alive]
    assert not lost
    assert np.isclose(core.status(0.0)["lost_after_s"], core.registry.lost_after_s)


def test_a_stretched_cycle_keeps_the_frames_the_lost_timeout_allows() -> None:
    assert lost_timeout_s(3.0, 1.0, 1.0) == 3.0  # the cycle asked: the configured silence
    assert lost_timeout_s(3.0, 4.0, 4.0) == 10.0  # never less than 2.5 cycles
    assert lost_timeout_s(3.0, 1.0, 2.0) == 7.0  # stretched x2: 6 s and half a cycle
    core = GcsCore(CoreConfig(lost_after_s=3.0, rate_hz=5.0, cycle_s=1.0))
    for sysid in range(1, 16):  # fifteen boats stretch the asked 1 s cycle
        core.receive("l", ("h", sysid), _frames(sysid, n=5)[0], 0.0)
    core.tick(0.0)
    cycle = core.plan.cycle_s
    assert cycle > 1.0 and np.isclose(core.registry.lost_after_s, 3.5 * cycle)
    # Boat 1 misses two frames in a row (cycles 2, 3), then three (6, 7, 8); the rest miss none.
    lost = {}
    for k in range(1, 10):
        for sysid in range(1, 16):
            if not (sysid == 1 and k in (2, 3, 6, 7, 8)):
                core.receive("l", ("h", sysid), _frames(sysid, n=5)[0], k * cycle - 0.01)
        for t in (k * cycle, (k + 0.5) * cycle):
            lost.update(
                {(a.vid, k): t for a in core.tick(t) if type(a).__name__ == "Alive" and not a.alive}
            )
    assert list(lost) == [(1, 8)] and np.isclose(lost[(1, 8)], 8.5 * cycle)


def test_a_path_ack_past_the_paths_end_is_taken_only_up_to_it() -> None:
    core = GcsCore(CoreConfig())
    enc = Encoder(3, 1)
    core.receive("l", "b", enc.encode(dm.split_batches(realistic_samples(5), 5)[0]), 0.0)
    core.command({"verb": "assign", "vessel": 3, "waypoints": [[0, 0], [60, 0]]}, 0.0)
    path = core.vessels[3].path
    core.receive("l", "b", enc.encode(dm.PathAck(path.path_id, 0, 571, 570)), 1.0)
    assert (
        path.current_index == path.total - 1
        and path.held_end == path.total
        and path.acks_clamped == 1
    )
