"""The radio channel model: airtime, collisions, loss models, bit errors, determinism."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from simulator.errors import RadioError
from simulator.radio import BOATS, GCS, GilbertElliott, RadioChannel, RadioParams


def _random_traffic(ch, rng, n=600, rate_hz=20.0, stations=4):
    t, offered = 0.0, []
    for _ in range(n):
        t += rng.exponential(1.0 / rate_hz)
        st_ = int(rng.integers(stations))
        size = int(rng.integers(12, 80))
        side = GCS if st_ == 0 else BOATS
        tx = ch.transmit(t, side, bytes(rng.integers(0, 256, size, dtype=np.uint8)), station=st_)
        offered.append((tx, st_, t, size))
    return t, offered


def test_airtime_of_a_frame():
    ch = RadioChannel(RadioParams(latency_s=0.05))
    ch.transmit(1.0, BOATS, bytes(96))
    assert ch.deliveries(1.0 + 0.1 + 0.049) == []
    (d,) = ch.deliveries(1.0 + 0.1 + 0.05)
    assert d.t_s == pytest.approx(1.15) and d.side == GCS and not d.corrupted
    assert ch.stats.airtime_s == pytest.approx(0.1)


def test_throughput_never_exceeds_capacity_under_overload():
    for csma in (False, True):
        ch = RadioChannel(RadioParams(csma=csma), seed=1)
        rng = np.random.default_rng(2)
        t_end, _ = _random_traffic(ch, rng, n=3000, rate_hz=60.0)  # ~2.7x capacity offered
        got = ch.deliveries(t_end)
        delivered = sum(len(d.data) for d in got)
        assert delivered / t_end <= 960.0
        # Delivered frames never overlap on the air.
        ends = np.array([d.t_s for d in got])
        sizes = np.array([len(d.data) for d in got])
        starts = ends - sizes / 960.0
        assert np.all(starts[1:] >= ends[:-1] - 1e-9)
        assert ch.stats.busy_s <= t_end + 0.2
    assert ch.stats.dropped_queue > 0 and ch.stats.collisions == 0  # csma queues, drops


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(0.0, 0.05), st.integers(0, 2), st.integers(1, 60)),
        min_size=1,
        max_size=25,
    )
)
def test_collisions_happen_exactly_when_airtimes_overlap(events):
    ch = RadioChannel(RadioParams())
    t, sched, station_free = 0.0, [], {}
    for gap, station, size in events:
        t += gap
        tx = ch.transmit(t, BOATS if station else GCS, bytes(size), station=station)
        start = max(t, station_free.get(station, 0.0))
        end = start + size * 10 / 9600
        station_free[station] = end
        sched.append((tx, station, start, end))
    delivered = {d.tx_id for d in ch.flush()}
    for tx, station, start, end in sched:
        overlaps = any(o != station and s < end and start < e for _, o, s, e in sched)
        assert (tx not in delivered) == overlaps


def test_seeded_run_is_reproducible():
    params = RadioParams(loss_p=0.05, burst=GilbertElliott(0.02, 0.3), ber=2e-4, latency_s=0.02)

    def run(seed):
        ch = RadioChannel(params, seed=seed)
        t_end, _ = _random_traffic(ch, np.random.default_rng(7), n=800, rate_hz=10.0)
        return [(d.tx_id, d.t_s, d.data) for d in ch.flush()], ch.stats.as_dict(t_end)

    a, b, c = run(3), run(3), run(4)
    assert a == b
    assert a[0] != c[0]


def test_loss_models_have_their_rates():
    n = 20000
    ch = RadioChannel(RadioParams(loss_p=0.1), seed=0)
    for k in range(n):
        ch.transmit(k * 0.1, BOATS, bytes(20))
    ch.flush()
    assert ch.stats.dropped_random / n == pytest.approx(0.1, abs=0.01)
    ge = GilbertElliott(p_good_to_bad=0.02, p_bad_to_good=0.2, loss_bad=0.8, loss_good=0.01)
    ch = RadioChannel(RadioParams(burst=ge), seed=0)
    for k in range(n):
        ch.transmit(k * 0.1, BOATS, bytes(20))
    got = {d.tx_id for d in ch.flush()}
    lost = np.array([k not in got for k in range(n)])
    assert lost.mean() == pytest.approx(ge.mean_loss, abs=0.015)
    # Bursty: a loss is far likelier right after a loss than on average.
    p_after_loss = lost[1:][lost[:-1]].mean()
    assert p_after_loss > 3 * lost.mean()


def test_bit_errors_flip_bits_in_delivered_frames():
    ch = RadioChannel(RadioParams(ber=1e-3), seed=5)
    payload = bytes(range(100))
    n = 3000
    for k in range(n):
        ch.transmit(k * 0.2, GCS, payload)
    got = ch.flush()
    flipped = sum(
        int(np.unpackbits(np.frombuffer(d.data, np.uint8) ^ np.frombuffer(payload, np.uint8)).sum())
        for d in got
    )
    assert flipped == ch.stats.bits_flipped
    assert flipped / (n * 800) == pytest.approx(1e-3, rel=0.1)
    assert ch.stats.corrupted == sum(d.corrupted for d in got)
    assert all((d.data != payload) == d.corrupted for d in got)


def test_own_frames_queue_and_time_order_is_enforced():
    ch = RadioChannel(RadioParams())
    ch.transmit(0.0, BOATS, bytes(96), station="a")
    ch.transmit(0.0, BOATS, bytes(96), station="a")  # queued behind the first
    got = ch.flush()
    assert [round(d.t_s, 6) for d in got] == [0.1, 0.2] and ch.stats.collisions == 0
    ch = RadioChannel(RadioParams())
    ch.transmit(1.0, BOATS, bytes(10))
    with pytest.raises(RadioError, match="time order"):
        ch.transmit(0.5, BOATS, bytes(10))
    with pytest.raises(RadioError, match="side"):
        ch.transmit(2.0, "air", bytes(10))
