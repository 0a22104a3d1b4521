"""Digi XBee (900HP) radios: the API frame codec and the radios on the channel, sans-IO.

**The codec.** In API mode a host and its XBee exchange frames, not raw bytes: a start delimiter
``0x7E``, the frame data's length (2 bytes, big-endian), the frame data (an API identifier and
its fields) and a checksum, ``0xFF`` minus the low byte of the frame data's sum. In API mode 2
(``AP = 2``, ``escaped=True``) every byte after the delimiter that is ``0x7E``, ``0x7D``, ``0x11``
or ``0x13`` is sent as ``0x7D`` followed by the byte XOR ``0x20`` (length and checksum are of the
unescaped data). API mode 1 is the default here (and Digi's factory API setting); mode 2 is for
links that may carry XON/XOFF or need to resynchronise on a delimiter. Three frames matter:
``0x10`` Transmit Request (frame id, 64-bit destination, ``0xFFFE``, radius, options, payload of at
most 256 bytes, ``NP``), ``0x8B`` Transmit Status (frame id, 16-bit address, retry count, delivery
status, discovery status: one per request whose frame id is not 0) and ``0x90`` Receive Packet
(64-bit source, ``0xFFFE``, options: 0x01 acknowledged, 0x02 broadcast; payload). The 64-bit
broadcast address is ``0x000000000000FFFF``. :class:`ApiDecoder` is incremental (bytes in,
frames out, bad checksums and garbage counted, never raised), like :mod:`dialect.stream`.
The GCS's ``xbee:`` link (:mod:`gcs.link.xbee`) uses this codec; it lives here because the
emulator's radio speaks it too and the simulator imports nothing of ``gcs``.

**The radios** (:class:`XBeeNetwork`). The GCS's XBee is in API mode; each boat station has its own
XBee in transparent mode (its host writes MAVLink bytes, cut into RF packets of ``NP`` bytes at
most) whose destination is the GCS's radio. RF packets go over a
:class:`~simulator.radio.channel.RadioChannel` at the RF data rate (10 kbit/s for the 900HP's
long-range setting), with listen-before-talk by default (CSMA) and the channel's loss, bursts,
bit errors (a packet with a flipped bit fails the radio's CRC) and latency. A unicast that is not
delivered is sent again, up to ``retries`` more times (the MAC's ``RR``), and the GCS's host gets a
``0x8B`` with the retries used and status ``0x00`` (delivered) or ``0x21`` (no acknowledgement); a
broadcast is sent ``1 + broadcast_repeats`` times (``MT``), delivered at most once to each boat,
and reported ``0x00`` with no retries. The acknowledgement's own airtime is not modelled.
"""

from __future__ import annotations

import math
from collections.abc import Hashable
from dataclasses import asdict, dataclass, field

import numpy as np

from simulator.errors import RadioError, SimulatorParameterError
from simulator.radio.channel import BOATS, GCS, SIDES, Delivery, RadioChannel, RadioParams

START = 0x7E
ESCAPE = 0x7D
_ESCAPED = frozenset((0x7E, 0x7D, 0x11, 0x13))
BROADCAST = 0x000000000000FFFF
UNKNOWN16 = 0xFFFE
MAX_PAYLOAD = 256  # NP of the 900HP
TX_REQUEST, TX_STATUS, RX_PACKET = 0x10, 0x8B, 0x90
DELIVERED, NO_ACK, PAYLOAD_TOO_LARGE = 0x00, 0x21, 0x74
RX_ACKED, RX_BROADCAST = 0x01, 0x02
#: The emulator's radios: the GCS's and boat ``k``'s 64-bit addresses (Digi's OUI 0013A2).
GCS_ADDR = 0x0013A20040A00000
BOAT_ADDR_BASE = 0x0013A20040B00001


@dataclass(frozen=True)
class TransmitRequest:
    """``0x10``: send ``data`` to ``dest64`` (:data:`BROADCAST` for every radio)."""

    frame_id: int
    dest64: int
    data: bytes
    dest16: int = UNKNOWN16
    radius: int = 0
    options: int = 0


@dataclass(frozen=True)
class TransmitStatus:
    """``0x8B``: what became of the request ``frame_id``."""

    frame_id: int
    retries: int
    delivery: int
    discovery: int = 0
    dest16: int = UNKNOWN16


@dataclass(frozen=True)
class ReceivePacket:
    """``0x90``: ``data`` from the radio ``src64``."""

    src64: int
    data: bytes
    options: int = RX_ACKED
    src16: int = UNKNOWN16


@dataclass(frozen=True)
class OtherFrame:
    """A well-formed frame of another API identifier (AT commands, modem status, ...)."""

    api_id: int
    body: bytes


@dataclass(frozen=True)
class BadApiFrame:
    """Bytes the decoder dropped: ``"checksum"``, ``"garbage"`` (outside a frame) or ``"short"``
    (a frame too short for its API identifier)."""

    kind: str
    nbytes: int


ApiFrame = TransmitRequest | TransmitStatus | ReceivePacket | OtherFrame


def frame_data(frame: ApiFrame) -> bytes:
    """The frame data (API identifier and fields) of ``frame``."""
    if isinstance(frame, TransmitRequest):
        return (
            bytes((TX_REQUEST, frame.frame_id))
            + frame.dest64.to_bytes(8, "big")
            + frame.dest16.to_bytes(2, "big")
            + bytes((frame.radius, frame.options))
            + frame.data
        )
    if isinstance(frame, TransmitStatus):
        return (
            bytes((TX_STATUS, frame.frame_id))
            + frame.dest16.to_bytes(2, "big")
            + bytes((frame.retries, frame.delivery, frame.discovery))
        )
    if isinstance(frame, ReceivePacket):
        return (
            bytes((RX_PACKET,))
            + frame.src64.to_bytes(8, "big")
            + frame.src16.to_bytes(2, "big")
            + bytes((frame.options,))
            + frame.data
        )
    return bytes((frame.api_id,)) + frame.body


def checksum(data: bytes) -> int:
    """0xFF minus the low byte of the sum of the frame data."""
    return 0xFF - (sum(data) & 0xFF)


def escape(data: bytes) -> bytes:
    """API mode 2's escaping of the bytes after the start delimiter."""
    out = bytearray()
    for b in data:
        if b in _ESCAPED:
            out += bytes((ESCAPE, b ^ 0x20))
        else:
            out.append(b)
    return bytes(out)


def encode(frame: ApiFrame, escaped: bool = False) -> bytes:
    """The bytes of ``frame`` on the serial line (API mode 1, or 2 when ``escaped``)."""
    data = frame_data(frame)
    if len(data) > 0xFFFF:
        raise RadioError(f"XBee API frame of {len(data)} bytes: at most 65535")
    body = len(data).to_bytes(2, "big") + data + bytes((checksum(data),))
    return bytes((START,)) + (escape(body) if escaped else body)


def parse_frame_data(data: bytes) -> ApiFrame | BadApiFrame:
    """The frame of the (unescaped, checksum-verified) frame data ``data``."""
    api = data[0]
    n = len(data)
    if api == TX_REQUEST:
        if n < 14:
            return BadApiFrame("short", n)
        return TransmitRequest(
            data[1],
            int.from_bytes(data[2:10], "big"),
            bytes(data[14:]),
            int.from_bytes(data[10:12], "big"),
            data[12],
            data[13],
        )
    if api == TX_STATUS:
        if n < 7:
            return BadApiFrame("short", n)
        return TransmitStatus(data[1], data[4], data[5], data[6], int.from_bytes(data[2:4], "big"))
    if api == RX_PACKET:
        if n < 12:
            return BadApiFrame("short", n)
        return ReceivePacket(
            int.from_bytes(data[1:9], "big"),
            bytes(data[12:]),
            data[11],
            int.from_bytes(data[9:11], "big"),
        )
    return OtherFrame(api, bytes(data[1:]))


@dataclass
class ApiDecoder:
    """Incremental API frame decoder: :meth:`feed` bytes, get frames and :class:`BadApiFrame`.

    Bytes before a start delimiter are garbage; a frame whose checksum fails is dropped and the
    search resumes one byte after its delimiter (a delimiter inside a mode-1 payload is only
    data). Exact accounting: ``bytes_in == bytes_good + bytes_bad + pending``.
    """

    escaped: bool = False
    bytes_in: int = 0
    bytes_good: int = 0
    bytes_bad: int = 0
    frames: int = 0
    bad_checksums: int = 0
    _buf: bytearray = field(default_factory=bytearray, repr=False)

    @property
    def pending(self) -> int:
        return len(self._buf)

    def feed(self, data: bytes) -> list[ApiFrame | BadApiFrame]:
        self.bytes_in += len(data)
        self._buf += data
        out: list[ApiFrame | BadApiFrame] = []
        while self._buf:
            if self._buf[0] != START:
                j = self._buf.find(START)
                n = len(self._buf) if j < 0 else j
                del self._buf[:n]
                self.bytes_bad += n
                out.append(BadApiFrame("garbage", n))
                continue
            got = self._unescape_frame()
            if got is None:
                break  # wait for the rest
            raw_len, data_ = got
            if data_ is None:  # bad checksum: drop the delimiter, search again
                del self._buf[:1]
                self.bytes_bad += 1
                self.bad_checksums += 1
                out.append(BadApiFrame("checksum", 1))
                continue
            del self._buf[:raw_len]
            self.bytes_good += raw_len
            self.frames += 1
            out.append(parse_frame_data(data_) if data_ else BadApiFrame("short", raw_len))
        return out

    def _unescape_frame(self) -> tuple[int, bytes | None] | None:
        """``(raw bytes the frame spans, its frame data or None on a bad checksum)``, or None
        while incomplete."""
        buf = self._buf
        i, body = 1, bytearray()
        while len(body) < 2:
            b = self._next(buf, i)
            if b is None:
                return None
            i, v = b
            body.append(v)
        length = body[0] << 8 | body[1]
        while len(body) < 2 + length + 1:
            b = self._next(buf, i)
            if b is None:
                return None
            i, v = b
            body.append(v)
        data = bytes(body[2 : 2 + length])
        return i, data if checksum(data) == body[-1] else None

    def _next(self, buf: bytearray, i: int) -> tuple[int, int] | None:
        if i >= len(buf):
            return None
        if self.escaped and buf[i] == ESCAPE:
            if i + 1 >= len(buf):
                return None
            return i + 2, buf[i + 1] ^ 0x20
        return i + 1, buf[i]


# -- the radios ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class XBeeParams:
    """The XBees' settings.

    Attributes
    ----------
    rf_rate_bps : float
        RF data rate (10 000 for the 900HP's long-range setting, 200 000 otherwise).
    escaped : bool
        The GCS radio's API mode 2 (``AP = 2``) instead of 1.
    retries : int
        MAC retries of a unicast (``RR``).
    broadcast_repeats : int
        Extra transmissions of a broadcast (``MT``).
    max_payload : int
        ``NP``: payload bytes an RF packet carries.
    rf_overhead_bytes : int
        Preamble, MAC header and CRC an RF packet adds on the air.
    lbt : bool
        Listen before talk (CSMA): queue until the air is free instead of colliding.
    time_scale : float
        Run the radios' clock this many times faster (``oceano link --speed``).
    """

    rf_rate_bps: float = 10_000.0
    escaped: bool = False
    retries: int = 10
    broadcast_repeats: int = 3
    max_payload: int = MAX_PAYLOAD
    rf_overhead_bytes: int = 18
    lbt: bool = True
    time_scale: float = 1.0

    def __post_init__(self) -> None:
        if not (self.rf_rate_bps > 0 and math.isfinite(self.rf_rate_bps)):
            raise SimulatorParameterError(
                f"XBeeParams.rf_rate_bps = {self.rf_rate_bps!r}: must be > 0"
            )
        if not 0 <= self.retries <= 15:
            raise SimulatorParameterError(f"XBeeParams.retries = {self.retries!r}: need 0..15")
        if not 0 <= self.broadcast_repeats <= 15:
            raise SimulatorParameterError(
                f"XBeeParams.broadcast_repeats = {self.broadcast_repeats!r}: need 0..15"
            )
        if not 1 <= self.max_payload <= MAX_PAYLOAD:
            raise SimulatorParameterError(
                f"XBeeParams.max_payload = {self.max_payload!r}: need 1..{MAX_PAYLOAD}"
            )
        if not (self.time_scale > 0 and math.isfinite(self.time_scale)):
            raise SimulatorParameterError(
                f"XBeeParams.time_scale = {self.time_scale!r}: must be > 0"
            )

    def air(self, channel: RadioParams) -> RadioParams:
        """The channel at the RF rate (8 bits a byte, no start/stop bits on the air), with the
        loss, bursts, bit errors and latency of ``channel``."""
        return RadioParams(
            baud=self.rf_rate_bps * self.time_scale,
            bits_per_byte=8,
            loss_p=channel.loss_p,
            burst=channel.burst,
            ber=channel.ber,
            latency_s=channel.latency_s,
            csma=self.lbt or channel.csma,
            max_backlog_s=channel.max_backlog_s,
            outages=channel.outages,
        )


@dataclass
class XBeeStats:
    """Counters of the XBee link; the air's own (a :class:`RadioStats`) are merged in."""

    frames_offered: int = 0
    bytes_offered: int = 0
    tx_requests: int = 0
    tx_status_ok: int = 0
    tx_status_failed: int = 0
    retries: int = 0
    too_large: int = 0
    api_bad: int = 0
    api_other: int = 0
    rx_packets: int = 0
    broadcasts: int = 0
    payload_delivered: int = 0

    def as_dict(self, air: RadioChannel, elapsed_s: float | None = None) -> dict:
        d = air.stats.as_dict(elapsed_s)
        d.update(asdict(self))
        return d


@dataclass
class _Rf:
    """An RF packet in flight and what it is for."""

    src: Hashable  # the sending radio's station
    dest: Hashable | None  # a boat station, GCS, or None (broadcast)
    data: bytes
    frame_id: int = 0
    attempts: int = 1
    broadcast_id: int = -1


class XBeeNetwork:
    """The GCS's XBee (API mode) and one transparent-mode XBee per boat station.

    Parameters
    ----------
    params : XBeeParams
    channel : RadioParams, optional
        Loss, bursts, bit errors, outages and latency of the air (its baud is replaced by the RF
        rate).
    seed : int or numpy.random.Generator
    """

    def __init__(
        self,
        params: XBeeParams | None = None,
        channel: RadioParams | None = None,
        seed: int | np.random.Generator = 0,
    ) -> None:
        self.params = XBeeParams() if params is None else params
        air = self.params.air(RadioParams() if channel is None else channel)
        self.air = RadioChannel(air, seed)
        self.air.track_losses = True
        self.xstats = XBeeStats()
        self._decoders: dict[Hashable, ApiDecoder] = {}
        self._addr: dict[Hashable, int] = {}  # boat station -> its radio's 64-bit address
        self._station: dict[int, Hashable] = {}
        self._inflight: dict[int, _Rf] = {}
        self._broadcast_left: dict[int, int] = {}  # copies not settled yet
        self._broadcast_got: dict[int, set[Hashable]] = {}
        self._broadcast_req: dict[int, _Rf] = {}
        self._next_broadcast = 0
        self._ready: list[Delivery] = []
        self._seq = 0
        self._t_s = 0.0

    @property
    def stats(self) -> _StatsView:
        return _StatsView(self)

    @property
    def capacity_bytes_per_s(self) -> float:
        return self.air.params.bytes_per_s

    def address_of(self, station: Hashable) -> int:
        """The 64-bit address of a boat station's radio (given in the order they are heard)."""
        if station not in self._addr:
            addr = BOAT_ADDR_BASE + len(self._addr)
            self._addr[station] = addr
            self._station[addr] = station
        return self._addr[station]

    def transmit(
        self, t_s: float, side: str, data: bytes, station: Hashable | None = None
    ) -> int | None:
        """Bytes a host wrote to its radio at ``t_s``: API frames on the GCS's side, MAVLink
        bytes on a boat's. Returns the RF packets it started."""
        if side not in SIDES:
            raise RadioError(f"side = {side!r}: must be one of {SIDES}")
        if len(data) == 0:
            raise RadioError("data: a write has at least one byte")
        station = side if station is None else station
        self._t_s = t_s
        self.xstats.frames_offered += 1
        self.xstats.bytes_offered += len(data)
        self._settle(t_s)
        started = 0
        if side == GCS:
            dec = self._decoders.setdefault(station, ApiDecoder(self.params.escaped))
            for frame in dec.feed(data):
                if isinstance(frame, TransmitRequest):
                    started += self._request(t_s, station, frame)
                elif isinstance(frame, BadApiFrame):
                    self.xstats.api_bad += 1
                else:
                    self.xstats.api_other += 1
        else:
            self.address_of(station)
            n = self.params.max_payload
            for i in range(0, len(data), n):
                started += self._send(t_s, _Rf(station, GCS, bytes(data[i : i + n])))
        return started or None

    def _request(self, t_s: float, gcs: Hashable, req: TransmitRequest) -> int:
        x = self.xstats
        x.tx_requests += 1
        if len(req.data) > self.params.max_payload:
            x.too_large += 1
            self._status(t_s, gcs, req.frame_id, 0, PAYLOAD_TOO_LARGE)
            return 0
        if req.dest64 == BROADCAST:
            x.broadcasts += 1
            bid = self._next_broadcast
            self._next_broadcast += 1
            copies = 1 + self.params.broadcast_repeats
            self._broadcast_left[bid] = copies
            self._broadcast_got[bid] = set()
            self._broadcast_req[bid] = _Rf(gcs, None, req.data, req.frame_id)
            sent = 0
            for _ in range(copies):
                sent += self._send(t_s, _Rf(gcs, None, req.data, req.frame_id, broadcast_id=bid))
            return sent
        dest = self._station.get(req.dest64)
        if dest is None:  # nobody answers: every retry goes unacknowledged
            x.retries += self.params.retries
            self._status(t_s, gcs, req.frame_id, self.params.retries, NO_ACK)
            return 0
        return self._send(t_s, _Rf(gcs, dest, req.data, req.frame_id))

    def _send(self, t_s: float, rf: _Rf) -> int:
        side = BOATS if rf.dest == GCS else GCS
        on_air = rf.data + bytes(self.params.rf_overhead_bytes)
        t_s = max(t_s, self.air.earliest_transmit_s)
        tx = self.air.transmit(t_s, side, on_air, station=(side, rf.src))
        if tx is None:
            self._lost(t_s, rf)
            return 0
        self._inflight[tx] = rf
        return 1

    def _lost(self, t_s: float, rf: _Rf) -> None:
        if rf.broadcast_id >= 0:
            self._broadcast_done(t_s, rf.broadcast_id)
            return
        if rf.attempts <= self.params.retries:
            self.xstats.retries += 1
            rf.attempts += 1
            self._send(t_s, rf)
            return
        if rf.dest != GCS:
            self._status(t_s, rf.src, rf.frame_id, rf.attempts - 1, NO_ACK)

    def _broadcast_done(self, t_s: float, bid: int) -> None:
        self._broadcast_left[bid] -= 1
        if self._broadcast_left[bid] == 0:
            req = self._broadcast_req.pop(bid)
            del self._broadcast_left[bid], self._broadcast_got[bid]
            self._status(t_s, req.src, req.frame_id, 0, DELIVERED)

    def _status(self, t_s: float, gcs: Hashable, frame_id: int, retries: int, status: int) -> None:
        if status == DELIVERED:
            self.xstats.tx_status_ok += 1
        else:
            self.xstats.tx_status_failed += 1
        if frame_id == 0:
            return  # frame id 0 asks for no status
        frame = TransmitStatus(frame_id, retries, status)
        self._out(t_s, GCS, encode(frame, self.params.escaped), gcs)

    def _out(self, t_s: float, side: str, data: bytes, to: Hashable | None) -> None:
        self._ready.append(Delivery(t_s, side, "xbee", data, False, self._seq, to))
        self._seq += 1

    def _settle(self, until_t_s: float) -> None:
        for d in self.air.deliveries(until_t_s):
            rf = self._inflight.pop(d.tx_id)
            if d.corrupted:  # the radio's CRC fails: not received, not acknowledged
                self._lost(d.t_s, rf)
                continue
            self._arrived(d.t_s, rf)
        for tx_id in self.air.take_losses():
            self._lost(until_t_s, self._inflight.pop(tx_id))

    def _arrived(self, t_s: float, rf: _Rf) -> None:
        x = self.xstats
        if rf.dest == GCS:
            # The GCS's one radio hands it to every host on its serial side (a standby too).
            frame = ReceivePacket(self._addr[rf.src], rf.data, RX_ACKED)
            self._out(t_s, GCS, encode(frame, self.params.escaped), None)
            x.rx_packets += 1
            x.payload_delivered += len(rf.data)
            return
        if rf.broadcast_id >= 0:
            got = self._broadcast_got[rf.broadcast_id]
            for boat in self._addr:
                if boat not in got:
                    got.add(boat)
                    self._out(t_s, BOATS, rf.data, boat)
                    x.payload_delivered += len(rf.data)
            self._broadcast_done(t_s, rf.broadcast_id)
            return
        self._out(t_s, BOATS, rf.data, rf.dest)
        x.payload_delivered += len(rf.data)
        self._status(t_s, rf.src, rf.frame_id, rf.attempts - 1, DELIVERED)

    def deliveries(self, until_t_s: float) -> list[Delivery]:
        """What the radios hand their hosts by ``until_t_s``, in time order."""
        self._t_s = max(self._t_s, until_t_s if math.isfinite(until_t_s) else self._t_s)
        self._settle(until_t_s)
        self._ready.sort(key=lambda d: (d.t_s, d.tx_id))
        out = [d for d in self._ready if d.t_s <= until_t_s]
        self._ready = self._ready[len(out) :]
        return out

    def next_event_s(self) -> float | None:
        times = [d.t_s for d in self._ready]
        nxt = self.air.next_event_s()
        if nxt is not None:
            times.append(nxt)
        return min(times) if times else None

    def flush(self) -> list[Delivery]:
        out: list[Delivery] = []
        for _ in range(2 + self.params.retries):
            out += self.deliveries(math.inf)
        return out


class _StatsView:
    """``link.stats.as_dict(elapsed_s)`` as the relay's report reads it: the air's counters and
    the XBees' in one dictionary."""

    def __init__(self, link: XBeeNetwork) -> None:
        self._link = link

    def as_dict(self, elapsed_s: float | None = None) -> dict:
        return self._link.xstats.as_dict(self._link.air, elapsed_s)


__all__ = [
    "BROADCAST",
    "GCS_ADDR",
    "MAX_PAYLOAD",
    "ApiDecoder",
    "ApiFrame",
    "BadApiFrame",
    "OtherFrame",
    "ReceivePacket",
    "TransmitRequest",
    "TransmitStatus",
    "XBeeNetwork",
    "XBeeParams",
    "XBeeStats",
    "encode",
    "escape",
    "frame_data",
]
