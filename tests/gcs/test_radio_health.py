"""RADIO_STATUS at the GCS (gcs.core.radio): the radio is never a vessel, its health is reported in
raw SiK units and dBm, and its buffer gates the GCS's uplink as ArduPilot's flow control does."""

from __future__ import annotations

import math

import numpy as np
import pytest

import dialect as mav
from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder, Frame, FrameParser
from gcs.core import CoreConfig, GcsCore, Publish, Send
from gcs.core.radio import (
    MIN_SHARE,
    SIK_BUFFER_BYTES,
    STALE_AFTER_S,
    RadioHealth,
    UplinkFlow,
    sik_dbm,
)

RADIO = Encoder(51, 68)  # a SiK radio's ids ('3', 'D')


def _status(txbuf: int, rssi: int = 106, noise: int = 22, enc: Encoder = RADIO) -> bytes:
    """A RADIO_STATUS frame (rssi, remrssi, txbuf, noise, remnoise, rxerrors, fixed)."""
    return enc.encode(mav.mavlink_map[109](rssi, rssi + 2, txbuf, noise, noise - 1, 3, 1))


def _decode(actions) -> list[Frame]:
    out: list[Frame] = []
    for a in actions:
        if isinstance(a, Send):
            out += [e for e in FrameParser(datagram=True).feed(a.data) if isinstance(e, Frame)]
    return out


def test_levels_in_dbm_are_the_sik_formula() -> None:
    assert sik_dbm(0) == -127.0
    assert sik_dbm(106) == pytest.approx(106 / 1.9 - 127, abs=0.05)  # -71.2 dBm
    assert sik_dbm(255) == pytest.approx(7.2, abs=0.05)


def test_a_radio_status_is_reported_never_admitted_as_a_vessel() -> None:
    core = GcsCore()
    actions = core.receive("radio", "pty", _status(97), 1.0)
    assert core.vessels == {} and core.registry.vessels == {} and core.channels == {}
    assert core.stats["frames"] == 0  # no vessel frame
    (pub,) = [a for a in actions if isinstance(a, Publish)]
    assert pub.what == "radio" and pub.vid == 0  # the network's number
    p = pub.payload
    assert (p["sysid"], p["compid"], p["radio"]) == (51, 68, "radio/51.68")
    assert (p["rssi"], p["remrssi"], p["noise"], p["remnoise"]) == (106, 108, 22, 21)
    assert p["rssi_dbm"] == -71.2 and p["noise_dbm"] == -115.4
    assert (p["rxerrors"], p["fixed"], p["txbuf_pct"], p["reports"]) == (3, 1, 97, 1)
    # from any source: another radio's (or a modem's) status is a radio too, on its own line
    core.receive("radio", "pty", _status(60, enc=Encoder(7, 68)), 2.0)
    core.receive("radio", "pty", _status(80), 3.0)
    radios = core.status(3.5)["radios"]["0"]["radios"]
    assert [(r["sysid"], r["txbuf_pct"], r["min_txbuf_pct"]) for r in radios] == [
        (7, 60, 60),
        (51, 80, 80),
    ]
    assert radios[1]["reports"] == 2 and radios[1]["age_s"] == 0.5
    assert core.vessels == {}


def test_vessel_51_never_gets_a_slot_beside_the_boats() -> None:
    core = GcsCore(CoreConfig(cycle_s=1.0))
    for sysid in (1, 2):
        core.receive("l", ("h", sysid), Encoder(sysid, 1).encode(_batch()), 0.0)
    for t in np.arange(0.0, 5.0, 0.5):
        core.receive("l", ("h", 0), _status(95), float(t))
        core.tick(float(t))
    assert sorted(core.vessels) == [1, 2]
    assert sorted(s.sysid for s in core.plan.slots) == [1, 2]
    assert [v["vessel"] for v in core.status(5.0)["vessels"]] == [1, 2]


def _batch():
    return dm.split_batches(realistic_samples(5), 5)[0]


def test_uplink_flow_holds_slows_and_speeds_up_as_arducopter_does() -> None:
    flow = UplinkFlow()
    assert flow.allowance(400, 0.0, STALE_AFTER_S) == 400  # never reported: not gated
    flow.on_report(15, 1.0)
    assert flow.allowance(400, 1.0, STALE_AFTER_S) == 0  # < 20 % free: hold back
    assert flow.share == 0.5  # (and below 50 %: slowed)
    shares = []
    for t in range(2, 7):  # < 50 %: the share halves at each report, down to an eighth
        flow.on_report(45, float(t))
        shares.append(flow.share)
    assert shares == [0.25, 0.125, 0.125, 0.125, 0.125]
    flow.on_report(70, 7.0)  # between 50 and 90 %: kept
    assert flow.share == MIN_SHARE
    assert flow.allowance(400, 7.0, STALE_AFTER_S) == 50
    for t, want in ((8, 0.25), (9, 0.5), (10, 1.0), (11, 1.0)):  # > 90 %: doubles back up
        flow.on_report(95, float(t))
        assert flow.share == want
    assert flow.counts["held"] == 1 and flow.counts["slowed"] == 1


def test_uplink_flow_never_writes_past_what_the_buffer_was_said_to_have_free() -> None:
    flow = UplinkFlow()
    flow.on_report(60, 0.0)  # 1 110 B free of 1 850; 20 % (370 B) is kept free
    assert flow.free_bytes() == 60 * SIK_BUFFER_BYTES // 100 == 1110
    assert flow.allowance(1000, 0.1, STALE_AFTER_S) == 1110 - 370
    flow.written += 600
    assert flow.allowance(1000, 0.2, STALE_AFTER_S) == 1110 - 600 - 370
    flow.written += 400
    assert flow.allowance(1000, 0.3, STALE_AFTER_S) == 0  # nothing more until it says again
    assert flow.counts["capped"] == 3
    flow.on_report(99, 1.0)  # a new report: what it says now, nothing written since
    assert flow.allowance(1000, 1.1, STALE_AFTER_S) == 1000
    # a radio silent for longer than the stale time no longer gates
    flow.on_report(10, 2.0)
    assert flow.allowance(300, 2.0 + STALE_AFTER_S + 0.1, STALE_AFTER_S) == 300


def test_radio_health_gates_each_network_apart() -> None:
    health = RadioHealth()
    msg = mav.mavlink_map[109](100, 100, 10, 20, 20, 0, 0)
    health.report(1, "link1", 51, 68, msg, 0.0)
    assert health.allowance(1, 300, 0.5) == 0
    assert health.allowance(0, 300, 0.5) == 300  # network 0's radio never reported
    health.wrote(1, 100)
    health.wrote(0, 100)  # nothing to account on a network without a radio report
    assert health.flows[1].written == 100 and 0 not in health.flows
    s = health.status(1.0)
    assert list(s) == ["1"] and s["1"]["uplink"]["held"] == 1
    assert s["1"]["uplink"]["free_bytes"] == 10 * SIK_BUFFER_BYTES // 100 - 100


def _joined_core() -> GcsCore:
    core = GcsCore(CoreConfig(cycle_s=1.0, window_points=20))
    enc = Encoder(1, 1)
    core.receive("l", "b", enc.encode(_batch()), 0.0)
    core.receive(
        "l",
        "b",
        enc.encode(dm.UplinkAck(mav.MAVLINK_MSG_ID_OCEANO_ORIGIN, 0, dm.Result.ACCEPTED)),
        0,
    )
    core.receive(
        "l",
        "b",
        enc.encode(
            dm.UplinkAck(mav.MAVLINK_MSG_ID_OCEANO_LINK_PLAN, core.plan.plan_id, dm.Result.ACCEPTED)
        ),
        0.0,
    )
    core.command({"verb": "assign", "sysid": 1, "waypoints": [[0, 0], [300, 0]]}, 0.0)
    return core


def test_a_full_radio_holds_the_uplink_back_but_the_beacon_goes() -> None:
    core = _joined_core()
    core.receive("l", "b", _status(12), 0.5)  # the radio's buffer is 88 % full
    frames = _decode(core.tick(1.0))
    assert [f.message.msgname for f in frames] == ["HEARTBEAT"]  # no path window
    flow = core.radios.flows[0]
    assert flow.counts["held"] == 1 and flow.written == len(frames[0].raw)
    core.receive("l", "b", _status(99), 1.5)  # drained
    names = [f.message.msgname for f in _decode(core.tick(2.0))]
    assert names[0] == "HEARTBEAT" and "OCEANO_PATH_WINDOW" in names


def test_the_uplink_writes_no_more_than_the_radio_said_it_could_take() -> None:
    """Reports that say 40 % free: the uplink's share falls to an eighth of the slot, and what it
    writes between two reports stays within the free bytes less the fifth kept free."""
    core = _joined_core()
    budget = core.plan.uplink_bytes_per_cycle
    written = []
    for t in range(1, 8):
        core.receive("l", "b", _status(40), t - 0.5)
        sent = sum(len(a.data) for a in core.tick(float(t)) if isinstance(a, Send))
        written.append(sent)
        room = 40 * SIK_BUFFER_BYTES // 100 - 20 * SIK_BUFFER_BYTES // 100
        assert sent <= room + 21  # the beacon goes on top
    assert core.radios.flows[0].share == MIN_SHARE
    assert max(written[3:]) <= math.ceil(budget * MIN_SHARE) + 21


def test_a_signed_fleet_hears_its_radio_unsigned_and_nothing_else_unsigned() -> None:
    # The radio holds no key: its RADIO_STATUS passes a signed fleet's verifier unsigned (as in
    # ArduPilot), while an unsigned sample batch from a vessel is still refused.
    core = GcsCore(CoreConfig(), signing_key=bytes(range(32)))
    core.receive("radio", "pty", _status(88), 1.0)
    (radio,) = core.status(1.5)["radios"]["0"]["radios"]
    assert (radio["sysid"], radio["txbuf_pct"]) == (51, 88)
    core.receive("radio", "pty", Encoder(1, 1).encode(_batch()), 2.0)
    assert core.vessels == {} and core.stats["frames"] == 0
