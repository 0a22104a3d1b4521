"""A flood of valid-checksum, wrong-key frames costs the GCS a few signature checks a datagram.

A real :class:`GcsService` holding the fleet key, on a UDP socket of loopback. Three genuine boats
send signed samples through one socket, as they do through one radio; an attacker socket sends
datagrams of 256 OCEANO_SAMPLEs in the boats' names with valid checksums, fresh timestamps and a
key the GCS does not hold (issue 32: each one cost 256 signature checks, 2.3-5.5 ms). The
service's clock is held still, so the attacker's refusal bucket refills by nothing and the
count of checks it earns is exact.
"""

from __future__ import annotations

import asyncio
import socket
import time
from pathlib import Path

from dialect import messages as dm
from dialect.budget import realistic_samples
from dialect.signing import create_key_file
from dialect.stream import Encoder
from gcs.config import GcsConfig, LinkConfig
from gcs.service.shell import GcsService

BOATS = (1, 2, 3)
ROUNDS = 20
FLOODS_PER_ROUND = 4
FRAMES_PER_FLOOD = 256
WRONG_KEY = bytes(range(50, 82))


def _floods() -> list[bytes]:
    encs = [Encoder(s, 1, signing_key=WRONG_KEY) for s in BOATS]
    batch = dm.split_batches(realistic_samples(5), 5)[0]
    return [
        b"".join(encs[i % len(encs)].encode(batch) for i in range(FRAMES_PER_FLOOD))
        for _ in range(FLOODS_PER_ROUND)
    ]


async def _until(predicate, what: str, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        await asyncio.sleep(0.01)


def test_wrong_key_floods_cost_a_few_checks_a_datagram_and_every_genuine_sample_is_fused(
    tmp_path: Path,
) -> None:
    key_file = tmp_path / "fleet.key"
    key = create_key_file(key_file)
    frozen_s = 1000.0  # GCS seconds: the clock never moves, so no bucket refills

    async def scenario() -> None:
        service = GcsService(
            GcsConfig(links=(LinkConfig("udpin:127.0.0.1:0"),), signing_key=str(key_file)),
            clock=lambda: frozen_s,
        )
        core = service.core
        stop = asyncio.Event()
        task = asyncio.create_task(service.run(stop))
        await service.ready.wait()
        radio = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        attacker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        attacker.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 22)
        encs = {s: Encoder(s, 1, signing_key=key) for s in BOATS}
        batches = {s: dm.split_batches(realistic_samples(5 * ROUNDS, seed=s), 5) for s in BOATS}
        floods = _floods()
        sent = 0
        try:
            for r in range(ROUNDS):
                for flood in floods:
                    attacker.sendto(flood, service.local_address())
                for s in BOATS:
                    genuine = encs[s].encode(batches[s][r])
                    # Through the radio the flood may share a datagram with a genuine frame: the
                    # frames ahead of its budget are kept.
                    radio.sendto(
                        genuine + floods[0] if s == 1 else genuine, service.local_address()
                    )
                sent += FLOODS_PER_ROUND + len(BOATS)
                await _until(
                    lambda sent=sent: service.stats.datagrams >= sent, f"{sent} datagrams read"
                )
            await _until(
                lambda: core.stats["samples"] == 5 * len(BOATS) * ROUNDS,
                "every genuine sample fused",
            )
            parser = core.parser("link0")
            floods_sent = ROUNDS * FLOODS_PER_ROUND
            # The attacker: 3 refusals a datagram until its 30-refusal burst is spent, then one.
            attacker_checks = 30 + (floods_sent - 10)
            # The radio: the same for its mixed datagrams, and its genuine frames pass all along.
            radio_checks = 30 + (ROUNDS - 10)
            assert (
                core.refused["bad_signature"] == attacker_checks + radio_checks
            )  # 256 a datagram before
            # Datagrams that came while their source's bucket was spent: the attacker's after its
            # 10th, the radio's after its 10th mixed one (boats 2 and 3 of that round, then all).
            assert parser.stats.source_spent == (floods_sent - 10) + (
                2 + len(BOATS) * (ROUNDS - 10)
            )
            assert parser.stats.flood_refused == floods_sent + ROUNDS
            assert (
                sum(parser.verifier.counts.values())
                == attacker_checks + radio_checks + len(BOATS) * ROUNDS
            )
            assert core.refused["replay"] == core.refused["unsigned"] == 0
            assert sorted(core.vessels) == list(BOATS)
        finally:
            radio.close()
            attacker.close()
            stop.set()
            await task

    asyncio.run(scenario())
