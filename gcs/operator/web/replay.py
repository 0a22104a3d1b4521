"""Replay for the web console: a GCS's recorded ``states.jsonl`` played back at a chosen speed.

The GCS's ``states_out`` file holds one JSON object a line, the ``oceano.state/1`` and
``oceano.path/1`` payloads it published (and raw GNSS and sample records, skipped here).
:func:`read_states` reads and checks them; :func:`play` hands them to a
:class:`gcs.operator.web.feed.WebFeed` as if they came from the bus, paced by their ``t_s``
(simulated or GCS seconds) divided by ``speed``. A tlog (:func:`read_tlog_states`) is played as the
states the fusion makes from it again (no paths).
"""

from __future__ import annotations

import asyncio
import json
import time
from collections.abc import Callable
from pathlib import Path

from gcs.bus.client import Received
from gcs.bus.errors import BusKeyError
from gcs.bus.keys import vessel_key
from gcs.errors import GcsError
from gcs.schemas import SCHEMAS

from .feed import Message, WebFeed


class ReplayFileError(GcsError, ValueError):
    """A states file that cannot be replayed (names the file and line)."""


def read_tlog_states(path: str | Path, fleet: str) -> list[tuple[float, Received]]:
    """``(t_s, event)`` of the states the fusion makes again from a GCS's tlog
    (:func:`gcs.records.replay.replay_states`)."""
    from gcs.records.replay import replay_states

    out = []
    try:
        for n, state in enumerate(replay_states(path), 1):
            out.append(
                (
                    float(state["t_s"]),
                    Received(
                        "replay",
                        vessel_key(fleet, state["vessel"], "state"),
                        json.dumps(state).encode(),
                        n,
                    ),
                )
            )
    except OSError as exc:
        raise ReplayFileError(f"{path}: {exc.strerror or exc}") from exc
    except (
        ValueError
    ) as exc:  # TlogError: a record that is not a frame, or no such log (it names the file)
        text = str(exc)
        raise ReplayFileError(text if str(path) in text else f"{path}: {text}") from exc
    return out


def read_states(
    path: str | Path, fleet: str, max_lines: int = 5_000_000
) -> list[tuple[float, Received]]:
    """``(t_s, event)`` of every state, path or link record of ``path``, in file order.

    Other records (raw GNSS, samples) are skipped; a record without ``t_s`` (a path) takes the
    time of the record before it (or of the first state, before any). Raises
    :class:`ReplayFileError` naming the file and line.
    """
    kinds = {schema: kind for kind, schema in SCHEMAS.items()}
    out: list[tuple[float | None, Received]] = []
    t_last: float | None = None
    try:
        with open(path, encoding="utf-8") as f:
            for n, line in enumerate(f, 1):
                if n > max_lines:
                    raise ReplayFileError(f"{path}: more than {max_lines} lines")
                try:
                    record = json.loads(line)
                except ValueError as exc:
                    raise ReplayFileError(f"{path}:{n}: not JSON ({exc})") from None
                kind = kinds.get(record.get("schema")) if isinstance(record, dict) else None
                if kind is None:
                    continue
                t, vid = record.get("t_s", t_last), record.get("vessel", record.get("sysid"))
                timed = t is not None or kind != "state"
                if (
                    not (timed and isinstance(vid, int) and not isinstance(vid, bool))
                    or isinstance(t, bool)
                    or not isinstance(t, (int, float, type(None)))
                ):
                    raise ReplayFileError(
                        f"{path}:{n}: a {kind} record needs an integer vessel "
                        "(and a state, a numeric t_s)"
                    )
                t_last = None if t is None else float(t)
                try:
                    key = vessel_key(fleet, vid, kind)
                except BusKeyError as exc:
                    raise ReplayFileError(f"{path}:{n}: {exc}") from None
                out.append((t_last, Received("replay", key, line.encode(), n)))
    except OSError as exc:
        raise ReplayFileError(f"{path}: {exc.strerror or exc}") from exc
    # Records before the first state (the first paths) play at its time.
    first = next((t for t, _ in out if t is not None), 0.0)
    return [(first if t is None else t, event) for t, event in out]


async def play(
    records: list[tuple[float, Received]],
    speed: float,
    feed: WebFeed,
    publish: Callable[[list[Message]], None],
    loop_forever: bool = False,
) -> None:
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
