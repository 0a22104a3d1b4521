"""The boat's mission-protocol server, sans-IO: driven by messages and times alone, no core, no
socket."""

from __future__ import annotations

import dialect as mav
from simulator.vehicle.missions import (
    CurrentRequested,
    MissionCleared,
    MissionItem,
    MissionServer,
    MissionStored,
    Reply,
    waypoint_items,
)

GCS = (255, 190)


def _item(
    seq: int,
    frame: int = mav.MAV_FRAME_GLOBAL_INT,
    lat: int = 570525000,
    lon: int = 99270000,
    command: int = mav.MAV_CMD_NAV_WAYPOINT,
) -> mav.MAVLink_mission_item_int_message:
    return mav.MAVLink_mission_item_int_message(
        1, 1, seq, frame, command, 0, 1, 0, 0, 0, 0, lat + seq, lon, 0.0
    )


def _replies(events) -> list:
    return [e.message for e in events if isinstance(e, Reply)]


def _requested(events) -> list[int]:
    return [m.seq for m in _replies(events) if m.get_type() == "MISSION_REQUEST_INT"]


def _acks(events) -> list[int]:
    return [m.type for m in _replies(events) if m.get_type() == "MISSION_ACK"]


def _upload(server: MissionServer, n: int, t: float = 0.0) -> list:
    events = server.receive(mav.MAVLink_mission_count_message(1, 1, n), *GCS, t)
    for seq in range(n):
        assert _requested(events) == [seq]
        events = server.receive(_item(seq), *GCS, t)
    return events


def test_an_upload_requests_each_item_in_turn_then_stores_and_acknowledges():
    server = MissionServer()
    events = _upload(server, 3)
    stored = [e for e in events if isinstance(e, MissionStored)]
    assert len(stored) == 1 and [it.seq for it in stored[0].items] == [0, 1, 2]
    assert isinstance(events[0], MissionStored) and _acks(events) == [
        mav.MAV_MISSION_ACCEPTED
    ]  # stored first
    ack = _replies(events)[-1]
    assert (ack.target_system, ack.target_component) == GCS
    assert server.upload is None and [it.x for it in server.items] == [
        570525000,
        570525001,
        570525002,
    ]


def test_a_duplicate_item_is_requested_again_and_a_later_one_ignored():
    server = MissionServer()
    server.receive(mav.MAVLink_mission_count_message(1, 1, 3), *GCS, 0.0)
    server.receive(_item(0), *GCS, 0.1)
    assert _requested(server.receive(_item(0), *GCS, 0.2)) == [1]  # seq 0 again: ask for 1 again
    assert server.receive(_item(2), *GCS, 0.3) == []  # ahead of the one needed: dropped
    assert len(server.upload.items) == 1


def test_a_missing_item_is_re_requested_after_the_timeout_then_the_upload_is_cancelled():
    server = MissionServer(item_timeout_s=1.5, retries=2)
    server.receive(mav.MAVLink_mission_count_message(1, 1, 2), *GCS, 0.0)
    assert server.tick(1.5) == []  # not yet overdue
    assert _requested(server.tick(1.6)) == [0]
    assert server.tick(2.0) == []  # the timeout restarts with each request
    assert _requested(server.tick(3.2)) == [0]
    events = server.tick(4.8)
    assert _acks(events) == [mav.MAV_MISSION_OPERATION_CANCELLED] and server.upload is None
    assert server.tick(10.0) == [] and server.items == []


def test_an_item_the_boat_cannot_fly_refuses_the_upload():
    server = MissionServer()
    server.receive(mav.MAVLink_mission_count_message(1, 1, 2), *GCS, 0.0)
    events = server.receive(_item(0, frame=mav.MAV_FRAME_LOCAL_NED), *GCS, 0.0)
    assert _acks(events) == [mav.MAV_MISSION_UNSUPPORTED_FRAME] and server.upload is None
    server.receive(mav.MAVLink_mission_count_message(1, 1, 1), *GCS, 0.0)
    events = server.receive(_item(0, lat=950_000_000), *GCS, 0.0)
    assert _acks(events) == [mav.MAV_MISSION_INVALID_PARAM5_X]
    assert not any(isinstance(e, MissionStored) for e in events) and server.items == []


def test_download_lists_and_serves_items_as_int_and_as_float():
    server = MissionServer()
    server.store(waypoint_items((57.0, 9.9), [57.001, 57.002], [9.901, 9.902]))
    (count,) = _replies(server.receive(mav.MAVLink_mission_request_list_message(1, 1), *GCS, 0.0))
    assert count.get_type() == "MISSION_COUNT" and count.count == 3
    (item,) = _replies(server.receive(mav.MAVLink_mission_request_int_message(1, 1, 2), *GCS, 0.0))
    assert item.get_type() == "MISSION_ITEM_INT" and item.x == 570020000 and item.y == 99020000
    (flt,) = _replies(server.receive(mav.MAVLink_mission_request_message(1, 1, 1), *GCS, 0.0))
    assert flt.get_type() == "MISSION_ITEM" and abs(flt.x - 57.001) < 1e-9
    assert flt.frame == mav.MAV_FRAME_GLOBAL_RELATIVE_ALT  # the float form of the stored INT frame
    assert MissionItem.from_mavlink(flt) == server.items[1]  # and back
    assert _acks(server.receive(mav.MAVLink_mission_request_int_message(1, 1, 3), *GCS, 0.0)) == [
        mav.MAV_MISSION_INVALID_SEQUENCE
    ]
    assert (
        server.receive(mav.MAVLink_mission_ack_message(1, 1, mav.MAV_MISSION_ACCEPTED), *GCS, 0.0)
        == []
    )


def test_fences_and_rally_points_are_answered_but_not_kept():
    server = MissionServer()
    fence = mav.MAV_MISSION_TYPE_FENCE
    assert _acks(server.receive(mav.MAVLink_mission_count_message(1, 1, 0, fence), *GCS, 0.0)) == [
        mav.MAV_MISSION_ACCEPTED
    ]
    assert _acks(server.receive(mav.MAVLink_mission_count_message(1, 1, 4, fence), *GCS, 0.0)) == [
        mav.MAV_MISSION_UNSUPPORTED
    ]
    (count,) = _replies(
        server.receive(mav.MAVLink_mission_request_list_message(1, 1, fence), *GCS, 0.0)
    )
    assert count.count == 0 and count.mission_type == fence and server.upload is None


def test_clearing_and_an_empty_upload_clear_the_mission_and_set_current_is_left_to_the_caller():
    server = MissionServer()
    _upload(server, 2)
    events = server.receive(
        mav.MAVLink_mission_clear_all_message(1, 1, mav.MAV_MISSION_TYPE_RALLY), *GCS, 0.0
    )
    assert (
        events and not any(isinstance(e, MissionCleared) for e in events) and len(server.items) == 2
    )
    events = server.receive(mav.MAVLink_mission_clear_all_message(1, 1), *GCS, 0.0)
    assert isinstance(events[0], MissionCleared) and _acks(events) == [mav.MAV_MISSION_ACCEPTED]
    assert server.items == []
    _upload(server, 2)
    events = server.receive(mav.MAVLink_mission_count_message(1, 1, 0), *GCS, 0.0)
    assert isinstance(events[0], MissionCleared) and server.items == []
    assert server.receive(mav.MAVLink_mission_set_current_message(1, 1, 4), *GCS, 0.0) == [
        CurrentRequested(4)
    ]
