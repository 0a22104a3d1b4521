"""SiK telemetry radios (3DR Radio, RFD900) as their firmware behaves, sans-IO on simulated time.

A SiK radio is not a pipe. Its host writes into a serial receive buffer of 1 850 bytes
(:data:`SERIAL_BUFFER_BYTES`); bytes that find it full are dropped and counted (``serrors``), as
the firmware's serial interrupt does. The radio empties that buffer into packets of at most 252
bytes on the air (:data:`MAX_PACKET_LENGTH`: 250 bytes of data and a 2-byte trailer), or 118
bytes of data with Golay ECC, which doubles each byte's airtime and adds 4 to the preamble. With
MAVLink framing on, a packet holds whole MAVLink frames (a frame larger than a packet goes in
pieces), and a frame whose tail has not arrived yet waits for it (up to one transmit window).

The air is time-divided between the radios (``tdm.c``'s ``tdm_init``, in its 16 µs ticks):
``ticks_per_byte = (8 + 8 000 000 / (air_rate · 1000)) // 16 + 1`` (twice that with ECC),
``packet_latency = 13 · ticks_per_byte + 13`` (plus 4 bytes with ECC), a silence gap of
``2 · packet_latency`` between two windows, and a transmit window of three full packets,
``3 · (packet_latency + max_data · ticks_per_byte)``, at least 3 × 5 ms with listen-before-talk,
and at most ``MAX_WINDOW`` ms (131 by default) and 13 bits of ticks (0x1fff: 131 ms). A radio
sends packets back to back in its window while they fit and it has data, and yields its window
as soon as its buffer is empty (one empty packet's latency). A duty cycle below 100 % keeps a
radio silent in its windows while its airtime so far exceeds that share of the time elapsed.

Point to point (:class:`SikLink`, ``multipoint=False``) there are two radios, the GCS's and the
boats' (every boat-side host shares the one radio, as boats would share a modem). Multipoint
(RFD's firmware, ``multipoint=True``) has a master radio at the GCS (node 0) that hands node ids
1 … ``node_count - 1`` and their slots to the boats' radios as it hears them (one id per boat
station, in the order they are first heard, at the master's next window); a radio without an id
holds its bytes, one that finds every id taken is refused (``unassigned``). Slots go round
master, node 1, node 2, …; a node's packets reach the master, the master's reach every node.

Each radio injects a RADIO_STATUS (MAVLink 2, system 51 ``'3'``, component 68 ``'D'``, message
109) into its own host's serial output once after each HEARTBEAT it forwards: ``rssi`` and
``noise`` (its averages, SiK units: dBm ≈ rssi / 1.9 − 127), ``remrssi`` and ``remnoise`` (its
peer's), ``rxerrors`` (packets that failed their CRC), ``fixed`` (packets Golay corrected) and
``txbuf``, the percentage of its serial buffer free when it took the HEARTBEAT. Signal strength
comes from the channel model: ``signal_dbm`` in the good state, ``fade_db`` lower in a
Gilbert–Elliott bad state or an outage, with a Gaussian jitter; the channel's loss, bursts,
outages and bit errors decide each packet's fate as :class:`simulator.radio.channel.RadioChannel`
does (a bit error fails the packet's CRC unless ECC corrects it: Golay (24, 12) corrects up to 3
bit errors in each 24-bit codeword).

:class:`SikLink` has the channel's face (``transmit`` bytes a host wrote, ``deliveries`` up to a
time, ``next_event_s``, ``stats``, ``capacity_bytes_per_s``), so the relay core drives it as it
drives the transparent channel. The settings, the TDM's timing and each packet's fate on the air
are :mod:`simulator.radio.sik_air`'s; this module holds the radios (buffers, MAVLink framing,
RADIO_STATUS) and the TDM that runs them.
"""

from __future__ import annotations

import math
from collections.abc import Hashable
from dataclasses import asdict, dataclass, field

import numpy as np

import dialect as mav
from dialect.stream import (
    HEADER_V1,
    HEADER_V2,
    INCOMPAT_SIGNED,
    MAGIC_V1,
    MAGIC_V2,
    SIGNATURE_LEN,
    Encoder,
)
from simulator.errors import RadioError
from simulator.radio.channel import BOATS, GCS, SIDES, Delivery, RadioParams, other_side
from simulator.radio.sik_air import (
    AIR_RATES_KBPS,
    LBT_MIN_TICKS,
    MAX_PACKET_LENGTH,
    SERIAL_BUFFER_BYTES,
    TICK_S,
    Air,
    SikParams,
    SikTiming,
    dbm_to_sik,
    sik_to_dbm,
)

RADIO_SYSID, RADIO_COMPID = 51, 68  # '3', 'D'
MSG_ID_HEARTBEAT, MSG_ID_RADIO_STATUS = 0, 109


def _frame_len(buf: bytes | bytearray, i: int) -> int | None:
    """Length of the MAVLink frame starting at ``buf[i]`` (a start marker), None until its
    header's length bytes are there."""
    if buf[i] == MAGIC_V2:
        if len(buf) - i < 3:
            return None
        return HEADER_V2 + buf[i + 1] + 2 + (SIGNATURE_LEN if buf[i + 2] & INCOMPAT_SIGNED else 0)
    if len(buf) - i < 2:
        return None
    return HEADER_V1 + buf[i + 1] + 2


def heartbeats_in(data: bytes) -> int:
    """HEARTBEATs among the whole MAVLink frames of ``data`` (header read only, as SiK does)."""
    n, i = 0, 0
    while i < len(data):
        if data[i] not in (MAGIC_V2, MAGIC_V1):
            i += 1
            continue
        total = _frame_len(data, i)
        if total is None or i + total > len(data):
            break
        if data[i] == MAGIC_V2:
            msgid = data[i + 7] | data[i + 8] << 8 | data[i + 9] << 16
        else:
            msgid = data[i + 5]
        n += msgid == MSG_ID_HEARTBEAT
        i += total
    return n


def _head_incomplete(buf: bytes | bytearray) -> bool:
    """Whether ``buf`` starts with a MAVLink frame whose tail has not arrived."""
    if not buf or buf[0] not in (MAGIC_V2, MAGIC_V1):
        return False
    total = _frame_len(buf, 0)
    return total is None or total > len(buf)


def take_packet(
    buf: bytes | bytearray, limit: int, framing: bool, split_above: int | None = None
) -> int:
    """Bytes of ``buf`` the next packet of at most ``limit`` bytes takes (0: none now).

    With ``framing``, whole MAVLink frames (and any garbage before a start marker) as many as
    fit; a frame longer than ``split_above`` (the largest packet, default ``limit``) goes in a
    first piece of ``limit`` bytes, while one that would fit a packet but not the ``limit`` left
    takes nothing (it waits for the next window); a frame whose tail has not arrived takes
    nothing either (the caller decides when waiting has lasted long enough).
    """
    split_above = limit if split_above is None else split_above
    if not buf or limit <= 0:
        return 0
    if not framing:
        return min(len(buf), limit)
    i = 0
    while i < len(buf):
        if buf[i] not in (MAGIC_V2, MAGIC_V1):
            j = i + 1
            while j < len(buf) and buf[j] not in (MAGIC_V2, MAGIC_V1):
                j += 1
            n = j - i
        else:
            total = _frame_len(buf, i)
            if total is None or i + total > len(buf):
                break
            n = total
        if i + n > limit:
            if i == 0 and n > split_above:
                return limit
            break
        i += n
    return i


@dataclass
class SikRadio:
    """One radio: its serial buffer, its counters, its view of the link."""

    name: str
    side: str
    node: int
    hosts: list[Hashable] = field(default_factory=list)
    buf: bytearray = field(default_factory=bytearray)
    last_rx_s: float = -math.inf  # when its host last wrote
    high_water: int = 0
    overflow_bytes: int = 0
    overflows: int = 0
    packets: int = 0
    bytes_sent: int = 0
    airtime_s: float = 0.0
    rssi: int | None = None
    noise: int | None = None
    remrssi: int = 0
    remnoise: int = 0
    rxerrors: int = 0
    fixed: int = 0
    radio_status: int = 0
    last_txbuf: int = 100

    def summary(self) -> dict:
        return {
            "node": self.node,
            "high_water_bytes": self.high_water,
            "overflow_bytes": self.overflow_bytes,
            "overflows": self.overflows,
            "packets": self.packets,
            "bytes_sent": self.bytes_sent,
            "rssi": self.rssi,
            "noise": self.noise,
            "rxerrors": self.rxerrors,
            "fixed": self.fixed,
            "radio_status": self.radio_status,
            "last_txbuf": self.last_txbuf,
        }


@dataclass
class SikStats:
    """Counters of a SiK link since its creation (times in s, sizes in bytes)."""

    frames_offered: int = 0  # host writes
    bytes_offered: int = 0
    serial_overflow_bytes: int = 0
    serial_overflows: int = 0
    frames_sent: int = 0  # packets on the air
    bytes_sent: int = 0
    airtime_s: float = 0.0
    busy_s: float = 0.0
    windows: int = 0
    collisions: int = 0  # the TDM never collides; kept for the channel's report shape
    dropped_random: int = 0
    dropped_burst: int = 0  # in a burst's bad state or a scheduled outage
    dropped_outage: int = 0  # in a scheduled outage (counted in dropped_burst too)
    corrupted: int = 0  # failed the CRC (rxerrors)
    fixed: int = 0
    delivered: int = 0
    bytes_delivered: int = 0
    radio_status: int = 0
    high_water_bytes: int = 0
    unassigned: int = 0  # multipoint: stations refused a node id
    per_radio: dict[str, dict] = field(default_factory=dict)

    def as_dict(self, elapsed_s: float | None = None) -> dict:
        d = asdict(self)
        if elapsed_s is not None and elapsed_s > 0:
            d["elapsed_s"] = elapsed_s
            d["utilisation"] = self.busy_s / elapsed_s
            d["throughput_bytes_per_s"] = self.bytes_delivered / elapsed_s
        return d


class SikLink:
    """SiK radios between the GCS's side and the boats' side.

    Parameters
    ----------
    params : SikParams
    channel : RadioParams, optional
        Loss, bursts, outages, bit errors and latency of the air (its baud is not used: the air
        rate is ``params.air_rate_kbps``).
    seed : int or numpy.random.Generator
    multipoint : bool
        RFD's multipoint firmware: a master at the GCS, a radio (node) per boat station.
    """

    def __init__(
        self,
        params: SikParams | None = None,
        channel: RadioParams | None = None,
        seed: int | np.random.Generator = 0,
        *,
        multipoint: bool = False,
    ) -> None:
        self.params = SikParams() if params is None else params
        self.channel = RadioParams() if channel is None else channel
        self.timing = SikTiming.of(self.params)
        self.multipoint = multipoint
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self._air = Air(self.channel, self.params, rng)
        self.stats = SikStats()
        self.master = SikRadio("gcs", GCS, 0)
        self.radios: list[SikRadio] = [self.master]
        if not multipoint:
            self.radios.append(SikRadio("boats", BOATS, 1))
        self._by_station: dict[Hashable, SikRadio | None] = {}
        self._joining: list[SikRadio] = []
        self._encoders: dict[str, Encoder] = {}
        self._ready: list[Delivery] = []
        self._seq = 0
        self._last_t_s = -math.inf
        # The TDM: the decision time, whose slot it is, and where that window ends.
        self._t = 0.0
        self._slot = 0
        self._fresh = True  # self._t is the start of a window
        self._window_end = self.timing.window_s
        self._sent_in_window = 0
        self._t0: float | None = None

    @property
    def capacity_bytes_per_s(self) -> float:
        """Bytes a second one radio's packets carry while it holds the air (in the run's time)."""
        return 1.0 / self.timing.byte_s

    # -- the hosts' side -------------------------------------------------------------------------

    def _radio(self, side: str, station: Hashable) -> SikRadio | None:
        if station in self._by_station:
            return self._by_station[station]
        radio: SikRadio
        if side == GCS:
            radio = self.master
        elif not self.multipoint:
            radio = self.radios[1]
        else:
            radio = SikRadio(f"node-{station}", BOATS, -1)
            self._joining.append(radio)
        radio.hosts.append(station)
        self._by_station[station] = radio
        return radio

    def transmit(
        self, t_s: float, side: str, data: bytes, station: Hashable | None = None
    ) -> int | None:
        """Bytes a host on ``side`` wrote to its radio at ``t_s`` (nondecreasing); None when
        the radio's buffer took none of them."""
        if side not in SIDES:
            raise RadioError(f"side = {side!r}: must be one of {SIDES}")
        if not t_s >= self._last_t_s:
            raise RadioError(
                f"t_s = {t_s!r}: writes must come in time order, after {self._last_t_s!r}"
            )
        if len(data) == 0:
            raise RadioError("data: a write has at least one byte")
        self._last_t_s = t_s
        if self._t0 is None:
            self._t0 = self._t = t_s
            self._window_end = t_s + self.timing.window_s
        self._advance(t_s, inclusive=False)
        radio = self._radio(side, side if station is None else station)
        self.stats.frames_offered += 1
        self.stats.bytes_offered += len(data)
        if radio is None:
            return None
        room = self.params.serial_buffer_bytes - len(radio.buf)
        taken = data[: max(room, 0)]
        if len(taken) < len(data):
            lost = len(data) - len(taken)
            radio.overflow_bytes += lost
            radio.overflows += 1
            self.stats.serial_overflow_bytes += lost
            self.stats.serial_overflows += 1
        radio.buf += taken
        radio.last_rx_s = t_s
        radio.high_water = max(radio.high_water, len(radio.buf))
        self.stats.high_water_bytes = max(self.stats.high_water_bytes, radio.high_water)
        return len(taken) if taken else None

    # -- the TDM ---------------------------------------------------------------------------------

    def _idle(self) -> bool:
        return not self._joining and not any(r.buf for r in self.radios)

    def _next_slot(self, t_s: float) -> None:
        self._slot = (self._slot + 1) % len(self.radios)
        self._t = t_s + self.timing.silence_s
        self._window_end = self._t + self.timing.window_s
        self._fresh = True
        self._sent_in_window = 0

    def _advance(self, until_s: float, inclusive: bool = True) -> None:
        tm = self.timing
        while self._t < until_s or (inclusive and self._t == until_s):
            radio = self.radios[self._slot]
            if self._fresh:
                self.stats.windows += 1
                if self._slot == 0 and self._joining:
                    self._assign()
                if self._idle():
                    if not math.isfinite(until_s):
                        return  # the end of the run: nothing left to send
                    # Every radio yields at once: skip whole idle rounds without stepping them.
                    round_s = len(self.radios) * (tm.latency_s + tm.silence_s)
                    k = math.floor((until_s - self._t) / round_s)
                    if k > 0:
                        for r in self.radios:  # the last of each radio's empty packets
                            self._fly(r, self._t, self._t + tm.latency_s, b"")
                        self._t += k * round_s
                        self._window_end = self._t + tm.window_s
                        self.stats.windows += k * len(self.radios) - 1
                        continue
            start = self._t
            if self._fresh and self.params.lbt_rssi:
                start += max(0.0, LBT_MIN_TICKS * TICK_S / tm.time_scale - tm.silence_s)
            self._fresh = False
            n = self._take(radio, start)
            if n:
                self._send(radio, start, n)
                continue
            # Nothing (more) to send: yield the rest of the window (with an empty packet when
            # nothing went in it, which keeps the TDM in step and lets the peers hear the radio).
            end = self._t
            if not self._sent_in_window:
                end += tm.latency_s
                self._fly(radio, self._t, end, b"")
            self._next_slot(end)

    def _take(self, radio: SikRadio, start_s: float) -> int:
        tm, p = self.timing, self.params
        if not radio.buf:
            return 0
        duty = p.duty_cycle_pct / 100.0
        if duty < 1 and self._t0 is not None and radio.airtime_s > duty * (start_s - self._t0):
            return 0
        fits = math.floor((self._window_end - start_s - tm.latency_s) / tm.byte_s + 1e-9)
        limit = min(tm.max_xmit, fits)
        n = take_packet(radio.buf, limit, p.mavlink_framing, tm.max_xmit)
        if n == 0 and limit > 0 and _head_incomplete(radio.buf):
            full = len(radio.buf) >= p.serial_buffer_bytes
            if full or start_s - radio.last_rx_s >= tm.window_s:
                n = min(len(radio.buf), limit)  # a frame's tail never came: send what is there
        return n

    def _send(self, radio: SikRadio, start_s: float, n: int) -> None:
        tm = self.timing
        payload = bytes(radio.buf[:n])
        free_pct = (
            100
            * (self.params.serial_buffer_bytes - len(radio.buf))
            // (self.params.serial_buffer_bytes)
        )
        del radio.buf[:n]
        end_s = start_s + tm.airtime_s(n)
        self._t = end_s
        self._sent_in_window += 1
        radio.packets += 1
        radio.bytes_sent += n
        radio.airtime_s += end_s - start_s
        st = self.stats
        st.frames_sent += 1
        st.bytes_sent += n
        st.airtime_s += end_s - start_s
        st.busy_s += end_s - start_s
        if self.params.mavlink_framing:
            for _ in range(heartbeats_in(payload)):
                self._radio_status(radio, start_s, free_pct)
        self._fly(radio, start_s, end_s, payload)

    def _fly(self, radio: SikRadio, start_s: float, end_s: float, payload: bytes) -> None:
        st = self.stats
        receivers = (
            [r for r in self.radios if r is not radio] if radio is self.master else [self.master]
        )
        for rx in receivers:
            verdict, signal = self._air.fate(start_s, end_s, len(payload), self.params.ecc)
            # Counters of the link are of data packets; a radio's own errors count every packet.
            if verdict in ("burst", "outage"):
                st.dropped_burst += bool(payload)
                st.dropped_outage += bool(payload) and verdict == "outage"
                continue
            if verdict == "random":
                st.dropped_random += bool(payload)
                continue
            rx.rssi = self._average(rx.rssi, dbm_to_sik(signal))
            rx.noise = self._average(rx.noise, dbm_to_sik(self._air.noise_dbm()))
            rx.remrssi, rx.remnoise = radio.rssi or 0, radio.noise or 0
            if verdict == "crc":
                rx.rxerrors += 1
                st.corrupted += bool(payload)
                continue
            if verdict == "fixed":
                rx.fixed += 1
                st.fixed += 1
            if not payload:
                continue  # an empty packet: heard, nothing to hand on
            st.delivered += 1
            st.bytes_delivered += len(payload)
            to = rx.hosts[0] if self.multipoint and rx is not self.master else None
            t_s = end_s + self.channel.latency_s + self._serial_s(len(payload))
            self._deliver(t_s, other_side(radio.side), radio, payload, to)

    def _serial_s(self, n_bytes: int) -> float:
        """Time ``n_bytes`` take on the serial line to the host (8N1 at ``serial_baud``)."""
        return n_bytes * 10 / (self.params.serial_baud * self.params.time_scale)

    @staticmethod
    def _average(avg: int | None, value: int) -> int:
        # radio.c: average_rssi = (last + 3 · average) / 4
        return value if avg is None else (value + 3 * avg) // 4

    def _deliver(
        self, t_s: float, side: str, radio: SikRadio, data: bytes, to: Hashable | None
    ) -> None:
        self._ready.append(Delivery(t_s, side, radio.name, data, False, self._seq, to))
        self._seq += 1

    def _radio_status(self, radio: SikRadio, t_s: float, free_pct: int) -> None:
        enc = self._encoders.get(radio.name)
        if enc is None:
            enc = self._encoders[radio.name] = Encoder(RADIO_SYSID, RADIO_COMPID)
        msg = mav.mavlink_map[MSG_ID_RADIO_STATUS](
            radio.rssi or 0,
            radio.remrssi,
            free_pct,
            radio.noise or 0,
            radio.remnoise,
            radio.rxerrors & 0xFFFF,
            radio.fixed & 0xFFFF,
        )
        radio.radio_status += 1
        radio.last_txbuf = free_pct
        self.stats.radio_status += 1
        to = radio.hosts[0] if self.multipoint and radio is not self.master else None
        frame = enc.encode(msg)
        self._deliver(t_s + self._serial_s(len(frame)), radio.side, radio, frame, to)

    def _assign(self) -> None:
        for radio in self._joining:
            if len(self.radios) < self.params.node_count:
                radio.node = len(self.radios)
                radio.name = f"node{radio.node}"
                self.radios.append(radio)
            else:
                self.stats.unassigned += 1
                for host in radio.hosts:
                    self._by_station[host] = None  # refused: its bytes are dropped
        self._joining.clear()

    # -- the channel's face ----------------------------------------------------------------------

    def deliveries(self, until_t_s: float) -> list[Delivery]:
        """What the radios hand their hosts by ``until_t_s``, in time order."""
        if self._t0 is not None:
            self._advance(until_t_s)
        self._ready.sort(key=lambda d: (d.t_s, d.tx_id))
        out = [d for d in self._ready if d.t_s <= until_t_s]
        self._ready = self._ready[len(out) :]
        self._refresh_stats()
        return out

    def next_event_s(self) -> float | None:
        times = [d.t_s for d in self._ready]
        if self._t0 is not None and not self._idle():
            times.append(self._t)
        return min(times) if times else None

    def flush(self) -> list[Delivery]:
        """Everything the radios still hold, sent and delivered (ends the run)."""
        return self.deliveries(math.inf)

    def _refresh_stats(self) -> None:
        self.stats.per_radio = {r.name: r.summary() for r in self.radios}


__all__ = [
    "AIR_RATES_KBPS",
    "MAX_PACKET_LENGTH",
    "MSG_ID_HEARTBEAT",
    "MSG_ID_RADIO_STATUS",
    "RADIO_COMPID",
    "RADIO_SYSID",
    "SERIAL_BUFFER_BYTES",
    "SikLink",
    "SikParams",
    "SikRadio",
    "SikStats",
    "SikTiming",
    "dbm_to_sik",
    "heartbeats_in",
    "sik_to_dbm",
    "take_packet",
]
