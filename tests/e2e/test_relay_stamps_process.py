"""``oceano link --stamps`` as a real process on 127.0.0.1: a sender that sends two boats' frames
late on purpose, in one go, stamped with their slots, gets both through; the same two frames
unstamped are timed at their arrival and collide; what the GCS sends back reaches the boat that
stamps stamped with its delivery time, and a plain boat plain.

The radio is the 9.6 kbps transparent channel at real time (``--speed 1``): a 48-byte frame is
50 ms on the air, so two frames sent together overlap unless their stamps part them. Judged by
what arrives and by the relay's own statistics (``--stats-json``), never by the test's clock."""

from __future__ import annotations

import json
import socket
import time
from pathlib import Path

import pytest

from simulator.radio_relay import read_stamp, stamp_datagram
from tests.procs import free_port, oceano_process, wait_until

pytestmark = pytest.mark.e2e

BOUND_MS = 400.0  # how far back the relay believes a stamp: room for a loaded machine
LATE_S = 0.25  # how late the sender's turn comes after the first boat's slot


def _sock() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.setblocking(False)
    return s


def _received(s: socket.socket, into: list[bytes], senders: set | None = None) -> list[bytes]:
    """What has come to ``s`` so far (appended to ``into``; ``senders`` gets their addresses)."""
    while True:
        try:
            data, addr = s.recvfrom(2048)
        except BlockingIOError:
            return into
        into.append(data)
        if senders is not None:
            senders.add(addr)


def test_stamped_late_frames_keep_their_slots_and_plain_ones_are_timed_at_arrival(
    tmp_path: Path,
) -> None:
    boats_port = free_port()
    gcs, boat_a, boat_b, stock_c, stock_d = (_sock() for _ in range(5))
    relay_boats = ("127.0.0.1", boats_port)
    stats = tmp_path / "link.json"
    frame_a, frame_b = b"\xfd" + b"A" * 47, b"\xfd" + b"B" * 47  # 50 ms each on the air
    try:
        with oceano_process(
            "link",
            "--boats-side",
            f"udpin:127.0.0.1:{boats_port}",
            "--gcs-side",
            f"udpout:127.0.0.1:{gcs.getsockname()[1]}",
            "--stamps",
            "--stamp-bound",
            str(BOUND_MS),
            "--stats-json",
            str(stats),
            log=tmp_path / "link.log",
        ) as relay:
            log = tmp_path / "link.log"
            wait_until(lambda: "boats side" in log.read_text(), "the relay's sides", [relay])
            # One late turn sends it all at once, now: boat A's frame meant for LATE_S ago and
            # boat B's 80 ms after it, stamped with their slots, and the same two frames from two
            # stock boats, plain (timed at arrival: together, so they collide).
            now = time.monotonic()
            boat_a.sendto(stamp_datagram(frame_a, now - LATE_S), relay_boats)
            boat_b.sendto(stamp_datagram(frame_b, now - LATE_S + 0.08), relay_boats)
            stock_c.sendto(frame_a, relay_boats)
            stock_d.sendto(frame_b, relay_boats)
            at_gcs: list[bytes] = []
            relay_gcs: set = set()  # where the relay's GCS side sends from (udpout: ephemeral)
            wait_until(
                lambda: len(_received(gcs, at_gcs, relay_gcs)) >= 2,
                "both stamped frames at the GCS",
                [relay],
            )
            # They come a hold (the bound) after their air time, by when C's and D's has ended: a
            # marker sent now goes on the air after theirs, and comes after them unless they
            # collided.
            boat_a.sendto(stamp_datagram(b"\xfdmark", time.monotonic()), relay_boats)
            wait_until(lambda: b"\xfdmark" in _received(gcs, at_gcs), "the marker", [relay])
            assert at_gcs == [frame_a, frame_b, b"\xfdmark"]  # nothing of C's and D's
            # The GCS's answer: stamped for the boats that stamp, plain for the stock ones.
            (gcs_side,) = relay_gcs
            gcs.sendto(b"\xfdup" + bytes(9), gcs_side)
            at_a: list[bytes] = []
            at_c: list[bytes] = []
            wait_until(lambda: _received(boat_a, at_a), "the GCS's frame at boat A", [relay])
            wait_until(lambda: _received(stock_c, at_c), "the GCS's frame at boat C", [relay])
            t_mono, burst = read_stamp(at_a[0])
            assert burst == b"\xfdup" + bytes(9) and t_mono is not None
            assert t_mono <= time.monotonic()  # when the radio delivered it: not in the future
            assert at_c == [b"\xfdup" + bytes(9)]
        wait_until(stats.exists, "the relay's statistics")
        report = json.loads(stats.read_text())
    finally:
        for s in (gcs, boat_a, boat_b, stock_c, stock_d):
            s.close()
    st = report["stamps"]
    assert (st["stamped"], st["plain"], st["refused"]) == (3, 3, 0), st  # plain: C, D, the GCS
    assert st["clamped_early"] == 0 and st["clamped_order"] == 0, st
    assert st["lead_max_ms"] >= LATE_S * 1e3 - 1.0, st  # the late turn's 250 ms, believed
    assert report["per_side"]["boats"] == {"sent": 5, "delivered": 3, "collided": 2}, report
    assert report["collisions"] == 2 and st["delivered_stamped"] >= 1, report
