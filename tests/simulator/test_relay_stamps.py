"""The relay core's stamps, sans-IO: a stamped burst goes on the air at its sender's time
(bounded), a plain one at its arrival, a malformed one nowhere; what goes back to a peer that
stamps is stamped.

Times are the relay's (s); the channel is the 9.6 kbps transparent one, so a 48-byte burst is
50 ms on the air."""

from __future__ import annotations

import pytest

from simulator.errors import RelayError
from simulator.radio import BOATS, GCS, RadioChannel, RadioParams
from simulator.radio_relay import (
    STAMP_BYTES,
    STAMP_MAGIC,
    RelayCore,
    StampPolicy,
    read_stamp,
    stamp_datagram,
    stats_report,
)

EPOCH_S = 1000.0  # the senders' CLOCK_MONOTONIC at the relay's time 0
A, B, C = ("127.0.0.1", 1), ("127.0.0.1", 2), ("127.0.0.1", 3)
GCS_ADDR = ("127.0.0.1", 9)
BURST = b"\xfd" + bytes(47)  # 48 B: 50 ms at 960 B/s


def _core(bound_s: float = 0.1, **kw) -> RelayCore:
    return RelayCore(
        RadioChannel(RadioParams(**kw), seed=1), GCS_ADDR, stamps=StampPolicy(EPOCH_S, bound_s)
    )


def _stamped(data: bytes, t_s: float) -> bytes:
    return stamp_datagram(data, EPOCH_S + t_s)


def _run(core: RelayCore, until_s: float) -> list[tuple[str, object, bytes]]:
    """Poll the core at every event it names up to ``until_s``, as the shell does."""
    out = []
    t = 0.0
    while True:
        out += core.poll(t)
        nxt = core.next_event_s()
        if nxt is None or nxt > until_s:
            return out + core.poll(until_s)
        t = max(t, nxt)


def test_a_stamp_round_trips_and_a_plain_frame_is_left_alone() -> None:
    t, burst = read_stamp(stamp_datagram(BURST, 12.345678901))
    assert t == pytest.approx(12.345678901, abs=1e-9) and burst == BURST
    assert len(stamp_datagram(BURST, 1.0)) == len(BURST) + STAMP_BYTES == 60
    assert read_stamp(BURST) == (None, BURST)  # MAVLink 2 starts 0xFD, never the magic
    assert read_stamp(b"\xfe" + bytes(7)) == (None, b"\xfe" + bytes(7))
    assert read_stamp(_stamped(b"", 0.5)) == (pytest.approx(EPOCH_S + 0.5), b"")  # a hello


@pytest.mark.parametrize(
    "bad",
    [STAMP_MAGIC, STAMP_MAGIC + bytes(7), STAMP_MAGIC + (-5).to_bytes(8, "big", signed=True)],
)
def test_a_malformed_stamp_is_refused_and_counted(bad: bytes) -> None:
    with pytest.raises(RelayError, match="stamp"):
        read_stamp(bad)
    core = _core()
    core.datagram_received(0.0, BOATS, A, bad + BURST[: 0 if len(bad) < STAMP_BYTES else 48])
    assert core.stamp_stats.refused == 1 and _run(core, 1.0) == []
    assert core.channel.stats.frames_offered == 0  # nothing of it went on the air


def test_late_stamped_bursts_keep_their_slots_where_plain_ones_collide() -> None:
    # Two boats' slots at 0.00 and 0.06 s; a late turn sends both at 0.08 s.
    stamped = _core()
    stamped.datagram_received(0.08, BOATS, A, _stamped(BURST, 0.0))
    stamped.datagram_received(0.08, BOATS, B, _stamped(BURST, 0.06))
    got = _run(stamped, 1.0)
    assert [(side, data) for side, _, data in got] == [(GCS, BURST), (GCS, BURST)]
    st = stamped.stamp_stats
    assert (st.stamped, st.plain, st.clamped_early, st.clamped_late) == (2, 0, 0, 0)
    assert st.lead_max_s == pytest.approx(0.08) and st.lead_sum_s == pytest.approx(0.10)
    assert stamped.channel.stats.collisions == 0
    plain = _core()
    plain.datagram_received(0.08, BOATS, A, BURST)
    plain.datagram_received(0.08, BOATS, B, BURST)
    assert _run(plain, 1.0) == [] and plain.channel.stats.collisions == 2
    assert plain.stamp_stats.plain == 2 and plain.stamp_stats.stamped == 0


def test_a_late_burst_goes_before_one_that_arrived_first() -> None:
    # B's burst (plain, at 0.10) arrives before A's, which was meant for 0.00 and comes at 0.12:
    # the hold lets A take its place on the air ahead of B (in time order, as the radio needs).
    core = _core(bound_s=0.15)
    core.datagram_received(0.10, BOATS, B, b"B" * 48)
    core.datagram_received(0.12, BOATS, A, _stamped(b"A" * 48, 0.0))
    got = _run(core, 1.0)
    assert [data[:1] for _, _, data in got] == [b"A", b"B"]
    assert core.channel.stats.collisions == 0 and core.stamp_stats.clamped_order == 0


def test_a_stamp_is_believed_only_within_the_bound() -> None:
    core = _core(bound_s=0.05)
    # 0.3 s late: held to arrival - 0.05; 0.2 s in the future: held to the arrival.
    core.datagram_received(0.30, BOATS, A, _stamped(BURST, 0.0))
    core.datagram_received(0.30, BOATS, B, _stamped(BURST, 0.5))
    st = core.stamp_stats
    assert (st.stamped, st.clamped_early, st.clamped_late) == (2, 1, 1)
    assert st.lead_max_s == pytest.approx(0.05)  # a burst is never placed further back
    # Placed at 0.25 and 0.30 s: back to back (50 ms each), no overlap.
    _run(core, 1.0)
    assert core.channel.stats.collisions == 0


def test_a_stamp_before_what_the_radio_settled_is_placed_after_it() -> None:
    # The hold is the bound, so a shell whose clock runs forward never meets this; an arrival
    # handed in behind the last poll still leaves the radio its time order.
    core = _core(bound_s=0.1)
    core.datagram_received(0.0, GCS, GCS_ADDR, BURST)  # the GCS's, plain: on the air 0.00-0.05
    _run(core, 0.3)  # delivered; the radio is settled up to 0.2 s
    core.datagram_received(0.25, BOATS, A, _stamped(BURST, 0.16))  # within the bound, settled
    _run(core, 1.0)
    assert core.stamp_stats.clamped_order == 1 and core.stamp_stats.clamped_early == 0
    assert core.channel.stats.delivered == 2


def test_deliveries_are_held_by_the_bound_and_stamped_for_peers_that_stamp() -> None:
    core = _core(bound_s=0.1)
    core.datagram_received(0.0, BOATS, A, _stamped(b"", 0.0))  # A says hello, stamped
    core.datagram_received(0.0, BOATS, C, b"")  # C, a stock boat, plain
    core.datagram_received(0.2, GCS, GCS_ADDR, BURST)  # on the air 0.20-0.25 s
    assert core.poll(0.30) == []  # held: the radio is settled up to 0.20 s only
    assert core.next_event_s() == pytest.approx(0.35)
    got = {addr: data for _, addr, data in core.poll(0.35)}
    assert got[C] == BURST
    t_mono, burst = read_stamp(got[A])
    assert burst == BURST and t_mono - EPOCH_S == pytest.approx(0.25)  # when the radio delivered
    report = stats_report(core, 1.0, speed=5.0)["stamps"]
    assert report["delivered_stamped"] == 1 and report["bound_ms_wall"] == pytest.approx(100.0)
    assert report["stamped"] == 0 and report["plain"] == 1  # hellos are no bursts


def test_without_a_policy_nothing_is_parsed_or_held() -> None:
    core = RelayCore(RadioChannel(RadioParams(), seed=1), GCS_ADDR)
    core.datagram_received(0.0, BOATS, A, _stamped(BURST, -1.0))
    assert core.hold_s == 0.0 and core.next_event_s() == pytest.approx(60 / 960)
    ((_, _, data),) = core.poll(1.0)
    assert data.startswith(STAMP_MAGIC)  # on the air as it came, stamp and all
    assert "stamps" not in stats_report(core, 1.0)


def test_the_policy_refuses_a_bound_that_is_no_time() -> None:
    for bad in (-0.01, float("nan"), float("inf")):
        with pytest.raises(RelayError, match="bound_s"):
            StampPolicy(0.0, bad)
