"""Real MAVProxy operates two SITL boats through the GCS's MAVLink vehicle proxy.

The boats are behind the emulated radio (``oceano link``), the GCS shows them on a ``udpin``
proxy endpoint, MAVProxy connects there and an operator's commands are typed at its prompt:
``wp load`` of a QGC WPL file to vessel 2, ``mode AUTO``, ``arm throttle`` (the GCS plans the
Euler-spiral path and uplinks it; the boat sails it), ``wp list``, ``mode HOLD``,
``param fetch`` and ``guided LAT LON ALT``. Everything runs 5x sped up.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import LineString, Point

import dialect as mav
from dialect.stream import Frame, FrameParser
from gcs.records.tlog import read_tlog
from planner import GeoOrigin, to_geodetic
from tests.e2e.mavproxy_session import MavproxySession
from tests.e2e.proxy_fleet import proxy_fleet

pytestmark = pytest.mark.e2e

ORIGIN = GeoOrigin(57.0525, 9.9270, 0.0)  # the GCS's and the boats' default frame
WAYPOINTS_M = np.array([[40.0, -10.0], [70.0, -40.0], [40.0, -70.0]])  # vessel 2 starts at (0, -10)
GOAL_M = (20.0, -30.0)


def _wpl(path: Path) -> list[tuple[float, float]]:
    """A QGC WPL 110 file: home, then the waypoints (frame 3: relative altitude)."""
    lat, lon = to_geodetic(WAYPOINTS_M[:, 0], WAYPOINTS_M[:, 1], ORIGIN)
    pts = [(ORIGIN.lat_deg, ORIGIN.lon_deg)] + [(float(a), float(b)) for a, b in zip(lat, lon)]
    lines = ["QGC WPL 110"]
    for k, (a, b) in enumerate(pts):
        lines.append(
            f"{k}\t{int(k == 0)}\t{0 if k == 0 else 3}\t16\t0\t0\t0\t0\t{a:.7f}\t{b:.7f}\t0\t1"
        )
    path.write_text("\n".join(lines) + "\n")
    return pts


def _states(out: Path) -> list[dict]:
    try:
        text = (out / "states.jsonl").read_text()
    except FileNotFoundError:
        return []
    return [json.loads(line) for line in text.splitlines() if line.endswith("}")]


def _wait_for(out: Path, what, timeout_s: float = 60.0) -> dict:
    """The first vessel-2 state for which ``what(state)`` holds (read as the GCS writes them)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        for p in _states(out):
            if p["schema"] == "oceano.state/1" and p["sysid"] == 2 and what(p):
                return p
        time.sleep(0.2)
    raise AssertionError("vessel 2 never reached the state asked for")


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    out = tmp_path_factory.mktemp("mavproxy")
    file_points = _wpl(out / "mission.txt")
    steps: dict[str, object] = {"file_points": file_points}
    with proxy_fleet(out) as fleet:
        mp = MavproxySession(fleet.url, out, target_system=2)
        try:
            mp.expect(r"Detected vehicle 2:1")
            mp.expect(r"Received 15 parameters")  # MAVProxy fetches them on connect
            mp.send("param fetch")
            mp.expect(r"Received 15 parameters")
            mp.send(f"wp load {out / 'mission.txt'}")
            mp.expect(r"Got MISSION_ACK: TYPE_MISSION: ACCEPTED")
            mp.send("mode AUTO")
            mp.expect(r"DO_SET_MODE: ACCEPTED")
            mp.send("arm throttle")
            mp.expect(r"COMPONENT_ARM_DISARM: ACCEPTED")
            mp.expect(r"waypoint 3", 60)
            steps["finished"] = _wait_for(
                out, lambda p: p.get("mission", {}).get("path_id") == 1 and p["mission"]["finished"]
            )
            mp.send("wp list")
            mp.expect(r"Saved 4 waypoints")
            steps["before_hold"] = len(mp.lines)
            mp.send("mode HOLD")
            mp.expect(r"DO_SET_MODE: ACCEPTED")
            steps["held"] = _wait_for(out, lambda p: p["mode"] == "HOLD")
            lat, lon = to_geodetic(np.array([GOAL_M[0]]), np.array([GOAL_M[1]]), ORIGIN)
            mp.send(f"guided {float(lat[0]):.7f} {float(lon[0]):.7f} 0")
            mp.expect(r"DO_REPOSITION: ACCEPTED")
            # The boat slows to stop at the path's end (its guidance caps the speed there) and
            # holds station; judged once it has settled.
            finished_at: dict[str, float] = {}

            def settled(p: dict) -> bool:
                m = p.get("mission", {})
                if not (m.get("path_id", 0) >= 2 and m["finished"]):
                    return False
                finished_at.setdefault("t_s", p["t_s"])
                return p["t_s"] >= finished_at["t_s"] + 15.0 and p["speed_mps"] < 0.3

            steps["goal"] = _wait_for(out, settled)
        finally:
            mp.close()
    steps["text"] = mp.text()
    steps["states"] = _states(out)
    steps["way"] = (out / "way_2.txt").read_text()
    steps["tlog"] = out / "gcs.tlog"
    return steps


def test_both_vessels_are_seen_with_their_status(session) -> None:
    text = session["text"]
    assert "Detected vehicle 1:1" in text and "Detected vehicle 2:1" in text
    assert "fence breach" not in text  # SYS_STATUS has the geofence bits present, enabled, healthy
    assert "Mode HOLD" in text  # the vessels' mode, from the GCS's vessel model


def test_the_uploaded_mission_is_sailed_along_the_planned_path(session) -> None:
    paths = [p for p in session["states"] if p["schema"] == "oceano.path/1" and p["sysid"] == 2]
    path = next(p for p in paths if p["path_id"] == 1)
    line = LineString(list(zip(path["x_m"], path["y_m"])))
    # The planner was given the file's waypoints: the path passes each of them, a 90° corner cut
    # by its Euler-spiral turn (3.5 m at the 2 m/s, 0.05 g limits), the ends exactly.
    for wp in WAYPOINTS_M:
        assert line.distance(Point(*wp)) < 4.0, wp
    assert line.distance(Point(*WAYPOINTS_M[-1])) < 0.5
    track = [
        p
        for p in session["states"]
        if p["schema"] == "oceano.state/1"
        and p["sysid"] == 2
        and p.get("mission", {}).get("path_id") == 1
        and p["mission"]["current_index"] > 0
        and not p["mission"]["finished"]
    ]
    assert len(track) > 20
    xt = np.array([line.distance(Point(p["x_m"], p["y_m"])) for p in track])
    assert np.sqrt(np.mean(xt**2)) < 1.5, xt.max()


def test_wp_list_returns_the_files_waypoints(session) -> None:
    rows = [line.split("\t") for line in session["way"].splitlines()[1:]]
    got = [(float(r[8]), float(r[9])) for r in rows]
    assert len(got) == len(session["file_points"])
    assert np.allclose(got, session["file_points"], atol=2e-7)


def test_mode_hold_is_acked_after_the_boat_confirmed_it(session) -> None:
    after = session["text"].splitlines()[session["before_hold"] :]
    acks = [line for line in after if "DO_SET_MODE" in line]
    assert acks and "ACCEPTED" in acks[0]  # the first answer MAVProxy had was the boat's
    # The boat's own COMMAND_ACK (DO_SET_MODE, ACCEPTED) came back over the radio: it is in the
    # tlog.
    parser = FrameParser(datagram=True)
    frames = [
        e for _, raw in read_tlog(session["tlog"]) for e in parser.feed(raw) if isinstance(e, Frame)
    ]
    boat = [
        f.message
        for f in frames
        if f.msgid == mav.MAVLINK_MSG_ID_COMMAND_ACK
        and f.sysid == 2
        and f.message.command == mav.MAV_CMD_DO_SET_MODE
    ]
    assert sum(m.result == mav.MAV_RESULT_ACCEPTED for m in boat) >= 2  # AUTO, then HOLD
    # The tlog holds both directions: the GCS's own mode command to the boat is there too.
    sent = [
        f.message for f in frames if f.sysid == 255 and f.msgid == mav.MAVLINK_MSG_ID_COMMAND_LONG
    ]
    assert any(
        m.command == mav.MAV_CMD_DO_SET_MODE and m.param2 == 4 and m.target_system == 2
        for m in sent
    )
    assert session["held"]["mode"] == "HOLD"


def test_guided_sends_the_boat_there(session) -> None:
    goal = session["goal"]
    assert np.hypot(goal["x_m"] - GOAL_M[0], goal["y_m"] - GOAL_M[1]) < 2.0
