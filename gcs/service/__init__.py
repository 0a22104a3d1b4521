"""The GCS service: :class:`GcsService` composes the links, the core and the outputs on one loop.

The shell (:mod:`~gcs.service.shell`) only composes; each job is a collaborator of its own
module: :mod:`~gcs.service.links` (oceano radios, the tlog, one fuse per burst),
:mod:`~gcs.service.standard` (MAVSDK links), :mod:`~gcs.service.proxies` (the vehicle proxy),
:mod:`~gcs.service.persistence` (the state DB and its retry), :mod:`~gcs.service.states` (the
states file), :mod:`~gcs.service.publisher` (the bus), :mod:`~gcs.service.words` (narration),
:mod:`~gcs.service.commands` (operator verbs), :mod:`~gcs.service.report` and
:mod:`~gcs.service.stats`.
"""

from __future__ import annotations

from .shell import GcsService

__all__ = ["GcsService"]
