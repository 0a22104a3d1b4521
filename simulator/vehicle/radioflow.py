"""The boat's view of its own radio: the HEARTBEAT that makes a SiK radio report, and the flow
control that follows its reports.

A SiK radio with MAVLink framing injects a RADIO_STATUS into its host's serial line once after each
HEARTBEAT it forwards (:mod:`simulator.radio.sik`). Under a link plan the oceano boat folds its
HEARTBEAT into the telemetry frame, so without more its radio never reports to it and the boat
cannot see its radio's buffer fill. :class:`RadioFlow` decides the **radio HEARTBEAT**: under a
plan, one HEARTBEAT every ``VehicleConfig.radio_heartbeat_s`` (:data:`RADIO_HEARTBEAT_S`, 5 s),
in the boat's own slot (queued as the keyed ``"heartbeat"`` telemetry: it goes first in a slot
and the telemetry frame behind it fits the room left, shedding its oldest samples). Its price: a
HEARTBEAT is 21 B (MAVLink 2: 9 of payload, 12 of framing; 34 B signed), 4.2 B/s at one per
5 s (6.8 B/s signed), 0.44 % of a 960 B/s channel and about one sample of a 5 Hz boat's batch every
fifth cycle; one every second, as ArduPilot beats, would cost 21 B/s, a boat's share on a
12-boat channel. Slower than ArduPilot's 1 Hz, the reports come every 5 s: each report's step
is scaled by the time since the last one (:meth:`RadioFlow.report`), so the slowdown moves as
fast per second as ArduPilot's. The GCS takes a HEARTBEAT from a vessel whose telemetry still
comes as this, not as a request for a new slot (:meth:`gcs.core.core.GcsCore._heartbeat_in_slot`).

How the boat knows it is behind such a radio: ``radio_heartbeat_s`` None (the default) beats once
the radio has reported (the HEARTBEATs of a boat still listening or joining make it report);
``oceano sim --radio-heartbeat-s S`` (``VehicleConfig.radio_heartbeat_s = S``) beats from the
first cycle of a plan (a radio it knows frames MAVLink, whose first report may never come
otherwise: a boat that joins a running GCS sends its origin, not a HEARTBEAT); 0 never beats.

The flow control is ArduPilot's (``GCS_MAVLINK::handle_radio_status``, :func:`stream_slowdown_ms`):
``txbuf`` under 20 % free adds 60 ms to every stream's interval, under 50 % 20 ms, above 90 %
takes 20 ms back and above 95 % 40 ms. The standard streams take it as ArduPilot's do; the
telemetry frame, one a cycle in a slot that must not go silent (the GCS counts a vessel lost after
3 s), goes every other cycle once the slowdown passes half a cycle
(:meth:`RadioFlow.cycles_a_frame`) and is **thinned**: it carries the newest waiting samples at
the rate ``cycle / (cycle + slowdown)`` of the plan's, evenly spaced and the newest always among
them (:meth:`RadioFlow.thin`), so its bytes fall as the streams' would while the GCS still hears
it every two seconds. At the slowdown's bound (2 s, a 1 s cycle of 5 samples) a boat's telemetry
is 4 samples every 2 s, about 28 B/s against 55 B/s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TypeVar

from dialect.units import RADIO_HEARTBEAT_S

#: ArduPilot's flow control: below these ``txbuf`` (% free) the streams slow, above them they speed
#: up again, by these steps (ms), and the slowdown grows only while under its bound (ms).
SLOW_A_LOT_PCT, SLOW_PCT, FAST_PCT, FAST_A_LOT_PCT = 20, 50, 90, 95
SLOW_A_LOT_MS, SLOW_MS, FAST_MS, FAST_A_LOT_MS = 60, 20, 20, 40
MAX_SLOWDOWN_MS, FAST_A_LOT_ABOVE_MS = 2000, 200
#: The radio HEARTBEAT's bytes; its period under a plan once the radio has reported is
#: :data:`dialect.units.RADIO_HEARTBEAT_S` (the GCS budgets it too).
HEARTBEAT_FRAME_BYTES = 21
#: ArduPilot's reports come once a second (its 1 Hz HEARTBEAT): a report this long after the last
#: moves the slowdown by one step, a later one by as many steps as seconds passed (at most this).
REPORT_PERIOD_S, MAX_STEPS_A_REPORT = 1.0, 10
#: A telemetry frame every cycle at most this many cycles apart, however slow the radio.
MAX_CYCLES_A_FRAME = 2

T = TypeVar("T")


def stream_slowdown_ms(slowdown_ms: int, txbuf_pct: int, steps: int = 1) -> int:
    """The streams' slowdown (ms added to every interval) after a RADIO_STATUS of ``txbuf_pct``
    free: ArduPilot's rule, < 20 %: +60 ms, < 50 %: +20 ms (while below 2 000 ms), > 95 %: −40 ms
    (while above 200 ms), > 90 %: −20 ms (down to 0); ``steps`` times."""
    for _ in range(steps):
        if txbuf_pct < SLOW_A_LOT_PCT and slowdown_ms < MAX_SLOWDOWN_MS:
            slowdown_ms += SLOW_A_LOT_MS
        elif txbuf_pct < SLOW_PCT and slowdown_ms < MAX_SLOWDOWN_MS:
            slowdown_ms += SLOW_MS
        elif txbuf_pct > FAST_A_LOT_PCT and slowdown_ms > FAST_A_LOT_ABOVE_MS:
            slowdown_ms -= FAST_A_LOT_MS
        elif txbuf_pct > FAST_PCT and slowdown_ms > 0:
            slowdown_ms = max(0, slowdown_ms - FAST_MS)
    return slowdown_ms


class RadioFlow:
    """The boat's radio as its reports show it: the slowdown, when to beat for a report.

    Parameters
    ----------
    heartbeat_s : float or None
        ``VehicleConfig.radio_heartbeat_s``: None beats every :data:`RADIO_HEARTBEAT_S` once the
        radio has reported, 0 never, S > 0 every S s from the start (simulated s).
    """

    def __init__(self, heartbeat_s: float | None = None) -> None:
        self.heartbeat_s = heartbeat_s
        #: ArduPilot's ``stream_slowdown_ms`` (:func:`stream_slowdown_ms`), simulated ms.
        self.slowdown_ms = 0
        self.reports = 0
        self.last_txbuf_pct: int | None = None
        self.min_txbuf_pct: int | None = None
        self._last_report_s: float | None = None

    def report(self, txbuf_pct: int, now_s: float | None = None) -> None:
        """A RADIO_STATUS from the boat's radio at ``now_s``: its buffer ``txbuf_pct`` % free.
        The step is ArduPilot's once per :data:`REPORT_PERIOD_S` since the last report."""
        steps = 1
        if now_s is not None and self._last_report_s is not None:
            gap = (now_s - self._last_report_s) / REPORT_PERIOD_S
            steps = max(1, min(MAX_STEPS_A_REPORT, int(round(gap))))
        if now_s is not None:
            self._last_report_s = now_s
        self.reports += 1
        self.last_txbuf_pct = int(txbuf_pct)
        self.min_txbuf_pct = min(self.min_txbuf_pct or 100, int(txbuf_pct))
        self.slowdown_ms = stream_slowdown_ms(self.slowdown_ms, int(txbuf_pct), steps)

    @property
    def heartbeat_interval_s(self) -> float:
        """The radio HEARTBEAT's period under a plan (s; 0: none)."""
        if self.heartbeat_s is None:
            return RADIO_HEARTBEAT_S if self.reports else 0.0
        return max(0.0, self.heartbeat_s)

    def cycles_a_frame(self, cycle_s: float) -> int:
        """Cycles from one telemetry frame to the next: ``(cycle + slowdown) / cycle`` rounded, at
        most :data:`MAX_CYCLES_A_FRAME` (the GCS counts a vessel lost after 3 s of silence)."""
        if self.slowdown_ms <= 0 or not cycle_s > 0:
            return 1
        every = round((cycle_s + self.slowdown_ms / 1000.0) / cycle_s)
        return int(min(MAX_CYCLES_A_FRAME, max(1, every)))

    def frame_due(self, since_s: float, cycle_s: float) -> bool:
        """Whether a telemetry frame may be queued ``since_s`` after the last one."""
        return since_s > (self.cycles_a_frame(cycle_s) - 0.5) * cycle_s

    def keep(self, n: int, cycle_s: float) -> int:
        """How many of the ``n`` newest samples a frame carries: all of them without a slowdown;
        with one, the plan's rate times ``cycle / (cycle + slowdown)`` over the cycles from this
        frame to the next (at least one)."""
        if n <= 1 or self.slowdown_ms <= 0 or not cycle_s > 0:
            return n
        span_s = self.cycles_a_frame(cycle_s) * cycle_s
        k = math.ceil(n * span_s / (cycle_s + self.slowdown_ms / 1000.0) - 1e-9)
        return max(1, min(n, k))

    def thin(self, samples: Sequence[T], cycle_s: float) -> list[T]:
        """``samples`` (oldest first) thinned to :meth:`keep` of them, evenly spaced, the newest
        kept."""
        n = len(samples)
        k = self.keep(n, cycle_s)
        if k >= n:
            return list(samples)
        stride = n / k
        picked = sorted({n - 1 - int(i * stride) for i in range(k)})
        return [samples[i] for i in picked]


__all__ = [
    "FAST_A_LOT_MS",
    "FAST_A_LOT_PCT",
    "FAST_MS",
    "FAST_PCT",
    "HEARTBEAT_FRAME_BYTES",
    "MAX_CYCLES_A_FRAME",
    "MAX_SLOWDOWN_MS",
    "RADIO_HEARTBEAT_S",
    "SLOW_A_LOT_MS",
    "SLOW_A_LOT_PCT",
    "SLOW_MS",
    "SLOW_PCT",
    "RadioFlow",
    "stream_slowdown_ms",
]
