"""The GCS core and three SITL boats over a SiK radio pair, in process on simulated time: the
radio's RADIO_STATUS never makes a vessel, and its txbuf gates the GCS's uplink so that missions
uplinked through a radio slower than the link plan assumes never overflow its 1 850-byte buffer,
where the same run without the gate does.

The radio: 16 kbit/s on the air at a 3 % duty cycle (a regulated band's share), so the GCS's
radio carries less than the 9 600-baud plan's uplink slot offers."""

from __future__ import annotations

from gcs.core import CoreConfig, GcsCore
from gcs.sitl.harness import Harness
from planner import bundled_mission_path, load_mission
from simulator.fleet import SimFleet
from simulator.radio.sik import SERIAL_BUFFER_BYTES, SikLink, SikParams


def _run(gated: bool) -> tuple[GcsCore, SikLink]:
    mission = load_mission(bundled_mission_path())
    core = GcsCore(CoreConfig(origin=mission.origin))
    if not gated:
        core.transmitter.flow = None  # the GCS as it was: blind to the radio's buffer
    radio = SikLink(SikParams(air_rate_kbps=16, duty_cycle_pct=3), seed=1)
    h = Harness(core, SimFleet(3, mission.origin, seed=1), radio, keep_states=False)
    h.run(20.0)
    for s in (1, 2, 3):
        core.command(
            {
                "verb": "assign",
                "sysid": s,
                "mission": str(bundled_mission_path()),
                "offset_m": [0, 8 * (s - 1)],
                "start": True,
            },
            h.t_s,
        )
    h.run(60.0)
    return core, radio


def test_missions_uplinked_over_a_slow_sik_radio_never_overflow_its_buffer() -> None:
    core, radio = _run(gated=True)
    gcs_radio = radio.stats.per_radio["gcs"]
    assert gcs_radio["overflow_bytes"] == 0
    assert gcs_radio["high_water_bytes"] < SERIAL_BUFFER_BYTES
    assert sorted(core.vessels) == [1, 2, 3]  # and no vessel 51
    (net,) = core.status(80.0)["radios"].values()
    (status,) = net["radios"]
    assert status["sysid"] == 51 and status["reports"] >= 60  # one after each beacon
    assert status["min_txbuf_pct"] < 50  # the radio filled,
    assert net["uplink"]["slowed"] > 0  # and the uplink slowed down for it
    assert -80 < status["rssi_dbm"] < -60  # the channel model's -70 dBm

    blind, blind_radio = _run(gated=False)
    assert blind_radio.stats.per_radio["gcs"]["overflow_bytes"] > 0  # the same run, ungated
    assert blind.radios.flows[0].counts["slowed"] == 0
