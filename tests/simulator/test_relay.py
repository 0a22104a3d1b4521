"""The UDP relay on loopback: forwarding both ways, collisions, statistics, endpoints."""

import asyncio
import socket

import pytest

from gcs.cli import build_parser
from gcs.sitl.relay import Endpoint, serve
from simulator.errors import RelayError
from simulator.radio import RadioParams
from simulator.radio_relay import stats_report


def _sock():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.setblocking(False)
    return s


async def _recv(loop, s, timeout=2.0):
    return await asyncio.wait_for(loop.sock_recvfrom(s, 2048), timeout)


async def _scenario(params):
    loop = asyncio.get_running_loop()
    gcs, boat_a, boat_b = _sock(), _sock(), _sock()
    stop, ready = asyncio.Event(), asyncio.get_running_loop().create_future()
    gcs_port = gcs.getsockname()[1]
    task = asyncio.ensure_future(
        serve(
            "udpin:127.0.0.1:0",
            f"udpout:127.0.0.1:{gcs_port}",
            params,
            seed=1,
            stop=stop,
            on_ready=ready.set_result,
        )
    )
    try:
        addrs = await asyncio.wait_for(ready, 2.0)
        relay_boats = addrs["boats"]
        boat_a.sendto(b"\xfd" + bytes(47), relay_boats)  # 48 bytes = 50 ms on the air
        data, relay_gcs = await _recv(loop, gcs)
        assert data == b"\xfd" + bytes(47)
        boat_b.sendto(b"B" * 20, relay_boats)  # a second boat is learnt too
        assert (await _recv(loop, gcs))[0] == b"B" * 20
        gcs.sendto(b"up" * 10, relay_gcs)  # downlink reaches every known boat
        assert (await _recv(loop, boat_a))[0] == b"up" * 10
        assert (await _recv(loop, boat_b))[0] == b"up" * 10
        # Two boats at once: their airtimes overlap.
        boat_a.sendto(bytes(96), relay_boats)
        boat_b.sendto(bytes(96), relay_boats)
        results = []
        for _ in range(2):
            try:
                results.append((await _recv(loop, gcs, timeout=0.5))[0])
            except TimeoutError:
                break
    finally:
        stop.set()
        core = await asyncio.wait_for(task, 2.0)
        for s in (gcs, boat_a, boat_b):
            s.close()
    return core, results


def test_relay_forwards_and_collides_on_loopback():
    core, results = asyncio.run(_scenario(RadioParams()))
    st = core.channel.stats
    assert results == [] and st.collisions == 2
    assert st.delivered == 3 and len(core.boat_peers) == 2  # the downlink frame counts once
    report = stats_report(core, 1.0)
    assert report["capacity_bytes_per_s"] == 960.0 and report["delivered"] == 3


def test_relay_with_csma_queues_instead():
    core, results = asyncio.run(_scenario(RadioParams(csma=True)))
    assert len(results) == 2 and core.channel.stats.collisions == 0


def test_endpoint_parsing_and_cli_arguments():
    assert Endpoint.parse("udpin:0.0.0.0:14560") == Endpoint("udpin", "0.0.0.0", 14560)
    assert Endpoint.parse("udpout://127.0.0.1:14550").port == 14550
    for bad in ("tcp:1.2.3.4:5", "udpin:14550", "udpin:host:notaport", "udpout:h:70000"):
        with pytest.raises(RelayError):
            Endpoint.parse(bad)
    args = build_parser().parse_args(
        [
            "link",
            "--boats-side",
            "udpin:0.0.0.0:1",
            "--gcs-side",
            "udpout:127.0.0.1:2",
            "--burst",
            "0.01,0.3",
            "--csma",
        ]
    )
    assert args.csma and args.baud == 9600.0 and args.burst == "0.01,0.3"
