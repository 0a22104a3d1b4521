"""Pseudo-terminal pairs: a serial device that a process serves and another opens with pyserial.

:func:`open_pty` makes a pair with :func:`os.openpty`: the slave (``/dev/pts/N``) is what the GCS
or the boats open as ``serial:/dev/pts/N:BAUD``, exactly as they open a USB radio; the master is
the radio's end (the emulator's, ``oceano link --gcs-side serial-pty``). The slave is put in raw
mode (no echo, no line discipline: bytes pass as they are) and held open by the pair too, so the
master never reads an end of file while nobody has the device open; a reader that opens it later
gets what was written meanwhile, up to the pty's buffer (a few kB on Linux), and a write beyond
that is cut short (:meth:`PtyPair.write` returns what it took). ``link_path`` puts a symlink to
the slave at a stable path, as udev's ``/dev/serial/by-id/...`` does for a USB radio; it goes when
the pair is closed, and with it the device: a reader's next read fails, as on an unplug.
"""

from __future__ import annotations

import contextlib
import os
import tty
from dataclasses import dataclass


@dataclass
class PtyPair:
    """An open pty pair: ``master`` (the radio's end) and the slave's ``device`` path."""

    master: int
    slave: int
    device: str
    link_path: str | None = None

    @property
    def name(self) -> str:
        """What a reader opens: the symlink when there is one, else the device."""
        return self.link_path or self.device

    def read(self, size: int = 65536) -> bytes:
        """What the slave's reader wrote (b'' when nothing is there)."""
        try:
            return os.read(self.master, size)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError:  # EIO: no slave open (never while the pair holds it)
            return b""

    def write(self, data: bytes) -> int:
        """Bytes of ``data`` the pty took (fewer when its buffer is full)."""
        try:
            return os.write(self.master, data)
        except (BlockingIOError, InterruptedError):
            return 0
        except OSError:
            return 0

    def close(self) -> None:
        if self.link_path is not None:
            with contextlib.suppress(OSError):
                os.unlink(self.link_path)
        for fd in (self.master, self.slave):
            with contextlib.suppress(OSError):
                os.close(fd)
        self.master = self.slave = -1


def open_pty(link_path: str | None = None) -> PtyPair:
    """A new pty pair (raw, the master non-blocking), with a symlink at ``link_path`` if given
    (an existing symlink there is replaced; any other file is an error)."""
    master, slave = os.openpty()
    try:
        tty.setraw(slave)
        os.set_blocking(master, False)
        device = os.ttyname(slave)
        if link_path is not None:
            if os.path.islink(link_path):
                os.unlink(link_path)
            os.symlink(device, link_path)
    except OSError:
        os.close(master)
        os.close(slave)
        raise
    return PtyPair(master, slave, device, link_path)


__all__ = ["PtyPair", "open_pty"]
