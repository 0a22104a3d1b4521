"""The product end to end, as real processes on loopback: ``oceano demo``.

GCS (embedded Zenoh router, tlog, MAVLink out), the radio relay at 5 % loss, three oceano SITL
boats and one stock (standard-only) SITL boat, three console processes and a late one; a pymavlink
client listens on MAVLink out. The GCS drives the stock boat (system 4) through MAVSDK on a second
link of kind ``standard`` (behind its own ``oceano link`` relay, 5 % loss), the oceano boats over
the dialect. The run is sped up 10x on every clock (boats, GCS, radio baud), so the Limfjord
mission takes about a minute of wall time. One demo serves both fleets' tests: a second demo
process tree (the mixed fleet had its own) cost the suite a minute and a half.
"""

from __future__ import annotations

import json
import math

import pytest

import dialect as mav
from gcs.config import GcsConfig
from gcs.demo import DemoConfig, run_demo
from gcs.records.replay import replay_states
from gcs.service.shell import core_config
from tests.procs import free_tcp_port, mavlink_listener

pytestmark = pytest.mark.e2e


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    with mavlink_listener() as (port, seen):
        cfg = DemoConfig(
            boats=3,
            standard_boats=1,
            loss=0.05,
            speed=10.0,
            duration_s=2400.0,
            out=out,
            consoles=3,
            zenoh_port=free_tcp_port(),
            mavlink_out_port=port,
        )
        summary = run_demo(cfg, log=lambda m: None)
    return cfg, summary, seen


OCEANO, STANDARD = ("1", "2", "3"), "4"  # the boats' system ids, by kind


def test_every_boat_finishes_and_fusion_beats_raw_gnss(demo) -> None:
    _cfg, summary, _ = demo
    assert {summary["boats"][s]["kind"] for s in OCEANO} == {"oceano"}
    assert summary["boats"][STANDARD]["kind"] == "standard"
    for sysid in (*OCEANO, STANDARD):
        b = summary["boats"][sysid]
        assert b["finished"], (sysid, b)
        assert b["fused_rmse_m"] < b["gnss_rmse_m"], (sysid, b)
        assert b["fused_rmse_m"] < 0.5 and b["cross_track_rms_m"] < 1.5, (sysid, b)
    link = summary["link"]
    assert link["dropped_random"] > 0  # the 5 % loss was really there
    assert link["throughput_bytes_per_s"] <= link["capacity_bytes_per_s"]


def test_every_console_receives_every_boat_at_90_percent(demo) -> None:
    _, summary, _ = demo
    published = summary["published_states"]
    assert set(published) == {*OCEANO, STANDARD}
    assert len(summary["consoles"]) == 3
    for name, counts in summary["consoles"].items():
        for sysid, n in published.items():
            got = counts.get(f"oceano/demo/vessel/{sysid}/state", 0)
            assert got >= 0.9 * n, (name, sysid, got, n)


def test_a_late_console_gets_every_boats_latest_state_at_once(demo) -> None:
    cfg, _, _ = demo
    lines = [
        json.loads(line)
        for line in (cfg.out / "late_console.txt").read_text().splitlines()
        if line.startswith("{")
    ]
    keys = {rec["key"] for rec in lines if rec.get("key", "").endswith("/state")}
    assert keys == {f"oceano/demo/vessel/{s}/state" for s in (1, 2, 3, 4)}


def test_mavlink_out_shows_one_system_per_boat_at_the_fused_position(demo) -> None:
    cfg, _, seen = demo
    boats = {
        s
        for s, msgs in seen.items()
        if any(m.get_type() == "HEARTBEAT" and m.type == mav.MAV_TYPE_SURFACE_BOAT for m in msgs)
    }
    assert boats == {1, 2, 3, 4}
    states = {}
    for line in (cfg.out / "states.jsonl").read_text().splitlines():
        p = json.loads(line)
        if p["schema"] == "oceano.state/1":
            states[p["sysid"]] = p
    for s in (1, 2, 3, 4):
        gpi = [m for m in seen[s] if m.get_type() == "GLOBAL_POSITION_INT"][-1]
        # MAVLink out runs at 2 Hz of GCS time: the last one is within a few metres of the last
        # state.
        d_lat_m = (gpi.lat * 1e-7 - states[s]["lat_deg"]) * 111_320
        d_lon_m = (gpi.lon * 1e-7 - states[s]["lon_deg"]) * 111_320 * math.cos(math.radians(57.05))
        assert math.hypot(d_lat_m, d_lon_m) < 10.0


def test_replaying_the_tlog_reproduces_the_fused_states(demo) -> None:
    cfg, _, _ = demo
    live = [json.loads(line) for line in (cfg.out / "states.jsonl").read_text().splitlines()]
    # the oceano boats' (the stock boat's states come from MAVSDK's telemetry, which no tlog holds)
    live = [p for p in live if p["schema"] == "oceano.state/1" and str(p["sysid"]) in OCEANO]
    replayed = list(replay_states(cfg.out / "gcs.tlog", core_config(GcsConfig(fleet="demo"))))
    assert len(replayed) == len(live)
    # Vessel by vessel: the live GCS interleaves vessels as its tasks ran (on a loaded machine two
    # states of different vessels once came in the other order), the replay as the tlog's
    # records go.
    for sysid in {p["sysid"] for p in live}:
        mine = [p for p in live if p["sysid"] == sysid]
        again = [p for p in replayed if p["sysid"] == sysid]
        assert [p["t_s"] for p in mine] == [p["t_s"] for p in again], sysid
        for a, b in zip(mine, again):
            assert abs(a["x_m"] - b["x_m"]) <= 2e-3 and abs(a["y_m"] - b["y_m"]) <= 2e-3


def test_the_stock_boat_is_fused_from_its_raw_fixes_and_flies_decimated_windows(demo) -> None:
    _, summary, _ = demo
    std = summary["boats"][STANDARD]
    # Fused against the receiver's raw fixes, from its GPS_RAW_INT (its GLOBAL_POSITION_INT is its
    # own filter's estimate, which the fused track matches within a quarter).
    assert std["fused_rmse_m"] < 1.25 * std["reported_rmse_m"], std
    # Its mission went up in decimated windows, not one item per sub-waypoint.
    up = std["uplink"]
    assert up["windows_acked"] >= 3 and up["mission_items_sent"] < 0.5 * up["waypoints"] * 10


def test_the_standard_channel_costs_what_the_budget_says(demo) -> None:
    _, summary, _ = demo
    from dialect.budget import LinkParams, standard_boat

    std = summary["link_std"]
    per_s = (
        std["per_side"]["boats"]["sent"] and std["throughput_bytes_per_s"]
    )  # simulated s already
    assert per_s == pytest.approx(standard_boat(LinkParams()).bytes_per_boat_s, rel=0.35)
