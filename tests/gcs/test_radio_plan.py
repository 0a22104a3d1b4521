"""The link plan knows the radio (gcs.core.radioplan): our own TDMA on a transparent pipe and an
XBee, to the byte as before; on SiK the radio's TDM is the channel: one boat per point-to-point
pair (a second is refused, counted, named), every boat in a slot of the whole cycle at the rate its
radio's windows carry, and on multipoint the radio's capacity divided over its nodes."""

from __future__ import annotations

import typing

import pytest

from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder
from gcs.config import ConfigError, config_from_dict
from gcs.core import CoreConfig, GcsCore, Notice
from gcs.core.linkplan import VesselTraffic, plan_channel
from gcs.core.radioplan import (
    ProfileName,
    RadioProfile,
    boat_bytes_per_s,
    plan_radio,
    sik_budget,
)
from gcs.errors import LinkPlanError
from simulator.radio.profiles import PROFILES

SIK16 = RadioProfile("sik", air_rate_kbps=16)


def _fleet(n: int, standard: tuple[int, ...] = ()) -> list[VesselTraffic]:
    return [VesselTraffic(s) for s in range(1, n + 1)] + [
        VesselTraffic(s, "standard", 150.0) for s in standard
    ]


@pytest.mark.parametrize("name", ["transparent", "xbee"])
@pytest.mark.parametrize(("n", "depth"), [(1, 0.0), (8, 0.0), (12, 8.0)])
def test_our_own_tdma_is_the_plan_it_was_to_the_byte(
    name: ProfileName, n: int, depth: float
) -> None:
    fleet = _fleet(n, standard=(40,))
    plan, refused = plan_radio(RadioProfile(name), fleet, depth_bytes_per_s=depth, plan_id=3)
    assert plan == plan_channel(fleet, depth_bytes_per_s=depth, plan_id=3) and refused == ()


def test_what_a_sik_window_carries_from_the_firmware_numbers() -> None:
    # 16 kbit/s: 32 ticks a byte, a 130 ms window of one 240-byte packet, a silence of 858 ticks
    b = sik_budget(SIK16, 2)
    assert (b.window_bytes, b.packets) == (240, 1)
    assert b.round_s == pytest.approx(2 * (8122 + 858) * 16e-6)
    assert b.bytes_per_s == pytest.approx(835.2, abs=0.1)
    # 64 kbit/s: three full packets of 250 B a window; frames of 80 B pack three a packet
    fast = RadioProfile("sik")
    assert (sik_budget(fast, 2).window_bytes, sik_budget(fast, 2, 80).window_bytes) == (750, 720)
    assert sik_budget(fast, 2).bytes_per_s == pytest.approx(3167.2, abs=0.1)
    # ECC: 118-byte packets at twice the airtime, four of them in the 131 ms window
    ecc = sik_budget(RadioProfile("sik", ecc=True), 2, 80)
    assert (ecc.window_bytes, ecc.packets) == (320, 4)
    # a 5 % duty cycle bounds a radio to 5 % of the air: 1 953 B/s on the air, 97 of data
    duty = sik_budget(RadioProfile("sik", air_rate_kbps=16, duty_cycle_pct=5), 2)
    assert duty.bytes_per_s == pytest.approx(0.05 * 240 / duty.airtime_s)
    assert 90 < duty.bytes_per_s < 100
    # multipoint: a round of every radio's window, each one's share falls as radios join
    assert sik_budget(SIK16, 11).bytes_per_s == pytest.approx(835.2 * 2 / 11, abs=0.1)


def test_packets_at_low_air_rates_bound_the_frames() -> None:
    assert [RadioProfile("sik", air_rate_kbps=k).packet_bytes for k in (64, 16, 8, 4)] == [
        250,
        240,
        113,
        64,  # (51 B packets: the floor of a link plan's frame, split as SiK does)
    ]
    assert RadioProfile("sik", ecc=True).packet_bytes == 118
    assert RadioProfile("xbee").packet_bytes == 256 and RadioProfile().packet_bytes is None
    assert typing.get_args(ProfileName) == PROFILES  # the emulator's names, the same


def test_sik_pair_one_boat_in_a_slot_of_the_whole_cycle_the_others_refused() -> None:
    plan, refused = plan_radio(SIK16, _fleet(3), order=[2], depth_bytes_per_s=8.0)
    # the boat already in the plan keeps the pair
    assert [(s.sysid, s.start_s, s.len_s) for s in plan.slots] == [(2, 0.0, 1.0)]
    assert [(r.sysid, r.reason) for r in refused] == [
        (1, "one boat per SiK pair"),
        (3, "one boat per SiK pair"),
    ]
    text = refused[0].message(4)
    assert "network 4" in text and "one boat per SiK pair; give it its own --link" in text
    # no TDMA of ours on top: no guard, no depth slot (depth goes in the boat's slot), full rate
    assert plan.guard_s == 0.0 and plan.depth_slot_len_s == 0.0 and plan.contention_s == 0.0
    assert (plan.rate_hz, plan.cycle_s, plan.batch_len) == (5.0, 1.0, 5)
    need, frame = boat_bytes_per_s(5.0, 1.0, depth_bytes_per_s=8.0)
    assert plan.utilisation == pytest.approx(need / sik_budget(SIK16, 2, frame).bytes_per_s)
    assert 0.05 < plan.utilisation < 0.2  # a 5 Hz boat takes a tenth of a 16 kbit/s radio
    # the GCS's uplink: its radio's share of the cycle, within what its buffer holds at once
    assert plan.bytes_per_s == pytest.approx(835.2, abs=0.1)
    assert plan.uplink_bytes_per_cycle == int(plan.gcs_slot_s * plan.bytes_per_s) - 21
    assert plan.uplink_bytes_per_cycle <= 0.8 * 1850
    msg = plan.message_for(2)
    back = dm.LinkPlan.from_mavlink(msg.to_mavlink())
    assert (back.slot_start_s, back.slot_len_s, back.cycle_s) == (0.0, 1.0, 1.0)
    # alone on the pair: nothing refused
    assert plan_radio(SIK16, _fleet(1))[1] == ()


def test_a_slow_sik_radio_lowers_the_rate_and_says_so() -> None:
    slow = RadioProfile("sik", air_rate_kbps=4)  # 51-byte packets, 140 B/s each way
    plan, _ = plan_radio(slow, _fleet(1))
    need, frame = boat_bytes_per_s(plan.rate_hz, plan.cycle_s)
    assert frame <= (slow.packet_bytes or 0) and need <= sik_budget(slow, 2, frame).bytes_per_s
    assert (plan.rate_hz, plan.cycle_s) == (5.0, 1.0)
    slower = RadioProfile("sik", air_rate_kbps=2)  # 19-byte packets, 40 B/s
    plan, _ = plan_radio(slower, _fleet(1))
    need, frame = boat_bytes_per_s(plan.rate_hz, plan.cycle_s)
    assert plan.rate_hz < 5.0 and need <= sik_budget(slower, 2, frame).bytes_per_s
    assert frame <= 64 and any("the radio holds" in n for n in plan.notes)
    with pytest.raises(LinkPlanError, match="does not fit"):
        plan_radio(RadioProfile("sik", air_rate_kbps=2, ecc=True), _fleet(1))


def test_multipoint_divides_the_radio_over_its_nodes() -> None:
    mp = RadioProfile("sik-multipoint", air_rate_kbps=16)
    plan, refused = plan_radio(mp, _fleet(10))
    assert refused == () and len(plan.slots) == 10
    assert {(s.start_s, s.len_s) for s in plan.slots} == {(0.0, 1.0)}  # the master's slots
    assert plan.rate_hz == 5.0
    assert plan.bytes_per_s == pytest.approx(sik_budget(mp, 11).bytes_per_s)
    # one plan for all of them (a fleet that joins): the slot they share goes as one frame
    many = plan.message_for_many(list(range(1, 11)))
    back = dm.LinkPlan.from_mavlink(many.to_mavlink())
    assert back.slot_step_s == 0.0
    mine = back.for_vessel(7)
    assert mine is not None and (mine.slot_start_s, mine.slot_len_s) == (0.0, 1.0)
    # 31 boats share a 32-radio round: 5 Hz no longer fits each one's 52 B/s
    crowd, _ = plan_radio(mp, _fleet(31))
    need, frame = boat_bytes_per_s(crowd.rate_hz, crowd.cycle_s)
    assert (crowd.rate_hz, crowd.cycle_s) != (5.0, 1.0)
    assert need <= sik_budget(mp, 32, frame).bytes_per_s
    # a network of four radios holds three boats
    small, refused = plan_radio(RadioProfile("sik-multipoint", 16, node_count=4), _fleet(5))
    assert [s.sysid for s in small.slots] == [1, 2, 3]
    assert [(r.sysid, r.reason) for r in refused] == [
        (4, "sik-multipoint network full"),
        (5, "sik-multipoint network full"),
    ]


def _batch(sysid: int) -> bytes:
    return Encoder(sysid, 1).encode(dm.split_batches(realistic_samples(5), 5)[0])


def test_the_core_on_a_sik_pair_refuses_the_second_boat_once_and_counts_it() -> None:
    core = GcsCore(CoreConfig(radio=SIK16))
    notices: list[Notice] = []
    for t, sysid in ((0.0, 1), (0.5, 2), (1.0, 1), (1.5, 2)):
        actions = core.receive("l", ("h", sysid), _batch(sysid), t)
        actions += core.tick(t)
        notices += [a for a in actions if isinstance(a, Notice)]
    assert core.plan is not None and [(s.sysid, s.len_s) for s in core.plan.slots] == [(1, 1.0)]
    warned = [n for n in notices if n.level == "warning" and "SiK pair" in n.text]
    assert len(warned) == 1 and warned[0].vid == 2
    assert "system 2 on network 0" in warned[0].text and "its own --link" in warned[0].text
    assert core.replanner.refused == {"one boat per SiK pair": 1}


def test_the_radio_profile_in_the_configuration() -> None:
    cfg = config_from_dict({"radio": {"profile": "sik", "air_rate_kbps": 16, "ecc": False}})
    core = cfg.core()
    assert core.radio == SIK16 and core.max_frame_bytes == 240  # the packet at 16 kbit/s
    assert config_from_dict({"radio": {"profile": "xbee"}}).core().max_frame_bytes == 256
    assert config_from_dict({}).core().radio == RadioProfile()
    assert config_from_dict({}).core().max_frame_bytes is None
    explicit = {"radio": {"profile": "sik", "max_frame_bytes": 100}}
    assert config_from_dict(explicit).core().max_frame_bytes == 100
    with pytest.raises(ConfigError, match=r"radio: air_rate_kbps = 10: a SiK air rate"):
        config_from_dict({"radio": {"profile": "sik", "air_rate_kbps": 10}})
    with pytest.raises(ConfigError, match=r"radio.node_count = 1"):
        config_from_dict({"radio": {"profile": "sik-multipoint", "node_count": 1}})


def test_oceano_gcs_radio_profile_flag() -> None:
    import argparse

    from gcs.cli.gcs import add_arguments, overlay

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    doc, flags = overlay(parser.parse_args(["--radio-profile", "sik-multipoint"]), {})
    assert doc["radio"] == {"profile": "sik-multipoint"} and "--radio-profile" in flags.values()
    assert config_from_dict(doc).core().radio.name == "sik-multipoint"
    assert CoreConfig().radio.name == "transparent"
