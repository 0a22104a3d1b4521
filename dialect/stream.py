"""Sans-IO MAVLink framing: bytes in, events out; messages in, bytes out.

:class:`FrameParser` never touches a socket and never raises on bad input. Its ``feed`` takes
whatever bytes a transport received and returns the frames it could verify plus an explicit
:class:`BadFrame` event for everything else (CRC failure, unknown message id, unsupported
flags, garbage between frames, a frame cut short). After a failed candidate frame it resumes
the search one byte after that frame's start marker, so a good frame hidden behind garbage,
or behind a false start marker with a long length byte, is still found.

That search is bounded per datagram: a datagram of 64 KiB can hold tens of thousands of false
start markers, each one a candidate to reject, or thousands of real frames, each one a decode.
In datagram mode, after ``max_rejects`` failed candidates or ``max_frames`` frames in one
datagram, the rest of it is dropped as one :attr:`BadKind.FLOOD` event, so any datagram costs a
bounded time (about a millisecond) however it was made. No link sends that much: a datagram
holds one frame, or a few dozen from a router that packs them, and UDP's checksum leaves bit
errors to the radio side.

Frames a signature verifier refuses are bounded tighter, since each costs a CRC and a SHA-256
per candidate key: after ``max_refused`` refusals in one datagram its rest is dropped the same
way, unparsed and unhashed (a datagram of 256 wrong-key frames costs 3 checks, not 256). Given
the datagram's ``source`` and the time, a per-source token bucket of refusals per second
narrows that to one refusal per datagram for a source that keeps sending refused frames. It
never shuts a source out: every boat may reach the GCS through one radio, i.e. one address, so
each datagram's frames are still checked up to its first refusal, and a good frame is never
refused for where it came from. A verifier's verdict comes before the payload is decoded, so a
refused frame costs no decode either.

Byte accounting is exact: ``stats.bytes_in == stats.bytes_good + stats.bytes_discarded +
parser.pending``. :class:`Encoder` packs messages for one source system with its own sequence
numbers (and, when given a key, MAVLink 2 signatures).
"""

from __future__ import annotations

import enum
import struct
import sys
import time
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Any

from ._generated import oceano as mav

if TYPE_CHECKING:
    from collections.abc import Callable

    from .signing import SignatureVerifier

MAGIC_V2 = 0xFD
MAGIC_V1 = 0xFE
HEADER_V2 = 10
HEADER_V1 = 6
SIGNATURE_LEN = 13
INCOMPAT_SIGNED = 0x01
MAX_FRAME = HEADER_V2 + 255 + 2 + SIGNATURE_LEN

_CRC_EXTRA = {msgid: cls.crc_extra for msgid, cls in mav.mavlink_map.items()}
#: Each message id's full payload length (bytes, before MAVLink 2's trailing-zero truncation).
MAX_PAYLOAD_LEN: dict[int, int] = {
    msgid: cls.unpacker.size for msgid, cls in mav.mavlink_map.items()
}
_HEADER_V2 = struct.Struct("<BBBBBBBHB")
_UNBOUNDED = sys.maxsize  # a serial stream is bounded by its baud rate, not per read


class BadKind(enum.Enum):
    """Why bytes were discarded."""

    GARBAGE = "garbage"  # bytes before a start marker
    CRC = "crc"  # checksum failed (bit errors, or a false start marker)
    UNKNOWN_ID = "unknown_id"  # a message id this dialect does not know: cannot be verified
    BAD_FLAGS = "bad_flags"  # incompatibility flags this implementation does not support
    TRUNCATED = "truncated"  # the input ended inside a frame
    DECODE = "decode"  # checksum passed but the payload did not unpack
    # Rejected by a signature verifier (a whole, CRC-valid frame; see dialect.signing).
    UNSIGNED = "unsigned"  # no signature where one is required
    BAD_SIGNATURE = "bad_signature"  # signed, but with no key the verifier holds
    REPLAY = "replay"  # timestamp not newer than its stream's last, or too old
    FUTURE = "future"  # signed, but its timestamp leads the verifier's clock by more than allowed
    # The rest of a datagram after too many failed candidates or frames in it (not searched).
    FLOOD = "flood"


_STAT = {
    kind: kind.value for kind in BadKind
}  # the ParserStats counter of each kind (no enum lookups per event)

#: Kinds of verifier rejections (the frame itself was intact).
REJECTED_KINDS = frozenset(
    {BadKind.UNSIGNED, BadKind.BAD_SIGNATURE, BadKind.REPLAY, BadKind.FUTURE}
)


@dataclass(frozen=True, slots=True)
class Frame:
    """A verified frame and its decoded message."""

    message: mav.MAVLink_message
    raw: bytes
    sysid: int
    compid: int
    seq: int
    msgid: int
    signed: bool
    #: True when a verifier checked the signature and timestamp (``signed`` alone is the flag).
    authenticated: bool = False


@dataclass(frozen=True, slots=True)
class BadFrame:
    """Bytes that were discarded, and why.

    ``nbytes`` bytes were dropped from the stream for this event; for a candidate frame that
    failed (CRC, unknown id, flags) that is its start marker alone, since the rest is searched
    again for a frame. A frame a verifier rejected (``REJECTED_KINDS``) was intact: all its
    bytes are dropped, and ``sysid`` and ``msgid`` say whose and what it was.
    """

    kind: BadKind
    nbytes: int
    offset: int
    detail: str = ""
    sysid: int | None = None
    msgid: int | None = None


Event = Frame | BadFrame


@dataclass(slots=True)
class ParserStats:
    """Counters of a :class:`FrameParser` (monotonic)."""

    bytes_in: int = 0
    bytes_good: int = 0
    bytes_discarded: int = 0
    frames: int = 0
    garbage: int = 0
    crc: int = 0
    unknown_id: int = 0
    bad_flags: int = 0
    truncated: int = 0
    decode: int = 0
    unsigned: int = 0
    bad_signature: int = 0
    replay: int = 0
    future: int = 0
    flood: int = 0
    #: FLOOD events that cut a datagram after its budget of refused frames (also in ``flood``).
    flood_refused: int = 0
    #: Datagrams that came while their source's refusal bucket was spent (cut at a first refusal).
    source_spent: int = 0

    def as_dict(self) -> dict[str, int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @property
    def bad_frames(self) -> int:
        return (
            self.crc + self.unknown_id + self.bad_flags + self.truncated + self.decode + self.flood
        )

    @property
    def rejected(self) -> int:
        """Intact frames a verifier refused (not counted in :attr:`bad_frames`)."""
        return self.unsigned + self.bad_signature + self.replay + self.future


@dataclass(slots=True)
class _Bucket:
    """One source's refusals left (a token bucket) and when they were last counted (s)."""

    tokens: float
    t_s: float


@dataclass
class FrameParser:
    """Incremental MAVLink 1/2 frame parser for the oceano dialect (includes common.xml).

    Parameters
    ----------
    datagram : bool
        When True, every ``feed`` is one whole datagram: a frame still incomplete at its end is
        reported as :attr:`BadKind.TRUNCATED` and dropped. When False (serial streams), it waits
        for more bytes; call :meth:`flush` when the stream ends or goes quiet.
    verifier : dialect.signing.SignatureVerifier, optional
        When given, every intact frame is judged by it: accepted ones come out as
        :class:`Frame` (``authenticated`` when signed), rejected ones as a :class:`BadFrame`
        of kind ``UNSIGNED``, ``BAD_SIGNATURE`` or ``REPLAY`` covering the whole frame.
    max_rejects, max_frames : int
        Datagram mode only: after this many failed candidates (CRC, id, flags, length,
        truncated), or this many frames (verified or refused by the verifier), in one datagram,
        the rest of it is dropped as one ``FLOOD`` event. The defaults cost about 0.1 ms and
        3 ms of parsing; no genuine datagram comes near either.
    max_refused : int
        Datagram mode only: after this many frames refused by the verifier in one datagram, the
        rest of it is dropped as one ``FLOOD`` event (about 10 µs a refusal).
    refused_per_s, refused_burst : float
        The per-source bucket (datagram mode, when ``feed`` is given a ``source`` and
        ``now_s``): a source may have ``refused_burst`` frames refused at once and
        ``refused_per_s`` a second after that; a datagram from a source whose bucket is empty
        is cut at its first refused frame. A boat with a wrong or stale key on a 5 Hz link
        stays under the default rate.
    max_sources : int
        Buckets kept (the least recently heard source's is forgotten first, and starts full
        when it comes back: forgetting is lenient, never a lock-out).
    """

    datagram: bool = False
    verifier: SignatureVerifier | None = None
    max_rejects: int = 64
    max_frames: int = 256
    max_refused: int = 3
    refused_per_s: float = 10.0
    refused_burst: float = 30.0
    max_sources: int = 256
    stats: ParserStats = field(default_factory=ParserStats)
    _buf: bytearray = field(default_factory=bytearray, repr=False)
    _offset: int = 0  # stream offset of _buf[0]
    _mav: mav.MAVLink = field(default_factory=lambda: mav.MAVLink(None), repr=False)
    _rejects_left: int = field(default=_UNBOUNDED, repr=False)  # of the datagram being parsed
    _frames_left: int = field(default=_UNBOUNDED, repr=False)
    _refused_left: int = field(default=_UNBOUNDED, repr=False)
    _buckets: dict[object, _Bucket] = field(default_factory=dict, repr=False)  # in order of recency

    @property
    def pending(self) -> int:
        """Bytes held while waiting for the rest of a frame."""
        return len(self._buf)

    @property
    def sources(self) -> int:
        """Sources whose refusal bucket is kept (at most ``max_sources``)."""
        return len(self._buckets)

    def feed(self, data: bytes, source: object = None, now_s: float | None = None) -> list[Event]:
        """Add received bytes; return the events they complete, in stream order.

        ``source`` (hashable: the sender's address) and ``now_s`` (s, any monotonic clock) put
        a datagram under its source's bucket of refusals; without them only the per-datagram
        bounds apply.
        """
        self.stats.bytes_in += len(data)
        self._buf += data
        if not self.datagram:
            return self._scan()
        bucket = None if source is None or now_s is None else self._bucket(source, now_s)
        refusals = self.max_refused
        if bucket is not None and bucket.tokens < 1.0:
            refusals = 1
            self.stats.source_spent += 1
        self._rejects_left, self._frames_left, self._refused_left = (
            self.max_rejects,
            self.max_frames,
            refusals,
        )
        events = self._scan()
        events.extend(self.flush())
        if bucket is not None:
            bucket.tokens = max(0.0, bucket.tokens - (refusals - self._refused_left))
        self._rejects_left = self._frames_left = self._refused_left = _UNBOUNDED
        return events

    def _bucket(self, source: object, now_s: float) -> _Bucket:
        """``source``'s bucket, refilled to ``now_s`` and moved to the recent end."""
        bucket = self._buckets.pop(source, None)
        if bucket is None:
            bucket = _Bucket(self.refused_burst, now_s)
            if len(self._buckets) >= self.max_sources:
                del self._buckets[next(iter(self._buckets))]
        else:
            dt_s = max(0.0, now_s - bucket.t_s)  # a clock that steps back refills nothing
            bucket.tokens = min(self.refused_burst, bucket.tokens + dt_s * self.refused_per_s)
            bucket.t_s = now_s
        self._buckets[source] = bucket
        return bucket

    def flush(self) -> list[Event]:
        """End of input: report a partial frame as truncated and search what followed its marker.

        The partial frame may be a false start marker whose length byte ran past the end, with
        good frames after it, so only its marker is dropped before scanning again.
        """
        events: list[Event] = []
        while self._buf:
            n = len(self._buf)
            self._reject(BadKind.TRUNCATED, f"input ended {n} bytes into a frame", events)
            events.extend(self._scan())
        return events

    def _discard(self, n: int) -> None:
        del self._buf[:n]
        self._offset += n
        self.stats.bytes_discarded += n

    def _reject(self, kind: BadKind, detail: str, events: list[Event]) -> None:
        events.append(BadFrame(kind, 1, self._offset, detail))
        name = _STAT[kind]
        setattr(self.stats, name, getattr(self.stats, name) + 1)
        self._discard(1)
        self._rejects_left -= 1
        if self._rejects_left <= 0 and self._buf:
            self._flood(f"{self.max_rejects} failed candidates in one datagram", events)

    def _flood(self, detail: str, events: list[Event]) -> None:
        """Drop the rest of the datagram unsearched, as one event."""
        events.append(BadFrame(BadKind.FLOOD, len(self._buf), self._offset, detail))
        self.stats.flood += 1
        self._discard(len(self._buf))

    def _scan(self) -> list[Event]:
        events: list[Event] = []
        buf = self._buf
        while buf:
            if buf[0] not in (MAGIC_V2, MAGIC_V1):
                i2, i1 = buf.find(MAGIC_V2), buf.find(MAGIC_V1)
                cut = min(i for i in (i2, i1, len(buf)) if i >= 0)
                events.append(
                    BadFrame(BadKind.GARBAGE, cut, self._offset, "bytes before a start marker")
                )
                self.stats.garbage += 1
                self._discard(cut)
                continue
            v2 = buf[0] == MAGIC_V2
            header = HEADER_V2 if v2 else HEADER_V1
            if len(buf) < header:
                break
            length = buf[1]
            if v2:
                incompat = buf[2]
                if incompat & ~INCOMPAT_SIGNED:
                    self._reject(BadKind.BAD_FLAGS, f"incompat_flags 0x{incompat:02x}", events)
                    continue
                signed = bool(incompat & INCOMPAT_SIGNED)
                msgid = buf[7] | buf[8] << 8 | buf[9] << 16
            else:
                signed = False
                msgid = buf[5]
            total = header + length + 2 + (SIGNATURE_LEN if signed else 0)
            crc_extra = _CRC_EXTRA.get(msgid)
            if crc_extra is None:
                self._reject(BadKind.UNKNOWN_ID, f"message id {msgid}", events)
                continue
            if length > MAX_PAYLOAD_LEN[msgid]:
                # Longer than the message can be: a false start marker (checked before the CRC,
                # so a chance CRC match inside garbage cannot swallow the frames behind it).
                self._reject(
                    BadKind.DECODE,
                    f"message id {msgid}: {length} bytes > {MAX_PAYLOAD_LEN[msgid]}",
                    events,
                )
                continue
            if len(buf) < total:
                break
            end = header + length
            crc = mav.x25crc(bytes(buf[1:end]) + bytes((crc_extra,))).crc
            if crc != buf[end] | buf[end + 1] << 8:
                self._reject(BadKind.CRC, f"message id {msgid}, {total} bytes", events)
                continue
            raw = bytes(buf[:total])
            sysid, compid, seq = (buf[5], buf[6], buf[4]) if v2 else (buf[3], buf[4], buf[2])
            authenticated = False
            if self.verifier is not None:  # before the decode: a refused frame is never decoded
                verdict = self.verifier.check(raw, sysid, compid, msgid, signed)
                if not verdict.accepted:
                    kind = BadKind(verdict.value)
                    events.append(
                        BadFrame(
                            kind,
                            total,
                            self._offset,
                            f"message id {msgid} from {sysid}/{compid}",
                            sysid,
                            msgid,
                        )
                    )
                    setattr(self.stats, kind.value, getattr(self.stats, kind.value) + 1)
                    self._discard(total)
                    self._refused_left -= 1
                    if self._refused_left <= 0 and buf:
                        self.stats.flood_refused += 1
                        self._flood("refused frames: the datagram's budget is spent", events)
                    self._count_frame(events)
                    continue
                authenticated = signed
            try:
                msg = self._mav.decode(bytearray(raw))
            except Exception as exc:  # pymavlink raises MAVError and struct.error alike
                self._reject(BadKind.DECODE, f"message id {msgid}: {exc}", events)
                continue
            events.append(Frame(msg, raw, sysid, compid, seq, msgid, signed, authenticated))
            self.stats.frames += 1
            self.stats.bytes_good += total
            del buf[:total]
            self._offset += total
            self._count_frame(events)
        return events

    def _count_frame(self, events: list[Event]) -> None:
        self._frames_left -= 1
        if self._frames_left <= 0 and self._buf:
            self._flood(f"{self.max_frames} frames in one datagram", events)


class Encoder:
    """Packs messages as one MAVLink 2 source (system, component) with its own sequence.

    Parameters
    ----------
    system_id, component_id : int
        Source of every frame.
    signing_key : bytes, optional
        32-byte secret: when given, every frame is signed (MAVLink 2 signing).
    link_id : int
        Signing link id.
    clock : callable, optional
        Unix time (s) for signing timestamps; :func:`time.time` by default. Each signed frame
        carries ``max(clock in 10 µs ticks, previous + 1)``, so timestamps strictly increase
        even for many frames within one tick, or if the clock steps back.
    """

    def __init__(
        self,
        system_id: int,
        component_id: int,
        signing_key: bytes | None = None,
        link_id: int = 0,
        clock: Callable[[], float] | None = None,
    ) -> None:
        self._mav = mav.MAVLink(None, system_id, component_id)
        self.system_id = system_id
        self.component_id = component_id
        self.signing_key = None
        if signing_key is not None:
            if len(signing_key) != 32:
                raise ValueError(f"signing_key: {len(signing_key)} bytes, need 32")
            if not 0 <= link_id <= 255:
                raise ValueError(f"link_id = {link_id!r}: need 0..255")
            self.signing_key = bytes(signing_key)
            self._mav.signing.secret_key = bytes(signing_key)
            self._mav.signing.link_id = link_id
            self._mav.signing.sign_outgoing = True
        self._clock: Callable[[], float] = time.time if clock is None else clock
        self.frames = 0
        self.bytes = 0

    @property
    def signed(self) -> bool:
        return self.signing_key is not None

    def max_frame_len(self, msgid: int) -> int:
        """Bytes of a frame of message ``msgid`` at most (MAVLink 2 trims trailing zero bytes of
        the payload, so the frame may be shorter): a budget check that costs no encoding."""
        return (
            HEADER_V2
            + MAX_PAYLOAD_LEN[msgid]
            + 2
            + (SIGNATURE_LEN if self.signing_key is not None else 0)
        )

    def encode(self, message: Any, key: bytes | None = None) -> bytes:
        """Frame bytes of ``message`` (a pymavlink message, or anything with ``to_mavlink()``).

        ``key``: sign this frame with another 32-byte key than the encoder's (a boat's own key);
        the signing timestamp stays one increasing sequence for every key.
        """
        msg = message.to_mavlink() if hasattr(message, "to_mavlink") else message
        if self.signing_key is not None:
            from .signing import unix_to_ticks

            # pymavlink signs with signing.timestamp and then increments it; raising it to the
            # clock first keeps it near real time across restarts.
            sig = self._mav.signing
            sig.timestamp = max(sig.timestamp, unix_to_ticks(self._clock()))
            sig.secret_key = self.signing_key if key is None else bytes(key)
        frame = msg.pack(self._mav)
        self._mav.seq = (self._mav.seq + 1) % 256
        self.frames += 1
        self.bytes += len(frame)
        return bytes(frame)
