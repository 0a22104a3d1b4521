"""The UDP link on real loopback sockets: every queued datagram per wake-up, both directions."""

from __future__ import annotations

import asyncio
import socket

import pytest

from gcs.link.transports import TransportError, UdpLink, open_link


def test_a_burst_reaches_the_callback_in_one_wake_up_and_replies_go_to_the_sender() -> None:
    async def main():
        got: list[tuple[bytes, object]] = []
        wakeups: list[int] = []
        link = await open_link("udpin:127.0.0.1:0", lambda data, addr: got.append((data, addr)))
        assert isinstance(link, UdpLink)
        reader = link._readable

        def counting():
            wakeups.append(len(got))
            reader()

        loop = asyncio.get_running_loop()
        loop.remove_reader(link._sock.fileno())
        loop.add_reader(link._sock.fileno(), counting)
        peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        peer.bind(("127.0.0.1", 0))
        peer.setblocking(False)
        for k in range(40):  # queued in the kernel before the loop looks
            peer.sendto(bytes([k]) * 20, link.local_address)
        for _ in range(50):
            await asyncio.sleep(0.01)
            if len(got) == 40:
                break
        assert [d[0] for d, _ in got] == list(range(40))  # all, in order
        assert len(wakeups) <= 2  # one wake-up took the burst (not one per datagram)
        assert got[0][1] == peer.getsockname() and link.last_peer == peer.getsockname()
        assert link.rx_bytes == 800
        assert link.send(b"reply") and peer.recv(100) == b"reply"
        link.close()
        assert not link.send(b"after close")
        peer.close()

    asyncio.run(main())


def test_udpout_sends_to_its_peer_and_a_bad_address_is_a_transport_error() -> None:
    async def main():
        peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        peer.bind(("127.0.0.1", 0))
        got = []
        link = await open_link(
            f"udpout:127.0.0.1:{peer.getsockname()[1]}", lambda d, a: got.append(d)
        )
        assert link.send(b"hello") and peer.recv(100) == b"hello"
        peer.sendto(b"back", link.local_address)
        for _ in range(50):
            await asyncio.sleep(0.01)
            if got:
                break
        assert got == [b"back"]
        link.close()
        peer.close()
        with pytest.raises(TransportError, match=r"udpin:203\.0\.113\.9"):
            await open_link("udpin:203.0.113.9:0", lambda d, a: None)  # not an address of this host

    asyncio.run(main())
