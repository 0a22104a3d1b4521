"""Files an operator names over the bus (``assign mission=``, ``survey area= lines=``): a FIFO,
``/dev/zero``, a path out of the allowed folders, a missing one and a symbolic link out are refused
at once with one message that tells nothing of the host's files, while ``status`` goes on
answering; a bundled name (``limfjord``) and a file in the allowed folder work. Against a real
``oceano gcs`` over Zenoh."""

from __future__ import annotations

import os
import shutil
import socket
import threading
import time
from pathlib import Path

import pytest
import zenoh

from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder
from gcs.bus import BusConfig, send_command
from planner.mission import BUNDLED_MISSIONS, bundled_mission_path
from tests.procs import free_tcp_port, free_udp_port, oceano_process, wait_until

pytestmark = pytest.mark.e2e
#: A refusal must come this fast (s): it is decided by a stat, no read is waited for (a loaded CI
#: machine answers a status in ~20 ms; today's GCS blocks its loop on the FIFO until the bus's 5 s).
REFUSAL_BOUND_S = 1.0
REFUSED = "not a file in the allowed mission folders"


def _mission_folder(folder: Path) -> Path:
    """The bundled mission and the water it names, copied into ``folder``; returns the mission."""
    folder.mkdir()
    src = bundled_mission_path()
    shutil.copy(src, folder / "survey.toml")
    shutil.copy(src.parent / "limfjord_water.geojson", folder / "limfjord_water.geojson")
    return folder / "survey.toml"


def test_named_files_are_refused_at_once_alike_and_status_goes_on(tmp_path) -> None:
    allowed = _mission_folder(tmp_path / "missions")
    outside = _mission_folder(tmp_path / "elsewhere")  # a valid mission, out of the folders
    fifo = allowed.parent / "pipe.toml"
    os.mkfifo(fifo)
    (allowed.parent / "out.toml").symlink_to(outside)
    port, zport = free_udp_port(), free_tcp_port()
    endpoint = f"tcp/127.0.0.1:{zport}"
    boat = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    enc = Encoder(1, 1)
    # The GCS's own mission (for vessel 9, never heard) makes its folder the allowed one.
    with (
        oceano_process(
            "gcs",
            "--link",
            f"udpin:127.0.0.1:{port}",
            "--zenoh-listen",
            endpoint,
            "--mission",
            f"9:{allowed}",
        ) as gcs,
        zenoh.open(BusConfig.client([endpoint], connect_timeout_s=30.0).to_zenoh()) as session,
    ):

        def ask(payload: dict, timeout_s: float = 10.0) -> dict:
            return send_command(session, "default", payload, timeout_s)

        def heard() -> bool:
            for b in dm.split_batches(realistic_samples(5), 5):
                boat.sendto(enc.encode(b), ("127.0.0.1", port))
            try:
                return bool(ask({"verb": "status"}, 1.0)["result"]["vessels"])
            except Exception:
                return False

        try:
            wait_until(heard, "the GCS to serve commands and know vessel 1", [gcs])
            answered, stop = [], threading.Event()

            def keep_asking() -> None:  # status, all the while the bad files are named
                while not stop.is_set():
                    t = time.monotonic()
                    answered.append((ask({"verb": "status"}, 5.0)["ok"], time.monotonic() - t))

            watcher = threading.Thread(target=keep_asking)
            watcher.start()
            replies, surveys = {}, {}
            for name in (
                str(fifo),
                "/dev/zero",
                str(outside),
                str(allowed.parent / "nope.toml"),
                str(allowed.parent / "out.toml"),
                "../elsewhere/survey.toml",
                "pipe.toml",
            ):
                t = time.monotonic()
                replies[name] = (
                    ask({"verb": "assign", "vessel": 1, "mission": name}, 15.0),
                    time.monotonic() - t,
                )
            for kind in ("area", "lines"):  # the survey's loaders share the path
                t = time.monotonic()
                surveys[kind] = (
                    ask(
                        {"verb": "survey", "id": kind, "vessels": [1], "area": str(fifo)}
                        | ({"lines": "/dev/zero", "area": "limfjord"} if kind == "lines" else {}),
                        15.0,
                    ),
                    time.monotonic() - t,
                )
            wait_until(lambda: len(answered) >= 3, "status replies alongside", [gcs])
            stop.set()
            watcher.join()
            good = ask({"verb": "assign", "vessel": 1, "mission": str(allowed)})
            by_name = ask({"verb": "assign", "vessel": 1, "mission": "limfjord"})
            relative = ask({"verb": "assign", "vessel": 1, "mission": "survey.toml"})
            status = ask({"verb": "status"})["result"]
        finally:
            boat.close()
            try:  # today's GCS sits in open() on the FIFO: a writer lets it go
                os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
            except OSError:
                pass
    for name, (reply, took_s) in replies.items():
        assert not reply["ok"], name
        assert took_s <= REFUSAL_BOUND_S, (name, took_s, reply)
        assert reply["error"]["type"] == "OperatorFileError", (name, reply)
        # one message for missing, forbidden and not regular: only the name as given, no host path
        assert reply["error"]["message"] == f"assign: mission {name!r}: {REFUSED}", reply
    for kind, (reply, took_s) in surveys.items():
        name = str(fifo) if kind == "area" else "/dev/zero"
        assert not reply["ok"] and took_s <= REFUSAL_BOUND_S, (kind, took_s, reply)
        assert reply["error"] == {
            "type": "OperatorFileError",
            "message": f"survey: {kind} {name!r}: not a file in the allowed {kind} folders",
        }, reply
    assert all(ok for ok, _ in answered) and max(s for _, s in answered) <= REFUSAL_BOUND_S, (
        answered
    )
    assert good["ok"] and relative["ok"] and by_name["ok"], (good, relative, by_name)
    assert (
        by_name["result"]["points"] == good["result"]["points"] > 100
    )  # the same mission, by its name
    assert "limfjord" in BUNDLED_MISSIONS
    files = status["service"]["files"]
    assert (
        files["refused"] == len(replies) + len(surveys)
        and files["read"] == 3
        and files["timeouts"] == 0
    ), files
