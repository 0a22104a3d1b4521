"""The SITL boat slows its streams on its radio's RADIO_STATUS as ArduPilot does (sans-IO, on
simulated time): < 20 % free +60 ms, < 50 % +20 ms, > 90 % −20 ms, > 95 % −40 ms, bounded; and
under a link plan it beats every 5 s for its radio's report and thins its telemetry on it."""

from __future__ import annotations

import dialect as mav
from dialect.stream import Encoder, Frame, FrameParser
from planner import GeoOrigin
from simulator.fleet import SimFleet
from simulator.radio.sik import RADIO_COMPID, RADIO_SYSID
from simulator.vehicle import VehicleConfig
from simulator.vehicle.radioflow import (
    MAX_SLOWDOWN_MS,
    RADIO_HEARTBEAT_S,
    RadioFlow,
    stream_slowdown_ms,
)

RADIO = Encoder(RADIO_SYSID, RADIO_COMPID)


def test_the_slowdown_steps_are_ardupilots() -> None:
    assert stream_slowdown_ms(0, 10) == 60
    assert stream_slowdown_ms(0, 30) == 20
    assert stream_slowdown_ms(100, 70) == 100  # 50 … 90 %: kept
    assert stream_slowdown_ms(100, 92) == 80
    assert stream_slowdown_ms(300, 99) == 260
    assert stream_slowdown_ms(200, 99) == 180  # -40 only above 200 ms, then -20
    assert stream_slowdown_ms(0, 99) == 0
    s = 0
    for _ in range(100):  # a radio that stays full: bounded
        s = stream_slowdown_ms(s, 5)
    assert MAX_SLOWDOWN_MS <= s < MAX_SLOWDOWN_MS + 60
    for _ in range(200):  # and it drains: back to the configured rates
        s = stream_slowdown_ms(s, 99)
    assert s == 0


def _positions(core, parser, t0: float, t1: float, status_txbuf: int | None) -> int:
    """GLOBAL_POSITION_INT frames the boat sends in ``[t0, t1)``, its radio reporting
    ``status_txbuf`` after each of its HEARTBEATs (as a SiK radio does), or nothing."""
    n, t = 0, t0
    while t < t1 - 1e-9:
        for frame in core.poll(t):
            for ev in parser.feed(frame):
                assert isinstance(ev, Frame)
                n += ev.msgid == mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
                if ev.msgid == mav.MAVLINK_MSG_ID_HEARTBEAT and status_txbuf is not None:
                    msg = mav.mavlink_map[109](120, 110, status_txbuf, 20, 20, 0, 0)
                    core.receive(RADIO.encode(msg), t)
        t = round(t + 0.005, 9)
    return n


def test_a_stock_boat_slows_its_streams_while_its_radio_fills_and_speeds_up_as_it_drains() -> None:
    cfg = VehicleConfig(standard_only=True, free_jitter_s=0.0, listen_s=0.0)
    sim = SimFleet(1, GeoOrigin(57.0525, 9.9270), config=cfg, seed=1)
    core, parser = sim.cores[0], FrameParser(datagram=True)
    free = _positions(core, parser, 0.0, 10.0, None)
    assert 38 <= free <= 42  # ArduPilot's 4 Hz
    # 10 % free: +60 ms a heartbeat (1 Hz); after 30 s the interval is 0.25 + 1.8 s
    _positions(core, parser, 10.0, 40.0, 10)
    assert core.telemetry.slowdown_ms == 30 * 60 and core.telemetry.radio_reports == 30
    slowed = _positions(core, parser, 40.0, 50.0, 10)
    # bounded: it grows while below 2 000 ms (1 980 + 60, then no more)
    assert core.telemetry.slowdown_ms == MAX_SLOWDOWN_MS + 40
    assert slowed <= 6  # an interval of 2.0 s or more: 5 in 10 s, against 40
    # the radio empties (99 % free): -40 ms a report down to 200 ms, then -20 ms to none
    _positions(core, parser, 50.0, 130.0, 99)
    assert core.telemetry.slowdown_ms == 0
    again = _positions(core, parser, 130.0, 140.0, 99)
    assert 38 <= again <= 42


def test_the_boat_beats_for_its_radio_once_it_has_reported_and_thins_on_its_slowdown() -> None:
    auto, forced, never = RadioFlow(None), RadioFlow(5.0), RadioFlow(0.0)
    assert auto.heartbeat_interval_s == 0.0 and forced.heartbeat_interval_s == 5.0
    auto.report(99, 0.0)
    assert auto.heartbeat_interval_s == RADIO_HEARTBEAT_S == 5.0
    never.report(99, 0.0)
    assert never.heartbeat_interval_s == 0.0
    # A report 5 s after the last moves the slowdown as ArduPilot's five 1 Hz reports would.
    flow = RadioFlow()
    flow.report(10, 0.0)
    flow.report(10, 5.0)
    assert flow.slowdown_ms == 60 + 5 * 60 and flow.min_txbuf_pct == 10
    # 360 ms on a 1 s cycle: a frame a cycle, 4 of 5 samples (1 / 1.36 of the rate), newest kept
    assert flow.cycles_a_frame(1.0) == 1 and flow.keep(5, 1.0) == 4
    assert flow.thin([1, 2, 3, 4, 5], 1.0) == [2, 3, 4, 5]
    for t in range(6, 60, 5):
        flow.report(10, float(t))
    assert flow.slowdown_ms >= MAX_SLOWDOWN_MS  # bounded: a frame every other cycle
    assert flow.cycles_a_frame(1.0) == 2 and flow.keep(5, 1.0) == 4  # 4 samples in 2 s
    assert flow.thin([1, 2, 3, 4, 5], 1.0)[-1] == 5
    assert not flow.frame_due(1.0, 1.0) and flow.frame_due(1.6, 1.0)


def test_a_boat_under_a_plan_beats_every_5_s_in_its_slot_once_its_radio_reported() -> None:
    from gcs.core import CoreConfig, GcsCore
    from gcs.sitl.harness import Harness
    from simulator.radio.sik import SikLink, SikParams

    origin = GeoOrigin(57.0525, 9.9270)
    core = GcsCore(CoreConfig(origin=origin))
    sim = SimFleet(2, origin, seed=1)
    h = Harness(core, sim, SikLink(SikParams(), seed=1), keep_states=False)
    h.run(20.0)
    assert all(c.schedule.plan is not None for c in sim.cores)
    beats = [c.tx.stats["frames_out"] for c in sim.cores]
    reports = [c.telemetry.radio_reports for c in sim.cores]
    h.run(30.0)
    # each boat's radio reports after each boat's beat (one radio): 2 boats x 6 beats in 30 s
    for c, before in zip(sim.cores, reports):
        assert 10 <= c.telemetry.radio_reports - before <= 14
        assert c.telemetry.flow.heartbeat_interval_s == 5.0
    assert core.stats.get("rejoins", 0) == 0  # a beat is no request for a new slot
    assert all(c.tx.stats["frames_out"] > b for c, b in zip(sim.cores, beats))
