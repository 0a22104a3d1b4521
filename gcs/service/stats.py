"""The service's own counters, and the rule for an exception it survives: counted always, logged
once.

One bad input or one bug never stops the GCS: the loop's steps, the receive path and the
commands catch what they raise, and :meth:`ServiceStats.fault` counts it by place and kind
(``"tick:KeyError"``), with its traceback logged the first time only, so a fault that repeats at
the sample rate fills no disk. ``oceano command status`` shows the counts.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

log = logging.getLogger("oceano.gcs")


@dataclass
class ServiceStats:
    datagrams: int = 0
    published: dict[str, int] = field(default_factory=lambda: {"state": 0, "path": 0, "link": 0})
    commands: int = 0
    command_errors: int = 0
    notices: int = 0
    publish_errors: int = 0
    #: Link reports not put: their vessel's token and publisher were still to declare.
    links_deferred: int = 0
    #: Exceptions the loop caught and survived, by where and kind ("tick:KeyError", ...).
    faults: dict[str, int] = field(default_factory=dict)

    def fault(self, where: str, exc: BaseException) -> None:
        """Count an exception the service survived; log its traceback once per place and kind."""
        kind = f"{where}:{type(exc).__name__}"
        n = self.faults.get(kind, 0)
        self.faults[kind] = n + 1
        if n == 0:
            log.error("%s failed (logged once, counted as %r): %s", where, kind, exc, exc_info=exc)


__all__ = ["ServiceStats"]
