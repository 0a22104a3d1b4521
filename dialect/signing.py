"""MAVLink 2 message signing: key files and a sans-IO signature verifier.

A signing key is a 32-byte secret shared by the GCS and its boats. On disk it is one line of
64 lowercase hexadecimal characters (and a newline) in a file only its owner may read
(mode 0600): :func:`create_key_file` writes one, :func:`load_key` reads one back (and refuses
a file that group or others can read), :func:`fingerprint` names a key without revealing it;
:func:`rotate_key_file` replaces a key and keeps the old one as ``FILE.prev`` for the overlap,
:func:`retire_key_file` drops it, and :func:`load_key_pair` reads both.

:class:`SignatureVerifier` classifies a CRC-valid frame exactly as the MAVLink 2 signing
specification (and pymavlink's ``MAVLink.check_signature``) does: the 13-byte signature block
is ``link_id`` (1 byte), ``timestamp`` (6 bytes, little-endian, units of 10 µs since
2015-01-01 00:00 UTC) and the first 6 bytes of ``sha256(secret_key + frame[:-6])``, where
``frame[:-6]`` is header, payload, CRC, link id and timestamp. A frame is accepted when some
key gives its signature and its timestamp is newer than the last one accepted on its stream
``(link_id, sysid, compid)``; a stream seen for the first time may start at most
``replay_window_s`` behind the newest timestamp accepted so far (or behind the clock, when one
is given). Unlike pymavlink, the stream's timestamp only advances once the signature checked
out, so a forged frame with a future timestamp cannot lock the genuine sender out; and with a
clock and ``max_lead_s``, a timestamp further ahead of the clock than that is refused (verdict
``FUTURE``) even when its signature is good, so one frame from a key holder whose clock is a year
ahead cannot lock everyone else out for a year either.

With a clock, one frame moves its stream's timestamp at most to the clock's now: a frame dated
ahead of it (a key holder's, or a sender whose clock leads by a little) is accepted, but its
stream then resumes at the receiver's now, so the genuine sender's next frame (dated when it was
sent, after the receiver's now at the forgery) still goes in. A frame dated ahead is remembered
(at most :data:`MAX_AHEAD_FRAMES` per stream) until the stream's timestamp passes it, so a
captured frame is still a ``REPLAY`` however it was dated. A key holder that forges a frame
every 9.5 s dated 9.9 s ahead no longer refuses 9.9 s of every 9.5 s of the genuine sender's
frames; it costs only the frames in flight when it lands. Without a clock (a simulated run that
gives none) the stream's timestamp is the newest accepted, as in pymavlink.

Keys can be limited to message ids (``msgid_keys``: e.g. the fleet key only for the GCS's
broadcast beacon on a boat that holds its own key), replaced while running (:meth:`rekey`,
streams kept: a key rotation refuses no replay it refused before), and the verifier counts how
many frames each key verified (:attr:`SignatureVerifier.accepted_by_key`) and which key signed
each source's latest frame (:attr:`SignatureVerifier.key_of`), so a key rotation can tell when
a peer has moved to the new key.
:class:`dialect.stream.FrameParser` takes a verifier and reports what it rejects as
``BadKind.UNSIGNED``, ``BAD_SIGNATURE``, ``REPLAY`` or ``FUTURE``.
"""

from __future__ import annotations

import enum
import hashlib
import hmac
import os
import secrets
import stat
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path

from .errors import DialectError

KEY_LEN = 32
SIGNATURE_BLOCK_LEN = 13
#: 2015-01-01T00:00:00Z as a Unix time (s): the epoch of signing timestamps.
SIGNING_EPOCH_UNIX_S = 1420070400
TICKS_PER_S = 100_000  # one tick is 10 µs
#: Frames dated ahead of the clock a stream remembers (against their replay) until its timestamp
#: passes them; one more is refused as FUTURE. A sender whose clock leads by 0.1 s at 50 Hz needs 5.
MAX_AHEAD_FRAMES = 128


class SigningKeyError(DialectError, ValueError):
    """A key file that cannot be used: names the file and what is wrong with it."""


class Verdict(enum.Enum):
    """How a verifier judged one frame."""

    SIGNED = "signed"  # signature good, timestamp fresh: accepted
    UNSIGNED_ACCEPTED = "unsigned_accepted"  # no signature, and unsigned frames are allowed
    UNSIGNED = "unsigned"  # rejected: no signature
    BAD_SIGNATURE = "bad_signature"  # rejected: no configured key gives this signature
    REPLAY = "replay"  # rejected: timestamp not newer than its stream's, or too old
    FUTURE = "future"  # rejected: signed, but its timestamp leads the clock by more than allowed

    @property
    def accepted(self) -> bool:
        return self in (Verdict.SIGNED, Verdict.UNSIGNED_ACCEPTED)


def unix_to_ticks(t_unix_s: float) -> int:
    """A Unix time (s) as a signing timestamp (10 µs ticks since 2015-01-01 UTC)."""
    return max(0, int((t_unix_s - SIGNING_EPOCH_UNIX_S) * TICKS_PER_S))


def ticks_to_unix(ticks: int) -> float:
    """A signing timestamp back to Unix time (s)."""
    return ticks / TICKS_PER_S + SIGNING_EPOCH_UNIX_S


def _check_key(key: bytes | bytearray, what: str = "key") -> bytes:
    if not isinstance(key, (bytes, bytearray)) or len(key) != KEY_LEN:
        n = len(key) if isinstance(key, (bytes, bytearray)) else type(key).__name__
        raise SigningKeyError(f"{what}: {n} bytes, need {KEY_LEN}")
    return bytes(key)


def fingerprint(key: bytes) -> str:
    """A short, non-secret name of ``key``: 16 hex chars of ``sha256("oceano-key-id" + key)``.

    The domain prefix makes it differ from any signature prefix; 64 bits suffice to tell a
    fleet's keys apart and reveal nothing usable about the key.
    """
    digest = hashlib.sha256(b"oceano-key-id\0" + _check_key(key)).hexdigest()[:16]
    return ":".join(digest[i : i + 4] for i in range(0, 16, 4))


def create_key_file(path: str | os.PathLike[str], *, force: bool = False) -> bytes:
    """Write a new random key to ``path`` (mode 0600) and return it.

    Raises
    ------
    SigningKeyError
        When ``path`` exists and ``force`` is False.
    """
    p = Path(path)
    key = secrets.token_bytes(KEY_LEN)
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL
    if force and p.exists():
        # Replace atomically, so the old key never sits half-overwritten with loose permissions.
        tmp = p.with_name(f".{p.name}.{secrets.token_hex(4)}.tmp")
        fd = os.open(tmp, flags, 0o600)
        try:
            with os.fdopen(fd, "w", encoding="ascii") as fh:
                fh.write(key.hex() + "\n")
            os.chmod(tmp, 0o600)
            os.replace(tmp, p)
        finally:
            if tmp.exists():
                tmp.unlink()
        return key
    try:
        fd = os.open(p, flags, 0o600)
    except FileExistsError:
        raise SigningKeyError(f"{p}: exists; refusing to overwrite a key (use --force)") from None
    with os.fdopen(fd, "w", encoding="ascii") as fh:
        fh.write(key.hex() + "\n")
    os.chmod(p, 0o600)  # the umask may have narrowed it further; never wider
    return key


def load_key(path: str | os.PathLike[str], *, check_mode: bool = True) -> bytes:
    """Read a key file (one line of 64 hex characters).

    Raises
    ------
    SigningKeyError
        When the file is missing, readable by group or others (with ``check_mode``), or not
        exactly 64 hex characters (surrounding whitespace aside).
    """
    p = Path(path)
    try:
        st = p.stat()
        text = p.read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError) as exc:
        raise SigningKeyError(f"{p}: cannot read the key file ({exc})") from None
    if check_mode and os.name == "posix" and st.st_mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise SigningKeyError(
            f"{p}: mode {stat.S_IMODE(st.st_mode):04o}, a key file must be 0600 "
            f"(chmod 600 {p.name})"
        )
    hexkey = text.strip()
    if len(hexkey) != 2 * KEY_LEN:
        raise SigningKeyError(
            f"{p}: {len(hexkey)} characters, need {2 * KEY_LEN} hex characters on one line"
        )
    try:
        return bytes.fromhex(hexkey)
    except ValueError:
        raise SigningKeyError(
            f"{p}: not hexadecimal; need {2 * KEY_LEN} hex characters on one line"
        ) from None


#: What ``oceano keys rotate FILE`` names the key it replaces: ``FILE`` + this.
PREVIOUS_SUFFIX = ".prev"


def previous_path(path: str | os.PathLike[str]) -> Path:
    """Where the key that ``path``'s key replaced waits until retired: ``path`` + ``.prev``."""
    p = Path(path)
    return p.with_name(p.name + PREVIOUS_SUFFIX)


def rotate_key_file(path: str | os.PathLike[str]) -> tuple[bytes, bytes]:
    """Replace ``path``'s key by a new random one, keeping the old as ``path.prev`` (both 0600).

    ``path`` never goes missing: the old key is hard-linked as ``path.prev`` (same file, same
    mode), then the new one replaces ``path`` atomically. Returns ``(new, old)``.

    Raises
    ------
    SigningKeyError
        When ``path`` is not a usable key, or a previous key still waits (retire it first: a
        second rotation would drop a key some peer may still sign with).
    """
    p, prev = Path(path), previous_path(path)
    old = load_key(p)
    if prev.exists():
        raise SigningKeyError(
            f"{p}: {prev.name} exists: retire the previous key first (oceano keys retire)"
        )
    tmp = p.with_name(f".{p.name}.{secrets.token_hex(4)}.tmp")
    new = create_key_file(tmp)
    try:
        os.link(p, prev)
        os.replace(tmp, p)
    except OSError as exc:
        raise SigningKeyError(f"{p}: cannot rotate ({exc.strerror})") from None
    finally:
        if tmp.exists():
            tmp.unlink()
    return new, old


def retire_key_file(path: str | os.PathLike[str]) -> bytes | None:
    """Drop ``path.prev``, the key a rotation kept for the overlap; returns it (None: none was)."""
    prev = previous_path(path)
    if not prev.exists():
        return None
    old = load_key(prev)
    prev.unlink()
    return old


def load_key_pair(path: str | os.PathLike[str]) -> tuple[bytes, bytes | None]:
    """``path``'s key and the previous one of a rotation not yet retired (None: no path.prev)."""
    prev = previous_path(path)
    return load_key(path), (load_key(prev) if prev.exists() else None)


def signature_fields(raw: bytes) -> tuple[int, int]:
    """``(link_id, timestamp)`` of a signed MAVLink 2 frame's signature block."""
    block = raw[-SIGNATURE_BLOCK_LEN:]
    return block[0], int.from_bytes(block[1:7], "little")


def compute_signature(key: bytes, raw_without_sig: bytes) -> bytes:
    """The 6-byte signature of a frame, given its bytes up to and including the timestamp."""
    return hashlib.sha256(key + raw_without_sig).digest()[:6]


KeySpec = bytes | Iterable[bytes] | Mapping[int | None, "bytes | Iterable[bytes]"]


def _key_list(spec: bytes | Iterable[bytes]) -> tuple[bytes, ...]:
    if isinstance(spec, (bytes, bytearray)):
        return (_check_key(spec),)
    return tuple(_check_key(k) for k in spec)


class SignatureVerifier:
    """Checks MAVLink 2 signatures and timestamps of incoming frames (sans-IO, never raises).

    Parameters
    ----------
    keys : bytes, iterable of bytes, or mapping
        One 32-byte key, several (any may sign), or ``{sysid: key or keys}`` for keys per
        source system, where the entry ``None`` holds the keys for any other source.
    accept_unsigned : bool
        Pass unsigned frames (verdict ``UNSIGNED_ACCEPTED``) instead of rejecting them;
        signed frames are still checked.
    replay_window_s : float
        How far behind the newest accepted timestamp a new stream may start (s). 60 s, as
        pymavlink.
    allow_unsigned_msgids : iterable of int
        Message ids passed unsigned even when ``accept_unsigned`` is False (e.g. a radio
        modem's own RADIO_STATUS).
    clock : callable, optional
        Returns the Unix time (s); when given, "newest" is at least the clock's, so a
        verifier that just started still refuses frames recorded more than the window ago.
    max_lead_s : float, optional
        With ``clock``: how far a signed timestamp may lead the clock (s) before the frame is
        refused as ``FUTURE``. None: no bound (pymavlink's behaviour).
    msgid_keys : mapping of int to bytes or iterable of bytes, optional
        Further keys that may sign only these message ids, from any source (a boat with its own
        key takes the fleet key for the GCS's beacon only).
    """

    def __init__(
        self,
        keys: KeySpec,
        *,
        accept_unsigned: bool = False,
        replay_window_s: float = 60.0,
        allow_unsigned_msgids: Iterable[int] = (),
        clock: Callable[[], float] | None = None,
        max_lead_s: float | None = None,
        msgid_keys: Mapping[int, bytes | Iterable[bytes]] | None = None,
    ) -> None:
        self.rekey(keys, msgid_keys)
        if not replay_window_s >= 0:
            raise ValueError(f"replay_window_s = {replay_window_s!r}: must be >= 0")
        self.accept_unsigned = bool(accept_unsigned)
        self.window_ticks = int(replay_window_s * TICKS_PER_S)
        self.allow_unsigned_msgids = frozenset(allow_unsigned_msgids)
        if max_lead_s is not None and not max_lead_s >= 0:
            raise ValueError(f"max_lead_s = {max_lead_s!r}: must be >= 0")
        self.clock = clock
        self.lead_ticks = (
            None if max_lead_s is None or clock is None else int(max_lead_s * TICKS_PER_S)
        )
        self.newest = 0  # newest timestamp accepted (ticks)
        self.streams: dict[
            tuple[int, int, int], int
        ] = {}  # (link_id, sysid, compid) → last timestamp
        #: Per stream, the (timestamp, signature) of each frame accepted ahead of the clock that the
        #: stream's timestamp has not passed: the same frame again is a replay, but a frame dated
        #: the same tick by another sender is not (a key holder cannot claim the genuine sender's
        #: next ticks).
        self._ahead: dict[tuple[int, int, int], set[tuple[int, bytes]]] = {}
        self.counts = {v.value: 0 for v in Verdict}

    def rekey(
        self, keys: KeySpec, msgid_keys: Mapping[int, bytes | Iterable[bytes]] | None = None
    ) -> None:
        """Use ``keys`` (and ``msgid_keys``) from now on, as the constructor takes them.

        The streams' timestamps are kept, so a frame refused as a replay before is refused after;
        :attr:`accepted_by_key` keeps the counts of the keys still held.

        Raises
        ------
        SigningKeyError
            When no key is given or one is not 32 bytes (the old keys then stay).
        """
        if isinstance(keys, Mapping):
            new = {k: _key_list(v) for k, v in keys.items()}
        else:
            new = {None: _key_list(keys)}
        if not any(new.values()):
            raise SigningKeyError("keys: no key given")
        by_msgid = {int(m): _key_list(v) for m, v in (msgid_keys or {}).items()}
        self._keys, self._msgid_keys = new, by_msgid
        held = {k for ks in (*new.values(), *by_msgid.values()) for k in ks}
        old = getattr(self, "accepted_by_key", {})
        #: Frames accepted (``SIGNED``) per key held, e.g. to tell when a peer signs with a new key.
        self.accepted_by_key: dict[bytes, int] = {k: old.get(k, 0) for k in held}
        #: The key that verified each source system's latest accepted frame (at most 256 entries).
        self.key_of: dict[int, bytes] = {
            s: k for s, k in getattr(self, "key_of", {}).items() if k in held
        }

    def forget(self, sysid: int | None = None) -> None:
        """Forget the streams of ``sysid`` (None: all), so their next frame starts a new stream.

        The documented way back in after a lock-out: a stream whose last timestamp went far
        ahead (a sender whose clock jumped) is otherwise refused until real time catches up.
        A new stream still has to be within the replay window of the clock.
        """
        for stream in [s for s in self.streams if sysid is None or s[1] == sysid]:
            del self.streams[stream]
            self._ahead.pop(stream, None)
        self.newest = max(self.streams.values(), default=0)

    def keys_for(self, sysid: int, msgid: int | None = None) -> tuple[bytes, ...]:
        """The keys that may sign frames from ``sysid`` (of message ``msgid``, when given)."""
        keys = self._keys.get(sysid) or self._keys.get(None, ())
        return keys + self._msgid_keys.get(msgid, ()) if msgid is not None else keys

    def check(self, raw: bytes, sysid: int, compid: int, msgid: int, signed: bool) -> Verdict:
        """Judge one CRC-valid frame ``raw``; updates the stream's timestamp when accepted."""
        verdict = self._check(raw, sysid, compid, msgid, signed)
        self.counts[verdict.value] += 1
        return verdict

    def _check(self, raw: bytes, sysid: int, compid: int, msgid: int, signed: bool) -> Verdict:
        if not signed or len(raw) < SIGNATURE_BLOCK_LEN + 12:
            if self.accept_unsigned or msgid in self.allow_unsigned_msgids:
                return Verdict.UNSIGNED_ACCEPTED
            return Verdict.UNSIGNED
        link_id, timestamp = signature_fields(raw)
        sig, body = raw[-6:], raw[:-6]
        key = next(
            (
                k
                for k in self.keys_for(sysid, msgid)
                if hmac.compare_digest(compute_signature(k, body), sig)
            ),
            None,
        )
        if key is None:
            return Verdict.BAD_SIGNATURE
        now = unix_to_ticks(self.clock()) if self.clock is not None else None
        if self.lead_ticks is not None and now is not None and timestamp > now + self.lead_ticks:
            return Verdict.FUTURE
        stream = (link_id, sysid, compid)
        last = self.streams.get(stream)
        ahead = self._ahead.get(stream)
        if last is not None:
            if timestamp <= last or (ahead is not None and (timestamp, sig) in ahead):
                return Verdict.REPLAY
        else:
            newest = self.newest if now is None else max(self.newest, now)
            if timestamp + self.window_ticks < newest:
                return Verdict.REPLAY
        # One frame moves its stream at most to the clock's now (see the module's docstring).
        moved = timestamp if now is None else min(timestamp, now)
        if moved < timestamp:
            if ahead is None:
                ahead = self._ahead[stream] = set()
            if len(ahead) >= MAX_AHEAD_FRAMES:
                return Verdict.FUTURE
            ahead.add((timestamp, sig))
        if last is None or moved > last:
            self.streams[stream] = last = moved
            if ahead:
                ahead.difference_update([a for a in ahead if a[0] <= last])
            if not ahead:
                self._ahead.pop(stream, None)
        self.newest = max(self.newest, moved)
        self.accepted_by_key[key] += 1
        self.key_of[sysid] = key
        return Verdict.SIGNED


__all__ = [
    "KEY_LEN",
    "MAX_AHEAD_FRAMES",
    "PREVIOUS_SUFFIX",
    "SignatureVerifier",
    "SigningKeyError",
    "Verdict",
    "compute_signature",
    "create_key_file",
    "fingerprint",
    "load_key",
    "load_key_pair",
    "previous_path",
    "retire_key_file",
    "rotate_key_file",
    "signature_fields",
    "ticks_to_unix",
    "unix_to_ticks",
]
