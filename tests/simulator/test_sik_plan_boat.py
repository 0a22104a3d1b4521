"""The boat's side of a SiK plan (gcs.core.radioplan), in process on simulated time: the GCS core
told its radio is a SiK pair at 16 kbit/s plans no slots of its own; the SITL boat takes the plan's
slot of the whole cycle as leave to send each telemetry frame as soon as it is built (its radio's
TDM decides when it goes on the air), every sample reaches the fusion, its radio's buffer never
overflows, and it sails the uplinked mission."""

from __future__ import annotations

from gcs.core import CoreConfig, GcsCore
from gcs.core.radioplan import RadioProfile
from gcs.sitl.harness import Harness
from planner import bundled_mission_path, load_mission
from simulator.fleet import SimFleet
from simulator.radio.sik import SikLink, SikParams
from simulator.vehicle import VehicleConfig


def test_a_boat_on_a_sik_plan_sends_freely_and_sails() -> None:
    mission = load_mission(bundled_mission_path())
    profile = RadioProfile("sik", air_rate_kbps=16)
    packet = profile.packet_bytes
    core = GcsCore(CoreConfig(origin=mission.origin, radio=profile, max_frame_bytes=packet))
    radio = SikLink(SikParams(air_rate_kbps=16), seed=1)
    sim = SimFleet(1, mission.origin, seed=1, config=VehicleConfig(max_frame_bytes=packet))
    h = Harness(core, sim, radio, keep_states=False)
    h.run(10.0)
    core.command({"verb": "assign", "sysid": 1, "mission": str(bundled_mission_path())}, h.t_s)
    core.command({"verb": "start", "sysid": 1}, h.t_s)
    samples_at_start = core.vessels[1].samples
    h.run(40.0)
    plan = sim.cores[0].schedule.plan
    assert plan is not None and (plan.slot_start_s, plan.slot_len_s) == (0.0, plan.cycle_s)
    assert (plan.sample_rate_hz, plan.cycle_s) == (5.0, 1.0)
    fused = core.vessels[1].samples - samples_at_start
    assert fused >= 0.97 * 5.0 * 40.0  # the samples of 40 s at 5 Hz, bar the last batch
    boats = radio.stats.per_radio["boats"]
    assert boats["overflow_bytes"] == 0 and boats["high_water_bytes"] < 300
    path = core.vessels[1].path
    assert path is not None and path.current_index >= 20  # it sails the mission
    assert core.status(h.t_s)["plans"]["0"]["vessels"] == 1
