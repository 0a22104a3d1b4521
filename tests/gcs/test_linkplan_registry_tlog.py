"""Channel plans, the vessel registry, tlogs, URLs and configuration errors."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest

import dialect as mav
from dialect.stream import Encoder
from gcs.config import ConfigError, config_from_dict, load_config
from gcs.core.linkplan import (
    DEFAULT_STEPS,
    HEARTBEAT_BYTES,
    LinkPlanError,
    VesselTraffic,
    plan_channel,
    price_batches,
    telemetry_frame_bytes,
)
from gcs.core.registry import DuplicateSysid, Registry, VesselLost
from gcs.link.urls import LinkUrlError, parse_url
from gcs.records.tlog import TlogError, TlogWriter, read_tlog


@pytest.mark.parametrize("n", [1, 3, 5, 8, 12])
def test_plan_fits_the_cycle_and_slots_do_not_overlap(n: int) -> None:
    plan = plan_channel([VesselTraffic(i) for i in range(1, n + 1)])
    assert plan.utilisation <= 1.0
    beacon_s = HEARTBEAT_BYTES / plan.bytes_per_s  # vessels time their slots from the beacon's end
    edges = sorted(
        [
            (0.0, plan.gcs_slot_s),
            (beacon_s + plan.join_start_s, beacon_s + plan.join_start_s + plan.join_len_s),
        ]
        + [(beacon_s + s.start_s, beacon_s + s.start_s + s.len_s) for s in plan.slots]
    )
    for (_a0, a1), (b0, _b1) in itertools.pairwise(edges):
        assert a1 <= b0 + 5e-4  # slot times go on the wire in whole ms
    assert edges[-1][1] <= plan.cycle_s + 1e-9
    # A slot holds the vessel's telemetry frame (status and samples at the plan's steps) with room
    # to spare.
    per_frame_s = telemetry_frame_bytes(plan.batch_len, plan.step_mult) * 10 / 9600
    assert all(s.len_s >= per_frame_s for s in plan.slots)


def test_thirteen_boats_at_5_hz_fit_by_lengthening_the_cycle() -> None:
    plan = plan_channel([VesselTraffic(i) for i in range(1, 14)], rate_hz=5.0)
    assert plan.rate_hz == 5.0 and plan.cycle_s > 1.0 and plan.notes


def test_twelve_boats_at_5_hz_in_a_1_s_cycle_unsigned_and_ten_signed() -> None:
    """The issue's target on 9600 8N1 with 15 % uplink reserve; the old encoding held 6."""
    for n, signed in ((12, False), (10, True)):
        plan = plan_channel([VesselTraffic(i) for i in range(1, n + 1)], signed=signed)
        assert (plan.rate_hz, plan.cycle_s, len(plan.slots)) == (5.0, 1.0, n)
        assert plan.utilisation <= 1.0 and plan.step_mult == DEFAULT_STEPS
    old = plan_channel([VesselTraffic(i) for i in range(1, 8)], encoding="batch", guard_s=0.01)
    assert old.cycle_s > 1.0 and old.step_mult == (1,) * 8


def test_plan_that_cannot_fit_names_what_was_tried() -> None:
    with pytest.raises(LinkPlanError, match="do not fit"):
        plan_channel([VesselTraffic(i) for i in range(1, 60)])


def test_standard_vessels_take_contention_airtime() -> None:
    a = plan_channel([VesselTraffic(1), VesselTraffic(2)])
    b = plan_channel([VesselTraffic(1), VesselTraffic(2), VesselTraffic(3, "standard", 300.0)])
    assert b.contention_s == pytest.approx(300.0 / 960) and b.utilisation > a.utilisation
    assert [s.sysid for s in b.slots] == [1, 2]


def test_registry_reports_duplicate_ids_from_two_addresses() -> None:
    r = Registry(lost_after_s=3.0)
    assert not [e for e in r.seen(5, 1, 0, "l", "A", 0.0) if isinstance(e, DuplicateSysid)]
    events = r.seen(5, 1, 0, "l", "B", 0.5)
    assert any(isinstance(e, DuplicateSysid) for e in events)


def test_registry_reports_interleaved_sequences_behind_one_relay() -> None:
    r = Registry()
    events = []
    for k in range(20):  # two senders, one id, one address: 0,100,1,101,...
        events += r.seen(7, 1, (k // 2) + (100 if k % 2 else 0), "l", "relay", k * 0.1)
    assert any(isinstance(e, DuplicateSysid) for e in events)


def test_registry_counts_lost_frames_by_sequence() -> None:
    r = Registry()
    for seq in (0, 1, 2, 5, 6):
        r.seen(1, 1, seq, "l", "a", 0.0)
    assert r.vessels[1].seq_lost == 2 and r.vessels[1].loss == pytest.approx(2 / 7)
    assert isinstance(r.tick(10.0)[0], VesselLost)


def test_tlog_roundtrip_is_readable_by_pymavlink_format(tmp_path: Path) -> None:
    enc = Encoder(1, 1)
    frames = [enc.encode(mav.MAVLink_heartbeat_message(11, 3, 0, 4, 3, 3)) for _ in range(5)]
    path = tmp_path / "run.tlog"
    with TlogWriter(path) as w:
        for k, f in enumerate(frames):
            w.write(1_700_000_000 + k * 0.25, f)
    records = list(read_tlog(path))
    assert [f for _, f in records] == frames
    assert records[1][0] - records[0][0] == pytest.approx(0.25)
    raw = path.read_bytes()
    assert raw[8] == 0xFD and int.from_bytes(raw[:8], "big") == 1_700_000_000_000_000
    path.write_bytes(raw[:-5])  # a writer killed mid-record: every whole record survives
    assert len(list(read_tlog(path))) == 4
    with pytest.raises(TlogError, match="cut short"):
        list(read_tlog(path, strict=True))


def test_urls() -> None:
    assert parse_url("udpin:0.0.0.0:14550").port == 14550
    assert parse_url("udpin://0.0.0.0:14540").scheme == "udpin"
    assert parse_url("serial:/dev/ttyUSB0:57600").baud == 57600
    for bad in ("tpc:1.2.3.4:5", "tcp:1.2.3.4:0", "udpout:host:0", "udpin:host:x", "serial:/dev/x"):
        with pytest.raises(LinkUrlError):
            parse_url(bad)


def test_config_errors_name_file_and_key(tmp_path: Path) -> None:
    p = tmp_path / "gcs.toml"
    p.write_text('fleet = "f"\n[radio]\nbaud = -5\n')
    with pytest.raises(ConfigError, match=r"gcs.toml: radio.baud = -5"):
        load_config(p)
    p.write_text('[[link]]\nurl = "tpc:1:2"\n')
    with pytest.raises(ConfigError, match=r"link\[0\].url"):
        load_config(p)
    p.write_text("fleet = \n")
    with pytest.raises(ConfigError, match="line 1"):
        load_config(p)
    with pytest.raises(ConfigError, match="unknown key"):
        config_from_dict({"flete": "x"})
    with pytest.raises(ConfigError, match=r"mission\[0\].file"):
        config_from_dict({"mission": [{"sysid": 1, "file": "nope.toml"}]}, base=tmp_path)
    cfg = config_from_dict(
        {"origin": {"lat_deg": 57.0, "lon_deg": 9.9}, "link": [{"url": "udpin:0.0.0.0:0"}]}
    )
    assert cfg.origin.lat_deg == 57.0 and cfg.links[0].url == "udpin:0.0.0.0:0"


def test_batches_priced_at_start_up_leave_no_packing_for_the_first_plans() -> None:
    telemetry_frame_bytes.cache_clear()
    price_batches(5.0, 1.0)
    priced = telemetry_frame_bytes.cache_info().misses
    assert priced >= 4  # 5, 10, 15, 20 samples at least
    for n in (1, 3, 9, 40, 250):  # from one vessel to far more than the channel holds
        try:
            plan_channel([VesselTraffic(i + 1) for i in range(n)], rate_hz=5.0, cycle_s=1.0)
        except LinkPlanError:
            pass
    assert telemetry_frame_bytes.cache_info().misses == priced
