"""The configuration tree refuses every unknown or mistyped key, at any depth, naming it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from gcs.config import ConfigError, GcsConfig, config_from_dict, load_config
from gcs.core import CoreConfig


@pytest.mark.parametrize(
    "doc,where",
    [
        ({"planner": {"spacing": 2.0}}, "planner: unknown key 'spacing'"),
        (
            {"link": [{"url": "udpin:0.0.0.0:14550", "netwrok": 1}]},
            "link[0]: unknown key 'netwrok'",
        ),
        (
            {"zenoh": {"listen": ["tcp/127.0.0.1:7447"], "mdoe": "peer"}},
            "zenoh: unknown key 'mdoe'",
        ),
        ({"origin": {"lat_deg": 57.0, "lon_deg": 9.9, "alt": 3}}, "origin: unknown key 'alt'"),
        (
            {"mission": [{"vessel": 1, "file": "m.toml", "strat": True}]},
            "mission[0]: unknown key 'strat'",
        ),
        ({"admission": {"roster": [1], "retention": 60}}, "admission: unknown key 'retention'"),
        ({"limits": {"max_path_km": 5}}, "limits: unknown key 'max_path_km'"),
        ({"radio": {"rate_hz": "fast"}}, "radio.rate_hz = 'fast'"),
        ({"radio": {"uplink_reserve": 1.0}}, "radio.uplink_reserve = 1.0"),
        ({"planner": {"window_points": 41}}, "planner.window_points = 41"),
        (
            {"link": [{"url": "udpin:0.0.0.0:14550", "accept_unsigned": "yes"}]},
            "link[0].accept_unsigned = 'yes'",
        ),
        ({"registry": {"lost_after_s": True}}, "registry.lost_after_s = True"),
        ({"fleet": "a/b"}, "fleet = 'a/b'"),
        ({"fleet": "a$b"}, "fleet = 'a$b'"),  # the bus's rule for a key chunk, not a second one
        ({"source": "x"}, "unknown key 'source'"),
    ],
)
def test_every_table_and_key_is_checked(doc: dict, where: str) -> None:
    with pytest.raises(ConfigError) as info:
        config_from_dict(doc, "gcs.toml")
    assert str(info.value).startswith("gcs.toml: ") and where in str(info.value), str(info.value)


def test_defaults_are_the_cores_own() -> None:
    core, tree = CoreConfig(), GcsConfig().core()
    for name in (
        "baud",
        "rate_hz",
        "cycle_s",
        "uplink_reserve",
        "lost_after_s",
        "spacing_m",
        "window_points",
        "retention_s",
        "max_lead_s",
        "max_path_m",
        "max_points",
        "origin",
        "fleet",
    ):
        assert getattr(tree, name) == getattr(core, name), name


def test_a_full_file_reads_into_the_tree(tmp_path: Path) -> None:
    (tmp_path / "m.toml").write_text("")
    (tmp_path / "gcs.toml").write_text("""
fleet = "limfjord"
[radio]
rate_hz = 2
[admission]
roster = [1, 2, 1001]
[[link]]
url = "udpin:0.0.0.0:14550"
accept_unsigned = true
[[mission]]
sysid = 2
file = "m.toml"
[mavlink_out]
url = "udpout:127.0.0.1:14551"
""")
    cfg = load_config(tmp_path / "gcs.toml")
    core = cfg.core()
    assert (
        core.rate_hz == 2.0
        and core.roster == frozenset({1, 2, 1001})
        and cfg.links[0].accept_unsigned
    )
    assert cfg.missions[0].vid == 2 and Path(cfg.missions[0].file) == tmp_path / "m.toml"
    assert cfg.mavlink_outs[0].url == "udpout:127.0.0.1:14551"


def test_the_gcs_refuses_a_nested_typo_before_it_starts(tmp_path: Path) -> None:
    bad = tmp_path / "gcs.toml"
    bad.write_text('[[link]]\nurl = "udpin:127.0.0.1:0"\nnetwrok = 1\n')
    out = subprocess.run(
        [sys.executable, "-m", "gcs.cli", "gcs", "--config", str(bad), "--no-zenoh"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2 and "gcs.toml: link[0]: unknown key 'netwrok'" in out.stderr
    assert "Traceback" not in out.stderr
