"""The GCS processes' tokens on real Zenoh sessions (loopback): claims, refusals, a token gone with
its session."""

from __future__ import annotations

import queue
import socket
import threading
import time

import pytest

from gcs.bus import BusConfig, FleetBus, send_command
from gcs.errors import NetworkClaimed
from gcs.mesh import Claim, ClaimSeen, GcsSeen, Presence, alive_names, owners
from tests.gcs.test_bus import WAIT_S, free_endpoint


def _next(events: queue.Queue, want) -> object:
    while True:
        ev = events.get(timeout=WAIT_S)
        if want(ev):
            return ev


class _LateRelay:
    """A TCP relay on 127.0.0.1 that starts listening only when :meth:`open` is called and then
    pipes every connection to ``target`` (host, port): a router that a peer cannot reach yet."""

    def __init__(self, target: tuple[str, int]) -> None:
        self.target = target
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            self.port = s.getsockname()[1]
        self._socks: list[socket.socket] = []

    def open(self) -> None:
        server = socket.create_server(("127.0.0.1", self.port))
        self._socks.append(server)
        threading.Thread(target=self._accept, args=(server,), daemon=True).start()

    def _accept(self, server: socket.socket) -> None:
        while True:
            try:
                a, _ = server.accept()
            except OSError:
                return
            b = socket.create_connection(self.target)
            self._socks += [a, b]
            for src, dst in ((a, b), (b, a)):
                threading.Thread(target=self._pipe, args=(src, dst), daemon=True).start()

    @staticmethod
    def _pipe(src: socket.socket, dst: socket.socket) -> None:
        try:
            while data := src.recv(65536):
                dst.sendall(data)
        except OSError:
            pass

    def close(self) -> None:
        for s in self._socks:
            try:
                s.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            s.close()


def test_a_peer_that_reaches_its_router_late_still_sees_the_claims_before_it_checks():
    # Zenoh opens a peer before its transport is up, and until then every liveliness query is
    # empty: two empty answers 0.1 s apart let a claimed network look free (CI, once). settle
    # waits for the transport first.
    endpoint = free_endpoint()
    with FleetBus(BusConfig(fleet="m", listen=(endpoint,))) as router:
        alpha = Presence(router.session, "m", "alpha").start()
        alpha.claim([1], term=1)
        host, port = endpoint.removeprefix("tcp/").split(":")
        relay = _LateRelay((host, int(port)))
        peer = FleetBus(
            BusConfig(
                fleet="m",
                mode="peer",
                connect=(f"tcp/127.0.0.1:{relay.port}",),
                listen=(),
                reconnect_period_s=(0.05, 0.1),
            )
        ).open()
        late = threading.Timer(0.5, relay.open)
        try:
            bravo = Presence(peer.session, "m", "bravo").start()
            late.start()
            t0 = time.monotonic()
            bravo.settle(WAIT_S, connects=True)
            assert time.monotonic() - t0 >= 0.5  # it waited for the relay
            with pytest.raises(NetworkClaimed, match="network 1: already owned by GCS 'alpha'"):
                bravo.check_free([1])
            bravo.close()
        finally:
            late.cancel()
            late.join()
            peer.close()
            relay.close()
        alpha.close()


def test_claims_are_seen_refused_when_taken_and_gone_with_their_session():
    endpoint = free_endpoint()
    with FleetBus(BusConfig(fleet="m", listen=(endpoint,))) as router:
        alpha = Presence(router.session, "m", "alpha").start()
        alpha.check_free([0, 1])
        alpha.claim([0, 1], term=1)
        peer = FleetBus(BusConfig(fleet="m", mode="peer", connect=(endpoint,), listen=())).open()
        bravo = Presence(peer.session, "m", "bravo").start()
        bravo.settle(WAIT_S, connects=True)
        with pytest.raises(
            NetworkClaimed, match="network 1: already owned by GCS 'alpha' \\(term 1\\)"
        ):
            bravo.check_free([1, 2])
        assert bravo.check_free([2, 3]) == {0: Claim(0, 1, "alpha"), 1: Claim(1, 1, "alpha")}
        bravo.claim([2], term=1)
        assert _next(alpha.events, lambda e: isinstance(e, ClaimSeen)) == ClaimSeen(
            Claim(2, 1, "bravo"), True
        )
        assert owners(router.session, "m") == {
            0: Claim(0, 1, "alpha"),
            1: Claim(1, 1, "alpha"),
            2: Claim(2, 1, "bravo"),
        }
        assert alive_names(router.session, "m") == {"alpha", "bravo"}
        peer.close()  # bravo's session ends without a word: its tokens go with it
        gone = {
            _next(alpha.events, lambda e: not getattr(e, "alive", getattr(e, "present", True)))
            for _ in range(2)
        }
        assert gone == {GcsSeen("bravo", False), ClaimSeen(Claim(2, 1, "bravo"), False)}
        assert set(owners(router.session, "m")) == {0, 1}
        alpha.release([1])
        assert set(owners(router.session, "m")) == {0}
        alpha.close()


def test_a_command_goes_to_the_owner_of_its_vessel_and_status_to_every_gcs():
    endpoint = free_endpoint()
    with (
        FleetBus(BusConfig(fleet="m", listen=(endpoint,))) as a,
        FleetBus(BusConfig(fleet="m", mode="peer", connect=(endpoint,), listen=())) as b,
    ):
        for bus, name, net in ((a, "alpha", 0), (b, "bravo", 1)):
            presence = Presence(bus.session, "m", name).start()
            presence.claim([net], term=1)
            bus.serve_commands(
                lambda req, name=name, net=net: {
                    "answered_by": name,
                    "vessels": [{"vessel": net * 1000 + 1, "network": net}],
                    "stats": {"n": 1},
                },
                gcs_name=name,
            )
        with FleetBus(
            BusConfig(fleet="m", mode="client", connect=(endpoint,), listen=())
        ) as client:
            for vid, who in ((1, "alpha"), (1001, "bravo"), (1002, "bravo")):
                reply = send_command(client, None, {"verb": "hold", "vessel": vid}, WAIT_S)
                assert reply["result"]["answered_by"] == who
            merged = send_command(client, None, {"verb": "status"}, WAIT_S)["result"]
            assert [(v["vessel"], v["gcs"]) for v in merged["vessels"]] == [
                (1, "alpha"),
                (1001, "bravo"),
            ]
            assert merged["stats"] == {"n": 2}
