"""Faults in the GCS's own outputs: a tlog that cannot be written never blinds fusion; a state DB
that is not ours, empty or corrupt stops start-up with a message naming it (``--fresh-state`` is the
way out).

In process: a real :class:`GcsService` on a UDP link, its tlog on ``/dev/full`` (every write fails
with ENOSPC, for real) and its state DB made read-only while it runs. As processes: ``oceano gcs``
with a tlog that is a directory, on ``/dev/full``, and with an empty or corrupt state DB.
"""

from __future__ import annotations

import asyncio
import json
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder
from gcs.config import GcsConfig, LinkConfig
from gcs.records.store import Store
from gcs.service.shell import GcsService
from tests.procs import free_udp_port

DEV_FULL = Path("/dev/full")
needs_dev_full = pytest.mark.skipif(not DEV_FULL.exists(), reason="no /dev/full here")
PY = [sys.executable, "-m", "gcs.cli", "gcs", "--no-zenoh"]


def _send_batches(addr: tuple[str, int], n_batches: int, gap_s: float, sysid: int = 1) -> int:
    """Send a boat's sample batches (5 samples each) to ``addr``; returns the samples sent."""
    samples = realistic_samples(5 * n_batches)
    enc = Encoder(sysid, 1)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for k in range(0, len(samples), 5):
            s.sendto(enc.encode(dm.SampleBatch(tuple(samples[k : k + 5]))), addr)
            time.sleep(gap_s)
    return len(samples)


async def _run(service: GcsService, during) -> None:
    stop = asyncio.Event()
    task = asyncio.create_task(service.run(stop))
    await service.ready.wait()
    await during(service)
    stop.set()
    await task


@needs_dev_full
def test_fusion_goes_on_while_every_tlog_write_fails(tmp_path: Path) -> None:
    cfg = GcsConfig(
        fleet="t",
        links=(LinkConfig("udpin:127.0.0.1:0"),),
        tlog=str(DEV_FULL),
        state_db=str(tmp_path / "gcs.db"),
    )
    service = GcsService(cfg)
    seen: dict[str, int] = {}

    async def during(svc: GcsService) -> None:
        loop = asyncio.get_running_loop()
        seen["sent"] = await loop.run_in_executor(None, _send_batches, svc.local_address(), 24, 0.1)
        for _ in range(100):
            if svc.core.stats["samples"] >= seen["sent"]:
                break
            await asyncio.sleep(0.05)
        seen["mid_errors"] = sum(svc.output_status()["tlog"]["errors"].values())

    asyncio.run(_run(service, during))
    tlog = service.summary()["tlog"]
    # Every sample was fused and published, though not one frame reached the tlog.
    assert service.core.stats["samples"] == seen["sent"] == 120
    assert service.stats.published["state"] == 120
    # every frame handled, received and sent (the beacons), is counted as dropped
    assert tlog["records"] == 0 and tlog["frames_dropped"] >= service.stats.datagrams >= 24
    # 2.4 s of failing writes: the first at once, then reopened and retried after 1 s and 2 s.
    assert tlog["errors"]["ENOSPC"] >= 2 == tlog["reopens"] + 1 and tlog["writing"] is False
    assert seen["mid_errors"] >= 2
    (r,) = Store(tmp_path / "gcs.db").load()  # the state DB still saw the estimates
    assert r.vid == 1 and r.estimate is not None


def test_fusion_goes_on_while_the_state_db_cannot_be_written(tmp_path: Path) -> None:
    cfg = GcsConfig(
        fleet="t", links=(LinkConfig("udpin:127.0.0.1:0"),), state_db=str(tmp_path / "gcs.db")
    )
    service = GcsService(cfg)
    seen: dict[str, int] = {}

    async def during(svc: GcsService) -> None:
        loop = asyncio.get_running_loop()
        svc.persistence.store._db.execute(
            "PRAGMA query_only=1"
        )  # every write refused, as by a full or read-only disk
        seen["sent"] = await loop.run_in_executor(None, _send_batches, svc.local_address(), 15, 0.1)
        seen["failed"] = svc.output_status()["store"]["save_errors"]
        seen["published"] = svc.stats.published["state"]
        svc.persistence.store._db.execute("PRAGMA query_only=0")  # the disk has room again
        await asyncio.sleep(1.3)

    asyncio.run(_run(service, during))
    assert seen["sent"] == 75 and seen["published"] >= 70  # published while no save succeeded
    assert seen["failed"] >= 1
    (r,) = Store(tmp_path / "gcs.db").load()  # what was kept dirty was written once it could be
    assert r.vid == 1 and r.estimate is not None
    assert service.summary()["store"]["writes"] >= 1


# ------------------------------------------------------------------- processes
def _gcs(*args: str, timeout: float = 30) -> subprocess.CompletedProcess:
    return subprocess.run(
        PY + ["--link", f"udpin:127.0.0.1:{free_udp_port()}", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.mark.e2e
def test_a_tlog_that_is_a_directory_stops_start_up_with_a_clear_message(tmp_path: Path) -> None:
    r = _gcs("--tlog", str(tmp_path), "--duration", "5")
    assert r.returncode == 2, r.stderr
    assert f"oceano gcs: tlog {tmp_path}: cannot open for appending: Is a directory" in r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.e2e
@pytest.mark.parametrize(
    "make, message",
    [
        (lambda p: p.write_bytes(b""), "is empty (0 bytes)"),
        (lambda p: p.write_text("these are my notes\n"), "is not an SQLite database"),
    ],
)
def test_an_unusable_state_db_stops_start_up_unless_fresh(
    tmp_path: Path, make, message: str
) -> None:
    db = tmp_path / "gcs.db"
    make(db)
    before = db.read_bytes()
    r = _gcs("--state-db", str(db), "--duration", "5")
    assert r.returncode == 2 and f"oceano gcs: state DB {db}: {message}" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr and db.read_bytes() == before
    r = _gcs("--state-db", str(db), "--fresh-state", "--duration", "1")
    assert r.returncode == 0, r.stderr
    (aside,) = tmp_path.glob("gcs.db.unusable-*")
    assert aside.read_bytes() == before and Store(db).load() == []


@pytest.mark.e2e
def test_a_corrupt_row_stops_start_up_naming_table_and_row(tmp_path: Path) -> None:
    import numpy as np

    from gcs.core.records import PathRecord, VesselRecord

    db = tmp_path / "gcs.db"
    s = Store(db)
    pts = np.column_stack((np.arange(100.0), np.zeros(100), np.full(100, 2.0)))
    s.save([VesselRecord(1, "oceano", 2, None, PathRecord(1, pts, 0, 40, 10, {"path_id": 1}))])
    s.close()
    c = sqlite3.connect(db)
    c.execute(
        "UPDATE path SET current_index = 280"
    )  # the boat's index on a path it no longer flies
    c.commit()
    c.close()
    r = _gcs("--state-db", str(db), "--duration", "5")
    assert r.returncode == 2, r.stderr
    assert (
        f"oceano gcs: state DB {db}: table path, row 1 (vessel 1): current_index = 280: "
        "expected an integer in 0..99"
    ) in r.stderr


@pytest.mark.e2e
@needs_dev_full
def test_a_gcs_process_with_its_tlog_on_a_full_device_fuses_and_counts(tmp_path: Path) -> None:
    port = free_udp_port()
    summary = tmp_path / "summary.json"
    proc = subprocess.Popen(
        PY
        + [
            "--link",
            f"udpin:127.0.0.1:{port}",
            "--tlog",
            str(DEV_FULL),
            "--states-out",
            str(tmp_path / "states.jsonl"),
            "--summary-out",
            str(summary),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    states = tmp_path / "states.jsonl"

    def published(sysid: int) -> int:
        lines = states.read_text().splitlines() if states.exists() else []
        return sum(
            p["schema"] == "oceano.state/1" and p["sysid"] == sysid for p in map(json.loads, lines)
        )

    try:
        end = time.monotonic() + 20
        warmups = 0
        while not published(9) and time.monotonic() < end:  # a warm-up boat until the GCS listens
            assert proc.poll() is None, proc.communicate()[1]
            _send_batches(("127.0.0.1", port), 1, 0.2, sysid=9)
            warmups += 1
        sent = _send_batches(("127.0.0.1", port), 20, 0.1)
        end = time.monotonic() + 10
        while published(1) < sent and time.monotonic() < end:
            time.sleep(0.1)
        proc.send_signal(signal.SIGINT)
        _out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    s = json.loads(summary.read_text())
    assert published(1) == sent == 100  # every sample of the boat fused and published
    # The warm-up boat sends the same five samples each time: fused once, the repeats are not news.
    assert (
        s["stats"]["published"]["state"] == 105 and 105 <= s["core"]["samples"] <= 100 + 5 * warmups
    )
    assert (
        s["tlog"]["records"] == 0 and s["tlog"]["frames_dropped"] >= s["stats"]["datagrams"] >= 21
    )
    assert s["tlog"]["errors"]["ENOSPC"] >= 2
    assert err.count("No space left on device") == 1  # logged once, not once per frame


def test_a_vessel_deleted_from_the_state_db_does_not_get_a_path_id_its_boat_may_hold(
    tmp_path: Path,
) -> None:
    import numpy as np

    from gcs.core.records import PathRecord, VesselRecord

    db = tmp_path / "gcs.db"
    s = Store(db)
    pts = np.column_stack((np.arange(100.0), np.zeros(100), np.full(100, 2.0)))
    s.save([VesselRecord(5, "oceano", 9, None, PathRecord(8, pts, 0, 40, 10, {"path_id": 8}))])
    s.delete([5])  # retention: forgotten, but its boat still holds path 8
    s.close()
    service = GcsService(GcsConfig(fleet="t", links=(), state_db=str(db)))

    async def during(svc: GcsService) -> None:
        samples = realistic_samples(5)
        svc.core.receive("l", "b", Encoder(5, 1).encode(dm.SampleBatch(tuple(samples))), 1.0)
        svc.core.command({"verb": "assign", "vessel": 5, "waypoints": [[0, 0], [100, 0]]}, 1.0)
        seen["path_id"] = svc.core.vessels[5].path.path_id

    seen: dict[str, int] = {}
    asyncio.run(_run(service, during))
    assert service.core.vessels[5].next_path_id == 10 and seen["path_id"] == 9  # not 1, not 8
