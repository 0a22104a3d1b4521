"""The survey desk's plans in a process of their own: the planner's CPU off the loop and its GIL.

Planning a 64-boat survey (:meth:`gcs.survey.plan_job.PlanJob.run`) takes 0.35-0.41 s of CPU, on
a loaded machine up to 0.96 s (``benchmarks/gcs.py --in-process``): inline, every frame of the
second a fleet is found waits behind it. A worker *thread* was tried and was worse (the planner
holds the GIL that the loop gives up at every socket call: :mod:`gcs.survey.shell`), so the
jobs go to a child Python (:class:`PlanProcess`), which has a GIL of its own and a core of its
own where the machine has two.

The desk hands a job over through its :attr:`~gcs.survey.desk.SurveyDesk.runner` hook
(:meth:`PlanProcess.submit`) and returns at once; the job is pickled onto the child's stdin (one
job in flight: a job asked while another plans waits here, so a write never blocks on a busy
child), and :meth:`PlanProcess.poll`, a step of the service's loop, reads what has come back
without blocking (a non-blocking pipe: one ``read`` a step while a job is out, nothing
otherwise) and gives the plan to :meth:`~gcs.survey.desk.SurveyDesk.plan_done` on the loop, which
books it if the survey's book has not moved meanwhile. The wire is a frame a message: 8 bytes of
length (big endian), then a pickle (the child is this GCS's own code, started by it: nothing
else writes to these pipes).

The child is started with the service when a survey is configured (``eager``: its imports,
~1 s of CPU on the other core, paid while the GCS starts, before the fleet is found), else at the
first job. It holds nothing worth keeping: :meth:`PlanProcess.close` closes its stdin and kills
it if it has not ended within 0.2 s (still importing, or planning a job nobody will book). A
child that cannot be started or dies leaves the plans to the loop, inline as before
(``plans_inline`` in :attr:`stats`, logged once): a survey never waits on a planner that is gone.
"""

from __future__ import annotations

import logging
import os
import pickle
import struct
import subprocess
import sys
from collections import deque
from collections.abc import Callable
from typing import Any

from ..errors import SurveyError

log = logging.getLogger("oceano.gcs.plans")

_HEADER = struct.Struct(">Q")
#: The child's program: this GCS's import path, then :func:`serve` on stdin/stdout.
_BOOT = "import sys; sys.path[:0] = {path!r}; from gcs.service.plans import serve; serve()"


def _frame(obj: Any) -> bytes:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    return _HEADER.pack(len(data)) + data


def serve() -> None:
    """The child's loop: a job in (stdin), ``("plan", SurveyPlan | None)`` or ``("error", text)``
    out (stdout), until stdin closes. The planner's modules are imported before the first job."""
    import shapely

    import planner.survey_alloc  # noqa: F401  (imported now: the first job pays no import)

    src, out = sys.stdin.buffer, sys.stdout.buffer
    while True:
        head = src.read(_HEADER.size)
        if len(head) < _HEADER.size:
            return  # the GCS closed the pipe: done
        job = pickle.loads(src.read(_HEADER.unpack(head)[0]))
        try:
            if job.lines is not None:
                shapely.prepare(job.sea)  # a pickle carries no prepared geometry
            reply: tuple[str, Any] = ("plan", job.run())
        except SurveyError as exc:
            reply = ("error", str(exc))
        except Exception as exc:  # a planner bug: said to the GCS, the child goes on
            reply = ("error", f"survey {job.survey_id}: planner failed: {exc!r}")
        out.write(_frame(reply))
        out.flush()


def _no_desk(job: Any, plan: Any, error: Any, now_s: float) -> list:
    return []


class PlanProcess:
    """Plans :class:`~gcs.survey.plan_job.PlanJob` in a child process (module docstring).

    ``desk`` is a :class:`~gcs.survey.desk.SurveyDesk` (or None): this becomes its ``runner``,
    and what comes back goes to its ``plan_done`` (the actions returned by :meth:`poll`);
    ``clock`` is the service's (s); ``eager``: start the child now."""

    def __init__(self, desk: Any, clock: Callable[[], float], eager: bool = False) -> None:
        if desk is not None:
            desk.runner = self.submit
        self._done: Callable[..., list] = desk.plan_done if desk is not None else _no_desk
        self._clock = clock
        self._proc: subprocess.Popen[bytes] | None = None
        self._dead = False
        self._queue: deque[Any] = deque()  # jobs asked, the first one out at the child
        self._out = False  # the first of _queue is at the child
        self._buf = bytearray()
        self._ready: list = []  # actions of plans run inline at submit, for the next poll
        self.stats = {"plans_out": 0, "plans_back": 0, "plans_inline": 0, "job_bytes": 0}
        if eager:
            self.start()

    def start(self) -> None:
        """Start the child now (idempotent); a failure leaves the plans inline."""
        if self._proc is not None or self._dead:
            return
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-c", _BOOT.format(path=list(sys.path))],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                close_fds=True,
            )
        except OSError as exc:
            self._gone(f"cannot start the planner process: {exc}")
            return
        assert self._proc.stdout is not None
        os.set_blocking(self._proc.stdout.fileno(), False)

    def submit(self, job: Any) -> None:
        """The desk's runner: plan ``job`` in the child (back through :meth:`poll`)."""
        self._queue.append(job)
        self.start()
        self._send()

    def poll(self, now_s: float) -> list:
        """What came back since the last step, handed to the desk: its core actions."""
        actions, self._ready = self._ready, []
        if not self._out or self._proc is None:
            return actions
        assert self._proc.stdout is not None
        try:
            while chunk := os.read(self._proc.stdout.fileno(), 1 << 20):
                self._buf += chunk
            self._gone("the planner process ended")  # b"": EOF
            return actions + self._drain_inline(now_s)
        except BlockingIOError:
            pass  # nothing more for now
        while len(self._buf) >= _HEADER.size:
            n = _HEADER.unpack_from(self._buf)[0]
            if len(self._buf) < _HEADER.size + n:
                break
            kind, value = pickle.loads(self._buf[_HEADER.size : _HEADER.size + n])
            del self._buf[: _HEADER.size + n]
            job, self._out = self._queue.popleft(), False
            self.stats["plans_back"] += 1
            if kind == "plan":
                actions += self._done(job, value, None, now_s)
            else:
                actions += self._done(job, None, SurveyError(value), now_s)
            self._send()
        return actions

    def close(self) -> None:
        """Stop the child (stdin closed: it ends; killed if it has not within 0.2 s)."""
        proc, self._proc = self._proc, None
        if proc is None:
            return
        for f in (proc.stdin, proc.stdout):
            if f is not None:
                try:
                    f.close()
                except OSError:  # a child already gone: what was buffered for it is moot
                    pass
        try:
            proc.wait(timeout=0.2)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()

    # ------------------------------------------------------------------ inside
    def _send(self) -> None:
        if self._out or not self._queue:
            return
        if self._proc is None:  # no child (it could not start, or died): on the loop
            self._ready += self._drain_inline(self._clock())
            return
        data = _frame(self._queue[0])
        assert self._proc.stdin is not None
        try:
            self._proc.stdin.write(data)
            self._proc.stdin.flush()
        except (BrokenPipeError, OSError) as exc:
            self._gone(f"the planner process ended: {exc}")
            self._ready += self._drain_inline(self._clock())
            return
        self._out = True
        self.stats["plans_out"] += 1
        self.stats["job_bytes"] += len(data)

    def _drain_inline(self, now_s: float) -> list:
        actions: list = []
        while self._queue:
            job = self._queue.popleft()
            self.stats["plans_inline"] += 1
            try:
                actions += self._done(job, job.run(), None, now_s)
            except SurveyError as exc:
                actions += self._done(job, None, exc, now_s)
        self._out = False
        return actions

    def _gone(self, why: str) -> None:
        if not self._dead:
            log.warning("%s: survey plans are made on the GCS loop from now on", why)
        self._dead = True
        if self._proc is not None:
            self.close()
        self._buf.clear()


__all__ = ["PlanProcess", "serve"]
