"""The GCS core and three SITL boats over a SiK radio pair, in process on simulated time: the
radio's RADIO_STATUS never makes a vessel, and its txbuf gates the GCS's uplink so that missions
uplinked through a radio slower than the link plan assumes never overflow its 1 850-byte buffer,
where the same run without the gate does.

The radio: 16 kbit/s on the air at a 3 % duty cycle (a regulated band's share), so the GCS's
radio carries less than the 9 600-baud plan's uplink slot offers. The boats' side too: under the
plan they beat every 5 s for their radio's report and thin their telemetry on it, so their radio's
buffer never overflows either; and with Golay ECC no frame either side builds exceeds its 118-byte
packet (``max_frame_bytes``)."""

from __future__ import annotations

from dialect.stream import Frame, FrameParser
from gcs.core import CoreConfig, GcsCore
from gcs.sitl.harness import Harness
from planner import bundled_mission_path, load_mission
from simulator.fleet import SimFleet
from simulator.radio.sik import SERIAL_BUFFER_BYTES, SikLink, SikParams
from simulator.vehicle import VehicleConfig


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


def _boats_run(
    boat_config: VehicleConfig, sik: SikParams, **core_config
) -> tuple[GcsCore, SikLink, SimFleet, dict[str, list[int]]]:
    """Three boats (missions from 20 s) over ``sik``; the frames each side wrote, by length."""
    mission = load_mission(bundled_mission_path())
    core = GcsCore(CoreConfig(origin=mission.origin, **core_config))
    radio = SikLink(sik, seed=1)
    sim = SimFleet(3, mission.origin, seed=1, config=boat_config)
    lengths: dict[str, list[int]] = {"boats": [], "gcs": []}
    parsers = {side: FrameParser(datagram=True) for side in lengths}
    transmit = radio.transmit

    def tap(t_s, side, data, station=None):
        lengths[side] += [len(e.raw) for e in parsers[side].feed(data) if isinstance(e, Frame)]
        return transmit(t_s, side, data, station)

    radio.transmit = tap  # type: ignore[method-assign]
    h = Harness(core, sim, radio, keep_states=False)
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
    return core, radio, sim, lengths


def test_boats_beat_for_their_radios_report_and_thin_their_telemetry_so_it_never_overflows() -> (
    None
):
    """16 kbit/s at a 6 % duty cycle: the boats' radio carries ~117 B/s, less than three boats'
    telemetry at 5 Hz. Beating every 5 s under the plan, the boats hear their radio and thin their
    frames; without the beat (``radio_heartbeat_s=0``) their radio never reports under the plan
    and its buffer overflows."""
    slow = SikParams(air_rate_kbps=16, duty_cycle_pct=6)
    core, radio, sim, _ = _boats_run(VehicleConfig(), slow)
    boats = radio.stats.per_radio["boats"]
    assert boats["overflow_bytes"] == 0 and boats["high_water_bytes"] > 1000  # it filled
    assert boats["radio_status"] >= 30  # a report after each boat's beat, to every boat
    for c in sim.cores:
        assert c.telemetry.radio_reports >= 30 and c.telemetry.slowdown_ms >= 1000
    assert core.stats.get("rejoins", 0) == 0  # the beats never asked for a new slot
    assert sorted(core.vessels) == [1, 2, 3]
    reached = sum(v.path.current_index for v in core.vessels.values() if v.path)

    blind_core, blind, _, _ = _boats_run(VehicleConfig(radio_heartbeat_s=0.0), slow)
    assert blind.stats.per_radio["boats"]["overflow_bytes"] > 500
    assert blind.stats.per_radio["boats"]["radio_status"] <= 3  # the HEARTBEATs before the plan
    assert reached > sum(v.path.current_index for v in blind_core.vessels.values() if v.path)


def test_with_golay_ecc_no_frame_on_either_side_exceeds_the_118_byte_packet() -> None:
    # a 2 s cycle at 10 Hz with a fifth of it the GCS's: 20-sample frames, 20-point windows
    ecc, plan = SikParams(air_rate_kbps=64, ecc=True), {"cycle_s": 2.0, "rate_hz": 10.0}
    plan |= {"uplink_reserve": 0.2}
    core, radio, _, lengths = _boats_run(
        VehicleConfig(max_frame_bytes=118), ecc, max_frame_bytes=118, **plan
    )
    assert radio.timing.max_data == 118
    assert max(lengths["gcs"]) <= 118 and max(lengths["boats"]) <= 118
    assert max(lengths["gcs"]) >= 90  # windows nearly as long as the packet allows
    reached = sum(v.path.current_index for v in core.vessels.values() if v.path)
    assert reached > 100 and sorted(core.vessels) == [1, 2, 3]
    print(f"max frames {max(lengths['gcs'])} / {max(lengths['boats'])} B, {reached} reached")
    # the same run unbounded: 20-point windows of 128 B, longer than a packet
    _, _, _, free = _boats_run(VehicleConfig(), ecc, **plan)
    assert max(free["gcs"]) > 118 and max(free["boats"]) > 118
