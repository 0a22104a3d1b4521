"""The service's ``--states-out`` file: one JSON object a line, of what it published and what it
heard.

:class:`StatesWriter` is the one writer of that file (``oceano.state/1`` and ``oceano.path/1``
payloads as published, a stock boat's samples as MAVSDK gave them, ``oceano.sample/1``, and its
receiver's fixes, ``oceano.gnss/1``), read back by the comparisons against truth
(:func:`tests.procs.read_states`, :mod:`gcs.demo.analysis`). Lines are written whole and
flushed at each newline, so a reader following the file never sees half a record.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from contextlib import ExitStack
from typing import Any, TextIO

from ..schemas import SCHEMA_GNSS, SCHEMA_SAMPLE
from ..vessel_id import split, vessel_id


class StatesWriter:
    """Append JSON lines to ``path`` (None: write nothing)."""

    def __init__(self, path: str | None) -> None:
        # The file stays open for the writer's life: the stack is handed to self, close() closes it.
        self._file: TextIO | None = None
        with ExitStack() as stack:
            if path:
                self._file = stack.enter_context(open(path, "a", buffering=1))
            self._closing = stack.pop_all()

    @property
    def enabled(self) -> bool:
        return self._file is not None

    def write(self, record: dict) -> None:
        """One record, one line (compact JSON)."""
        if self._file is not None:
            self._file.write(json.dumps(record, separators=(",", ":")) + "\n")

    def fix(self, vid: int, t_s: float, x_m: float, y_m: float) -> None:
        """A stock boat's receiver fix (GPS_RAW_INT, local ENU m): for the fused-vs-raw check
        only."""
        self.write(
            {
                "schema": SCHEMA_GNSS,
                "vessel": vid,
                "sysid": split(vid)[1],
                "t_s": round(t_s, 3),
                "x_m": round(x_m, 3),
                "y_m": round(y_m, 3),
            }
        )

    def samples(self, network: int, sysid: int, samples: Iterable[Any]) -> None:
        """A stock boat's samples (:class:`dialect.messages.VesselSample`) as they reached the
        core."""
        for smp in samples:
            self.write(
                {
                    "schema": SCHEMA_SAMPLE,
                    "vessel": vessel_id(network, sysid),
                    "sysid": sysid,
                    "t_s": smp.t_s,
                    "x_m": smp.x_m,
                    "y_m": smp.y_m,
                    "valid": int(smp.valid),
                }
            )

    def close(self) -> None:
        self._file = None
        self._closing.close()


__all__ = ["StatesWriter"]
