"""The words of issue 28, in process: ``--print-config``'s TOML read back to the same tree, the stop
line's grammar, the lanes of boats sharing a mission, the console's whole GCS names, the demo's
end text, the state DB closed whole."""

from __future__ import annotations

import argparse
import os
import signal
import sqlite3
import tomllib
from pathlib import Path

import msgspec
import numpy as np
import pytest

from gcs.cli import build_parser
from gcs.cli._stop import StopReason, stop_words
from gcs.cli._toml import config_toml, example_keys
from gcs.cli.gcs import build_config
from gcs.config import GcsConfig, config_from_dict
from gcs.records.store import Store
from planner import bundled_mission_path, load_mission
from simulator.fleet import SimFleet


def _gcs_args(*argv: str) -> argparse.Namespace:
    return build_parser(only="gcs").parse_args(["gcs", *argv])


def _read_back(text: str, base: Path | None = None) -> GcsConfig:
    return msgspec.structs.replace(
        config_from_dict(tomllib.loads(text), "<printed>", base=base), source="<defaults>"
    )


def _leaf_keys(struct: type, prefix: str = "") -> list[str]:
    out = []
    for f in msgspec.structs.fields(struct):
        t = f.default if f.default is not msgspec.NODEFAULT else None
        if isinstance(t, msgspec.Struct):
            out += _leaf_keys(type(t), f"{f.encode_name}.")
        elif f.encode_name != "source":
            out.append(prefix + f.encode_name)
    return out


def test_the_printed_defaults_read_back_to_the_defaults_and_name_every_key() -> None:
    text = config_toml(GcsConfig())
    assert _read_back(text) == GcsConfig()
    keys = _leaf_keys(GcsConfig)
    assert len(keys) >= 60  # every table's every key
    tables: dict[str, set[str]] = {"": set()}
    table = ""
    for line in text.splitlines():
        bare = line.removeprefix("# ")
        if line.startswith("[") and "]" in line:
            table = line.strip("[]")
            tables.setdefault(table, set())
        elif " = " in bare and not bare.startswith(("gcs.toml", "Written")):
            tables[table].add(bare.split(" = ")[0])
    missing = [
        k
        for k in keys
        if k not in tables  # an array of tables ([[link]])
        and k.rpartition(".")[2] not in tables[k.rpartition(".")[0]]
    ]
    assert missing == []
    # the documented example's words go with its keys; an unset key shows the example's value
    assert 'state_db = "gcs.db"' in text and "missions and uplink progress survive" in text
    assert any(
        line.startswith('url = "udpin:0.0.0.0:14550"') and "# udpin / udpout" in line
        for line in text.splitlines()
    )


def test_the_config_flags_make_prints_and_reads_back_to_the_same_tree(tmp_path: Path) -> None:
    os.chdir(tmp_path)  # the flags' relative paths are the working directory's
    args = _gcs_args(
        "--fleet",
        "limfjord",
        "--link",
        "udpin:127.0.0.1:14560?network=2",
        "--standard-link",
        "udpin:127.0.0.1:14570",
        "--mission",
        "2001:limfjord",
        "--state-db",
        "gcs.db",
        "--tlog",
        "run.tlog",
        "--roster",
        "2001,2002",
        "--lost-after",
        "2.5",
        "--cfg",
        "transport/unicast/lowlatency:true",
    )
    cfg = build_config(args, absolute=True)  # as --print-config builds it: paths absolute
    assert cfg.state_db == str(tmp_path / "gcs.db")
    text = config_toml(cfg)
    back = _read_back(text, base=tmp_path / "elsewhere")
    assert back == msgspec.structs.replace(cfg, source="<defaults>")
    assert [(lc.url, lc.kind, lc.network) for lc in back.links] == [
        ("udpin:127.0.0.1:14560", "oceano", 2),
        ("udpin:127.0.0.1:14570", "standard", 0),
    ]
    assert back.admission.roster == (2001, 2002) and back.registry.lost_after_s == 2.5
    assert text.count("[[link]]") == 2 and text.count("[[mission]]") == 1


def test_the_example_keys_are_read_from_the_config_docstring() -> None:
    import gcs.config

    said = example_keys(gcs.config.__doc__ or "")
    # a commented table heads only its own commented keys: state_db stays top-level
    assert said[("", "state_db")][0] == '"gcs.db"' and ("tlog", "rotate_mb") in said
    assert said[("zenoh", "mode")] == ('"router"', 'embedded router; or "peer" / "client"')
    assert said[("mesh", "standby_for")][0] == '"shore"'  # a commented key of a real table


def test_a_stop_says_its_first_reason_and_only_the_files_that_exist(tmp_path: Path) -> None:
    reason = StopReason()
    reason.signal(signal.SIGTERM)
    reason.duration(60.0)  # the same stop: the first reason stands
    (tmp_path / "a.json").write_text("{}")
    words = stop_words(reason.why, [tmp_path / "a.json", None, tmp_path / "absent"], "12 s")
    assert words == f"stopped by SIGTERM after 12 s; wrote {tmp_path / 'a.json'}"
    timed = StopReason()
    timed.duration(900, "simulated s")
    assert stop_words(timed.why, (), "901 s") == "stopped at the end of --duration 900 simulated s"
    ctrl_c = StopReason()
    ctrl_c.signal(signal.SIGINT)
    assert stop_words(ctrl_c.why) == "stopped by Ctrl-C (SIGINT)"
    assert stop_words(None) == "stopped at its end"


def test_boats_sharing_a_mission_sail_lanes_apart_and_zero_keeps_one_path() -> None:
    mission = load_mission(bundled_mission_path())
    sim = SimFleet(3, mission.origin, mission=mission, lane_m=10.0, seed=4)
    th = sim.path.heading_rad[0]
    left = np.array([-np.sin(th), np.cos(th)])
    starts = np.array([[p.x_m[0], p.y_m[0]] for p in sim.paths])
    # boat k's path starts k * 10 m to the left of the first leg, none behind another
    assert np.allclose((starts - starts[0]) @ left, [0.0, 10.0, 20.0], atol=1e-6)
    assert np.allclose((starts - starts[0]) @ np.array([np.cos(th), np.sin(th)]), 0.0, atol=1e-6)
    sim.advance_to(120.0)
    tracks = [sim.truth(i) for i in range(3)]
    for i, j, lanes in ((0, 1, 1), (1, 2, 1), (0, 2, 2)):
        d = np.hypot(tracks[i].x_m - tracks[j].x_m, tracks[i].y_m - tracks[j].y_m)
        assert 9.0 * lanes <= d.min() and d.max() <= 11.0 * lanes, (i, j, d.min(), d.max())
    one = SimFleet(3, mission.origin, mission=mission, seed=4)  # lane_m 0: as before
    assert all(p is one.path for p in one.paths)
    x0 = np.array([[c.state.x_m, c.state.y_m] for c in one.cores])
    assert np.allclose(np.hypot(*(x0[1:] - x0[:-1]).T), 10.0, atol=1e-6)


def test_a_lane_off_the_water_names_the_boat_and_the_shift() -> None:
    from simulator.errors import SimulatorParameterError

    mission = load_mission(bundled_mission_path())
    with pytest.raises(
        SimulatorParameterError, match=r"boat 2: its lane, the mission moved 1000 m .*geofence"
    ):
        SimFleet(2, mission.origin, mission=mission, lane_m=1000.0)  # Limfjorden is ~900 m wide
    with pytest.raises(SimulatorParameterError, match="lane_m"):
        SimFleet(2, mission.origin, mission=mission, lane_m=-1.0)


def _state(vid: int) -> dict:
    return {"schema": "oceano.state/1", "sysid": vid, "kind": "oceano", "x_m": 1.0, "y_m": 2.0}


def test_the_console_shows_gcs_names_whole_and_counts_in_words() -> None:
    from gcs.operator.console import FleetView

    view = FleetView("f")
    for vid, name in ((1, "gcs-vm-2221"), (1001, "gcs-vm-2222-standby")):
        view.gcs_token(f"oceano/f/gcs/{name}/owns/{vid // 1000}/1", True)
        view.apply(f"oceano/f/vessel/{vid}/state", _state(vid), 10.0)
    table = view.render(11.0)
    assert "2 vessels;" in table.splitlines()[0]
    rows = [line for line in table.splitlines() if line.split()[:1] in (["1"], ["1001"])]
    assert len(rows) == 2 and "gcs-vm-2221 " in rows[0] and "gcs-vm-2222-standby " in rows[1]
    header = table.splitlines()[1]
    # the status column still lines up under its title, past the longest name
    assert all(r.rindex(r.split()[-1]) == header.index("status") for r in rows), (header, rows)
    one = FleetView("f")
    one.apply("oceano/f/vessel/1/state", _state(1), 10.0)
    assert "1 vessel;" in one.render(11.0).splitlines()[0]


def test_the_demo_end_says_every_state_not_at_least_100_percent() -> None:
    from gcs.cli.demo import describe

    def summary(received: int) -> dict:
        return {
            "boats": {},
            "config": {"speed": 10},
            "published_states": {"1": 100},
            "consoles": {"c1": {"oceano/demo/vessel/1/state": received}},
            "ended": "time",
        }

    assert "consoles: 1 recording, each received every state the GCS published" in describe(
        summary(103)  # a state got both by a query and by a put counts twice
    )
    assert any("at least 99% of the states" in line for line in describe(summary(996 // 10)))


def test_the_state_db_closes_whole_and_a_reader_after_it_leaves_nothing(tmp_path: Path) -> None:
    db = tmp_path / "gcs.db"
    store = Store(db)
    assert (tmp_path / "gcs.db-wal").exists()  # WAL while it runs
    store.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gcs.db"]
    reader = sqlite3.connect(f"file:{db}?mode=ro", uri=True)  # as oceano replay --db, the demo
    assert reader.execute("SELECT count(*) FROM survey").fetchone() == (0,)
    reader.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gcs.db"]
    again = Store(db)  # WAL again on the next open, the file still ours
    assert again._db is not None
    assert again._db.execute("PRAGMA journal_mode").fetchone() == ("wal",)
    holder = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    holder.execute("BEGIN")
    holder.execute("SELECT count(*) FROM survey").fetchone()  # a reader mid-transaction
    again.close()  # cannot turn DELETE on under it: left in WAL, not raised
    holder.close()
    assert Store(db).load() == []
