"""The SITL boat follows the Limfjord demo mission sent as sub-waypoint windows over MAVLink.

The mission is planned by the planner (Euler-spiral turns, 1 m sub-waypoints, 2 m/s), and a
minimal GCS loop keeps 40-point OCEANO_PATH_WINDOWs ahead of the boat's PATH_ACK progress, in
bytes through the vehicle core, on a simulated clock; the boat's sensors have the project's
noise. The true track must stay on the path: cross-track RMS at most 0.5 m, maximum 2 m.
"""

from __future__ import annotations

import numpy as np

import dialect as mav
from dialect.messages import WINDOW_LAST, WINDOW_NEW_PATH, PathAck, PathWindow
from dialect.stream import Encoder, Frame, FrameParser
from planner import bundled_mission_path, load_mission, plan_mission
from simulator.clock import SimClock
from simulator.fleet import SimFleet
from simulator.guidance import Mode
from simulator.paths import cross_track_error
from simulator.vehicle import RoverMode


def test_limfjord_mission_in_windows_is_followed_within_half_a_metre_rms():
    mission = load_mission(bundled_mission_path())
    path = plan_mission(mission)
    pts = np.stack([path.x_m, path.y_m, path.speed_mps], axis=1)
    M = len(pts)
    x0 = [[path.x_m[0], path.y_m[0], 0.0, path.heading_rad[0], 0.0]]
    sim = SimFleet(1, mission.origin, seed=11, x0=x0)
    core = sim.cores[0]
    gcs = Encoder(255, mav.MAV_COMP_ID_MISSIONPLANNER)
    parser = FrameParser(datagram=True)
    clock = SimClock()

    def send(msg):
        core.receive(gcs.encode(msg), clock.now())

    send(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
    send(
        mav.MAVLink_command_long_message(
            1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
        )
    )
    send(
        mav.MAVLink_command_long_message(
            1,
            1,
            mav.MAV_CMD_DO_SET_MODE,
            0,
            mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            RoverMode.AUTO,
            0,
            0,
            0,
            0,
            0,
        )
    )
    held_end, current, outstanding, last_hb = 0, 0, None, 0.0
    finished = False
    while clock.now() < path.length_m / 2.0 + 60.0 and not finished:
        t = clock.now()
        if t - last_hb >= 1.0:
            send(
                mav.MAVLink_heartbeat_message(
                    mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3
                )
            )
            last_hb = t
        if (
            held_end < M
            and held_end - current < 30
            and (outstanding is None or t - outstanding > 2.0)
        ):
            end = min(held_end + 40, M)
            flags = (WINDOW_NEW_PATH if held_end == 0 else 0) | (WINDOW_LAST if end == M else 0)
            send(PathWindow(1, 1, held_end, pts[held_end:end], flags).to_mavlink())
            outstanding = t
        sim.advance_to(t)
        for frame in core.poll(t):
            for ev in parser.feed(frame):
                if isinstance(ev, Frame) and ev.msgid == mav.MAVLINK_MSG_ID_OCEANO_PATH_ACK:
                    ack = PathAck.from_mavlink(ev.message)
                    if ack.path_id == 1:
                        if ack.held_end > held_end:
                            outstanding = None
                        held_end, current = max(held_end, ack.held_end), ack.current_index
                        finished = core.follower.progress.finished and current == M - 1
        clock.advance(0.05)
    assert finished, f"stopped at sub-waypoint {current} of {M}"
    log = sim.truth(0)
    following = log.mode == Mode.FOLLOW
    e = cross_track_error(log.x_m[following], log.y_m[following], path.x_m, path.y_m)
    rms, worst = float(np.sqrt(np.mean(e**2))), float(np.max(e))
    print(
        f"Limfjord windows: {following.sum()} ticks, cross-track RMS {rms:.3f} m, max {worst:.3f} m"
    )
    assert following.sum() * sim.fleet.dt_s > 0.9 * path.length_m / 2.0
    assert rms <= 0.5
    assert worst <= 2.0
