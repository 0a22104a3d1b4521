"""Replay a tlog through the fusion: the same frames in the same order give the same states.

The live GCS writes every datagram to its tlog before processing it; feeding the records to a
fresh :class:`~gcs.core.GcsCore` in file order reproduces every fused state it published. The
frames the GCS itself sent (system id 255; the tlog holds both directions) are skipped. A rotated
log (its index, base name or folder; :func:`gcs.records.tlog.tlog_files`) is read file after file,
as one.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

from dialect.messages import GCS_SYSTEM_ID
from dialect.stream import MAGIC_V2

from ..core import Action, CoreConfig, GcsCore, Publish, Soundings
from .tlog import read_tlogs


def source_system(frame: bytes) -> int:
    """The system id in a MAVLink 1 or 2 frame's header."""
    return frame[5] if frame[0] == MAGIC_V2 else frame[3]


#: The default configuration of a replay (one instance, frozen).
_DEFAULT_CONFIG = CoreConfig()


def replay_actions(path: str | Path, config: CoreConfig = _DEFAULT_CONFIG) -> Iterator[Action]:
    """Yield the core's actions from a tlog's frames (or a rotated log's files), in order."""
    core = GcsCore(config)
    core.add_link("replay", datagram=True)
    for t_s, frame in read_tlogs(path):
        if source_system(frame) == GCS_SYSTEM_ID:
            continue  # what the GCS sent (the tlog holds both directions): not input to replay
        yield from core.receive("replay", "tlog", frame, t_s)


def replay_states(path: str | Path, config: CoreConfig = _DEFAULT_CONFIG) -> Iterator[dict]:
    """Yield the state payloads the fusion produces from a tlog (or a rotated log's files), in
    order."""
    for action in replay_actions(path, config):
        if isinstance(action, Publish) and action.what == "state":
            yield action.payload


def replay_soundings(path: str | Path, config: CoreConfig = _DEFAULT_CONFIG) -> Iterator[Soundings]:
    """Yield the boats' depth reports (:class:`~gcs.core.Soundings`) a tlog holds, in order: what
    the live grid was built of (:func:`gcs.survey.rebuild.rebuild_grid`)."""
    for action in replay_actions(path, config):
        if isinstance(action, Soundings):
            yield action
