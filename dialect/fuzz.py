"""Fuzz cases for the sans-IO parsers: random bytes, mutated and truncated frames, every id.

Shared by the test suite (100 000 cases) and ``benchmarks/fuzz.py`` (a million or more). Each
case is a byte string plus the frames that are known to be inside it intact (a good frame
appended after the garbage), so a harness can check that bad input never raises, that every
byte is accounted for, and that the good frame behind the garbage is still decoded.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from ._generated import oceano as mav
from .messages import VesselSample
from .stream import Encoder

_IDS = np.array(sorted(mav.mavlink_map))


def _valid_frames(rng: np.random.Generator, n: int) -> list[bytes]:
    enc = Encoder(7, 1)
    out = []
    for k in range(n):
        if k % 2:
            out.append(
                enc.encode(
                    VesselSample.from_values(
                        int(rng.integers(0, 2**32)),
                        [
                            *rng.uniform(-100, 100, 2),
                            *rng.uniform(-20, 20, 4),
                            float(rng.uniform(-3, 3)),
                            float(rng.uniform(-1, 1)),
                        ],
                        int(rng.integers(0, 256)),
                    )
                )
            )
        else:
            out.append(enc.encode(mav.MAVLink_heartbeat_message(11, 3, 0, 4, 3, 3)))
    return out


def _random_id_frame(rng: np.random.Generator, seq: int) -> bytes:
    """A frame of a random known id with a random payload and a correct checksum."""
    msgid = int(rng.choice(_IDS))
    cls = mav.mavlink_map[msgid]
    length = int(rng.integers(0, cls.unpacker.size + 1))
    payload = rng.integers(0, 256, length, dtype=np.uint8).tobytes()
    header = bytes(
        [0xFD, length, 0, 0, seq & 0xFF, 9, 1, msgid & 0xFF, msgid >> 8 & 0xFF, msgid >> 16]
    )
    crc: int = mav.x25crc(header[1:] + payload + bytes([cls.crc_extra])).crc
    return header + payload + crc.to_bytes(2, "little")


def cases(n: int, seed: int = 0) -> Iterator[tuple[bytes, bytes]]:
    """``n`` cases of ``(data, good_tail)``: ``data`` ends with the intact frame ``good_tail``."""
    rng = np.random.default_rng(seed)
    pool = _valid_frames(rng, 64)
    tail_enc = Encoder(42, 1)
    for i in range(n):
        kind = i % 5
        base = pool[int(rng.integers(len(pool)))]
        if kind == 0:  # random bytes, with start markers sprinkled in
            data = bytearray(
                rng.integers(0, 256, int(rng.integers(0, 120)), dtype=np.uint8).tobytes()
            )
            for _ in range(int(rng.integers(0, 4))):
                if data:
                    data[int(rng.integers(len(data)))] = 0xFD
        elif kind == 1:  # a valid frame with bit flips
            data = bytearray(base)
            for _ in range(int(rng.integers(1, 4))):
                j = int(rng.integers(len(data)))
                data[j] ^= 1 << int(rng.integers(8))
        elif kind == 2:  # truncated
            data = bytearray(base[: int(rng.integers(1, len(base)))])
        elif kind == 3:  # wrong length byte
            data = bytearray(base)
            data[1] = int(rng.integers(0, 256))
        else:  # a random id with a random payload, checksum right (decoders must cope)
            data = bytearray(_random_id_frame(rng, i))
        tail = tail_enc.encode(mav.MAVLink_heartbeat_message(11, 3, 0, 4, 3, 3))
        yield bytes(data) + tail, tail
