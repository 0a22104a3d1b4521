"""The synthetic fleet load shared by benchmarks/gcs.py and benchmarks/soak.py (not a benchmark).

A fleet of vessels sending OCEANO_SAMPLE_BATCH frames over UDP to an ``oceano gcs`` process of
its own; helpers to start it, wait until it has started, read a process's CPU and resident size
from /proc, and stop every process a benchmark started, whatever happened.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

from dialect.messages import SampleBatch, Valid, VesselSample
from gcs.demo import free_tcp_port, free_udp_port

PER_NETWORK = 250  # vessels per MAVLink network (one UDP link each)
EPOCH_S = (
    10.0  # sample clocks start 10 s before the run, so a batch's first sample time is positive
)


def cpu_s(pid: int, task: int | None = None) -> float:
    """CPU seconds of a process (or of one of its threads, ``task``)."""
    path = f"/proc/{pid}/stat" if task is None else f"/proc/{pid}/task/{task}/stat"
    with open(path) as f:
        parts = f.read().rsplit(")", 1)[1].split()
    return (int(parts[11]) + int(parts[12])) / os.sysconf("SC_CLK_TCK")


def rss_mb(pid: int, part: str = "VmRSS") -> float:
    """Resident size of a process (MB, 10^6 B), from /proc/<pid>/status: all of it (``VmRSS``), or
    its anonymous part (``RssAnon``: what the process allocated) or its file-backed part
    (``RssFile``: pages of the mapped libraries and files, at most their size, and the kernel's to
    drop and read again)."""
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith(part + ":"):
                return int(line.split()[1]) * 1024 / 1e6
    return 0.0


def wait_started(pid: int, timeout_s: float = 60.0) -> None:
    """Wait until the GCS has finished starting (imports, kernel load): its CPU goes idle."""
    end = time.monotonic() + timeout_s
    time.sleep(0.5)
    while time.monotonic() < end:
        before = cpu_s(pid)
        time.sleep(0.3)
        if cpu_s(pid) - before < 0.03:
            return
    raise SystemExit(f"the GCS (pid {pid}) was still busy starting after {timeout_s:g} s")


def batch(n: int, end_ms: int, size: int, period_ms: int, noise) -> SampleBatch:
    """Vessel ``n``'s batch of ``size`` samples ending at ``end_ms``: a boat at 0.4 m/s along x,
    ``noise`` an iterator of (x, y) sensor errors (m)."""
    samples = []
    for k in range(size):
        t = end_ms - (size - 1 - k) * period_ms
        ex, ey = next(noise)
        samples.append(
            VesselSample(
                t, 10.0 * n + 0.4 * t / 1000 + ex, 5.0 + ey, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0, Valid.ALL
            )
        )
    return SampleBatch(tuple(samples))


def start_gcs(vessels: int, extra: list[str] = ()) -> tuple[subprocess.Popen, list[int], int]:
    """``oceano gcs`` for ``vessels`` (one UDP link per network, an embedded Zenoh router, fleet
    ``bench``), started: the process, its UDP ports by network and its Zenoh port."""
    networks = -(-vessels // PER_NETWORK)
    ports, zport = [free_udp_port() for _ in range(networks)], free_tcp_port()
    links = [
        a for n, port in enumerate(ports) for a in ("--link", f"udpin:127.0.0.1:{port}?network={n}")
    ]
    gcs = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "gcs.cli",
            "gcs",
            *links,
            "--zenoh-listen",
            f"tcp/127.0.0.1:{zport}",
            "--fleet",
            "bench",
            "--lost-after",
            "30",
            *extra,
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        wait_started(gcs.pid)
    except BaseException:
        stop(gcs)
        raise
    return gcs, ports, zport


def stop(*procs: subprocess.Popen, timeout_s: float = 30.0) -> None:
    """Terminate every process, then kill any still running after ``timeout_s``; reap them all."""
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout_s)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
