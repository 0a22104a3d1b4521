"""A sans-IO model of the boats' 9.6 kbps half-duplex radio channel, on simulated time.

One channel is shared by every station (each boat and the GCS). A frame of ``n`` bytes
occupies it for ``n · bits_per_byte / baud`` seconds (8N1 framing: 10 bits a byte). A
station's own frames go out one after another (its radio queues them), but two frames from
different stations whose airtimes overlap collide and are both lost, whichever side sent
them: that is what half-duplex with one frequency means. With ``csma=True`` every station
listens before talking and waits until the channel is free, so there are no collisions but
frames queue (and are dropped when a station's backlog exceeds ``max_backlog_s``).
Frames that survive may be lost at random (independent loss, and/or a Gilbert–Elliott
two-state burst channel stepped once per frame), and may arrive with bits flipped (a bit
error rate; the receiver's CRC check fails). They arrive ``latency_s`` after their last
byte left; optionally a frame is delivered twice (``dup_p``, as a repeater or a retrying
modem does) or held back by up to ``reorder_delay_s`` (``reorder_p``) so that later frames
overtake it. Both default to off and then draw no random numbers, so older runs replay
identically. The channel is driven by explicit times: :meth:`RadioChannel.transmit` at
nondecreasing ``t_s``, :meth:`RadioChannel.deliveries` up to a time. One seeded
``numpy.random.Generator`` makes a run reproducible.
"""

from __future__ import annotations

import math
from collections.abc import Hashable
from dataclasses import asdict, dataclass, field

import numpy as np

from dialect.units import BAUD, BITS_PER_BYTE_8N1, bytes_per_s
from simulator.errors import RadioError, SimulatorParameterError

BOATS = "boats"
GCS = "gcs"
SIDES = (BOATS, GCS)


def other_side(side: str) -> str:
    """The side that receives what ``side`` sends."""
    return GCS if side == BOATS else BOATS


@dataclass(frozen=True)
class GilbertElliott:
    """Two-state burst-loss channel, stepped once per frame.

    Attributes
    ----------
    p_good_to_bad, p_bad_to_good : float
        Transition probabilities per frame.
    loss_good, loss_bad : float
        Loss probability of a frame in each state.
    mean_bad_s, mean_good_s : float
        When both are > 0 the chain runs in continuous time instead (bursts of mean length
        ``mean_bad_s`` seconds every ``mean_bad_s + mean_good_s`` on average, whatever the
        frame rate), and the per-frame probabilities are ignored; see :meth:`bursts`.
    """

    p_good_to_bad: float = 0.01
    p_bad_to_good: float = 0.3
    loss_good: float = 0.0
    loss_bad: float = 1.0
    mean_bad_s: float = 0.0
    mean_good_s: float = 0.0

    @classmethod
    def bursts(cls, mean_bad_s: float, mean_good_s: float, loss_bad: float = 1.0) -> GilbertElliott:
        """A time-based burst channel: outages of mean ``mean_bad_s`` s, gaps of mean
        ``mean_good_s`` s."""
        if not (mean_bad_s > 0 and mean_good_s > 0):
            raise SimulatorParameterError(
                f"GilbertElliott.bursts: mean_bad_s = {mean_bad_s!r}, "
                f"mean_good_s = {mean_good_s!r}: must be > 0"
            )
        return cls(0.0, 0.0, 0.0, loss_bad, float(mean_bad_s), float(mean_good_s))

    @property
    def time_based(self) -> bool:
        return self.mean_bad_s > 0 and self.mean_good_s > 0

    def p_bad_after(self, bad: bool, dt_s: float) -> float:
        """Probability of the bad state ``dt_s`` after being in ``bad`` (time-based chain)."""
        a, b = 1.0 / self.mean_good_s, 1.0 / self.mean_bad_s
        pi_bad = a / (a + b)
        return pi_bad + ((1.0 if bad else 0.0) - pi_bad) * math.exp(-(a + b) * max(dt_s, 0.0))

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if name in ("mean_bad_s", "mean_good_s"):
                if not (value >= 0 and math.isfinite(value)):
                    raise SimulatorParameterError(
                        f"GilbertElliott.{name} = {value!r}: must be >= 0"
                    )
                continue
            if not 0.0 <= value <= 1.0:
                raise SimulatorParameterError(f"GilbertElliott.{name} = {value!r}: need 0..1")
        if self.p_good_to_bad > 0 and self.p_bad_to_good == 0:
            raise SimulatorParameterError(
                "GilbertElliott.p_bad_to_good = 0: the bad state would never end"
            )

    @property
    def mean_loss(self) -> float:
        """Stationary frame-loss probability."""
        if self.time_based:
            pi_bad = self.mean_bad_s / (self.mean_bad_s + self.mean_good_s)
            return (1 - pi_bad) * self.loss_good + pi_bad * self.loss_bad
        total = self.p_good_to_bad + self.p_bad_to_good
        if total == 0:
            return self.loss_good
        pi_bad = self.p_good_to_bad / total
        return (1 - pi_bad) * self.loss_good + pi_bad * self.loss_bad


@dataclass(frozen=True)
class RadioParams:
    """Configuration of the channel.

    Attributes
    ----------
    baud : float
        Symbol rate (bit/s) of the radio's serial link.
    bits_per_byte : int
        Bits on the air per byte (10 for 8N1).
    loss_p : float
        Independent frame-loss probability.
    burst : GilbertElliott or None
        Burst-loss model, applied in addition to ``loss_p``.
    ber : float
        Bit error rate of delivered frames.
    latency_s : float
        Delay from a frame's last byte on the air to its delivery.
    csma : bool
        Listen before talk (queue until the channel is free) instead of colliding.
    max_backlog_s : float
        A frame is dropped when its station's queue already holds this much airtime.
    dup_p : float
        Probability that a delivered frame arrives a second time, ``dup_delay_s`` later.
    dup_delay_s : float
    reorder_p : float
        Probability that a delivered frame is delayed by a uniform random time up to
        ``reorder_delay_s`` (frames after it may arrive first).
    reorder_delay_s : float
    outages : tuple of (start_s, end_s)
        Scheduled outages (a boat behind an island, a jammer): every frame whose airtime
        overlaps one is lost (counted as ``dropped_burst`` and ``dropped_outage``).
    """

    baud: float = float(BAUD)
    bits_per_byte: int = BITS_PER_BYTE_8N1
    loss_p: float = 0.0
    burst: GilbertElliott | None = None
    ber: float = 0.0
    latency_s: float = 0.0
    csma: bool = False
    max_backlog_s: float = 5.0
    dup_p: float = 0.0
    dup_delay_s: float = 0.05
    reorder_p: float = 0.0
    reorder_delay_s: float = 0.5
    outages: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        if not (self.baud > 0 and math.isfinite(self.baud)):
            raise SimulatorParameterError(f"RadioParams.baud = {self.baud!r}: must be > 0")
        if not self.bits_per_byte >= 8:
            raise SimulatorParameterError(
                f"RadioParams.bits_per_byte = {self.bits_per_byte!r}: must be >= 8"
            )
        for name in ("loss_p", "ber", "dup_p", "reorder_p"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise SimulatorParameterError(
                    f"RadioParams.{name} = {getattr(self, name)!r}: need 0..1"
                )
        if not self.latency_s >= 0:
            raise SimulatorParameterError(
                f"RadioParams.latency_s = {self.latency_s!r}: must be >= 0"
            )
        for iv in self.outages:
            if not (len(iv) == 2 and iv[0] <= iv[1]):
                raise SimulatorParameterError(
                    f"RadioParams.outages: {iv!r}: need (start_s, end_s) with start <= end"
                )
        for name in ("dup_delay_s", "reorder_delay_s"):
            if not (getattr(self, name) >= 0 and math.isfinite(getattr(self, name))):
                raise SimulatorParameterError(
                    f"RadioParams.{name} = {getattr(self, name)!r}: must be >= 0"
                )
        if not self.max_backlog_s > 0:
            raise SimulatorParameterError(
                f"RadioParams.max_backlog_s = {self.max_backlog_s!r}: must be > 0"
            )

    @property
    def bytes_per_s(self) -> float:
        """Channel capacity (bytes/s): 960 at 9600 baud 8N1."""
        return bytes_per_s(self.baud, self.bits_per_byte)

    def airtime_s(self, n_bytes: int) -> float:
        """Time ``n_bytes`` occupy the channel (s)."""
        return n_bytes * self.bits_per_byte / self.baud


@dataclass
class RadioStats:
    """Counters of a channel since its creation (times in s, sizes in bytes)."""

    frames_offered: int = 0
    bytes_offered: int = 0
    frames_sent: int = 0
    airtime_s: float = 0.0
    busy_s: float = 0.0
    collisions: int = 0
    #: Overlaps between two different stations of the GCS side (two GCS transmitting at once).
    gcs_overlaps: int = 0
    dropped_random: int = 0
    dropped_burst: int = 0
    dropped_outage: int = 0  # in a scheduled outage (counted in dropped_burst too)
    dropped_queue: int = 0
    corrupted: int = 0
    bits_flipped: int = 0
    delivered: int = 0
    bytes_delivered: int = 0
    duplicated: int = 0
    reordered: int = 0
    per_side: dict[str, dict[str, int]] = field(
        default_factory=lambda: {s: {"sent": 0, "delivered": 0, "collided": 0} for s in SIDES}
    )

    def as_dict(self, elapsed_s: float | None = None) -> dict:
        """Plain dictionary (for JSON); with ``elapsed_s`` adds utilisation and throughput."""
        d = asdict(self)
        if elapsed_s is not None and elapsed_s > 0:
            d["elapsed_s"] = elapsed_s
            d["utilisation"] = self.busy_s / elapsed_s
            d["throughput_bytes_per_s"] = self.bytes_delivered / elapsed_s
        return d


@dataclass(frozen=True)
class Delivery:
    """A frame as the receiving side gets it.

    Attributes
    ----------
    t_s : float
        Arrival time.
    side : str
        Receiving side (``"boats"`` or ``"gcs"``).
    station : hashable
        Who sent it.
    data : bytes
        The frame, with bits flipped when ``corrupted``.
    corrupted : bool
    tx_id : int
    to : hashable or None
        The one station of the receiving side meant to get it (a radio's status to its own host,
        an XBee unicast), or None for every station of that side (the channel is broadcast).
    """

    t_s: float
    side: str
    station: Hashable
    data: bytes
    corrupted: bool
    tx_id: int
    to: Hashable | None = None


@dataclass
class _Tx:
    tx_id: int
    side: str
    station: Hashable
    data: bytes
    start_s: float
    end_s: float
    collided: bool = False


class RadioChannel:
    """The shared half-duplex channel.

    Parameters
    ----------
    params : RadioParams
    seed : int or numpy.random.Generator
    """

    def __init__(
        self, params: RadioParams | None = None, seed: int | np.random.Generator = 0
    ) -> None:
        self.params = RadioParams() if params is None else params
        self._rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self.stats = RadioStats()
        self._pending: list[_Tx] = []  # on the air or queued, sorted by start
        self._station_free: dict[Hashable, float] = {}
        self._channel_free_s = -math.inf
        self._busy_until_s = -math.inf  # end of the union of airtimes counted so far
        self._last_t_s = -math.inf
        self._next_id = 0
        self._ge_bad = False
        self._ge_t_s = -math.inf
        self._ready: list[Delivery] = []
        self._busy_buffer: list[tuple[float, float]] = []
        self._horizon_s = -math.inf  # frames ending by here are settled
        #: Keep the ids of frames settled as lost for :meth:`take_losses` (a radio that retries,
        #: the XBee profile); off by default, so that nobody's list grows unread.
        self.track_losses = False
        self._losses: list[int] = []

    @property
    def capacity_bytes_per_s(self) -> float:
        """Bytes a second the channel carries at most (the radio profiles' common face)."""
        return self.params.bytes_per_s

    @property
    def earliest_transmit_s(self) -> float:
        """The earliest time :meth:`transmit` accepts now."""
        return max(self._last_t_s, self._horizon_s)

    def take_losses(self) -> list[int]:
        """Ids of the frames settled as lost (collided, outage, burst, random loss) since the
        last call; empty unless :attr:`track_losses` is set."""
        out, self._losses = self._losses, []
        return out

    def transmit(
        self, t_s: float, side: str, data: bytes, station: Hashable | None = None
    ) -> int | None:
        """Offer a frame to the channel at ``t_s``.

        Parameters
        ----------
        t_s : float
            Time the station's radio gets the frame; nondecreasing across calls.
        side : str
            ``"boats"`` or ``"gcs"``; the frame is delivered to the other side.
        data : bytes
        station : hashable, optional
            The sending radio (defaults to ``side``); its frames never collide with each
            other, they queue.

        Returns
        -------
        int or None
            The transmission id, or None when the station's queue was full.
        """
        if side not in SIDES:
            raise RadioError(f"side = {side!r}: must be one of {SIDES}")
        if not t_s >= max(self._last_t_s, self._horizon_s):
            raise RadioError(
                f"t_s = {t_s!r}: transmissions must come in time order, after "
                f"{max(self._last_t_s, self._horizon_s)!r} (last transmission or settled time)"
            )
        if len(data) == 0:
            raise RadioError("data: a frame has at least one byte")
        self._last_t_s = t_s
        # Frames that ended by now can no longer collide: settle them, which keeps the
        # collision check short. Fates are drawn in end-time order however often this runs.
        self._settle(t_s)
        p = self.params
        station = side if station is None else station
        self.stats.frames_offered += 1
        self.stats.bytes_offered += len(data)
        start = max(t_s, self._station_free.get(station, -math.inf))
        if p.csma:
            start = max(start, self._channel_free_s)
        if start - t_s > p.max_backlog_s:
            self.stats.dropped_queue += 1
            return None
        airtime = p.airtime_s(len(data))
        tx = _Tx(self._next_id, side, station, bytes(data), start, start + airtime)
        self._next_id += 1
        for other in self._pending:
            if other.station != station and other.start_s < tx.end_s and tx.start_s < other.end_s:
                other.collided = True
                tx.collided = True
                if other.side == side == GCS:
                    self.stats.gcs_overlaps += 1
        self._pending.append(tx)
        self._station_free[station] = tx.end_s
        self._channel_free_s = max(self._channel_free_s, tx.end_s)
        self.stats.frames_sent += 1
        self.stats.airtime_s += airtime
        self.stats.per_side[side]["sent"] += 1
        return tx.tx_id

    def _account_busy(self, done: list[_Tx]) -> None:
        # Busy time is the union of airtimes. Sweep settled intervals in start order; an
        # interval waits while a frame still on the air starts before its end, so that
        # every later interval starts after the sweep edge or overlaps it from the right.
        self._busy_buffer.extend((tx.start_s, tx.end_s) for tx in done)
        cutoff = min((tx.start_s for tx in self._pending), default=math.inf)
        ready = sorted(iv for iv in self._busy_buffer if iv[1] <= cutoff)
        self._busy_buffer = [iv for iv in self._busy_buffer if iv[1] > cutoff]
        for start, end in ready:
            lo = max(start, self._busy_until_s)
            if end > lo:
                self.stats.busy_s += end - lo
            self._busy_until_s = max(self._busy_until_s, end)

    def _lose(self, tx: _Tx) -> None:
        if self.track_losses:
            self._losses.append(tx.tx_id)

    def _settle(self, until_t_s: float) -> None:
        """Decide the fate of every frame whose airtime ended by ``until_t_s``."""
        p = self.params
        self._horizon_s = max(self._horizon_s, until_t_s)
        done = [tx for tx in self._pending if tx.end_s <= until_t_s]
        if not done:
            return
        self._pending = [tx for tx in self._pending if tx.end_s > until_t_s]
        self._account_busy(done)
        done.sort(key=lambda tx: (tx.end_s, tx.tx_id))
        for tx in done:
            if tx.collided:
                self.stats.collisions += 1
                self.stats.per_side[tx.side]["collided"] += 1
                self._lose(tx)
                continue
            rng = self._rng
            if p.outages and any(a < tx.end_s and tx.start_s < b for a, b in p.outages):
                self.stats.dropped_burst += 1
                self.stats.dropped_outage += 1
                self._lose(tx)
                continue
            if p.burst is not None:
                ge = p.burst
                if ge.time_based:
                    dt = tx.end_s - self._ge_t_s if math.isfinite(self._ge_t_s) else math.inf
                    self._ge_bad = bool(rng.random() < ge.p_bad_after(self._ge_bad, dt))
                    self._ge_t_s = tx.end_s
                else:
                    self._ge_bad = (
                        (rng.random() >= ge.p_bad_to_good)
                        if self._ge_bad
                        else (rng.random() < ge.p_good_to_bad)
                    )
                if rng.random() < (ge.loss_bad if self._ge_bad else ge.loss_good):
                    self.stats.dropped_burst += 1
                    self._lose(tx)
                    continue
            if p.loss_p > 0 and rng.random() < p.loss_p:
                self.stats.dropped_random += 1
                self._lose(tx)
                continue
            data = tx.data
            corrupted = False
            if p.ber > 0:
                n_bits = len(data) * 8
                k = int(rng.binomial(n_bits, p.ber))
                if k:
                    flip = rng.choice(n_bits, size=k, replace=False)
                    buf = np.frombuffer(data, dtype=np.uint8).copy()
                    np.bitwise_xor.at(buf, flip // 8, (1 << (flip % 8)).astype(np.uint8))
                    data = buf.tobytes()
                    corrupted = True
                    self.stats.corrupted += 1
                    self.stats.bits_flipped += k
            self.stats.delivered += 1
            self.stats.bytes_delivered += len(data)
            self.stats.per_side[tx.side]["delivered"] += 1
            t_arrive = tx.end_s + p.latency_s
            if p.reorder_p > 0 and rng.random() < p.reorder_p:
                t_arrive += float(rng.uniform(0.0, p.reorder_delay_s))
                self.stats.reordered += 1
            self._ready.append(
                Delivery(t_arrive, other_side(tx.side), tx.station, data, corrupted, tx.tx_id)
            )
            if p.dup_p > 0 and rng.random() < p.dup_p:
                self.stats.duplicated += 1
                self._ready.append(
                    Delivery(
                        t_arrive + p.dup_delay_s,
                        other_side(tx.side),
                        tx.station,
                        data,
                        corrupted,
                        tx.tx_id,
                    )
                )

    def deliveries(self, until_t_s: float) -> list[Delivery]:
        """Frames that arrive by ``until_t_s``, in arrival order.

        Only frames whose airtime has ended can be settled, since a later transmission
        may still collide with one on the air; afterwards :meth:`transmit` refuses times
        before ``until_t_s − latency_s`` (they could have collided with a settled frame).
        """
        self._settle(until_t_s - self.params.latency_s if self.params.latency_s else until_t_s)
        self._ready.sort(key=lambda d: (d.t_s, d.tx_id))
        out = [d for d in self._ready if d.t_s <= until_t_s]
        self._ready = self._ready[len(out) :]
        return out

    def next_event_s(self) -> float | None:
        """Earliest time at which :meth:`deliveries` may return something new."""
        times = [d.t_s for d in self._ready]
        times += [tx.end_s + self.params.latency_s for tx in self._pending]
        return min(times) if times else None

    def flush(self) -> list[Delivery]:
        """Settle and return everything still on the air or in flight (ends the run)."""
        return self.deliveries(math.inf)
