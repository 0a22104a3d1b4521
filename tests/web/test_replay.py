"""Replay: a GCS's states.jsonl read, checked and played into the web console's feed at a chosen
speed."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest

from gcs.operator.web.feed import WebFeed
from gcs.operator.web.replay import ReplayFileError, play, read_states


def _write(path: Path, records: list) -> Path:
    path.write_text("".join(json.dumps(r) + "\n" for r in records))
    return path


def test_states_and_paths_replay_in_order_and_other_records_are_skipped(tmp_path: Path) -> None:
    f = _write(
        tmp_path / "states.jsonl",
        [
            {"schema": "oceano.path/1", "vessel": 1, "path_id": 1, "x_m": [0, 1], "y_m": [0, 0]},
            {"schema": "oceano.state/1", "vessel": 1, "t_s": 10.0, "x_m": 0.0, "y_m": 0.0},
            {"schema": "oceano.gnss/1", "vessel": 1, "t_s": 10.1, "x_m": 9.0, "y_m": 9.0},
            {"schema": "oceano.state/1", "vessel": 1, "t_s": 10.4, "x_m": 0.8, "y_m": 0.0},
            {"schema": "oceano.state/1", "vessel": 2, "t_s": 10.4, "x_m": 5.0, "y_m": 1.0},
        ],
    )
    records = read_states(f, "replayed")
    assert [(t, e.key.rsplit("/", 2)[-2:]) for t, e in records] == [
        (10.0, ["1", "path"]),
        (10.0, ["1", "state"]),
        (10.4, ["1", "state"]),
        (10.4, ["2", "state"]),
    ]
    feed = WebFeed("replayed")
    sent: list = []
    asyncio.run(play(records, speed=100.0, feed=feed, publish=sent.extend))
    assert [m["t"] for _, m in sent] == ["path", "state", "state", "state"]
    assert feed.view.vessels[1].state["x_m"] == 0.8 and feed.view.vessels[1].path["path_id"] == 1


@pytest.mark.parametrize(
    "line, match",
    [
        ("not json", ":1: not JSON"),
        (
            json.dumps({"schema": "oceano.state/1", "vessel": "one", "t_s": 1.0}),
            ":1: a state record needs",
        ),
        (json.dumps({"schema": "oceano.state/1", "vessel": 5000, "t_s": 1.0}), ":1: vessel"),
    ],
)
def test_a_bad_line_is_refused_naming_file_and_line(tmp_path: Path, line: str, match: str) -> None:
    f = tmp_path / "bad.jsonl"
    f.write_text(line + "\n")
    with pytest.raises(ReplayFileError, match=match):
        read_states(f, "replayed")


def test_a_missing_file_is_a_replay_error(tmp_path: Path) -> None:
    with pytest.raises(ReplayFileError, match="No such file"):
        read_states(tmp_path / "none.jsonl", "replayed")


def test_a_tlog_that_is_not_one_is_a_replay_error(tmp_path: Path) -> None:
    from gcs.operator.web.replay import read_tlog_states

    bad = tmp_path / "bad.tlog"
    bad.write_bytes(b"\x00" * 8 + b"not a mavlink frame at all")
    with pytest.raises(ReplayFileError, match=r"bad\.tlog"):
        read_tlog_states(bad, "replayed")
    with pytest.raises(
        ReplayFileError, match=r"none\.tlog: no such tlog, index \(none\.tlog\.index\) or rotated"
    ):
        read_tlog_states(tmp_path / "none.tlog", "replayed")
