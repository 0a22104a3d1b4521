"""Real MAVProxy as a child process, driven through its stdin like an operator at the prompt.

:class:`MavproxySession` starts ``mavproxy.py`` (from the test extras) on a master URL, reads
what it prints on a thread and lets a test type commands (:meth:`~MavproxySession.send`) and
wait for what MAVProxy says (:meth:`~MavproxySession.expect`, a regular expression and a wall
time limit: how long a person at the prompt would wait, never a measurement).
"""

from __future__ import annotations

import re
import subprocess
import sys
import threading
import time
from pathlib import Path


class MavproxySession:
    def __init__(
        self,
        master: str,
        cwd: Path,
        target_system: int = 1,
        modules: str = "wp,rally,fence,param,arm,mode,cmdlong,misc,ftp",
    ) -> None:
        exe = Path(sys.executable).with_name("mavproxy.py")
        self.proc = subprocess.Popen(
            [
                sys.executable,
                str(exe),
                f"--master={master}",
                f"--target-system={target_system}",
                f"--default-modules={modules}",
                f"--state-basedir={cwd}",
                "--nowait",
            ],
            cwd=cwd,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
        )
        self.lines: list[str] = []
        self._seen = 0
        self._lock = threading.Lock()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            with self._lock:
                self.lines.append(line.rstrip("\n"))

    def send(self, command: str) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def expect(self, pattern: str, timeout_s: float = 20.0) -> re.Match:
        """The first line after the last match that matches ``pattern``; AssertionError after
        ``timeout_s``."""
        rx = re.compile(pattern)
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            with self._lock:
                lines = self.lines[self._seen :]
            for k, line in enumerate(lines):
                m = rx.search(line)
                if m:
                    self._seen += k + 1
                    return m
            time.sleep(0.05)
        tail = "\n".join(self.lines[-40:])
        raise AssertionError(
            f"MAVProxy never printed /{pattern}/ in {timeout_s:g} s; last lines:\n{tail}"
        )

    def text(self) -> str:
        with self._lock:
            return "\n".join(self.lines)

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                assert self.proc.stdin is not None
                self.proc.stdin.close()  # end of input: MAVProxy stops
                self.proc.wait(timeout=5)
            except (OSError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait(timeout=5)
        self._reader.join(timeout=5)
        if self.proc.stdout is not None:
            self.proc.stdout.close()
