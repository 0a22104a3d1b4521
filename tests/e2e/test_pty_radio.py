"""Three SITL boats and the GCS on real serial devices through an emulated radio: ``oceano link
--radio sik --gcs-side serial-pty --boats-side serial-pty`` makes two ptys, the GCS opens one as
``serial:/dev/pts/N:57600`` and ``oceano sim --boats 3`` the other, as they would USB radios; the
boats complete their missions, the radio injected RADIO_STATUS after the heartbeats it forwarded,
and its buffer never overflowed; the GCS's pty, unplugged and plugged in again mid-mission
(``oceano link`` on SIGUSR1), is reopened and the fleet heard again. With ``--radio xbee`` the
GCS opens its side as ``xbee:PATH:57600`` and speaks API frames to the radio."""

from __future__ import annotations

import asyncio
import json
import signal
import time
from pathlib import Path

import pytest
import serial

import dialect as mav
from dialect.stream import Encoder, Frame, FrameParser
from gcs.sitl.relay import serve
from simulator.radio.sik import SikLink, SikParams
from tests.procs import ProcessGroup, leg_mission, read_states, wait_until, wait_until_async

pytestmark = pytest.mark.e2e

SPEED = 2.0  # 3 boats at 5 Hz on a loaded 2-core machine: see tests/e2e/test_restart_quiet.py
BOATS = (1, 2, 3)


def _devices(log: Path) -> dict | None:
    for line in log.read_text().splitlines() if log.exists() else []:
        if line.startswith("{") and '"radio"' in line:
            return json.loads(line)
    return None


@pytest.mark.parametrize(("radio", "gcs_form"), [("sik", "serial"), ("xbee", "xbee")])
def test_three_boats_complete_their_missions_over_a_radio_on_ptys(
    tmp_path: Path, radio: str, gcs_form: str
) -> None:
    missions = []
    for s in BOATS:
        f = tmp_path / f"m{s}.toml"
        f.write_text(leg_mission((0.0, 25.0 * s), (30.0, 25.0 * s), name=f"boat {s}"))
        missions += ["--mission", f"{s}:{f}"]
    states, link_json = tmp_path / "states.jsonl", tmp_path / "link.json"
    gcs_path = tmp_path / "gcs-radio"
    log = {name: tmp_path / f"{name}.log" for name in ("gcs", "link", "sim")}
    with ProcessGroup() as group:
        link = group.start(
            "link",
            "--radio",
            radio,
            "--gcs-side",
            f"serial-pty:{gcs_path}",  # a stable name: unplugged and plugged in again below
            "--boats-side",
            "serial-pty",
            "--speed",
            str(SPEED),
            "--json",
            "--stats-json",
            str(link_json),
            log=log["link"],
        )
        devices = wait_until(lambda: _devices(log["link"]), "the ptys", [link], timeout_s=30)
        assert devices["radio"] == radio
        assert devices["gcs_side"] == str(gcs_path) and gcs_path.is_symlink()
        assert devices["boats_side"].startswith("/dev/pts/")
        gcs = group.start(
            "gcs",
            "--link",
            f"{gcs_form}:{devices['gcs_side']}:57600",
            "--no-zenoh",
            "--states-out",
            str(states),
            "--time-scale",
            str(SPEED),
            *missions,
            "-v",
            log=log["gcs"],
        )
        sim = group.start(
            "sim",
            "--boats",
            str(len(BOATS)),
            "--gcs",
            f"serial:{devices['boats_side']}:57600",
            "--speed",
            str(SPEED),
            "--gcs-timeout",
            str(6 * SPEED),
            log=log["sim"],
        )

        def finished() -> bool:
            latest = {s["vessel"]: s for s in read_states(states)}
            return set(latest) == set(BOATS) and all(
                s.get("mission", {}).get("finished") for s in latest.values()
            )

        def heard() -> int:
            return len({s["vessel"] for s in read_states(states)})

        # Mid-mission the GCS's radio is pulled out and put back: the GCS reopens its device
        # and the fleet is heard again.
        wait_until(lambda: heard() == len(BOATS), "every boat heard", [link, gcs, sim])
        before = len(read_states(states))
        link.send_signal(signal.SIGUSR1)
        t0 = time.monotonic()
        wait_until(lambda: "reopened" in log["gcs"].read_text(), "the GCS reopened", [gcs])

        def heard_again() -> bool:
            return {s["vessel"] for s in read_states(states)[before:]} == set(BOATS)

        wait_until(heard_again, "the fleet heard again", [link, gcs, sim], timeout_s=30)
        heard_after_s = time.monotonic() - t0
        wait_until(finished, "the three missions finished", [link, gcs, sim], timeout_s=150)
        for p in (gcs, link, sim):
            p.send_signal(signal.SIGINT)  # the relay writes its report on the way out
        link.wait(15)
    report = json.loads(link_json.read_text())
    assert report["speed"] == SPEED and report["frames_sent"] > 0
    assert report["pty_replugs"] == 1
    # the serial link polls the path after 0.5 s, then 1 s, 2 s: the fleet is back within 3 s
    # (10 s allowed: a loaded machine delays every process)
    assert heard_after_s < 10.0, f"fleet heard {heard_after_s:.1f} s after the replug"
    print(f"fleet heard again {heard_after_s:.2f} s after the GCS's radio was replugged")
    if radio == "sik":
        radios = report["per_radio"]
        # RADIO_STATUS to each host after the heartbeats its radio forwarded
        assert radios["gcs"]["radio_status"] > 0 and radios["boats"]["radio_status"] > 0
        assert report["serial_overflow_bytes"] == 0  # the buffer never overflowed
        assert radios["boats"]["high_water_bytes"] < 1850
    else:
        # the GCS spoke API frames: a transmit status for each of its requests
        assert report["tx_requests"] > 0 and report["api_bad"] == 0
        assert report["tx_status_ok"] + report["tx_status_failed"] == report["tx_requests"]
        assert report["rx_packets"] > 0
    # The radio is no vessel: not in the states, never found (gcs.core.radio takes its reports).
    assert {s["vessel"] for s in read_states(states)} == set(BOATS)
    assert "vessel 51" not in log["gcs"].read_text()


def test_the_relay_on_two_ptys_carries_bytes_and_the_sik_radio_answers_heartbeats(
    tmp_path: Path,
) -> None:
    """In-process: ``serve`` with both sides ``serial-pty`` (one linked at a stable path), the
    SiK profile between, pyserial on each slave as the GCS and the boats would open them."""
    link_path = tmp_path / "gcs-radio"

    async def scenario():
        ready: asyncio.Future = asyncio.get_running_loop().create_future()
        stop = asyncio.Event()
        radio = SikLink(SikParams(air_rate_kbps=64))
        task = asyncio.ensure_future(
            serve(
                "serial-pty",
                f"serial-pty:{link_path}",
                stop=stop,
                on_ready=ready.set_result,
                radio=radio,
            )
        )
        addrs = await asyncio.wait_for(ready, 5.0)
        assert addrs["gcs"] == str(link_path) and addrs["boats"].startswith("/dev/pts/")
        boat = serial.serial_for_url(addrs["boats"], baudrate=57600, timeout=0)
        gcs = serial.serial_for_url(str(link_path), baudrate=57600, timeout=0)
        try:
            hb = Encoder(7, 1).encode(mav.mavlink_map[0](10, 3, 0, 0, 0, 3))
            boat.write(hb)
            at_gcs, at_boat = FrameParser(), FrameParser()
            got_gcs: list[Frame] = []
            got_boat: list[Frame] = []

            def heard() -> bool:
                got_gcs.extend(e for e in at_gcs.feed(gcs.read(4096)) if isinstance(e, Frame))
                got_boat.extend(e for e in at_boat.feed(boat.read(4096)) if isinstance(e, Frame))
                return bool(got_gcs and got_boat)

            await wait_until_async(heard, "the heartbeat and the radio's status")
            assert [(f.sysid, f.msgid) for f in got_gcs] == [(7, 0)]
            assert [(f.sysid, f.compid, f.msgid) for f in got_boat] == [(51, 68, 109)]
            assert got_boat[0].message.txbuf >= 98
        finally:
            boat.close()
            gcs.close()
            stop.set()
            core = await asyncio.wait_for(task, 5.0)
        assert core.gcs_peers == [str(link_path)] and not link_path.exists()

    asyncio.run(scenario())
