"""Three SITL boats and the GCS on real serial devices through an emulated radio, one test for each
profile (``transparent``, ``sik``, ``sik-multipoint``, ``xbee``): ``oceano link --radio R --gcs-side
serial-pty --boats-side serial-pty`` makes two ptys, the GCS opens one as
``serial:/dev/pts/N:57600`` (``xbee:PATH:57600`` on the XBee, speaking API frames to the radio) and
``oceano sim --boats 3`` the other, as they would USB radios, and the boats complete their missions.
The GCS's pty, unplugged and plugged in again mid-mission (``oceano link`` on SIGUSR1), is reopened
and the fleet heard again within 3 s (wall: a hand on a plug). On SiK the radio injected
RADIO_STATUS after the heartbeats it forwarded (the boats' too: they beat for it under the plan),
neither buffer overflowed, and the link dropped for 6 s (``--outage``, every 20 s of link time, so
that whenever the processes came up each boat's mission spans one) comes back with every boat heard
and its mission going on within 3 cycles. A GCS told its radio is a SiK (``--radio-profile sik``)
plans by the radio's TDM and its one boat (one boat per pair) finishes its mission. The four
profiles' runs are one module fixture, two at a time (they mostly wait), each judged by its
profile's test. The outages are judged in link time (the relay's ``started_unix`` and the GCS's
tlog), never by the test's own clock."""

from __future__ import annotations

import asyncio
import json
import signal
import struct
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest
import serial

import dialect as mav
from dialect import telemetry_codec as tc
from dialect.stream import Encoder, Frame, FrameParser
from gcs.core import CoreConfig
from gcs.sitl.relay import serve
from simulator.radio.sik import SikLink, SikParams
from simulator.vehicle.radioflow import MAX_CYCLES_A_FRAME
from tests.procs import (
    ProcessGroup,
    leg_mission,
    pty_devices,
    read_states,
    wait_until,
    wait_until_async,
)

#: (the module fixture runs in the first test's setup: four runs, two at a time, each up to ~5 min
#: before its own waits give up)
pytestmark = [pytest.mark.e2e, pytest.mark.timeout(900)]

SPEED = 2.0  # 3 boats at 5 Hz on a loaded 2-core machine: see tests/e2e/test_restart_quiet.py
BOATS = (1, 2, 3)
CYCLE_S = 1.0  # the link plan's cycle (the GCS's default)
#: After an outage a boat is heard again within this many cycles: its telemetry comes at least every
#: MAX_CYCLES_A_FRAME cycles however full its radio (simulator/vehicle/radioflow.py: the radio's
#: buffer filled in the outage and the boat's flow control thins it), and one more for its
#: delivery (the radio's TDM turn and its buffer ahead of the frame, or its slot moved as it was
#: found again).
#: Measured: 0.04-2.58 s over 31 recoveries (runs of this file and of main's one-outage test,
#: load 1.5-7.7), 2 of them over 2 s (the old bound, 2 cycles: a flake of its own) and 1.89 s.
BACK_CYCLES = MAX_CYCLES_A_FRAME + 1
#: SiK: the link drops both ways for OUTAGE_S every OUTAGE_EVERY_S of link time from OUTAGE_EVERY_S
#: on. One outage at a fixed time was luck: a loaded machine started the GCS and the boats ~40 s of
#: link time after the relay, and boat 3's mission was not yet uplinked at 45 s. A 60 m leg is
#: ~34 s of sailing (+6 s an outage), longer than a period, an outage and 5 cycles (31 s):
#: every boat's mission spans at least one outage, whenever it began.
OUTAGE_EVERY_S, OUTAGE_S = 20.0, 6.0
OUTAGES = tuple((k * OUTAGE_EVERY_S, k * OUTAGE_EVERY_S + OUTAGE_S) for k in range(1, 12))
#: Link time (s) after an outage's start in which the GCS may still log a frame the radio delivered
#: before it: the GCS's tlog stamps a frame when the GCS reads it (its wall clock, mapped to link
#: time), so a loaded GCS read late. 0.2 s held for one outage a run; with eleven a run a full
#: suite (load ~3) logged one at 0.221 s (0.11 s wall at SPEED 2). A radio that kept delivering
#: would be heard all through the outage's 6 s.
OUTAGE_EDGE_S = 0.5


def _tlog(path: Path) -> list[tuple[float, Frame]]:
    """``(t_unix_s, frame)`` of every record of a tlog (8-byte big-endian µs, then the frame)."""
    data, out, i = path.read_bytes(), [], 0
    parser = FrameParser(datagram=True)
    while i + 10 <= len(data):
        (t_us,) = struct.unpack(">Q", data[i : i + 8])
        j = i + 8
        if data[j] == 0xFD:
            n = 12 + data[j + 1] + (13 if data[j + 2] & 1 else 0)
        else:
            n = 8 + data[j + 1]
        out += [(t_us * 1e-6, e) for e in parser.feed(data[j : j + n]) if isinstance(e, Frame)]
        i = j + n
    return out


#: The profiles and how the GCS opens its side, the longest run (SiK's, with its outages) first.
PROFILES = {"sik": "serial", "xbee": "xbee", "sik-multipoint": "serial", "transparent": "serial"}
#: Runs at once: two, as the suite's other worker runs beside them. Four at once (12 processes
#: starting together, load 7.7) took 64 s against 111 s one by one, but the replug's and the
#: outage's margins shrank (2.02 s of 3 s; 2.48 s of 3 cycles).
AT_ONCE = 2


@dataclass
class Run:
    """One profile's run: where its files are, what the relay printed, when the test unplugged the
    GCS's pty (wall s), or why the run failed."""

    dir: Path
    devices: dict | None = None
    unplugged: float = 0.0
    error: BaseException | None = None


def _sail(tmp_path: Path, radio: str, gcs_form: str) -> Run:
    """The relay on ``radio``, the GCS and the three boats on its ptys; the GCS's pty replugged
    once every boat is heard; back when the missions have finished and the relay has written its
    report."""
    run = Run(tmp_path)
    sik = radio == "sik"
    leg_m = 60.0 if sik else 30.0  # the SiK run's missions span an outage
    missions = []
    for s in BOATS:
        # from where boat s lies (0, -10 (s - 1)) m, east: no approach to sail first (they had
        # 25-95 m of it, 12-48 s of link time)
        y = -10.0 * (s - 1)
        f = tmp_path / f"m{s}.toml"
        f.write_text(leg_mission((0.0, y), (leg_m, y), name=f"boat {s}"))
        missions += ["--mission", f"{s}:{f}"]
    states, link_json, tlog = tmp_path / "states.jsonl", tmp_path / "link.json", tmp_path / "t.tlog"
    gcs_path = tmp_path / "gcs-radio"
    log = {name: tmp_path / f"{name}.log" for name in ("gcs", "link", "sim")}
    windows = ",".join(f"{a:g}:{b - a:g}" for a, b in OUTAGES)
    outage = ["--outage", windows] if sik else []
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
            *outage,
            "--json",
            "--stats-json",
            str(link_json),
            log=log["link"],
        )
        devices = wait_until(lambda: pty_devices(log["link"]), "the ptys", [link], timeout_s=30)
        run.devices = devices
        assert gcs_path.is_symlink()  # (the relay removes it as it stops)
        gcs = group.start(
            "gcs",
            "--link",
            f"{gcs_form}:{devices['gcs_side']}:57600",
            "--no-zenoh",
            "--states-out",
            str(states),
            "--tlog",
            str(tlog),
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
        if sik:  # the replug (judged below) away from the outages: 1-3 s after one ended
            wait_until(
                lambda: (
                    OUTAGE_S + 1.0 < _link_s(run, time.time()) % OUTAGE_EVERY_S < OUTAGE_S + 3.0
                ),
                "a quiet spell of the link",
                [link, gcs, sim],
            )
        before = len(read_states(states))
        run.unplugged = time.time()
        link.send_signal(signal.SIGUSR1)
        wait_until(lambda: "reopened" in log["gcs"].read_text(), "the GCS reopened", [gcs])

        def heard_again() -> bool:
            return {s["vessel"] for s in read_states(states)[before:]} == set(BOATS)

        wait_until(heard_again, "the fleet heard again", [link, gcs, sim], timeout_s=30)
        wait_until(finished, "the three missions finished", [link, gcs, sim], timeout_s=150)
        for p in (gcs, link, sim):
            p.send_signal(signal.SIGINT)  # the relay writes its report on the way out
        link.wait(15)
    return run


def _link_s(run: Run, t_unix: float) -> float:
    """Link time (simulated s since the relay started) of a wall-clock instant."""
    assert run.devices is not None
    return (t_unix - run.devices["started_unix"]) * SPEED


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Run]:
    """Every profile's run, :data:`AT_ONCE` at a time: each mostly waits on its link (~8 CPU s
    for its 20-40 s, a quarter of a core or less), and the four one after another were ~110 s of
    a worker's time. A run that failed keeps its error for its own test to raise."""

    dirs = {radio: tmp_path_factory.mktemp(radio) for radio in PROFILES}  # (not thread-safe)

    def one(radio: str) -> Run:
        where = dirs[radio]
        try:
            return _sail(where, radio, PROFILES[radio])
        except BaseException as exc:  # judged (raised) by the profile's own test
            return Run(where, error=exc)

    with ThreadPoolExecutor(AT_ONCE) as pool:
        return dict(zip(PROFILES, pool.map(one, PROFILES), strict=True))


@pytest.mark.parametrize("radio", PROFILES)
def test_three_boats_complete_their_missions_over_a_radio_on_ptys(
    runs: dict[str, Run], radio: str
) -> None:
    run = runs[radio]
    if run.error is not None:
        raise run.error
    sik = radio == "sik"
    link_json, tlog, states = run.dir / "link.json", run.dir / "t.tlog", run.dir / "states.jsonl"
    log = {name: run.dir / f"{name}.log" for name in ("gcs", "link", "sim")}
    unplugged = run.unplugged
    devices = run.devices
    assert devices is not None
    assert devices["radio"] == radio
    assert devices["gcs_side"] == str(run.dir / "gcs-radio")
    assert devices["boats_side"].startswith("/dev/pts/")
    report = json.loads(link_json.read_text())
    assert report["speed"] == SPEED and report["frames_sent"] > 0
    assert report["pty_replugs"] == 1
    # The boats' frames the GCS took: nothing from the replug until it reopens its device, then
    # every boat again within the 3 s. A replug is a wall-clock event (a hand on a USB
    # plug; the GCS polls the path 0.5 s, then 1 s, later), so it is judged in wall seconds, where
    # the boats' link at SPEED runs SPEED cycles a second: quiet 0.95-1.0 s, 1.9 s at load 6.
    heard_wall = [(t, f) for t, f in _tlog(tlog) if f.sysid in BOATS]
    gap = 0.1 / SPEED
    back = max(min(t for t, f in heard_wall if t > unplugged + gap and f.sysid == s) for s in BOATS)
    heard_after_s = back - unplugged
    heard_at = [(_link_s(run, t), f) for t, f in heard_wall]  # link time, for the outage
    assert heard_after_s < 3.0, f"fleet heard {heard_after_s:.1f} s after the replug"
    print(f"{radio}: fleet heard again {heard_after_s:.2f} s (wall) after the replug")
    if sik:
        radios = report["per_radio"]
        # RADIO_STATUS to each host after the heartbeats its radio forwarded
        assert radios["gcs"]["radio_status"] > 0 and radios["boats"]["radio_status"] > 0
        assert report["serial_overflow_bytes"] == 0  # the buffer never overflowed
        assert radios["boats"]["high_water_bytes"] < 1850
        _outage_recovered(report, heard_at)
    elif radio == "xbee":
        # the GCS spoke API frames: a transmit status for each of its requests
        assert report["tx_requests"] > 0 and report["api_bad"] == 0
        assert report["tx_status_ok"] + report["tx_status_failed"] == report["tx_requests"]
        assert report["rx_packets"] > 0
    elif radio == "sik-multipoint":
        assert report["unassigned"] == 0 and set(report["per_radio"]) >= {"node1", "gcs"}
    # The radio is no vessel: not in the states, never found (gcs.core.radio takes its reports).
    assert {s["vessel"] for s in read_states(states)} == set(BOATS)
    assert "vessel 51" not in log["gcs"].read_text()


def _outage_recovered(report: dict, heard_at: list[tuple[float, Frame]]) -> None:
    """The outages in the relay's report and in what the GCS heard (link time): nothing from the
    boats inside one; and each boat, across every outage its mission spanned (its path begun
    before, its end not reached 5 cycles after: at least one, see :data:`OUTAGES`), heard again
    within :data:`BACK_CYCLES` cycles, its mission where it was or further on, and on within 2
    cycles more."""
    assert report["outages_s"] == [list(w) for w in OUTAGES]
    assert report["dropped_outage"] > 0
    for a, b in OUTAGES:  # (what left the radio before it, read by the GCS: OUTAGE_EDGE_S)
        assert not [t for t, _ in heard_at if a + OUTAGE_EDGE_S < t < b], (
            f"heard in the outage at {a:g} s"
        )
    steps = CoreConfig().steps

    def index(f: Frame) -> int | None:
        if f.msgid != mav.MAVLINK_MSG_ID_OCEANO_TELEMETRY:
            return None
        status = tc.unpack(f.message.time_boot_ms, bytes(f.message.data), steps)[0]
        return status.path[2] if status.path else None

    for s in BOATS:
        mine = [(t, i) for t, f in heard_at if f.sysid == s and (i := index(f)) is not None]
        assert mine, f"boat {s}: no path heard"
        began = mine[0][0]
        end = max(i for _, i in mine)
        ended = min(t for t, i in mine if i == end)
        spanned = [
            (a, b) for a, b in OUTAGES if began <= a and b + (BACK_CYCLES + 2) * CYCLE_S < ended
        ]
        assert spanned, f"boat {s}: its path from {began:.1f} s to {ended:.1f} s spans no outage"
        for a, b in spanned:
            last = [i for t, i in mine if t <= a + 0.2]
            first = [(t, i) for t, i in mine if t >= b]
            t_back, i_back = first[0]
            assert t_back - b <= BACK_CYCLES * CYCLE_S, (
                f"boat {s} heard {t_back - b:.2f} s after {a:g} s"
            )
            assert i_back >= last[-1]  # the mission went on where it was (it sailed on meanwhile)
            later = [i for t, i in first if t <= t_back + 2 * CYCLE_S]
            assert max(later) > last[-1], f"boat {s}: no progress within 2 cycles after {a:g} s"
            print(
                f"boat {s}: heard {t_back - b:.2f} s after the outage at {a:g} s, "
                f"index {last[-1]} -> {i_back}"
            )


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


def test_a_gcs_on_a_sik_profile_plans_by_the_radio_and_its_boat_finishes(tmp_path: Path) -> None:
    """``oceano gcs --radio-profile sik`` over a SiK pair on ptys, one boat (one boat per pair):
    the plan is the radio's (a slot of the whole cycle, no TDMA of ours), and the mission ends."""
    mission = tmp_path / "m1.toml"
    mission.write_text(leg_mission((0.0, 0.0), (20.0, 0.0), name="boat 1"))  # from where it lies
    states, link_json = tmp_path / "states.jsonl", tmp_path / "link.json"
    log = {name: tmp_path / f"{name}.log" for name in ("gcs", "link", "sim")}
    with ProcessGroup() as group:
        link = group.start(
            "link",
            "--radio",
            "sik",
            "--gcs-side",
            "serial-pty",
            "--boats-side",
            "serial-pty",
            "--speed",
            str(SPEED),
            "--json",
            "--stats-json",
            str(link_json),
            log=log["link"],
        )
        devices = wait_until(lambda: pty_devices(log["link"]), "the ptys", [link], timeout_s=30)
        gcs = group.start(
            "gcs",
            "--link",
            f"serial:{devices['gcs_side']}:57600",
            "--radio-profile",
            "sik",
            "--no-zenoh",
            "--states-out",
            str(states),
            "--time-scale",
            str(SPEED),
            "--mission",
            f"1:{mission}",
            "-v",
            log=log["gcs"],
        )
        sim = group.start(
            "sim",
            "--boats",
            "1",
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
            return latest.get(1, {}).get("mission", {}).get("finished", False)

        wait_until(finished, "the mission finished", [link, gcs, sim], timeout_s=90)
        for p in (gcs, link, sim):
            p.send_signal(signal.SIGINT)
        link.wait(15)
    text = log["gcs"].read_text()
    assert "sik at 64 kbit/s: the radio's TDM is the channel (2 radios, 3167 B/s" in text
    assert "1 vessel, 5 Hz, 1 s cycle" in text  # the asked rate: the radio carries it
    report = json.loads(link_json.read_text())
    assert report["serial_overflow_bytes"] == 0 and report["per_radio"]["boats"]["packets"] > 0
    assert {s["vessel"] for s in read_states(states)} == {1}
