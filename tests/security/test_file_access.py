"""The reader of named files (:mod:`planner.files`) and the GCS's read-ahead
(:mod:`gcs.operator.files`), in process: devices, FIFOs and oversized files refused without reading
them, links and ``..`` out of the folders refused like missing files, a read that hangs bounded by
its timeout, hung reads capped."""

from __future__ import annotations

import asyncio
import os
import threading
from pathlib import Path

import pytest

from gcs.errors import CommandError, OperatorFileError
from gcs.operator.files import OperatorFiles, allowed_folders, named_files
from planner.errors import FileRefusedError, MissionFileError
from planner.files import TRUSTED, FileAccess
from planner.geodesy import GeoOrigin
from planner.mission import bundled_mission_path, load_mission


def test_dev_zero_and_a_fifo_are_refused_without_a_read(tmp_path) -> None:
    os.mkfifo(tmp_path / "pipe")
    for reader in (TRUSTED, FileAccess((str(tmp_path),))):
        for name in ("/dev/zero", str(tmp_path / "pipe")):  # a read of either would never end
            with pytest.raises(FileRefusedError):
                reader.read(name, "mission")


def test_a_file_over_the_cap_is_refused_not_truncated(tmp_path) -> None:
    big = tmp_path / "big.toml"
    big.write_bytes(b"#" * 5000)
    with pytest.raises(FileRefusedError, match="5000 bytes, larger than the 4096 bytes allowed"):
        FileAccess((str(tmp_path),), max_bytes=4096).read(str(big), "mission")
    assert len(FileAccess((str(tmp_path),), max_bytes=5000).read(str(big), "mission").text) == 5000


def test_out_of_the_folders_reads_as_missing_and_shows_no_host_path(tmp_path) -> None:
    inside, outside = tmp_path / "in", tmp_path / "out"
    inside.mkdir(), outside.mkdir()
    (outside / "m.toml").write_text("name = 'x'\n")
    (inside / "link.toml").symlink_to(outside / "m.toml")
    (inside / "dir.toml").mkdir()
    reader = FileAccess((str(inside),))
    messages = {}
    for name in (
        str(outside / "m.toml"),
        "link.toml",
        "../out/m.toml",
        "nope.toml",
        "dir.toml",
        "/etc/passwd",
    ):
        with pytest.raises(FileRefusedError) as info:
            reader.read(name, "mission")
        messages[name] = str(info.value)
    assert all(
        m == f"mission {n!r}: not a file in the allowed mission folders"
        for n, m in messages.items()
    ), messages
    assert not any(str(tmp_path) in m for n, m in messages.items() if str(tmp_path) not in n)


def test_a_link_inside_the_folder_to_a_file_inside_is_read(tmp_path) -> None:
    (tmp_path / "real.toml").write_text("x = 1\n")
    (tmp_path / "alias.toml").symlink_to(tmp_path / "real.toml")
    assert FileAccess((str(tmp_path),)).read("alias.toml", "mission").text == "x = 1\n"


def test_the_bundled_name_and_a_geofence_out_of_the_folders(tmp_path) -> None:
    reader = FileAccess((str(tmp_path),))
    assert load_mission("limfjord", reader).name == load_mission(bundled_mission_path()).name
    text = (
        bundled_mission_path()
        .read_text()
        .replace('geofence = "limfjord_water.geojson"', 'geofence = "../limfjord_water.geojson"')
    )
    assert "../limfjord_water" in text
    (tmp_path / "m").mkdir()
    (tmp_path / "m" / "m.toml").write_text(text)
    with pytest.raises(
        FileRefusedError,
        match=r"geofence '\.\./limfjord_water\.geojson': not a file in the allowed",
    ):
        load_mission("m.toml", FileAccess((str(tmp_path / "m"),)))


class _Hangs(FileAccess):
    """A reader whose read never returns until released (a hung network mount)."""

    release = threading.Event()

    def read(self, name, what, bundled=None, base=None):
        self.release.wait(30.0)
        raise FileRefusedError("released", what)


def test_a_hung_read_times_out_and_hung_reads_are_capped() -> None:
    files = OperatorFiles(_Hangs(()), GeoOrigin(57.0, 9.9), timeout_s=0.2, max_reads=1)
    request = {"verb": "assign", "vessel": 1, "mission": "slow.toml"}

    async def two() -> list[BaseException]:
        out = []
        for _ in range(2):
            try:
                await files.read_ahead(request)
            except CommandError as exc:
                out.append(exc)
        return out

    try:
        first, second = asyncio.run(two())
    finally:
        _Hangs.release.set()
    assert isinstance(first, OperatorFileError) and "took longer than 0.2 s" in str(first)
    assert isinstance(second, OperatorFileError) and "still reading" in str(second)
    assert files.stats == {"read": 0, "refused": 0, "timeouts": 1, "busy": 1}


def test_named_files_and_allowed_folders(tmp_path) -> None:
    assert named_files({"verb": "assign", "vessel": 1, "mission": "m.toml"}) == [
        ("mission", "m.toml")
    ]
    assert named_files({"verb": "survey", "area": "a.geojson", "lines": "l.csv"}) == [
        ("area", "a.geojson"),
        ("lines", "l.csv"),
    ]
    assert named_files({"verb": "status"}) == [] and named_files([1]) == []
    assert allowed_folders(None, [str(tmp_path / "a.toml"), str(tmp_path / "b.toml")]) == (
        str(tmp_path),
    )
    assert allowed_folders(("x",), [str(tmp_path / "a.toml")]) == ("x",)
    assert issubclass(FileRefusedError, MissionFileError) and issubclass(
        OperatorFileError, ValueError
    )
    assert Path(bundled_mission_path()).exists()


def test_the_paths_table_resolves_its_folders_and_refuses_a_missing_one(tmp_path) -> None:
    from gcs.config import ConfigError, config_from_dict

    (tmp_path / "missions").mkdir()
    cfg = config_from_dict(
        {"paths": {"missions": ["missions"], "max_file_bytes": 65536}}, "gcs.toml", base=tmp_path
    )
    assert cfg.paths.missions == (str(tmp_path / "missions"),) and cfg.paths.max_file_bytes == 65536
    assert (
        config_from_dict({}, "gcs.toml").paths.missions is None
    )  # default: the GCS's own files' folders
    with pytest.raises(ConfigError, match=r"paths\.missions: .* is not a directory"):
        config_from_dict({"paths": {"missions": ["nowhere"]}}, "gcs.toml", base=tmp_path)
    with pytest.raises(ConfigError, match="max_file_bytes"):
        config_from_dict({"paths": {"max_file_bytes": 10}}, "gcs.toml")
    bundled = config_from_dict(
        {"mission": [{"vessel": 1, "file": "limfjord"}]}, "gcs.toml", base=tmp_path
    )
    assert bundled.missions[0].file == "limfjord"  # a bundled name, in a config as in a command


def test_the_trusted_reader_follows_a_link_the_person_who_starts_the_gcs_gives(tmp_path) -> None:
    (tmp_path / "alias.toml").symlink_to(bundled_mission_path())
    assert load_mission(tmp_path / "alias.toml").name == load_mission("limfjord").name
