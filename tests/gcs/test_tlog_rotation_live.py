"""A live GCS's tlog rotated mid-run: ``oceano replay`` reads it end to end.

A real ``oceano gcs`` process hears two boats over UDP on 127.0.0.1 with ``[tlog] rotate_mb``
small enough that the run makes several files; replaying the rotated log (by its base name)
gives exactly the fused states the live GCS published, as the same records in one file do.
"""

from __future__ import annotations

import json
import socket
from pathlib import Path

from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder
from gcs.cli import main
from gcs.config import load_config
from gcs.records.replay import replay_states
from gcs.records.tlog import index_path, read_tlog, tlog_files
from gcs.service.shell import core_config
from tests.procs import free_udp_port, oceano_process, wait_until

BATCHES, PER_BATCH = 12, 5


def _states(path: Path) -> list[dict]:
    if not path.exists():
        return []
    lines = [json.loads(line) for line in path.read_text().splitlines() if line.endswith("}")]
    return [p for p in lines if p.get("schema") == "oceano.state/1"]


def _key(p: dict) -> tuple:
    return p["sysid"], p["t_s"], p["x_m"], p["y_m"], p["sigma_pos_m"]


def test_a_tlog_rotated_mid_run_replays_to_the_live_fused_states(tmp_path: Path, capsys) -> None:
    port = free_udp_port()
    toml = tmp_path / "gcs.toml"
    toml.write_text('fleet = "t"\n[tlog]\npath = "run.tlog"\nrotate_mb = 0.001\n')  # 1 kB files
    states = tmp_path / "states.jsonl"
    base = tmp_path / "run.tlog"
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    encs = {sysid: Encoder(sysid, 1) for sysid in (1, 2, 9)}
    samples = realistic_samples(BATCHES * PER_BATCH)
    try:
        with oceano_process(
            "gcs",
            "--config",
            str(toml),
            "--link",
            f"udpin:127.0.0.1:{port}",
            "--no-zenoh",
            "--states-out",
            str(states),
            log=tmp_path / "gcs.log",
        ) as gcs:

            def warmed() -> bool:  # until the GCS listens: frames before that are in neither record
                sock.sendto(encs[9].encode(dm.SampleBatch(tuple(samples[:1]))), ("127.0.0.1", port))
                return any(p["sysid"] == 9 for p in _states(states))

            wait_until(warmed, "the GCS to hear the warm-up boat", [gcs], timeout_s=60)
            for k in range(BATCHES):
                for sysid in (1, 2):
                    batch = dm.SampleBatch(tuple(samples[k * PER_BATCH : (k + 1) * PER_BATCH]))
                    sock.sendto(encs[sysid].encode(batch), ("127.0.0.1", port))
                want = 2 * PER_BATCH * (k + 1)
                wait_until(
                    lambda want=want: sum(p["sysid"] != 9 for p in _states(states)) >= want,
                    f"{want} fused states",
                    [gcs],
                    timeout_s=60,
                )
        assert gcs.returncode == 0, (tmp_path / "gcs.log").read_text()[-2000:]
    finally:
        sock.close()
    live = _states(states)
    files = tlog_files(base)
    assert len(files) >= 3 and all(f.stat().st_size <= 1000 for f in files)
    assert [
        e["file"] for e in map(json.loads, index_path(base).read_text().splitlines()) if e["closed"]
    ] == [f.name for f in files]
    assert (
        main(["replay", "--states", "--config", str(toml), str(base)]) == 0
    )  # oceano replay run.tlog
    states_rotated = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert sum(p["sysid"] in (1, 2) for p in live) == 2 * BATCHES * PER_BATCH
    assert [_key(p) for p in states_rotated] == [_key(p) for p in live]
    assert main(["replay", "--config", str(toml), str(tmp_path)]) == 0  # the folder
    assert (
        f"{len(live)} fused states from {tmp_path} ({len(files)} files)" in capsys.readouterr().out
    )
    # The same records as one file: the same states.
    cfg = core_config(load_config(toml))
    one = tmp_path / "single" / "one.tlog"
    one.parent.mkdir()
    one.write_bytes(b"".join(f.read_bytes() for f in files))
    assert len(list(read_tlog(one, strict=True))) == sum(
        len(list(read_tlog(f, strict=True))) for f in files
    )
    assert [_key(p) for p in replay_states(one, cfg)] == [_key(p) for p in live]
