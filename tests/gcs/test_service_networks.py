"""Two MAVLink networks through the real service in-process: UDP links, the embedded Zenoh router,
a command. The boats are scripted sockets (they send samples and acknowledge every setup frame,
as a SITL boat does), not simulated boats: what is tested is the service's routing.

System 5 sails on network 0 and, a different boat, on network 1: the GCS keeps them apart as
vessels 5 and 1005 on Zenoh, and every uplink frame goes out on the vessel's own link, addressed
to system 5 there.
"""

from __future__ import annotations

import asyncio
import json
import socket
from dataclasses import replace

import zenoh

import dialect as mav
from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder, Frame, FrameParser
from gcs.bus import BusConfig, FleetBus, send_command
from gcs.config import GcsConfig, LinkConfig
from gcs.service.shell import GcsService
from tests.procs import free_tcp_port

SYSID = 5


async def _run(zport: int) -> tuple[dict, dict, dict]:
    cfg = GcsConfig(
        fleet="n",
        links=(
            LinkConfig("udpin:127.0.0.1:0", network=0),
            LinkConfig("udpin:127.0.0.1:0", network=1),
        ),
    )
    states: dict[str, list[dict]] = {}
    heard: dict[int, list] = {0: [], 1: []}  # network -> frames its boat received
    reply: dict = {}
    stop = asyncio.Event()
    with FleetBus(BusConfig(fleet="n", listen=(f"tcp/127.0.0.1:{zport}",))) as bus:
        service = GcsService(cfg, bus=bus)
        task = asyncio.create_task(service.run(stop))
        await service.ready.wait()
        gcs = {n: service.local_address(n) for n in (0, 1)}
        boats = {n: socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for n in (0, 1)}
        for s in boats.values():
            s.bind(("127.0.0.1", 0))
            s.setblocking(False)
        encs = {n: Encoder(SYSID, 1) for n in (0, 1)}
        parsers = {n: FrameParser(datagram=True) for n in (0, 1)}
        conf = BusConfig.client((f"tcp/127.0.0.1:{zport}",), fleet="n").to_zenoh()
        loop = asyncio.get_running_loop()

        def drain() -> None:
            """What the GCS sent each boat; the boat acknowledges the setup as a SITL boat does."""
            for n, s in boats.items():
                while True:
                    try:
                        data = s.recv(1024)
                    except BlockingIOError:
                        break
                    for ev in parsers[n].feed(data):
                        if not isinstance(ev, Frame):
                            continue
                        heard[n].append(ev)
                        if ev.msgid in (
                            mav.MAVLINK_MSG_ID_OCEANO_ORIGIN,
                            mav.MAVLINK_MSG_ID_OCEANO_LINK_PLAN,
                        ):
                            ref = (
                                ev.message.plan_id
                                if ev.msgid == mav.MAVLINK_MSG_ID_OCEANO_LINK_PLAN
                                else 0
                            )
                            s.sendto(
                                encs[n].encode(dm.UplinkAck(ev.msgid, ref, dm.Result.ACCEPTED)),
                                gcs[n],
                            )

        with zenoh.open(conf) as session:
            sub = session.declare_subscriber(
                "oceano/n/vessel/*/state",
                lambda sample: states.setdefault(str(sample.key_expr), []).append(
                    json.loads(sample.payload.to_bytes())
                ),
            )
            samples = realistic_samples(600)
            beacons_at_command = None  # network 0's beacons when the command reached network 1

            def beacons(n: int) -> int:
                return sum(f.msgid == mav.MAVLINK_MSG_ID_HEARTBEAT for f in heard[n])

            for k in range(0, 600, 5):  # until the command has gone out (2 s on an idle machine)
                for n, s in boats.items():
                    # the two boats sail apart: network 1's is 500 m east
                    batch = [replace(smp, x_m=smp.x_m + 500.0 * n) for smp in samples[k : k + 5]]
                    s.sendto(encs[n].encode(dm.SampleBatch(tuple(batch))), gcs[n])
                await asyncio.sleep(0.1)
                drain()
                if k == 100:  # the boats hold their slots by now: an operator holds vessel 1005
                    reply = await loop.run_in_executor(
                        None, send_command, session, "n", {"verb": "hold", "vessel": 1005}, 5.0
                    )
                if (
                    beacons_at_command is None
                    and k > 100
                    and any(f.message.msgname == "COMMAND_LONG" for f in heard[1])
                ):
                    beacons_at_command = beacons(0)
                if beacons_at_command is not None and beacons(0) >= beacons_at_command + 2:
                    # a whole cycle more on network 0 (two beacons): anything sent there arrived
                    break
            sub.undeclare()
        stop.set()
        await task
        for s in boats.values():
            s.close()
    return states, heard, reply


def test_one_system_id_on_two_networks_is_two_vessels_through_the_service() -> None:
    states, heard, reply = asyncio.run(_run(free_tcp_port()))
    a, b = states.get("oceano/n/vessel/5/state"), states.get("oceano/n/vessel/1005/state")
    assert a and b, sorted(states)
    assert (a[-1]["vessel"], a[-1]["network"], a[-1]["sysid"]) == (5, 0, SYSID)
    assert (b[-1]["vessel"], b[-1]["network"], b[-1]["sysid"]) == (1005, 1, SYSID)
    assert abs((b[-1]["x_m"] - a[-1]["x_m"]) - 500.0) < 5.0  # two boats, not one estimate
    assert reply["ok"] and reply["result"]["vessel"] == 1005 and reply["result"]["sysid"] == SYSID
    for n in (0, 1):
        names = {f.message.msgname for f in heard[n]}
        assert {"HEARTBEAT", "OCEANO_ORIGIN", "OCEANO_LINK_PLAN"} <= names, (n, names)
        targets = {
            f.message.target_system
            for f in heard[n]
            if hasattr(f.message, "target_system") and f.message.msgname != "OCEANO_JOIN_WINDOW"
        }  # the join window goes to all (0)
        assert targets == {SYSID}, (n, targets)
    holds = {
        n: [
            f
            for f in heard[n]
            if f.message.msgname == "COMMAND_LONG" and f.message.command == mav.MAV_CMD_DO_SET_MODE
        ]
        for n in (0, 1)
    }
    assert holds[1] and not holds[0]  # the command went out on network 1's link only
