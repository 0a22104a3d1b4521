"""The demo's child processes: started with their logs in the output folder, stopped in reverse
order of start (SIGINT, then SIGKILL after a timeout), checked for an exit of their own with an
error (:class:`gcs.errors.DemoError`, with the tail of its log)."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from contextlib import ExitStack
from pathlib import Path

from gcs.errors import DemoError


class Processes:
    """Child processes, stopped (SIGINT, then SIGKILL) in reverse order of start.

    ``output``: ``"file"`` (stdout and stderr to ``out/<name>.log``), ``"pipe"`` (stdout to a
    pipe the caller reads, stderr to the log) or ``"inherit"`` (this terminal).
    """

    def __init__(self, out: Path) -> None:
        self.out = out
        self.procs: list[tuple[str, subprocess.Popen, object]] = []

    def start(self, name: str, args: list[str], output: str = "file") -> subprocess.Popen:
        # The log stays open until stop() (or kill_all()) closes it; if the start fails, the
        # stack closes it here.
        with ExitStack() as stack:
            log = None
            if output != "inherit":
                log = stack.enter_context(open(self.out / f"{name}.log", "w"))
            stdout = {"file": log, "pipe": subprocess.PIPE, "inherit": None}[output]
            stderr = subprocess.STDOUT if output == "file" else log
            proc = subprocess.Popen(
                args,
                stdout=stdout,
                stderr=stderr,
                stdin=subprocess.DEVNULL,
                text=output == "pipe",
                start_new_session=True,
            )
            stack.pop_all()
        self.procs.append((name, proc, log))
        return proc

    def check(self) -> None:
        for name, proc, _ in self.procs:
            if proc.poll() is not None and proc.returncode not in (
                0,
                -signal.SIGINT,
                -signal.SIGTERM,
            ):
                tail = (
                    (self.out / f"{name}.log").read_text()[-2000:]
                    if (self.out / f"{name}.log").exists()
                    else ""
                )
                raise DemoError(f"{name} exited with {proc.returncode}:\n{tail}")

    def stop(
        self, name: str | None = None, timeout_s: float = 15.0, but: str | None = None
    ) -> None:
        """SIGINT to ``name`` (None: every process but ``but``, all at once, so that the stop takes
        as long as the slowest rather than their sum), then SIGKILL to any still there after
        ``timeout_s``."""
        chosen = [
            (n, proc, log)
            for n, proc, log in reversed(self.procs)
            if (n == name if name is not None else n != but)
        ]
        for _, proc, _ in chosen:
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGINT)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + timeout_s
        for _, proc, log in chosen:
            try:
                proc.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
            if log:
                log.close()

    def stop_all(self) -> None:
        """Every process, one after the other in reverse order of start."""
        for name in dict.fromkeys(n for n, _, _ in reversed(self.procs)):
            self.stop(name)

    def exited(self, *names: str) -> bool:
        """Whether any of the processes ``names`` (those started) has ended."""
        return any(n in names and proc.poll() is not None for n, proc, _ in self.procs)

    def kill_all(self) -> None:
        """SIGKILL to every process still running (an abort: nothing is waited for but their
        end)."""
        for _, proc, log in reversed(self.procs):
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                proc.wait()
            if log:
                log.close()
