"""The UDP link yields by time: a burst of costly datagrams cannot hold the event loop."""

from __future__ import annotations

import asyncio
import itertools
import socket
import time

from gcs.link.transports import UdpLink, open_link

COST_S = 0.001  # what the callback spends per datagram (a busy wait: it must not yield)


def test_a_wake_up_ends_after_its_time_budget_and_the_rest_follows_in_order() -> None:
    async def main():
        got: list[int] = []
        ticks: list[int] = []  # datagrams handled when each timer callback ran

        def on_data(data: bytes, addr) -> None:
            end = time.perf_counter() + COST_S
            while time.perf_counter() < end:
                pass
            got.append(data[0])

        link = await open_link("udpin:127.0.0.1:0", on_data)
        assert isinstance(link, UdpLink)
        loop = asyncio.get_running_loop()
        stop = loop.create_future()

        def tick() -> None:
            ticks.append(len(got))
            if len(got) < 60:
                loop.call_soon(tick)  # runs in the loop's next iteration, as a due timer does
            elif not stop.done():
                stop.set_result(None)

        peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        peer.bind(("127.0.0.1", 0))
        for k in range(60):  # all queued before the loop looks: 60 ms of work
            peer.sendto(bytes([k]) * 30, link.local_address)
        loop.call_soon(tick)
        await asyncio.wait_for(stop, 5)
        assert got == list(range(60))  # nothing lost, in order
        gaps = [b - a for a, b in itertools.pairwise(ticks)]
        per_wake = round(link.BUDGET_S / COST_S)
        # Timers ran between wake-ups: never more than one budget's worth (and one more) between
        # them.
        assert max(gaps) <= per_wake + 2, gaps
        assert link.yields >= 60 // (per_wake + 2)
        link.close()
        peer.close()

    asyncio.run(main())


def test_cheap_datagrams_are_all_taken_in_one_wake_up() -> None:
    async def main():
        got: list[bytes] = []
        link = await open_link("udpin:127.0.0.1:0", lambda d, a: got.append(d))
        # What is tested is that no count caps a wake-up; the time budget is set out of reach so
        # that a loaded machine (CI's two cores) cannot make it the reason for stopping.
        link.BUDGET_S = 60.0
        peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        peer.bind(("127.0.0.1", 0))
        for k in range(1000):  # more than the old 256-per-wake-up cap
            peer.sendto(k.to_bytes(2, "little"), link.local_address)
        link._readable()  # one wake-up, called directly
        assert len(got) == 1000 and link.yields == 0
        link.close()
        peer.close()

    asyncio.run(main())
