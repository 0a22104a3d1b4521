"""The paced fleet's send path (simulator.fleet): the sonar stepped after the sends gives the same
soundings as stepped with the physics, and a core polled late catches up with each frame at the
time its transmitter gave it, not at the late turn's."""

from __future__ import annotations

import io

from planner import GeoOrigin, bundled_mission_path, load_mission
from simulator.fleet import MAX_CATCH_UP_POLLS, SimFleet, _catch_up
from simulator.seabed import limfjord_seabed
from simulator.sonar import SonarSpec

ORIGIN = GeoOrigin(57.0525, 9.9270, 0.0)


def _sounded(defer: bool) -> tuple[list, bytes]:
    log = io.BytesIO()
    fleet = SimFleet(
        1,
        ORIGIN,
        mission=load_mission(bundled_mission_path()),
        seed=3,
        seabed=limfjord_seabed(ORIGIN),
        sonar=SonarSpec(),
        sounding_log=lambda sysid: log,
    )
    reports: list = []
    core = fleet.cores[0]
    queue = core.queue_depth
    core.queue_depth = lambda r, now: (reports.append((now, r)), queue(r, now))  # type: ignore[method-assign]
    calls = []
    for k in range(1, 31):  # 30 s in turns of 1 s: five ticks each, sounded after them
        fleet.advance_to(float(k), sound=not defer)
        fleet.sound_pending(between=lambda: calls.append(1))
    fleet.finish_soundings()
    if defer:
        assert len(calls) == 150  # once a boat a tick
    log.flush()
    return reports, log.getvalue()


def test_the_sonar_after_the_sends_sounds_as_with_the_physics() -> None:
    deferred, log_deferred = _sounded(defer=True)
    inline, log_inline = _sounded(defer=False)
    assert len(deferred) == len(inline) >= 10
    for (t_d, r_d), (t_i, r_i) in zip(deferred, inline):
        assert t_d == t_i
        assert [(c.i, c.j, c.depth_m, c.hits) for c in r_d.cells] == [
            (c.i, c.j, c.depth_m, c.hits) for c in r_i.cells
        ]
    assert log_deferred == log_inline and len(log_inline) > 10_000  # the same full-rate log


LATE_TURN_S = 5.4  # 0.4 s late: 40 ms of wall time at 10x


def _frames(late: bool) -> list[tuple[float, bytes]]:
    """Boat 1's frames from 5 s to LATE_TURN_S: polled whenever its core asks (``late`` False),
    or in one late turn at LATE_TURN_S from the 5 s it asked for."""
    fleet = SimFleet(1, ORIGIN, seed=1)
    fleet.advance_to(5.0)
    core = fleet.cores[0]
    if late:
        return _catch_up(core, 5.0, LATE_TURN_S, 0.0)
    out: list[tuple[float, bytes]] = []
    t = 5.0
    while t < LATE_TURN_S:
        out += [(t, frame) for frame in core.poll(t)]
        t = max(core.next_wakeup_s(t), t + 1e-3)
    return out + [(LATE_TURN_S, frame) for frame in core.poll(LATE_TURN_S)]


def test_a_late_poll_catches_up_at_the_times_the_core_asked_for() -> None:
    on_time, late = _frames(late=False), _frames(late=True)
    # The same frames at the same times (its HEARTBEAT, its telemetry, its random waits):
    # stamped with these, they take the air where an on-time loop would have put them.
    assert late == on_time and len(late) >= 5
    times = [t for t, _ in late]
    assert times[0] < 5.25 and sum(t < 5.35 for t in times) >= 4  # not all at the late turn
    # A loop far behind spends no more than MAX_CATCH_UP_POLLS polls a core on catching up (its
    # last at now): it stops within the first fraction of a second of the 55 s.
    fleet = SimFleet(1, ORIGIN, seed=1)
    fleet.advance_to(5.0)
    polls = []
    poll = fleet.cores[0].poll
    fleet.cores[0].poll = lambda t, horizon_s=0.0: (polls.append(t), poll(t, horizon_s))[1]  # type: ignore[method-assign]
    _catch_up(fleet.cores[0], 5.0, 60.0, 0.0)
    assert len(polls) == MAX_CATCH_UP_POLLS and polls[-1] == 60.0 and polls[-2] < 6.0, polls
