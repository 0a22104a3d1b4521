"""Timestamps from the source: a radio's buffering and its TDM's jitter never enter the fusion.

The GCS fuses every sample on its vessel's own boot clock (``time_boot_ms``, unwrapped by
:mod:`gcs.core.inbound`), never on the time it arrived. The same telemetry of three boats (one
OCEANO_TELEMETRY frame of 5 samples a second each) is delivered to the GCS core three ways: as
sent (50 ms late, one frame a read), through an emulated SiK pair at 16 kbit/s (its 1 850-byte
buffer, its windows, packets of several frames, :class:`simulator.radio.sik.SikLink`), and with
each frame held back a random 0-1 s (first in first out, as a radio's buffer is: frames that
catch up arrive together in one read). The fused estimates are the same to 1e-9, sample for
sample; what may follow arrival (the lost timeout, sample ages) is not the filter's state.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import numpy as np

from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder
from gcs.core import CoreConfig, GcsCore
from gcs.core.fusion import FusedState, Fusion
from simulator.radio import BOATS
from simulator.radio.sik import SikLink, SikParams

BOATS_IDS = (1, 2, 3)
SECONDS = 40


class Recording(Fusion):
    """The core's fusion, keeping every state it returns."""

    def __init__(self) -> None:
        super().__init__()
        self.states: list[FusedState] = []

    def fuse(self, batches: Mapping[int, Sequence[dm.VesselSample]]) -> list[FusedState]:
        out = super().fuse(batches)
        self.states += out
        return out


def _sent() -> list[tuple[float, int, bytes]]:
    """``(t_s, sysid, frame)`` as the boats send them: a batch a second, boats 20 ms apart, each
    boat's clock booted at another time (so no two share a sample time)."""
    steps = CoreConfig().steps
    out = []
    for sysid in BOATS_IDS:
        enc = Encoder(sysid, 1)
        boot_ms = 1000 * sysid + 17
        samples = [
            dataclasses.replace(s, time_boot_ms=s.time_boot_ms + boot_ms)
            for s in realistic_samples(5 * SECONDS, seed=sysid)
        ]
        for k in range(SECONDS):
            batch = tuple(samples[5 * k : 5 * k + 5])
            t = (batch[-1].time_boot_ms - boot_ms) * 1e-3 + 0.2 + 0.02 * sysid
            out.append((t, sysid, enc.encode(dm.Telemetry(batch, steps=steps, coarse=True))))
    return sorted(out)


def _run(deliveries: list[tuple[float, bytes]]) -> dict[int, np.ndarray]:
    """Each vessel's fused states (rows of FusedState's numbers) after ``(t_s, bytes)`` reads."""
    fusion = Recording()
    core = GcsCore(CoreConfig(), fusion=fusion)
    t_tick = 0.0
    for t, data in deliveries:
        while t_tick <= t:  # the core's timers run too: cycles, beacons, lost vessels
            core.tick(t_tick)
            t_tick += 0.1
        core.receive("radio", "pty", data, t)
    assert fusion.samples_late == 0
    return {
        vid: np.array([s[1:] for s in fusion.states if s.vid == vid], dtype=float)
        for vid in BOATS_IDS
    }


def _as_sent() -> list[tuple[float, bytes]]:
    return [(t + 0.05, f) for t, _, f in _sent()]


def _through_sik() -> list[tuple[float, bytes]]:
    radio = SikLink(SikParams(air_rate_kbps=16), seed=3)
    out = []
    for t, _, frame in _sent():
        out += [(d.t_s, d.data) for d in radio.deliveries(t) if d.side != BOATS]
        radio.transmit(t, BOATS, frame, (BOATS, "boats"))
    out += [(d.t_s, d.data) for d in radio.flush() if d.side != BOATS]
    return out


def _jittered(seed: int = 5) -> list[tuple[float, bytes]]:
    """Each frame held back 0-1 s, in order per boat; frames due together come in one read."""
    rng = np.random.default_rng(seed)
    last: dict[int, float] = {}
    held = []
    for t, sysid, frame in _sent():
        at = max(last.get(sysid, 0.0), t + float(rng.uniform(0.0, 1.0)))
        last[sysid] = at
        held.append((round(at, 1), sysid, frame))  # a read every 0.1 s takes what has come
    reads: dict[float, bytes] = {}
    for at, _, frame in sorted(held, key=lambda h: h[0]):
        reads[at] = reads.get(at, b"") + frame
    return sorted(reads.items())


def test_the_fused_estimates_do_not_depend_on_when_the_telemetry_arrived() -> None:
    base = _run(_as_sent())
    sik = _through_sik()
    jittered = _jittered()
    # the deliveries do differ: SiK packs frames together and holds them for its window
    assert len(sik) < len(_as_sent()) and len(jittered) < len(_as_sent())
    for other in (_run(sik), _run(jittered)):
        for vid in BOATS_IDS:
            assert base[vid].shape == (5 * SECONDS, 13)  # every sample fused, in both
            np.testing.assert_allclose(other[vid], base[vid], rtol=0, atol=1e-9)
    # and the estimate is of something: the boat moved 2 m/s, its position known to a metre
    speeds = np.hypot(base[1][:, 3], base[1][:, 4])
    assert abs(float(np.median(speeds)) - 2.0) < 0.1
    assert float(np.median(base[1][:, 9])) < 1.0
