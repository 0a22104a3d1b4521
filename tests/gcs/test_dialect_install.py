"""``oceano dialect install``: pymavlink's own ``mavlogdump.py --dialect oceano`` decodes every
frame.

The shared environment is never touched: each test installs into an overlay of the installed
pymavlink (a temporary package of links to its files, with real ``dialects/v10`` and ``v20``
folders) that comes first on the tools' PYTHONPATH, and runs the real ``mavlogdump.py``.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import dialect as mav
from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder
from gcs.records.dialect_install import MANIFEST, DialectInstallError, install, uninstall
from gcs.records.tlog import TlogWriter, read_tlog
from tests.procs import REPO

MAVLOGDUMP = (
    Path(sys.executable).parent / "mavlogdump.py"
)  # installed with pymavlink, beside the interpreter
OCEANO_IDS = sorted(i for i in mav.mavlink_map if 54000 <= i < 54100)


def _overlay(root: Path) -> Path:
    """A pymavlink package under ``root`` (returned: its ``dialects``): its own folders, links to
    the installed one's files (so whatever Python or a test writes stays in ``root``)."""
    real = Path(next(iter(importlib.util.find_spec("pymavlink").submodule_search_locations)))

    def mirror(src: Path, dst: Path) -> None:
        dst.mkdir(parents=True)
        for entry in src.iterdir():
            if entry.is_dir():
                if entry.name != "__pycache__":
                    mirror(entry, dst / entry.name)
            else:
                (dst / entry.name).symlink_to(entry)

    mirror(real, root / "pymavlink")
    return root / "pymavlink" / "dialects"


def _tree(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` but bytecode: what it is (a link's target or the bytes' hash)."""
    out = {}
    for p in sorted(folder.rglob("*")):
        if "__pycache__" in p.parts or p.is_dir():
            continue
        out[str(p.relative_to(folder))] = (
            os.readlink(p) if p.is_symlink() else str(hash(p.read_bytes()))
        )
    return out


def _message(msgid: int):
    """A message of ``msgid`` with every field set (arrays filled), as the boats and the GCS
    send."""
    cls = mav.mavlink_map[msgid]
    args = [
        [k % 7 for k in range(n)] if n else (b"x" if t == "char" else 3)
        for t, n in zip(cls.fieldtypes, cls.array_lengths)
    ]
    return cls(*args)


def _tlog(path: Path) -> int:
    """One of every oceano message, a real sample batch, and the GCS's standard frames; the record
    count."""
    boat, gcs = Encoder(3, 1), Encoder(dm.GCS_SYSTEM_ID, dm.GCS_COMPONENT_ID)
    with TlogWriter(path) as w:
        t = 1_800_000_000.0
        for msgid in OCEANO_IDS:
            w.write(
                t, (boat if msgid in (54000, 54001, 54004, 54008) else gcs).encode(_message(msgid))
            )
            t += 0.1
        w.write(t, boat.encode(dm.SampleBatch(tuple(realistic_samples(5)))))
        w.write(
            t,
            gcs.encode(
                mav.MAVLink_heartbeat_message(
                    mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3
                )
            ),
        )
        w.write(
            t,
            gcs.encode(
                mav.MAVLink_command_long_message(
                    3, 1, mav.MAV_CMD_DO_SET_MODE, 0, 1, 4, 0, 0, 0, 0, 0
                )
            ),
        )
    return sum(1 for _ in read_tlog(path, strict=True))


def _mavlogdump(site: Path, tlog: Path, mavlink20: bool = True) -> subprocess.CompletedProcess:
    # As a person runs it: no dialect from the environment, bytecode written beside the modules.
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("MAVLINK20", "MAVLINK_DIALECT", "PYTHONDONTWRITEBYTECODE")
    }
    env["PYTHONPATH"] = str(site)
    if mavlink20:
        env["MAVLINK20"] = "1"
    return subprocess.run(
        [sys.executable, str(MAVLOGDUMP), "--dialect", "oceano", str(tlog)],
        cwd=site,
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )


def _oceano(*args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run(
        [sys.executable, "-m", "gcs.cli", "dialect", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
    )


def test_after_install_stock_mavlogdump_decodes_every_frame_and_uninstall_restores_pymavlink(
    tmp_path: Path,
) -> None:
    dialects = _overlay(tmp_path / "site")
    tlog = tmp_path / "run.tlog"
    records = _tlog(tlog)
    before = _tree(dialects)
    refused = _mavlogdump(tmp_path / "site", tlog)  # the issue: no pymavlink.dialects.v20.oceano
    assert refused.returncode != 0 and "oceano" in refused.stderr
    done = _oceano("install", "--target", str(dialects))
    assert done.returncode == 0, done.stderr
    assert f"wrote    {dialects / 'v20' / 'oceano.py'}" in done.stdout
    for mavlink20 in (True, False):  # v20 with MAVLINK20=1, the v10 folder without it
        out = _mavlogdump(tmp_path / "site", tlog, mavlink20)
        assert out.returncode == 0, out.stderr
        types = [line.split()[2] for line in out.stdout.splitlines()]
        assert len(types) == records  # every frame decoded, one line each
        assert types == [mav.mavlink_map[i].msgname for i in OCEANO_IDS] + [
            "OCEANO_SAMPLE_BATCH",
            "HEARTBEAT",
            "COMMAND_LONG",
        ]
        assert "UNKNOWN" not in out.stdout and "BAD_DATA" not in out.stdout
    # MAVExplorer and other mavutil readers take the dialect from MAVLINK_DIALECT, not a flag.
    env = {k: v for k, v in os.environ.items() if k != "MAVLINK20"} | {
        "PYTHONPATH": str(tmp_path / "site"),
        "MAVLINK_DIALECT": "oceano",
    }
    read = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys; from pymavlink import mavutil\n"
            "m = mavutil.mavlink_connection(sys.argv[1])\n"
            "while (msg := m.recv_msg()) is not None: print(msg.get_type())",
            str(tlog),
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert read.returncode == 0, read.stderr
    assert read.stdout.split() == types
    assert (dialects / "v20" / "__pycache__").is_dir()  # the tool compiled our module there
    undone = _oceano("install", "--uninstall", "--target", str(dialects))
    assert undone.returncode == 0, undone.stderr
    assert (
        undone.stdout.count("removed") == 4 and "uninstalled" in undone.stdout
    )  # oceano.py, .xml in v10, v20
    assert _tree(dialects) == before and not (dialects / MANIFEST).exists()
    assert not list(dialects.glob("v*/__pycache__/oceano.*"))


def test_a_foreign_file_in_the_way_stops_the_install_before_anything_is_written(
    tmp_path: Path,
) -> None:
    dialects = _overlay(tmp_path / "site")
    foreign = dialects / "v10" / "oceano.py"
    foreign.write_text("# someone else's dialect\n")
    before = _tree(dialects)
    out = _oceano("install", "--target", str(dialects))
    assert out.returncode == 2 and "did not write" in out.stderr and "v10" in out.stderr
    assert _tree(dialects) == before and foreign.read_text() == "# someone else's dialect\n"
    with pytest.raises(DialectInstallError, match="not a pymavlink dialects folder"):
        install(tmp_path)


def test_pymavlinks_own_xml_is_kept_and_a_file_changed_since_install_is_left(
    tmp_path: Path,
) -> None:
    dialects = _overlay(tmp_path / "site")
    theirs = dialects / "v20" / "common.xml"
    theirs.unlink()
    theirs.write_bytes(b"<mavlink><!-- a newer pymavlink's --></mavlink>\n")  # differs from ours
    (dialects / "v10" / "minimal.xml").unlink()  # absent: ours is written
    changes = {(c.path.relative_to(dialects).as_posix(), c.action) for c in install(dialects)}
    assert ("v20/common.xml", "kept") in changes and ("v10/minimal.xml", "wrote") in changes
    assert (
        "v20/standard.xml",
        "kept",
    ) in changes  # the same bytes as ours: pymavlink's stays, unrecorded
    recorded = json.loads((dialects / MANIFEST).read_text())["files"]
    assert sorted(recorded) == [
        "v10/minimal.xml",
        "v10/oceano.py",
        "v10/oceano.xml",
        "v20/oceano.py",
        "v20/oceano.xml",
    ]
    assert (
        install(dialects) and json.loads((dialects / MANIFEST).read_text())["files"] == recorded
    )  # again: same
    (dialects / "v10" / "oceano.xml").write_text("<mavlink/>\n")  # edited by hand after the install
    gone = {(c.path.relative_to(dialects).as_posix(), c.action) for c in uninstall(dialects)}
    assert gone == {
        ("v10/minimal.xml", "removed"),
        ("v10/oceano.py", "removed"),
        ("v20/oceano.py", "removed"),
        ("v20/oceano.xml", "removed"),
        ("v10/oceano.xml", "left"),
    }
    assert (
        theirs.read_bytes().startswith(b"<mavlink><!-- a newer")
        and (dialects / "v10" / "oceano.xml").exists()
    )
    assert json.loads((dialects / MANIFEST).read_text())["files"] == {
        "v10/oceano.xml": recorded["v10/oceano.xml"]
    }


@pytest.mark.parametrize(
    "record",
    [
        {"kind": "oceano dialect install", "files": {"../../../victim": "0" * 64}},
        {"kind": "oceano dialect install", "files": {"/etc/passwd": "0" * 64}},
        {"kind": "something else", "files": {}},
        ["not", "a", "record"],
    ],
)
def test_a_record_naming_anything_outside_the_folders_is_refused(tmp_path: Path, record) -> None:
    dialects = _overlay(tmp_path / "site")
    (dialects / MANIFEST).write_text(json.dumps(record))
    with pytest.raises(DialectInstallError, match="install record"):
        uninstall(dialects)
