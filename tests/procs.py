"""Helpers for tests that run ``oceano`` processes: ports nobody else draws, a process that always
stops, and one deadline loop (:func:`wait_until`) for every wait on another process."""

from __future__ import annotations

import contextlib
import fcntl
import itertools
import os
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PY = [sys.executable, "-m", "gcs.cli"]

#: The ports the tests hand out: below the kernel's ephemeral range (32768-60999 on Linux), so no
#: socket bound to port 0 anywhere on the machine is given one of them between the test's choice
#: and the process's bind; a lock file per port keeps two xdist workers from choosing the same one.
PORT_RANGE = range(20000, 32000)
_LOCK_DIR = Path(tempfile.gettempdir()) / "oceano-test-ports"
_held: dict[int, object] = {}  # port -> its open, locked file, held until this process ends
_START = (os.getpid() * 97) % len(PORT_RANGE)  # workers start apart: seldom the same lock
_next = itertools.cycle(itertools.chain(PORT_RANGE[_START:], PORT_RANGE[:_START]))


def _bindable(port: int) -> bool:
    for kind in (socket.SOCK_DGRAM, socket.SOCK_STREAM):
        with socket.socket(socket.AF_INET, kind) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                return False
    return True


def free_port() -> int:
    """A port in :data:`PORT_RANGE` free for UDP and TCP on 127.0.0.1, and this process's alone
    across the test workers (its lock file stays locked until the worker exits)."""
    _LOCK_DIR.mkdir(exist_ok=True)
    for _ in range(len(PORT_RANGE)):
        port = next(_next)
        if port in _held:
            continue
        # The lock file is closed here unless the port is taken: then it is held (pop_all) until
        # this process ends.
        with contextlib.ExitStack() as opened:
            lock = opened.enter_context(open(_LOCK_DIR / f"{port}.lock", "w"))
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                continue
            if _bindable(port):
                _held[port] = lock
                opened.pop_all()
                return port
    raise RuntimeError(f"no free port in {PORT_RANGE}")


free_udp_port = free_tcp_port = free_port


def leg_mission(*points_m: tuple[float, float], name: str | None = None) -> str:
    """A mission file (TOML) through ``points_m`` (local ENU, m) from the fleet's default origin."""
    lines = ([f'name = "{name}"'] if name else []) + [
        "[origin]",
        "lat_deg = 57.0525",
        "lon_deg = 9.9270",
    ]
    for x, y in points_m:
        lines += ["[[waypoint]]", f"x_m = {x!r}", f"y_m = {y!r}"]
    return "\n".join(lines) + "\n"


@contextlib.contextmanager
def oceano_process(
    *args: str, log: Path | None = None, err: Path | None = None
) -> Iterator[subprocess.Popen]:
    """``python -m gcs.cli ARGS``, output to ``log`` (or text pipes), its stderr to ``err`` if given
    (else with the output); terminated (then killed) on exit, whatever happened."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    # The log files are the child's once it runs: this process closes its copies at once.
    with contextlib.ExitStack() as files:
        out = files.enter_context(open(log, "w")) if log is not None else subprocess.PIPE
        errs = (
            files.enter_context(open(err, "w"))
            if err is not None
            else subprocess.STDOUT
            if log is not None
            else subprocess.PIPE
        )
        proc = subprocess.Popen(
            [sys.executable, "-m", "gcs.cli", *args],
            cwd=REPO,
            env=env,
            stdout=out,
            stderr=errs,
            text=True,
        )
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10)
        for stream in (proc.stdout, proc.stderr):
            if stream is not None:
                stream.close()


class ProcessGroup:
    """Oceano processes started one by one as a test goes, every one stopped as
    :func:`oceano_process` stops it by :meth:`stop` (or the end of a ``with`` block), whatever
    happened: the one cleanup of the tests that run several processes."""

    def __init__(self) -> None:
        self._stack = contextlib.ExitStack()

    def start(
        self, *args: str, log: Path | None = None, err: Path | None = None
    ) -> subprocess.Popen:
        return self._stack.enter_context(oceano_process(*args, log=log, err=err))

    def stop(self) -> None:
        self._stack.close()

    def __enter__(self) -> ProcessGroup:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def read_states(path: Path) -> list[dict]:
    """The fused states (``oceano.state/1``) a GCS's ``--states-out`` file holds so far: a line a
    kill cut short, or one being written, is skipped; no file yet is no state."""
    import json

    out = []
    for line in path.read_text().splitlines() if path.exists() else []:
        try:
            p = json.loads(line)
        except json.JSONDecodeError:
            continue
        if p.get("schema") == "oceano.state/1":
            out.append(p)
    return out


def wait_until(pred, what: str, procs=(), timeout_s: float = 120.0):
    """``pred()``'s first true value, polled every 0.1 s; fails if one of ``procs`` exits or time
    runs out."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        for p in procs:
            assert p.poll() is None, (
                f"{p.args[3]} exited with {p.returncode} while waiting for {what}"
            )
        value = pred()
        if value:
            return value
        time.sleep(0.1)  # polling a condition, not waiting for time to pass
    raise AssertionError(f"timed out waiting for {what}")


def router_up(endpoint: str, procs=(), timeout_s: float = 120.0) -> None:
    """Wait until the zenoh router at ``endpoint`` (``tcp/HOST:PORT``, a GCS's ``--zenoh-listen``)
    takes TCP connections. A console or web server started beside a GCS that is still importing
    would give up after its ``--wait`` (5 s) on a loaded machine; started after this, it never
    races the GCS's start."""
    host, port = endpoint.split("/", 1)[1].rsplit(":", 1)

    def accepts() -> bool:
        try:
            with socket.create_connection((host, int(port)), timeout=0.5):
                return True
        except OSError:
            return False

    wait_until(accepts, f"the router at {endpoint}", procs, timeout_s)


def nth_frame(n: int, msgid: int):
    """A predicate over frames that holds at the ``n``-th frame of ``msgid`` it is shown: to
    collect a boat's frames up to its ``n``-th HEARTBEAT (a count of its clock's beats) rather
    than for a wall-clock window."""
    seen = 0

    def pred(frame) -> bool:
        nonlocal seen
        seen += frame.msgid == msgid
        return seen >= n

    return pred


async def wait_until_async(pred, what: str, timeout_s: float = 30.0):
    """:func:`wait_until` inside an event loop: ``pred()``'s first true value, polled every 0.02 s
    while the loop runs the code under test."""
    import asyncio

    end = time.monotonic() + timeout_s
    while not (value := pred()):
        if time.monotonic() >= end:
            raise AssertionError(f"timed out waiting for {what}")
        await asyncio.sleep(0.02)  # polling a condition, and letting the service run
    return value


def sim_process(*args: str) -> contextlib.AbstractContextManager[subprocess.Popen]:
    """``python -m gcs.cli sim ARGS`` with its output on pipes; stopped on exit, whatever
    happened."""
    return oceano_process("sim", *args)


@contextlib.contextmanager
def mavlink_listener() -> Iterator[tuple[int, dict]]:
    """A plain pymavlink client (the generated dialect, no mavutil) on a free UDP port.

    Yields ``(port, seen)``; ``seen`` maps each source system id to the messages it sent, filled
    by a thread that stops, with the socket closed, when the block ends.
    """
    import threading

    import dialect as mav

    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.2)
    seen: dict[int, list] = {}
    stop = threading.Event()

    def listen() -> None:
        m = mav.MAVLink(None)
        m.robust_parsing = True
        while not stop.is_set():
            try:
                data = sock.recv(2048)
            except OSError:
                continue
            for msg in m.parse_buffer(data) or []:
                seen.setdefault(msg.get_srcSystem(), []).append(msg)

    reader = threading.Thread(target=listen)
    reader.start()
    try:
        yield sock.getsockname()[1], seen
    finally:
        stop.set()
        reader.join()
        sock.close()


async def first_value(agen, predicate=lambda v: True, timeout_s: float = 20.0):
    """The first value of an async generator (a MAVSDK subscription) that ``predicate`` takes,
    within ``timeout_s`` (asyncio.TimeoutError otherwise); the generator is closed after."""
    import asyncio

    async def pick():
        async for value in agen:
            if predicate(value):
                return value

    try:
        return await asyncio.wait_for(pick(), timeout_s)
    finally:
        await agen.aclose()


def west_of_the_survey_area(path: Path, share: float = 0.5) -> Path:
    """Write to ``path`` the bundled Limfjord survey area cut to its western ``share`` (by
    longitude: the part nearest the boats' start), with its water and exclusion zones: a survey
    of the same water in fewer lines, for the demo's e2e tests (``DemoConfig.area``)."""
    import json

    from shapely.geometry import box, mapping, shape

    from planner.survey_io import resolve_area

    src = resolve_area("limfjord")
    doc = json.loads(src.read_text())
    area = next(f for f in doc["features"] if f["properties"].get("role") == "area")
    poly = shape(area["geometry"])
    w, s, e, n = poly.bounds
    area["geometry"] = mapping(poly.intersection(box(w, s, w + share * (e - w), n)))
    doc["water_file"] = str(src.parent / doc["water_file"])
    path.write_text(json.dumps(doc))
    return path


def pty_devices(log: Path) -> dict | None:
    """The device names ``oceano link --json`` printed to ``log`` (its first JSON line naming the
    radio: ``gcs_side``, ``boats_side``, ``started_unix``...), or None before it has."""
    import json

    for line in log.read_text().splitlines() if log.exists() else []:
        if line.startswith("{") and '"radio"' in line:
            return json.loads(line)
    return None
