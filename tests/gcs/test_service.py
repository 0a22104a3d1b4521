"""The GCS service on real sockets: UDP links, an embedded Zenoh router, MAVLink out, a tlog."""

from __future__ import annotations

import asyncio
import json
import socket
import threading
from pathlib import Path

import zenoh

import dialect as mav
from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.stream import Encoder, Frame, FrameParser
from gcs.bus import BusConfig, FleetBus
from gcs.config import GcsConfig, LinkConfig
from gcs.records.replay import replay_states
from gcs.service.shell import GcsService
from tests.procs import free_tcp_port, wait_until_async


async def _scenario(
    tmp_path: Path, zport: int, out_port: int, received: dict
) -> tuple[GcsService, list]:
    cfg = GcsConfig(
        fleet="t",
        links=(LinkConfig("udpin:127.0.0.1:0"),),
        mavlink_out=f"udpout:127.0.0.1:{out_port}",
        tlog=str(tmp_path / "gcs.tlog"),
        states_out=str(tmp_path / "states.jsonl"),
    )
    stop = asyncio.Event()
    with FleetBus(BusConfig(fleet="t", listen=(f"tcp/127.0.0.1:{zport}",))) as bus:
        service = GcsService(cfg, bus=bus)
        task = asyncio.create_task(service.run(stop))
        await service.ready.wait()
        host, port = service.local_address()
        conf = BusConfig.client((f"tcp/127.0.0.1:{zport}",), fleet="t").to_zenoh()
        boats = {sysid: socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for sysid in (1, 2)}
        for s in boats.values():
            s.bind(("127.0.0.1", 0))
            s.setblocking(False)
        uplink = []
        with zenoh.open(conf) as session:
            sub = session.declare_subscriber(
                "oceano/t/vessel/*/state",
                lambda sample: received.setdefault(str(sample.key_expr), []).append(
                    json.loads(sample.payload.to_bytes())
                ),
            )
            # Warm up until the subscription has reached the router (it propagates asynchronously).
            warm = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            warm_enc = Encoder(9, 1)
            warm_samples = iter(realistic_samples(100_000))

            def warmed() -> bool:
                warm.sendto(warm_enc.encode(next(warm_samples)), (host, port))
                return "oceano/t/vessel/9/state" in received

            await wait_until_async(warmed, "the subscription at the router")
            warm.close()
            received.pop("oceano/t/vessel/9/state", None)
            samples = realistic_samples(60)
            encs = {sysid: Encoder(sysid, 1) for sysid in boats}
            for k in range(0, 60, 5):
                for sysid, s in boats.items():
                    batch = dm.SampleBatch(tuple(samples[k : k + 5]))
                    s.sendto(encs[sysid].encode(batch), (host, port))
                    s.sendto(b"\xfd\x05garbage", (host, port))  # bad input on the same link
                await asyncio.sleep(0.15)  # the batches spread over more than one 1 s cycle

            def uplink_names() -> set[str]:  # what the boats heard so far
                for s in boats.values():
                    while True:
                        try:
                            uplink.append(s.recv(512))
                        except BlockingIOError:
                            break
                return {
                    e.message.msgname
                    for d in uplink
                    for e in FrameParser(datagram=True).feed(d)
                    if isinstance(e, Frame)
                }

            await wait_until_async(
                lambda: {"HEARTBEAT", "OCEANO_ORIGIN", "OCEANO_JOIN_WINDOW"} <= uplink_names(),
                "the beacon, the join window and the origins on the uplink",
            )
            await wait_until_async(
                lambda: (
                    sum(len(received.get(f"oceano/t/vessel/{b}/state", ())) for b in boats) >= 120
                ),
                "every estimate on the bus",
            )
            sub.undeclare()
            stop.set()
            await task
        for s in boats.values():
            s.close()
    return service, uplink


def test_service_fuses_publishes_logs_and_shows_mavlink_out(tmp_path: Path) -> None:
    zport = free_tcp_port()
    out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    out.bind(("127.0.0.1", 0))
    out.settimeout(0.1)
    received: dict = {}
    frames: list = []
    stop_reader = threading.Event()

    def read_out() -> None:
        parser = FrameParser(datagram=True)
        while not stop_reader.is_set():
            try:
                data = out.recv(1024)
            except OSError:
                continue
            frames.extend(e for e in parser.feed(data) if isinstance(e, Frame))

    reader = threading.Thread(target=read_out)
    reader.start()
    try:
        service, uplink = asyncio.run(_scenario(tmp_path, zport, out.getsockname()[1], received))
    finally:
        stop_reader.set()
        reader.join()
        out.close()
    # Every estimate of both boats reached the Zenoh subscriber (vessel 9 warmed it up).
    received.pop("oceano/t/vessel/9/state", None)
    assert {k: len(v) for k, v in received.items()} == {
        "oceano/t/vessel/1/state": 60,
        "oceano/t/vessel/2/state": 60,
    }
    assert received["oceano/t/vessel/1/state"][-1]["schema"] == "oceano.state/1"
    assert service.core.stats["bad_frames"] >= 12
    # The boats heard the beacon and their setup uplink.
    names = {
        e.message.msgname
        for d in uplink
        for e in FrameParser(datagram=True).feed(d)
        if isinstance(e, Frame)
    }
    # (the beacon, the join window, the origins; the link plans follow in the next cycle when the
    # join window took the room of the second)
    assert {"HEARTBEAT", "OCEANO_ORIGIN", "OCEANO_JOIN_WINDOW"} <= names, names
    # MAVLink out: one system per boat, positions from the fused state.
    systems = {f.sysid for f in frames if f.message.msgname == "HEARTBEAT"}
    assert systems == {1, 2, 9}
    gpi = [f.message for f in frames if f.message.msgname == "GLOBAL_POSITION_INT" and f.sysid == 1]
    assert gpi and all(
        f.message.type == mav.MAV_TYPE_SURFACE_BOAT
        for f in frames
        if f.message.msgname == "HEARTBEAT"
    )
    last = received["oceano/t/vessel/1/state"][-1]
    assert abs(gpi[-1].lat * 1e-7 - last["lat_deg"]) < 1e-4
    # Replaying the tlog gives the same fused states.
    live = [json.loads(line) for line in (tmp_path / "states.jsonl").read_text().splitlines()]
    live = [p for p in live if p["schema"] == "oceano.state/1"]
    replayed = list(replay_states(tmp_path / "gcs.tlog", service.core.config))
    live = [p for p in live if p["sysid"] != 9]
    replayed = [p for p in replayed if p["sysid"] != 9]
    assert len(replayed) == len(live) == 120
    for a, b in zip(live, replayed):
        assert (a["sysid"], a["t_s"], a["x_m"], a["y_m"], a["sigma_pos_m"]) == (
            b["sysid"],
            b["t_s"],
            b["x_m"],
            b["y_m"],
            b["sigma_pos_m"],
        )
