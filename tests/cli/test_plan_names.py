"""``oceano plan NAME``: a bundled mission by name, and an unknown name lists the bundled ones."""

from __future__ import annotations

import pytest

from gcs.cli import main
from planner.errors import MissionFileError
from planner.mission import BUNDLED_MISSIONS, bundled_mission_path, resolve_mission


def test_unknown_name_lists_the_bundled_missions(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # no file called "aalborg" here
    assert main(["plan", "aalborg"]) == 1
    err = capsys.readouterr().err
    assert "aalborg" in err
    assert "bundled missions: limfjord (the demo on Limfjorden at Aalborg)" in err


def test_bundled_name_plans(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["plan", "limfjord"]) == 0
    assert "sub-waypoints every" in capsys.readouterr().out


def test_a_file_of_that_name_wins_over_the_bundled_mission(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "limfjord").write_text("")
    assert resolve_mission("limfjord").resolve() == tmp_path / "limfjord"


def test_resolve_mission():
    assert resolve_mission("limfjord") == bundled_mission_path("limfjord")
    with pytest.raises(
        MissionFileError, match="bundled missions: " + ", ".join(sorted(BUNDLED_MISSIONS))
    ):
        resolve_mission("no-such-mission.toml")
    with pytest.raises(MissionFileError, match="bundled missions: limfjord"):
        bundled_mission_path("aalborg")
