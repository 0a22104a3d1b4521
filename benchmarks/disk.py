"""What the GCS's own files take on disk over a run, and what bounding them costs.

    python benchmarks/disk.py [--writes 400] [--points 5000] [--records 200000]

State DB: ``--writes`` saves of 3 vessels, each a new ``--points`` path (a replan) every third
write and the progress of the others, as a long run with many replans does. Two stores side by
side: ``checkpointed`` (:class:`gcs.records.store.Store` as the GCS runs it: the WAL folded and
truncated past 1 MiB) against the peer ``sqlite-auto`` (the same store with the checkpoint past
2^62 bytes: SQLite's own passive checkpoint every 1000 pages and ``journal_size_limit``, as
before issue 30). Printed: the largest WAL seen after a write, the file at the end, the seconds a
write.

Tlog: ``--records`` records written by :class:`gcs.records.tlog.TlogWriter` rotated every 1 MB
against one file: the files made and the microseconds a record (the rotation's cost is one
``open`` and two index lines a file).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(
    0, str(Path(__file__).resolve().parents[1])
)  # the repository, before benchmarks/gcs.py

from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder
from gcs.core.records import PathRecord, VesselRecord
from gcs.records.store import WAL_MAX_BYTES, Store
from gcs.records.tlog import TlogWriter, tlog_files


def _store_run(folder: Path, writes: int, points: int, wal_max_bytes: int) -> dict:
    db = folder / "gcs.db"
    store = Store(db, wal_max_bytes=wal_max_bytes)
    pts = np.column_stack((np.arange(points, dtype=float), np.zeros(points), np.zeros(points)))
    pid = {1: 1, 2: 1, 3: 1}
    peak, t0 = 0, time.perf_counter()
    for k in range(writes):
        vid = 1 + k % 3
        if k % 9 < 3:  # a replan: a new path id, its points written whole
            pid[vid] += 1
        cur = k % (points - 1)
        store.save(
            [
                VesselRecord(
                    vid,
                    "oceano",
                    pid[vid] + 1,
                    {"x_m": float(k)},
                    PathRecord(pid[vid], pts, 0, cur + 1, cur, {"path_id": pid[vid]}),
                )
            ]
        )
        wal = Path(f"{db}-wal")
        peak = max(peak, wal.stat().st_size if wal.exists() else 0)
    per_write_s = (time.perf_counter() - t0) / writes
    stats = store.stats()
    store.close()
    return {
        "wal_peak_bytes": max(peak, stats["wal_bytes_max"]),
        "db_bytes": db.stat().st_size,
        "checkpoints": stats["checkpoints"],
        "per_write_s": per_write_s,
    }


def _tlog_run(folder: Path, records: int, rotate_bytes: int) -> dict:
    frame = Encoder(3, 1).encode(dm.SampleBatch(tuple(realistic_samples(5))))
    w = TlogWriter(folder / "run.tlog", rotate_bytes=rotate_bytes, wall=lambda: 1.8e9)
    t0 = time.perf_counter()
    for k in range(records):
        w.write(1.8e9 + k * 0.01, frame)
    per_record_s = (time.perf_counter() - t0) / records
    w.close()
    return {
        "files": len(tlog_files(folder / "run.tlog")),
        "bytes": w.bytes,
        "per_record_s": per_record_s,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--writes", type=int, default=400)
    ap.add_argument("--points", type=int, default=5000)
    ap.add_argument("--records", type=int, default=200_000)
    args = ap.parse_args()
    print(
        f"state DB: {args.writes} writes of 3 vessels, "
        f"{args.points}-point paths ({args.points * 24 / 1e3:.0f} kB)"
    )
    runs = {}
    for name, limit in (("checkpointed", WAL_MAX_BYTES), ("sqlite-auto", 1 << 62)):
        with tempfile.TemporaryDirectory() as d:
            runs[name] = r = _store_run(Path(d), args.writes, args.points, limit)
        print(
            f"  {name:13s} WAL peak {r['wal_peak_bytes'] / 1e6:6.2f} MB  "
            f"file {r['db_bytes'] / 1e6:5.2f} MB  "
            f"{r['checkpoints']:4d} checkpoints  {r['per_write_s'] * 1e3:6.2f} ms a write"
        )
    a, b = runs["checkpointed"], runs["sqlite-auto"]
    print(
        "  ratio checkpointed/sqlite-auto: "
        f"WAL peak {a['wal_peak_bytes'] / b['wal_peak_bytes']:.2f}, "
        f"time a write {a['per_write_s'] / b['per_write_s']:.2f}"
    )
    print(f"tlog: {args.records} records")
    tl = {}
    for name, rotate in (("rotated 1 MB", 1_000_000), ("one file", 0)):
        with tempfile.TemporaryDirectory() as d:
            tl[name] = r = _tlog_run(Path(d), args.records, rotate)
        print(
            f"  {name:13s} {r['files']:4d} files  {r['bytes'] / 1e6:6.1f} MB  "
            f"{r['per_record_s'] * 1e6:5.2f} µs a record"
        )
    print(
        f"  ratio rotated/one file, time a record: "
        f"{tl['rotated 1 MB']['per_record_s'] / tl['one file']['per_record_s']:.2f}"
    )


if __name__ == "__main__":
    main()
