"""SIGTERM to ``oceano demo`` (a service manager's stop, ``kill PID``) ends it as Ctrl-C does: every
process it started is stopped, the summary is written and says so, and every port is free again."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import time
from pathlib import Path

import pytest

from tests.procs import PY, REPO, free_tcp_port, wait_until

pytestmark = pytest.mark.e2e
#: The demo's children must all be gone this long after the SIGTERM (s): each stops on SIGINT in
#: well under a second when idle; the margin is for a loaded machine.
CHILDREN_GONE_S = 10.0


def _children(pid: int) -> dict[int, list[str]]:
    """The live processes whose parent is ``pid``: their command lines (from /proc)."""
    out = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            state = stat.rsplit(")", 1)[1].split()[0]
            if ppid == pid and state != "Z":
                out[int(entry.name)] = (entry / "cmdline").read_text().split("\0")
        except (OSError, ValueError, IndexError):
            continue  # it ended while we looked
    return out


def _alive(pid: int, args: list[str]) -> bool:
    """Whether ``pid`` still runs as the process it was (``args``), whoever its parent is now."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        return state != "Z" and Path(f"/proc/{pid}/cmdline").read_text().split("\0") == args
    except (OSError, IndexError):
        return False


def _ports(cmdlines: list[list[str]]) -> set[tuple[str, int]]:
    """The ports the children listen on, as their command lines (and the GCS's config) name them."""
    found: set[tuple[str, int]] = set()
    for args in cmdlines:
        text = " ".join(args)
        found |= {("udp", int(p)) for p in re.findall(r"udpin:127\.0\.0\.1:(\d+)", text)}
        found |= {("tcp", int(p)) for p in re.findall(r"--listen 127\.0\.0\.1:(\d+)", text)}
        for i, a in enumerate(args[:-1]):
            if a == "--config":
                config = Path(args[i + 1]).read_text()
                found |= {("udp", int(p)) for p in re.findall(r"udpin:127\.0\.0\.1:(\d+)", config)}
    return found


def _free(kind: str, port: int) -> bool:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM if kind == "udp" else socket.SOCK_STREAM)
    try:
        if kind == "tcp":
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind(("127.0.0.1", port))
        return True
    except OSError:
        return False
    finally:
        s.close()


def test_sigterm_stops_every_child_writes_the_summary_and_frees_the_ports(tmp_path: Path) -> None:
    out, zport, wport = tmp_path / "out", free_tcp_port(), free_tcp_port()
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    demo = subprocess.Popen(
        PY
        + [
            "demo",
            "--boats",
            "1",
            "--speed",
            "10",
            "--consoles",
            "1",
            "--out",
            str(out),
            "--zenoh-port",
            str(zport),
            "--web-port",
            str(wport),
            "--json",
        ],
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        stdin=subprocess.DEVNULL,
    )
    children: dict[int, list[str]] = {}
    try:
        # running: its five children up and the GCS publishing the boat's states
        wait_until(
            lambda: (
                len(_children(demo.pid)) == 5
                and (out / "states.jsonl").exists()
                and (out / "states.jsonl").stat().st_size > 0
            ),
            "the demo's five children and a state",
            [demo],
        )
        children = _children(demo.pid)
        names = sorted(args[3] for args in children.values())
        ports = _ports(list(children.values())) | {("tcp", zport)}
        # in use while it runs (the web console binds its port only once it has reached the fleet's
        # Zenoh router, which may come after the first state on a loaded machine)
        wait_until(
            lambda: not any(_free(kind, port) for kind, port in ports),
            f"every port of {sorted(ports)} in use",
            [demo],
        )
        demo.send_signal(signal.SIGTERM)
        t0 = time.monotonic()
        wait_until(
            lambda: not any(_alive(pid, args) for pid, args in children.items()),
            "the children to stop",
            timeout_s=CHILDREN_GONE_S,
        )
        gone_s = time.monotonic() - t0
        stdout, stderr = demo.communicate(
            timeout=120
        )  # the plots take their time after the fleet is stopped
    finally:
        if demo.poll() is None:
            demo.kill()
            demo.communicate(timeout=30)
        for pid, args in children.items():  # what today's demo left behind on SIGTERM
            if _alive(pid, args):
                os.killpg(pid, signal.SIGKILL)
    assert names == ["console", "gcs", "link", "sim", "web"], names
    assert gone_s <= CHILDREN_GONE_S
    assert demo.returncode == 143, (
        demo.returncode,
        stderr[-2000:],
    )  # 128 + SIGTERM, as a shell reports it
    summary = json.loads((out / "summary.json").read_text())
    assert summary["ended"] == "terminated" and summary["simulated_s"] > 0, summary.get("ended")
    assert json.loads(stdout.splitlines()[-1])["ended"] == "terminated"
    assert all(_free(kind, port) for kind, port in ports), [p for p in ports if not _free(*p)]
    for name in (
        "gcs",
        "link",
        "sim",
        "web",
        "console1",
    ):  # each child ended as asked, no traceback
        log = (out / f"{name}.log").read_text()
        assert "Traceback" not in log, (name, log[-2000:])
