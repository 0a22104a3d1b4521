"""A stock boat's GLOBAL_POSITION_INT is its estimate at the time it stamps, not the last tick's."""

import numpy as np

import dialect as mav
from planner import bundled_mission_path, load_mission, to_local
from simulator.fleet import SimFleet
from simulator.sensors import SensorParams
from simulator.vehicle import VehicleConfig


def test_reported_position_is_of_the_stamped_time_between_ticks():
    mission = load_mission(bundled_mission_path())
    sim = SimFleet(
        1,
        mission.origin,
        mission=mission,
        seed=1,
        sensors=SensorParams.noiseless(),
        config=VehicleConfig(standard_only=True),
    )
    core = sim.cores[0]
    errs = []
    for now in np.arange(20.0, 60.0, 0.37):  # stamps anywhere within a 0.2 s tick
        sim.advance_to(float(now))
        msg = core.telemetry.message(mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, float(now))
        assert msg.time_boot_ms == round((now - core.boot_s) * 1000)
        x, y = to_local(msg.lat * 1e-7, msg.lon * 1e-7, mission.origin)
        log = sim.truth(0)  # up to the last tick's start; the physics is already at the next
        t_s, x_now = np.append(log.t_s, sim.t_s), sim.fleet.x[0]
        tx = np.interp(now, t_s, np.append(log.x_m, x_now[0]))
        ty = np.interp(now, t_s, np.append(log.y_m, x_now[1]))
        errs.append(np.hypot(float(x) - tx, float(y) - ty))
    # at 2 m/s the last tick's estimate would be up to 0.4 m behind; carried on, a few cm
    assert max(errs) < 0.05
