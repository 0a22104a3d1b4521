"""Replay for the web console: a GCS's recorded ``states.jsonl`` played back at a chosen speed.

The GCS's ``states_out`` file holds one JSON object a line, the ``oceano.state/1`` payloads it
published (and raw GNSS and sample records, skipped here). :func:`read_states` reads and checks
them; :func:`play` hands them to a :class:`gcs.web.feed.WebFeed` as if they came from the bus,
paced by their ``t_s`` (simulated or GCS seconds) divided by ``speed``.
"""

from __future__ import annotations

import asyncio
import json
import time
from collections.abc import Callable
from pathlib import Path

from gcs.bus.client import Received
from gcs.bus.keys import vessel_key
from gcs.bus.payloads import SCHEMA_STATE
from gcs.errors import GcsError

from .feed import Message, WebFeed


class ReplayFileError(GcsError, ValueError):
    """A states file that cannot be replayed (names the file and line)."""


def read_states(path: str | Path, fleet: str, max_lines: int = 5_000_000) -> list[tuple[float, Received]]:
    """``(t_s, event)`` of every state record of ``path``, in file order; other schemas are skipped."""
    out: list[tuple[float, Received]] = []
    try:
        with open(path, encoding="utf-8") as f:
            for n, line in enumerate(f, 1):
                if n > max_lines:
                    raise ReplayFileError(f"{path}: more than {max_lines} lines")
                try:
                    record = json.loads(line)
                except ValueError as exc:
                    raise ReplayFileError(f"{path}:{n}: not JSON ({exc})") from None
                if not isinstance(record, dict) or record.get("schema") != SCHEMA_STATE:
                    continue
                t, vid = record.get("t_s"), record.get("vessel", record.get("sysid"))
                if not isinstance(t, (int, float)) or not isinstance(vid, int):
                    raise ReplayFileError(f"{path}:{n}: a state needs numeric t_s and an integer vessel")
                out.append((float(t), Received("replay", vessel_key(fleet, vid, "state"), line.encode(), n)))
    except OSError as exc:
        raise ReplayFileError(f"{path}: {exc.strerror or exc}") from exc
    return out


async def play(records: list[tuple[float, Received]], speed: float, feed: WebFeed,
               publish: Callable[[list[Message]], None], loop_forever: bool = False) -> None:
    """Feed ``records`` to ``feed`` at ``speed`` times their own clock, publishing the messages."""
    if not speed > 0:
        raise ValueError(f"speed={speed!r}: must be > 0")
    while True:
        if not records:
            return
        start_wall, start_t = time.monotonic(), records[0][0]
        for t_s, event in records:
            delay = (t_s - start_t) / speed - (time.monotonic() - start_wall)
            if delay > 0:
                await asyncio.sleep(delay)
            messages, _ = feed.handle(event, time.time())
            publish(messages)
        if not loop_forever:
            return
        feed.view.vessels.clear()  # the stamps restart with the file
