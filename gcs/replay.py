"""Replay a tlog through the fusion: the same frames in the same order give the same states.

The live GCS writes every datagram to its tlog before processing it; feeding the records to a
fresh :class:`~gcs.core.GcsCore` in file order reproduces every fused state it published.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

from .core import CoreConfig, GcsCore, Publish
from .tlog import read_tlog


def replay_states(path: str | Path, config: CoreConfig = CoreConfig()) -> Iterator[dict]:
    """Yield the state payloads the fusion produces from a tlog, in order."""
    core = GcsCore(config)
    core.add_link("replay", datagram=True)
    for t_s, frame in read_tlog(path):
        for action in core.receive("replay", "tlog", frame, t_s):
            if isinstance(action, Publish) and action.what == "state":
                yield action.payload
