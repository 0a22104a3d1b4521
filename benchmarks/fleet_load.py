"""The synthetic fleet load shared by benchmarks/gcs.py and benchmarks/soak.py (not a benchmark).

A fleet of vessels sending OCEANO_SAMPLE_BATCH frames over UDP to an ``oceano gcs`` process of
its own; helpers to start it, wait until it has started, read a process's CPU and resident size
from /proc, and stop every process a benchmark started, whatever happened. Surveying vessels
also send OCEANO_DEPTH_CELLS (:func:`depth_report`): each sails a lane of its own across the
bundled Limfjord survey area (:func:`depth_lanes`), closing a row of :data:`SWATH_CELLS` 5 m cells
every 2.5 s (2 m/s), the rows of a 120° swath over 10 m of water, with the depth of a gently
sloping seabed, its σ and hits as a multibeam's gridder gives them; ``[survey]`` of
:func:`survey_config` makes the GCS merge them.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time

from dialect.messages import DepthCells, SampleBatch, Valid, VesselSample
from dialect.soundings import DEFAULT_CELL_M, CellSummary, DepthReport
from gcs.demo import free_tcp_port, free_udp_port

PER_NETWORK = 250  # vessels per MAVLink network (one UDP link each)
EPOCH_S = (
    10.0  # sample clocks start 10 s before the run, so a batch's first sample time is positive
)


#: The bundled survey area the depth summaries are over, and the boats a survey takes at most.
SURVEY_AREA = "limfjord"
SURVEY_BOATS = 64
#: Cells across a swath: 120° over 10 m of water is 34.6 m, seven 5 m cells.
SWATH_CELLS = 7


def survey_config(vessels: list[int]) -> str:
    """A GCS config (TOML) with a ``[survey]`` of the bundled area sailed by ``vessels``."""
    ids = ", ".join(str(v) for v in vessels)
    return f'[survey]\narea = "{SURVEY_AREA}"\nvessels = [{ids}]\npolicy = "manual"\n'


def depth_lanes(
    vessels: int, cell_m: float = DEFAULT_CELL_M
) -> tuple[list[tuple[int, int, int, int]], float]:
    """Each vessel's lane over the survey area's cells: ``(first i, j, cells along, start)``
    (cell indices of :mod:`dialect.soundings`, local ENU at the GCS's default origin), and the
    cell size (m). Lanes of :data:`SWATH_CELLS` rows tile the area's bounding box north to south;
    more vessels than lanes share them, each starting further along."""
    from gcs.core.model import CoreConfig
    from planner.survey_io import load_area

    x0, y0, x1, y1 = load_area(SURVEY_AREA, CoreConfig().origin).area.bounds
    i0, j0 = math.floor(x0 / cell_m), math.floor(y0 / cell_m)
    along = max(1, math.floor(x1 / cell_m) - i0 + 1)
    n_lanes = max(1, (math.floor(y1 / cell_m) - j0 + 1) // SWATH_CELLS)
    return [
        (i0, j0 + SWATH_CELLS * (v % n_lanes), along, (v // n_lanes) * 13 % along)
        for v in range(vessels)
    ], cell_m


def depth_report(
    lane: tuple[int, int, int, int], n: int, cells: int, time_boot_ms: int, cell_m: float
) -> DepthCells:
    """The ``n``-th OCEANO_DEPTH_CELLS frame of a vessel on ``lane``: the next ``cells`` cells
    it closed, row after row of :data:`SWATH_CELLS` across, on a seabed 6-12 m deep sloping
    east, with a multibeam gridder's σ (cm) and hits."""
    i0, j0, along, start = lane
    out = []
    for c in range(n * cells, (n + 1) * cells):
        row, across = divmod(c, SWATH_CELLS)
        i, j = i0 + (start + row) % along, j0 + across
        depth = 6.0 + 0.06 * ((i - i0) % 100) + 0.02 * across
        edge = abs(across - SWATH_CELLS // 2)  # outer beams: fewer hits, more noise
        sigma, hits = 0.03 + 0.01 * edge, 40 - 8 * edge
        out.append(CellSummary(i, j, depth, sigma, hits, depth - 0.08, depth + 0.08))
    nadir = out[-1].depth_m
    return DepthCells(DepthReport(time_boot_ms, cell_m, nadir, 40, tuple(out)))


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
