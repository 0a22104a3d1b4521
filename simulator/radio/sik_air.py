"""A SiK radio's air, sans-IO: its settings, the TDM's timing, and each packet's fate.

:class:`SikParams` are the ``ATS`` registers that matter here and the signal the channel model
gives; :class:`SikTiming` is what the firmware's ``tdm_init`` computes from them, in its 16 µs
ticks (``ticks_per_byte = (8 + 8 000 000 / (air_rate · 1000)) // 16 + 1``, twice that with ECC;
``packet_latency = 13 · ticks_per_byte + 13``, plus 4 bytes with ECC; a silence gap of
``2 · packet_latency``; a window of three full packets, at most ``MAX_WINDOW`` and 13 bits of
ticks); :class:`Air` draws each packet's fate and signal from the channel model's loss settings
(scheduled outages, Gilbert–Elliott bursts, random loss, bit errors that Golay ECC corrects up to 3
in each 24-bit codeword). The radios, their buffers, the MAVLink framing and the RADIO_STATUS they
inject are :mod:`simulator.radio.sik`'s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from simulator.errors import SimulatorParameterError
from simulator.radio.channel import RadioParams

#: Air data rates a SiK radio offers (kbit/s, the ``AIR_SPEED`` parameter's values).
AIR_RATES_KBPS = (2, 4, 8, 16, 19, 24, 32, 48, 64, 96, 128, 192, 250)
MAX_PACKET_LENGTH = 252  # bytes on the air, trailer included
TRAILER_LEN = 2
SERIAL_BUFFER_BYTES = 1850
TICK_S = 16e-6  # the firmware's timer tick
MAX_WINDOW_TICKS = 0x1FFF  # 13 bits of the trailer's window field: 131 ms
LBT_MIN_TICKS = 5000 // 16  # listen-before-talk listens 5 ms at least


def dbm_to_sik(dbm: float) -> int:
    """SiK's rssi/noise unit (0 … 255) of a level in dBm (dBm ≈ value / 1.9 − 127)."""
    return int(min(255, max(0, round((dbm + 127.0) * 1.9))))


def sik_to_dbm(value: int) -> float:
    """dBm of a SiK rssi/noise value."""
    return value / 1.9 - 127.0


@dataclass(frozen=True)
class SikParams:
    """A SiK radio's settings (the ``ATS`` registers that matter here) and its air.

    Attributes
    ----------
    air_rate_kbps : int
        ``AIR_SPEED``, one of :data:`AIR_RATES_KBPS` (default 64, the firmware's).
    serial_baud : int
        ``SERIAL_SPEED`` of the host's side (bit/s), apart from the air rate: what a radio hands
        its host takes ``10 / serial_baud`` s a byte on the line (a host's writes are taken as
        they arrive: a pty has no baud, and the buffer's overflow is what matters of them).
    ecc : bool
        Golay error correction: 118 bytes a packet at twice the airtime a byte.
    mavlink_framing : bool
        ``MAVLINK`` = 1: packets hold whole MAVLink frames, and RADIO_STATUS is injected.
    max_window_ms : int
        ``MAX_WINDOW`` (default 131).
    lbt_rssi : int
        Listen-before-talk threshold (0: off): a window of 15 ms at least, 5 ms of listening
        before the first packet of a window when the silence gap is shorter.
    duty_cycle_pct : int
        ``DUTY_CYCLE``: the share of time a radio may transmit (100: no limit).
    node_count : int
        Multipoint only: radios in the network, the master included.
    serial_buffer_bytes : int
    signal_dbm, noise_dbm : float
        Received signal and noise floor in the channel's good state.
    fade_db : float
        How much lower the signal is in a burst's bad state or an outage.
    jitter_db : float
        Standard deviation of each reading.
    time_scale : float
        Run the radio's clock this many times faster (``oceano link --speed``).
    """

    air_rate_kbps: int = 64
    serial_baud: int = 57600
    ecc: bool = False
    mavlink_framing: bool = True
    max_window_ms: int = 131
    lbt_rssi: int = 0
    duty_cycle_pct: int = 100
    node_count: int = 2
    serial_buffer_bytes: int = SERIAL_BUFFER_BYTES
    signal_dbm: float = -70.0
    noise_dbm: float = -115.0
    fade_db: float = 30.0
    jitter_db: float = 1.0
    time_scale: float = 1.0

    def __post_init__(self) -> None:
        if self.air_rate_kbps not in AIR_RATES_KBPS:
            raise SimulatorParameterError(
                f"SikParams.air_rate_kbps = {self.air_rate_kbps!r}: one of {AIR_RATES_KBPS}"
            )
        if not self.serial_baud > 0:
            raise SimulatorParameterError(
                f"SikParams.serial_baud = {self.serial_baud!r}: must be > 0"
            )
        if not 1 <= self.max_window_ms <= 131:
            raise SimulatorParameterError(
                f"SikParams.max_window_ms = {self.max_window_ms!r}: need 1..131"
            )
        if not 1 <= self.duty_cycle_pct <= 100:
            raise SimulatorParameterError(
                f"SikParams.duty_cycle_pct = {self.duty_cycle_pct!r}: need 1..100"
            )
        if not 2 <= self.node_count <= 32:
            raise SimulatorParameterError(f"SikParams.node_count = {self.node_count!r}: need 2..32")
        if not self.serial_buffer_bytes > 0:
            raise SimulatorParameterError(
                f"SikParams.serial_buffer_bytes = {self.serial_buffer_bytes!r}: must be > 0"
            )
        if not (self.time_scale > 0 and math.isfinite(self.time_scale)):
            raise SimulatorParameterError(
                f"SikParams.time_scale = {self.time_scale!r}: must be > 0"
            )


@dataclass(frozen=True)
class SikTiming:
    """The TDM's numbers as ``tdm_init`` computes them (ticks of 16 µs) and in seconds."""

    ticks_per_byte: int
    packet_latency_ticks: int
    silence_ticks: int
    window_ticks: int
    max_data: int  # bytes of data a packet can hold
    max_xmit: int  # bytes a packet holds given the window (packet_set_max_xmit)
    time_scale: float = 1.0

    @classmethod
    def of(cls, p: SikParams) -> SikTiming:
        tpb = (8 + 8_000_000 // (p.air_rate_kbps * 1000)) // 16 + 1
        latency = (8 + 10 // 2) * tpb + 13
        if p.ecc:
            max_data = MAX_PACKET_LENGTH // 2 - (6 + TRAILER_LEN)
            tpb *= 2
            latency += 4 * tpb
        else:
            max_data = MAX_PACKET_LENGTH - TRAILER_LEN
        silence = 2 * latency
        window = 3 * (latency + max_data * tpb)
        if p.lbt_rssi:
            window = max(window, 3 * LBT_MIN_TICKS)
        window = min(window, p.max_window_ms * (1000 // 16), MAX_WINDOW_TICKS)
        max_xmit = min((window - latency) // tpb, max_data)
        return cls(tpb, latency, silence, window, max_data, max_xmit, p.time_scale)

    def _s(self, ticks: float) -> float:
        return ticks * TICK_S / self.time_scale

    @property
    def byte_s(self) -> float:
        return self._s(self.ticks_per_byte)

    @property
    def latency_s(self) -> float:
        return self._s(self.packet_latency_ticks)

    @property
    def silence_s(self) -> float:
        return self._s(self.silence_ticks)

    @property
    def window_s(self) -> float:
        return self._s(self.window_ticks)

    def airtime_s(self, n_bytes: int) -> float:
        """One packet of ``n_bytes`` of data on the air (s)."""
        return self._s(self.packet_latency_ticks + n_bytes * self.ticks_per_byte)


class Air:
    """Each packet's fate and signal from the channel model's loss settings (seeded)."""

    def __init__(self, channel: RadioParams, p: SikParams, rng: np.random.Generator) -> None:
        self.channel = channel
        self.p = p
        self.rng = rng
        self._bad = False
        self._t_s = -math.inf

    def fate(self, start_s: float, end_s: float, n_bytes: int, ecc: bool) -> tuple[str, float]:
        """``("ok" | "fixed" | "crc" | "outage" | "burst" | "random", signal_dbm)``."""
        c, rng = self.channel, self.rng
        faded = False
        if c.outages and any(a < end_s and start_s < b for a, b in c.outages):
            return "outage", self.p.signal_dbm - self.p.fade_db
        if c.burst is not None:
            ge = c.burst
            if ge.time_based:
                dt = end_s - self._t_s if math.isfinite(self._t_s) else math.inf
                self._bad = bool(rng.random() < ge.p_bad_after(self._bad, dt))
                self._t_s = end_s
            else:
                self._bad = (
                    (rng.random() >= ge.p_bad_to_good)
                    if self._bad
                    else (rng.random() < ge.p_good_to_bad)
                )
            faded = self._bad
            if rng.random() < (ge.loss_bad if self._bad else ge.loss_good):
                return "burst", self.p.signal_dbm - self.p.fade_db
        signal = self.p.signal_dbm - (self.p.fade_db if faded else 0.0)
        signal += float(rng.normal(0.0, self.p.jitter_db)) if self.p.jitter_db else 0.0
        if c.loss_p > 0 and rng.random() < c.loss_p:
            return "random", signal
        if c.ber > 0:
            if ecc:
                words = math.ceil(n_bytes * 8 / 12) or 1
                flips = rng.binomial(24, c.ber, size=words)
                if int(flips.max()) > 3:
                    return "crc", signal
                if int(flips.sum()):
                    return "fixed", signal
            elif rng.binomial(n_bytes * 8 + 16, c.ber):
                return "crc", signal
        return "ok", signal

    def noise_dbm(self) -> float:
        j = self.p.jitter_db
        return self.p.noise_dbm + (float(self.rng.normal(0.0, j)) if j else 0.0)


__all__ = [
    "AIR_RATES_KBPS",
    "LBT_MIN_TICKS",
    "MAX_PACKET_LENGTH",
    "MAX_WINDOW_TICKS",
    "SERIAL_BUFFER_BYTES",
    "TICK_S",
    "TRAILER_LEN",
    "Air",
    "SikParams",
    "SikTiming",
    "dbm_to_sik",
    "sik_to_dbm",
]
