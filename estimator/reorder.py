"""A short re-ordering buffer for samples that arrive out of order.

The filters themselves drop any sample that is not strictly after the last fused time
(policy ``drop``). Placing a :class:`ReorderBuffer` in front trades a fixed latency of
``window_s`` for tolerance to reordering within that window: samples are held until the
newest timestamp seen is ``window_s`` ahead of them, then released in time order.
Samples older than the last released one are still late: dropped and counted.
"""

from __future__ import annotations

import heapq
import itertools

from estimator.errors import EstimatorConfigError
from estimator.measurement import Measurement


class ReorderBuffer:
    """Hold samples for ``window_s`` seconds of sample time and release them sorted.

    Parameters
    ----------
    window_s : float
        Re-ordering window, s (>= 0; 0 releases every sample at once).
    """

    def __init__(self, window_s: float) -> None:
        if not window_s >= 0.0:
            raise EstimatorConfigError(f"window_s={window_s!r} must be >= 0")
        self.window_s = float(window_s)
        self._heap: list[tuple[float, int, Measurement]] = []
        self._seq = itertools.count()
        self._newest = -float("inf")
        self._released = -float("inf")
        self.late = 0

    def push(self, m: Measurement) -> list[Measurement]:
        """Add ``m``; return the samples now due, oldest first."""
        if m.t_s <= self._released:
            self.late += 1
            return []
        heapq.heappush(self._heap, (m.t_s, next(self._seq), m))
        self._newest = max(self._newest, m.t_s)
        out = []
        while self._heap and self._heap[0][0] <= self._newest - self.window_s:
            t, _, item = heapq.heappop(self._heap)
            self._released = t
            out.append(item)
        return out

    def flush(self) -> list[Measurement]:
        """Release everything held, oldest first."""
        out = [heapq.heappop(self._heap)[2] for _ in range(len(self._heap))]
        if out:
            self._released = out[-1].t_s
        return out
