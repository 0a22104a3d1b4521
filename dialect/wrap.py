"""Counters that wrap on the wire: serial-number arithmetic (RFC 1982) and boot-clock unwrapping.

Every counter a vessel or the GCS sends in a fixed width comes back to its start: ``time_boot_ms``
(uint32 milliseconds: 49.7 days), the MAVLink sequence number (uint8), path and plan ids (uint16,
1..65535, 0 meaning "none"). A receiver that compares two of them with ``<`` reads the step over the
top as a step back (a restart, a stale id, 255 lost frames). This module is the one place that
compares them the right way:

- :func:`serial_delta` is the signed step from one value to the next modulo the counter's range,
  in ``[-range // 2, range - range // 2)``: 255 -> 0 of a uint8 is +1, not -255.
- :func:`next_id` steps an id in ``1..top``: the id after ``top`` is 1.
- :func:`unwrap_boot_ms` turns a vessel's ``time_boot_ms`` into a clock that keeps counting past
  2**32 ms, and still tells a reboot (the clock going back far, from anywhere) from a wrap (from
  within :data:`BOOT_WRAP_WINDOW_MS` of the top to within it of zero).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

UINT8_RANGE = 1 << 8
UINT32_RANGE = 1 << 32
MAX_ID = 65535  # path and plan ids: the wire's uint16, 0 excluded ("no path", "no plan")

#: A step from within this of the top of ``time_boot_ms`` to within this of zero is a wrap (ms):
#: 10 minutes, far more than any silence the estimate survives (``Fusion.max_gap_s``), far less
#: than the 49.7 days a boat must have run to be there; any other step back is a reboot.
BOOT_WRAP_WINDOW_MS = 600_000
#: A boot clock that goes back by more than this (ms), not over the wrap, is a reboot; less is a
#: late (reordered) sample.
BOOT_BACK_MS = 10_000


def serial_delta(new: int, old: int, modulus: int) -> int:
    """The signed step ``new - old`` of a counter that wraps at ``modulus`` (RFC 1982).

    In ``[-(modulus // 2), modulus - modulus // 2)``: half the range ahead reads as newer, the
    other half as older (a uint8 step of exactly 128 reads as back).
    """
    half = modulus // 2
    return (new - old + half) % modulus - half


def next_id(current: int, top: int = MAX_ID) -> int:
    """The id after ``current`` in ``1..top`` (after ``top`` comes 1: 0 is never an id)."""
    return current % top + 1


class BootTimes(NamedTuple):
    """What :func:`unwrap_boot_ms` makes of a run of ``time_boot_ms`` values."""

    times_ms: list[int]  # unwrapped, one per value
    last_ms: int  # the latest unwrapped time (ms), to give with the next run
    rebooted: bool  # the clock went back (the vessel restarted): the times count from its new boot


def unwrap_boot_ms(
    raw_ms: Sequence[int],
    last_ms: int,
    window_ms: int = BOOT_WRAP_WINDOW_MS,
    back_ms: int = BOOT_BACK_MS,
) -> BootTimes:
    """A vessel's ``time_boot_ms`` values, in order, on a clock that counts on past 2**32 ms.

    Parameters
    ----------
    raw_ms : sequence of int
        ``time_boot_ms`` as received (uint32 ms), in the order the vessel sent them.
    last_ms : int
        The unwrapped time (ms) of the vessel's latest sample before these (negative: none yet).
    window_ms : int
        A step from within this of 2**32 to within this of zero is a wrap.
    back_ms : int
        Going back further than this (not over the wrap) is a reboot.

    Returns
    -------
    BootTimes
        The times ``raw + k * 2**32`` with ``k`` the wraps since the vessel booted (as far as this
        receiver has followed it; after a reboot, the raw times again), the latest of them, and
        whether the clock went back by more than ``back_ms``.
    """
    out: list[int] = []
    rebooted = False
    for raw in raw_ms:
        t, went_back = raw, False
        if last_ms >= 0:
            base, last_raw = divmod(last_ms, UINT32_RANGE)
            if last_raw >= UINT32_RANGE - window_ms and raw < window_ms:
                base += 1  # over the top: a wrap, not a reboot
            elif base and last_raw < window_ms and raw >= UINT32_RANGE - window_ms:
                base -= 1  # a late sample from just before the wrap
            t = base * UINT32_RANGE + raw
            if t + back_ms < last_ms:
                went_back, t = True, raw  # the clock started again: count from this boot
        rebooted |= went_back
        last_ms = t if went_back else max(last_ms, t)
        out.append(t)
    return BootTimes(out, last_ms, rebooted)
