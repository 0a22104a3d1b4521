"""A mixed fleet end to end: one oceano SITL boat and one stock (standard-only) SITL boat.

``oceano demo`` with ``standard_boats=1``: the GCS drives the stock boat through MAVSDK on a
second link of kind ``standard`` (behind its own ``oceano link`` relay, 5 % loss), the oceano
boat over the dialect, both at ten times real time. Both must finish the Limfjord mission,
appear on Zenoh and on MAVLink out, and be fused better than raw GNSS (the stock boat reports
its own filtered estimate, which the fused track matches rather than beats).
"""

from __future__ import annotations

import pytest

from gcs.demo import DemoConfig, run_demo
from tests.procs import free_tcp_port, mavlink_listener

pytestmark = pytest.mark.e2e


@pytest.fixture(scope="module")
def mixed(tmp_path_factory):
    out = tmp_path_factory.mktemp("mixed")
    with mavlink_listener() as (port, seen):
        cfg = DemoConfig(
            boats=1,
            standard_boats=1,
            loss=0.05,
            speed=10.0,
            duration_s=2400.0,
            out=out,
            consoles=1,
            late_console=False,
            zenoh_port=free_tcp_port(),
            mavlink_out_port=port,
        )
        summary = run_demo(cfg, log=lambda m: None)
    return cfg, summary, seen


@pytest.mark.timeout(400)
def test_both_kinds_finish_and_fusion_beats_the_raw_positions(mixed) -> None:
    _, summary, _ = mixed
    ocean, std = summary["boats"]["1"], summary["boats"]["2"]
    assert (ocean["kind"], std["kind"]) == ("oceano", "standard")
    for b in (ocean, std):
        assert b["finished"], b
        assert b["fused_rmse_m"] < 0.5 and b["cross_track_rms_m"] < 1.5, b
    # Fused against the receivers' raw fixes: the oceano boat's from its samples, the stock
    # boat's from its GPS_RAW_INT (its GLOBAL_POSITION_INT is its own filter's estimate, which the
    # fused track matches within a quarter).
    for b in (ocean, std):
        assert b["fused_rmse_m"] < b["gnss_rmse_m"], b
    assert std["fused_rmse_m"] < 1.25 * std["reported_rmse_m"], std
    # The stock boat's mission went up in decimated windows, not one item per sub-waypoint.
    up = std["uplink"]
    assert up["windows_acked"] >= 3 and up["mission_items_sent"] < 0.5 * up["waypoints"] * 10


def test_both_appear_on_zenoh_and_mavlink_out(mixed) -> None:
    _, summary, seen = mixed
    published = summary["published_states"]
    assert set(published) == {"1", "2"}
    counts = summary["consoles"]["console1"]
    for sysid, n in published.items():
        assert counts.get(f"oceano/demo/vessel/{sysid}/state", 0) >= 0.9 * n
    for sysid in (1, 2):
        types = {m.get_type() for m in seen.get(sysid, [])}
        assert {"HEARTBEAT", "GLOBAL_POSITION_INT"} <= types, (sysid, types)


def test_the_standard_channel_costs_what_the_budget_says(mixed) -> None:
    _, summary, _ = mixed
    from dialect.budget import LinkParams, standard_boat

    std = summary["link_std"]
    per_s = (
        std["per_side"]["boats"]["sent"] and std["throughput_bytes_per_s"]
    )  # simulated s already
    assert per_s == pytest.approx(standard_boat(LinkParams()).bytes_per_boat_s, rel=0.35)
