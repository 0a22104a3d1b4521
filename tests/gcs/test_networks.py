"""More than one MAVLink network: vessel ids, per-network link plans and uplink targets."""

from __future__ import annotations

import pytest

import dialect as mav
from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder, Frame, FrameParser
from gcs import vessel_id
from gcs.bus import BusKeyError, vessel_key
from gcs.config import ConfigError, LinkConfig, config_from_dict
from gcs.core import Alive, CommandError, CoreConfig, GcsCore, Publish, Send


def _frames(sysid: int, n: int = 10) -> list[bytes]:
    enc = Encoder(sysid, 1)
    return [enc.encode(b) for b in dm.split_batches(realistic_samples(n), 5)]


def _decode(actions, link: str | None = None) -> list[Frame]:
    out = []
    for a in actions:
        if isinstance(a, Send) and (link is None or a.link == link):
            out += [e for e in FrameParser(datagram=True).feed(a.data) if isinstance(e, Frame)]
    return out


def _two_networks() -> GcsCore:
    core = GcsCore(CoreConfig(cycle_s=1.0))
    core.add_link("radio0", network=0)
    core.add_link("radio1", network=1)
    return core


def test_vessel_ids_read_as_network_and_system_id() -> None:
    assert vessel_id.vessel_id(0, 17) == 17 and vessel_id.vessel_id(2, 17) == 2017
    assert vessel_id.split(2017) == (2, 17)
    assert vessel_id.describe(17) == "vessel 17"
    assert vessel_id.describe(2017) == "vessel 2017 (system 17 on network 2)"
    for bad in (0, 255, 1000, 1255, -3, 1_000_001, True, "17"):
        with pytest.raises(vessel_id.VesselIdError, match="vessel id"):
            vessel_id.check(bad)
    assert vessel_key("f", 2017, "state") == "oceano/f/vessel/2017/state"
    with pytest.raises(BusKeyError, match="1255"):
        vessel_key("f", 1255, "state")


def test_one_system_id_on_two_networks_is_two_vessels() -> None:
    core = _two_networks()
    acts = core.receive("radio0", "a", _frames(5)[0], 0.0)
    acts += core.receive("radio1", "b", _frames(5)[0], 0.0)
    assert Alive(5, True) in acts and Alive(1005, True) in acts
    assert core.stats["duplicates"] == 0  # different networks: no clash
    states = {p.vid: p.payload for p in acts if isinstance(p, Publish) and p.what == "state"}
    assert set(states) == {5, 1005}
    assert (states[1005]["vessel"], states[1005]["network"], states[1005]["sysid"]) == (1005, 1, 5)
    assert (states[5]["vessel"], states[5]["network"], states[5]["sysid"]) == (5, 0, 5)
    assert set(core.plans) == {0, 1}  # one channel plan per network
    assert [s.sysid for s in core.plans[1].slots] == [5]


def test_redundant_links_on_one_network_share_the_vessel() -> None:
    core = GcsCore(CoreConfig())
    core.add_link("radioA", network=3)
    core.add_link("radioB", network=3)
    frames = _frames(7, 20)
    acts = core.receive("radioA", "a", frames[0], 0.0) + core.receive("radioB", "b", frames[1], 0.1)
    assert [a.vid for a in acts if isinstance(a, Alive)] == [3007]
    assert list(core.vessels) == [3007]


def test_each_network_gets_its_own_beacon_plan_and_targets() -> None:
    core = _two_networks()
    core.receive("radio0", "a", _frames(5)[0], 0.0)
    core.receive("radio1", "b", _frames(5)[0], 0.0)
    core.receive("radio1", "b", _frames(6)[0], 0.0)
    acts = core.tick(0.0) + core.tick(1.0)  # two cycles: the join window takes room in the first
    for link, n_boats in (("radio0", 1), ("radio1", 2)):
        frames = _decode(acts, link)
        beacons = [f for f in frames if f.message.msgname == "HEARTBEAT"]
        assert len(beacons) == 2 and {b.sysid for b in beacons} == {255}
        plans = [f.message for f in frames if f.message.msgname == "OCEANO_LINK_PLAN"]
        # Each vessel's own plan, or one plan for the vessels of its slot_order (two found at once).
        addressed = {
            s
            for p in plans
            for s in (dm.LinkPlan.from_mavlink(p).slot_order or (p.target_system,))
            if s
        }
        assert addressed == set([5, 6][:n_boats])
        assert {p.plan_id for p in plans} == {core.plans[0 if link == "radio0" else 1].plan_id}
    # Commands name the vessel id; the frame names the system id on that vessel's network.
    with pytest.raises(CommandError, match="vessel 2005 is not known"):
        core.command({"verb": "start", "vessel": 2005}, 0.1)
    result, _ = core.command({"verb": "hold", "vessel": 1006}, 0.1)
    assert result["vessel"] == 1006 and result["sysid"] == 6
    enc = Encoder(6, 1)
    for msgid, ref in (
        (mav.MAVLINK_MSG_ID_OCEANO_ORIGIN, 0),
        (mav.MAVLINK_MSG_ID_OCEANO_LINK_PLAN, core.plans[1].plan_id),
    ):
        core.receive("radio1", "b", enc.encode(dm.UplinkAck(msgid, ref, dm.Result.ACCEPTED)), 0.2)
    acts = core.tick(1.0) + core.tick(2.0) + core.tick(3.0)
    cmds = [
        (a.link, f.message)
        for a in acts
        for f in _decode([a])
        if f.message.msgname == "COMMAND_LONG"
    ]
    assert cmds and {(link, c.target_system, c.command) for link, c in cmds} == {
        ("radio1", 6, mav.MAV_CMD_DO_SET_MODE)
    }
    status, _ = core.command({"verb": "status"}, 4.0)
    assert set(status["plans"]) == {"0", "1"} and status["plans"]["1"]["vessels"] == 2
    assert {(v["vessel"], v["network"], v["sysid"]) for v in status["vessels"]} == {
        (5, 0, 5),
        (1005, 1, 5),
        (1006, 1, 6),
    }


def test_link_network_from_the_command_line_and_the_config_file() -> None:
    assert LinkConfig.from_arg("udpin:0.0.0.0:14551?network=2") == LinkConfig(
        "udpin:0.0.0.0:14551", "oceano", 2
    )
    assert LinkConfig.from_arg("udpin:0.0.0.0:14551").network == 0
    for bad in (
        "udpin:0.0.0.0:14551?network=x",
        "udpin:0.0.0.0:14551?net=1",
        "udpin:0.0.0.0:1?network=1000",
    ):
        with pytest.raises(ConfigError, match="network"):
            LinkConfig.from_arg(bad)
    cfg = config_from_dict(
        {"link": [{"url": "udpin:0.0.0.0:14550"}, {"url": "udpin:0.0.0.0:14551", "network": 1}]}
    )
    assert [lc.network for lc in cfg.links] == [0, 1]
    with pytest.raises(ConfigError, match=r"link\[0\]\.network = -1"):
        config_from_dict({"link": [{"url": "udpin:0.0.0.0:14550", "network": -1}]}, "gcs.toml")
    with pytest.raises(ConfigError, match=r"mission\[0\]\.vessel: vessel id 1255"):
        config_from_dict({"mission": [{"vessel": 1255, "file": "x"}]}, "gcs.toml")
