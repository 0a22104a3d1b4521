"""The generated dialect module is mavgen's output, untouched, and its ids collide with nothing."""

from __future__ import annotations

import re
from pathlib import Path

import pymavlink

from dialect import generate
from dialect._generated import oceano as mav
from dialect.messages import OCEANO_MESSAGE_IDS


def test_regenerating_gives_identical_bytes(tmp_path: Path) -> None:
    out = generate.generate_python(tmp_path / "oceano.py")
    assert out.read_bytes() == generate.PYTHON_OUT.read_bytes(), (
        "dialect/_generated/oceano.py differs from mavgen's output: "
        "run `python -m dialect.generate`"
    )


def test_common_messages_stay_available() -> None:
    for name in (
        "HEARTBEAT",
        "GLOBAL_POSITION_INT",
        "ATTITUDE",
        "MISSION_ITEM_INT",
        "COMMAND_LONG",
        "HIGH_LATENCY2",
        "SCALED_IMU",
    ):
        assert hasattr(mav, f"MAVLINK_MSG_ID_{name}")
    assert len(mav.mavlink_map) > 200


def test_ids_collide_with_no_dialect_pymavlink_ships() -> None:
    root = Path(pymavlink.__file__).parent / "dialects"
    xmls = sorted(root.glob("v*/*.xml"))
    assert len(xmls) > 10, "pymavlink's dialect XML files were not found"
    ours = {int(m) for m in re.findall(r'<message id="(\d+)"', generate.XML_PATH.read_text())}
    assert ours == set(OCEANO_MESSAGE_IDS)
    for xml in xmls:
        theirs = {
            int(m) for m in re.findall(r'<message id="(\d+)"', xml.read_text(errors="replace"))
        }
        if xml.name in ("common.xml", "all.xml"):
            assert not ours & theirs, xml.name
        else:
            assert not ours & theirs, f"{xml.parent.name}/{xml.name} uses {sorted(ours & theirs)}"


def test_oceano_xml_includes_common() -> None:
    assert "<include>common.xml</include>" in generate.XML_PATH.read_text()
