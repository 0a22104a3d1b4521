"""The GCS and three SITL boats on pty serial devices through an emulated SiK radio pair, with the
radio's own status: ``oceano link --radio sik`` injects RADIO_STATUS (system 51) after each
HEARTBEAT it forwards, and the GCS takes it as the radio's, never as a vessel. ``status`` (over
Zenoh) shows the radio's rssi, noise and txbuf and no vessel 51, the report is on the bus
(``network/0/radio``), a mission uploaded through the GCS's MAVLink proxy (a pymavlink client on
``--mavlink-out``) is sailed with the two given on the command line, and the GCS's radio buffer
stays below full all along (the relay's high-water mark and overflow counters)."""

from __future__ import annotations

import json
import math
import signal
import socket
import time
from pathlib import Path

import pytest

import dialect as mav
from gcs.bus import BusConfig, FleetBus, send_command
from gcs.bus.keys import network_key
from simulator.radio.sik import SERIAL_BUFFER_BYTES
from tests.procs import (
    ProcessGroup,
    free_tcp_port,
    free_udp_port,
    leg_mission,
    pty_devices,
    read_states,
    wait_until,
)

pytestmark = pytest.mark.e2e

SPEED = 2.0  # as tests/e2e/test_pty_radio.py: 3 boats at 5 Hz on a loaded 2-core machine
FLEET = "sik"
ORIGIN = (57.0525, 9.9270)  # the fleet's default origin (tests.procs.leg_mission's)


class ProxyClient:
    """A ground station on a UDP socket that the GCS's ``--mavlink-out udpout:`` sends to."""

    def __init__(self, port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))
        self.sock.settimeout(0.05)
        self.mav = mav.MAVLink(None, 255, mav.MAV_COMP_ID_MISSIONPLANNER)
        self.peer: tuple[str, int] | None = None

    def close(self) -> None:
        self.sock.close()

    def send(self, msg) -> None:
        assert self.peer is not None
        self.sock.sendto(msg.pack(self.mav), self.peer)
        self.mav.seq = (self.mav.seq + 1) % 256

    def wait_type(self, name: str, timeout_s: float = 30.0, **fields):
        """The next message ``name`` with ``fields`` (polled: a condition, not a wait for time)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                data, addr = self.sock.recvfrom(65536)
            except TimeoutError:
                continue
            self.peer = addr
            for m in self.mav.parse_buffer(data) or []:
                if m.get_type() == name and all(getattr(m, k) == v for k, v in fields.items()):
                    return m
        raise AssertionError(f"no {name} {fields} from the proxy within {timeout_s} s")


def _item(seq: int, east_m: float, north_m: float) -> object:
    lat = ORIGIN[0] + north_m / 111_320.0
    lon = ORIGIN[1] + east_m / (111_320.0 * math.cos(math.radians(ORIGIN[0])))
    return mav.MAVLink_mission_item_int_message(
        1,
        1,
        seq,
        mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT if seq else mav.MAV_FRAME_GLOBAL_INT,
        mav.MAV_CMD_NAV_WAYPOINT,
        0,
        1,
        0.0,
        2.0,
        0.0,
        0.0,
        int(round(lat * 1e7)),
        int(round(lon * 1e7)),
        0.0,
    )


def test_the_sik_radio_is_reported_never_a_vessel_and_its_buffer_never_fills(
    tmp_path: Path,
) -> None:
    missions = []
    # From where boat s lies, (0, -10 (s - 1)) m: no 60-95 m approach first. 50 m: the RADIO_STATUS
    # and uplink reports judged below come about one a GCS second (30 m legs: 24, bound 20).
    for s in (2, 3):
        f = tmp_path / f"m{s}.toml"
        y = -10.0 * (s - 1)
        f.write_text(leg_mission((0.0, y), (50.0, y), name=f"boat {s}"))
        missions += ["--mission", f"{s}:{f}"]
    states, link_json = tmp_path / "states.jsonl", tmp_path / "link.json"
    log = {name: tmp_path / f"{name}.log" for name in ("gcs", "link", "sim")}
    router = f"tcp/127.0.0.1:{free_tcp_port()}"
    proxy_port = free_udp_port()
    client = ProxyClient(proxy_port)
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
            "--fleet",
            FLEET,
            "--zenoh-listen",
            router,
            "--mavlink-out",
            f"udpout:127.0.0.1:{proxy_port}",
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
            "3",
            "--gcs",
            f"serial:{devices['boats_side']}:57600",
            "--speed",
            str(SPEED),
            "--gcs-timeout",
            str(6 * SPEED),
            log=log["sim"],
        )
        procs = [link, gcs, sim]
        try:
            wait_until(
                lambda: log["gcs"].exists() and "GCS up" in log["gcs"].read_text(),
                "the GCS up",
                procs,
            )
            with FleetBus(
                BusConfig(fleet=FLEET, mode="client", connect=(router,), listen=())
            ) as bus:
                radio_puts: list[dict] = []
                bus.session.declare_subscriber(
                    network_key(FLEET, 0),
                    lambda s: radio_puts.append(json.loads(s.payload.to_bytes())),
                )

                def status() -> dict | None:
                    reply = send_command(bus, None, {"verb": "status"}, 5.0)
                    return reply["result"] if reply["ok"] else None

                def fleet_and_radio() -> dict | None:
                    s = status()
                    ok = (
                        s is not None
                        and sorted(v["vessel"] for v in s["vessels"]) == [1, 2, 3]
                        and s["radios"].get("0", {}).get("radios")
                        and s["plans"].get("0", {}).get("vessels", 0) >= 3  # every boat joined
                    )
                    return s if ok else None

                s = wait_until(fleet_and_radio, "three boats and the radio in status", procs)
                (radio,) = s["radios"]["0"]["radios"]
                assert (radio["sysid"], radio["compid"]) == (51, 68)
                # the channel model's -70 dBm signal and -115 dBm noise, both ends
                assert -80 < radio["rssi_dbm"] < -60 and -80 < radio["remrssi_dbm"] < -60
                assert -125 < radio["noise_dbm"] < -105
                assert 50 <= radio["txbuf_pct"] <= 100 and radio["rxerrors"] == 0
                assert s["plans"]["0"]["vessels"] == 3  # three slots: none for the radio
                wait_until(lambda: len(radio_puts) >= 2, "the radio's reports on the bus", procs)
                assert radio_puts[-1]["schema"] == "oceano.radio/1"
                assert radio_puts[-1]["radio"] == radio["radio"]

                # Boat 1's mission comes from a ground station, through the proxy and the radio.
                client.wait_type("HEARTBEAT", timeout_s=60)
                # home, then two waypoints east from where boat 1 lies (it sailed 25 m north first)
                items = [_item(k, e, n) for k, (e, n) in enumerate([(0, 0), (25, 0), (50, 0)])]
                client.send(mav.MAVLink_mission_count_message(1, 1, len(items)))
                for _ in items:
                    client.send(items[client.wait_type("MISSION_REQUEST_INT").seq])
                assert client.wait_type("MISSION_ACK").type == mav.MAV_MISSION_ACCEPTED
                reply = wait_until(
                    lambda: send_command(bus, None, {"verb": "start", "vessel": 1}, 5.0),
                    "the start of boat 1's mission",
                    procs,
                )
                assert reply["ok"], reply

                def finished() -> bool:
                    latest = {p["vessel"]: p for p in read_states(states)}
                    return set(latest) == {1, 2, 3} and all(
                        p.get("mission", {}).get("finished") for p in latest.values()
                    )

                wait_until(finished, "the three missions finished", procs, timeout_s=240)
                end = status()
                assert end is not None and sorted(v["vessel"] for v in end["vessels"]) == [1, 2, 3]
                uplink = end["radios"]["0"]["uplink"]
                assert uplink["reports"] >= 20 and uplink["held"] == 0
        finally:
            client.close()
            for p in procs:
                p.send_signal(signal.SIGINT)  # the relay writes its report on the way out
            link.wait(15)
    report = json.loads(link_json.read_text())
    gcs_radio = report["per_radio"]["gcs"]
    assert gcs_radio["radio_status"] >= 20 and gcs_radio["overflow_bytes"] == 0
    assert gcs_radio["high_water_bytes"] < SERIAL_BUFFER_BYTES  # the mission upload's included
    assert report["serial_overflow_bytes"] == 0
    assert "vessel 51" not in log["gcs"].read_text()
    print(
        f"GCS radio: {gcs_radio['radio_status']} RADIO_STATUS, buffer high water "
        f"{gcs_radio['high_water_bytes']} B of {SERIAL_BUFFER_BYTES}; "
        f"lowest txbuf {end['radios']['0']['radios'][0]['min_txbuf_pct']} %"
    )
